"""The UR5e model: ROS names, the published DH kinematics, masses and limits."""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from handover_drake.station import UR5E_URDF, make_parser

DH_D = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
DH_A = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
DH_ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
          "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def dh_forward_kinematics(q):
    """The UR DH convention: T = prod Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    X = np.eye(4)
    for qi, d, a, alpha in zip(q, DH_D, DH_A, DH_ALPHA):
        c, s, ca, sa = np.cos(qi), np.sin(qi), np.cos(alpha), np.sin(alpha)
        X = X @ np.array([[c, -s * ca, s * sa, a * c], [s, c * ca, -c * sa, a * s],
                          [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])
    return X


@pytest.fixture(scope="module")
def arm():
    plant = MultibodyPlant(0.0)
    model = make_parser(plant).AddModels(str(UR5E_URDF))[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link"))
    plant.Finalize()
    return plant, model


def test_tool0_matches_the_dh_table_at_random_configurations(arm):
    plant, _ = arm
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        plant.SetPositions(context, q)
        X_BT = plant.CalcRelativeTransform(context, plant.GetFrameByName("base"), plant.GetFrameByName("tool0"))
        worst = max(worst, np.abs(X_BT.GetAsMatrix4() - dh_forward_kinematics(q)).max())
    assert worst < 1e-6


def test_frames_and_joints_have_ros_names(arm):
    plant, model = arm
    for frame in ("base_link", "base", "tool0", "flange", "shoulder_link", "wrist_3_link"):
        assert plant.HasFrameNamed(frame, model)
    assert [plant.get_joint(i).name() for i in plant.GetJointIndices(model)
            if plant.get_joint(i).num_positions() == 1] == JOINTS


def test_published_masses_limits_and_rotor_inertia(arm):
    plant, model = arm
    masses = {n: plant.GetBodyByName(n).default_mass() for n in
              ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")}
    assert masses == pytest.approx({"shoulder_link": 3.761, "upper_arm_link": 8.058, "forearm_link": 2.846,
                                    "wrist_1_link": 1.37, "wrist_2_link": 1.3, "wrist_3_link": 0.365})
    joints = [plant.GetJointByName(n) for n in JOINTS]
    upper = [j.position_upper_limits()[0] for j in joints]
    assert upper == pytest.approx([2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi])
    assert [j.velocity_upper_limits()[0] for j in joints] == pytest.approx([np.pi] * 6)
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(model)]
    assert [a.effort_limit() for a in actuators] == pytest.approx([150, 150, 150, 28, 28, 28])
    assert all(a.default_rotor_inertia() > 0 for a in actuators)


def test_collision_geometry_is_capsules(arm):
    plant, _ = arm
    from pydrake.geometry import Capsule, Role, SceneGraph
    scene_graph = SceneGraph()
    plant2 = MultibodyPlant(0.0)
    plant2.RegisterAsSourceForSceneGraph(scene_graph)
    make_parser(plant2).AddModels(str(UR5E_URDF))
    plant2.Finalize()
    inspector = scene_graph.model_inspector()
    moving = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    for name in moving:
        frame = plant2.GetBodyFrameIdOrThrow(plant2.GetBodyByName(name).index())
        shapes = [inspector.GetShape(g) for g in inspector.GetGeometries(frame, Role.kProximity)]
        assert shapes and all(isinstance(s, Capsule) for s in shapes), name
