"""Find the observation pose: the wrist camera straight above the table centre.

    python -m handover_drake.observation [--scenario FILE] [--height 0.72]

Solves inverse kinematics on the arm-and-gripper plant so that the camera frame
sits ``height`` metres above the table centre, looks at it, and the image's down
axis points back toward the robot (so the monitor shows the table as the robot
sees it). Prints q; put it in the scenario's ``robot.observation_q``.
"""

from __future__ import annotations

import argparse

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from handover_drake.scenario import OBSERVATION_Q, Scenario, load_scenario
from handover_drake.station import make_arm_plant, table_pose


def solve_observation_pose(scenario: Scenario, height_m: float = 0.72) -> np.ndarray | None:
    """Joint angles putting the camera above the table centre, or None if unreachable."""
    plant = make_arm_plant(scenario)
    camera = plant.GetFrameByName("camera_frame")
    world = plant.world_frame()
    X_WT = table_pose(scenario)
    target = X_WT.translation()
    p_WC = target + X_WT.rotation().col(2) * height_m
    ik = InverseKinematics(plant)
    ik.AddPositionConstraint(camera, [0, 0, 0], world, p_WC - 0.002, p_WC + 0.002)
    ik.AddAngleBetweenVectorsConstraint(camera, [0, 0, 1], world, target - p_WC, 0.0, 0.01)
    toward_robot = np.asarray(scenario.robot.base_xyz) - target
    toward_robot[2] = 0.0
    ik.AddAngleBetweenVectorsConstraint(camera, [0, 1, 0], world, toward_robot, 0.0, 0.005)
    q = ik.q()
    prog = ik.get_mutable_prog()
    guess = np.zeros(plant.num_positions())
    guess[:6] = OBSERVATION_Q
    prog.AddQuadraticErrorCost(0.1 * np.eye(6), guess[:6], q[:6])
    prog.SetInitialGuess(q, guess)
    result = Solve(prog)
    return np.asarray(result.GetSolution(q)[:6]) if result.is_success() else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", help="scenario YAML (default: the shipped one)")
    parser.add_argument("--height", type=float, default=0.72, help="camera height above the table (m)")
    args = parser.parse_args(argv)
    q = solve_observation_pose(load_scenario(args.scenario), args.height)
    if q is None:
        print("no observation pose found at that height; try a lower --height")
        return 1
    print("observation_q: [" + ", ".join(f"{v:.4f}" for v in q) + "]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
