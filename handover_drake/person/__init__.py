"""The simulated person, apart from the robot: gaze participants (`participants`), the hand that takes
the object (`hand`) and what the monitor shows them, the scene's ground truth (`scene_truth`). The robot's
side never imports this package; the Diagram builder plugs the person into the robot's ports."""
