"""The parallel gripper's geometry, one home for each number (`models/gripper/parallel_gripper.sdf`).

A 2F-85-class gripper: 85 mm stroke, pads 22 mm wide and 36 mm deep, 6 mm thick on 15 mm fingers. The
SDF's finger joints travel 0-42.5 mm each (a test checks the stroke against it).
"""

STROKE_M = 0.085                # fully open, between the pads
PAD_HALF_DEPTH_M = 0.018        # the pads span +-18 mm along the approach about the grasp frame
PAD_FIELD_PAST_TIP_M = 0.003    # the pads' compliant collision boxes reach this far past their tips (the SDF)
PAD_MODULUS_PA = 2.0e6          # the pads' hydroelastic modulus (the SDF): their pressure rises by it over half
                                # their 6 mm thickness (a compliant box's field), 6.7e8 Pa for each metre pressed in
FINGER_HALF_WIDTH_M = 0.011     # ... and +-11 mm across it, along the pads' width
FINGER_THICKNESS_M = 0.021      # pad (6 mm) plus finger (15 mm) outside the pad face
GRASP_FRAME_IN_TOOL0_M = 0.135  # the grasp frame (between the pads' centres) along tool0's z
FINGER_BACK_M = 0.051           # the fingers reach back this far toward the palm
# The SDF's collision boxes of the gripper's base, in the grasp frame: (x, y, z) (low, high) bounds.
PALM_BOX = ((-0.06, 0.06), (-0.025, 0.025), (-0.123, -0.043))   # housing
CAMERA_BOX = ((-0.045, 0.045), (0.025, 0.065), (-0.1175, -0.0925))   # the wrist camera's mount
FORCE_LIMIT_N = 60.0            # each pad's squeeze at most, the gripper's own setting (a 2F-85: 20-235 N)
FINGER_KP_N_PER_M = 20000.0     # the fingers' position gain (implicit PD): the force saturates within 6 mm
PREGRASP_M = 0.10               # the pre-grasp: this far back along the approach from the grasp (planner's
                                # straight-line check, supervisor's waypoint, controller's approach corridor)
