"""Motion quality of one run, from the loggers of `diagram.add_motion_loggers`.

Durations of the pick (approach, grasp, lift) and the handover (transport, present,
release), peak joint velocity, acceleration and jerk (finite differences of the logged
velocities at 100 Hz), the grasp frame's path length, and the smallest clearance of the
robot's spheres to the table, the person and the other objects; whether the joint
position and velocity limits held, the phase of the peak speed, and how much of its torque
limits the controller used (a clipped command is where the arm stops following it).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from handover_drake.supervision import PHASES

PICK_PHASES = ("approach", "grasp", "lift")
FREE_PHASES = ("approach", "lift", "transport", "retreat")
HANDOVER_PHASES = ("transport", "present", "release")


@dataclass(frozen=True)
class MotionReport:
    phases_s: dict[str, float]            # time spent in each phase
    pick_s: float
    handover_s: float
    peak_joint_speed_rad_s: float
    peak_joint_accel_rad_s2: float
    peak_joint_jerk_rad_s3: float         # all phases (closing on the object and the person's pull are impacts)
    peak_free_jerk_rad_s3: float          # in free motion: approach, lift, transport, retreat
    path_length_m: float
    min_clearance_m: dict[str, float]     # table, person, object
    joint_limits_held: bool
    speed_cap_held: bool
    final_phase: str
    peak_speed_phase: str = ""            # the phase the peak joint speed came in
    peak_torque_ratio: float | None = None   # the largest |torque| commanded over its joint's effort limit
    torque_limited_s: float | None = None    # time some joint's commanded torque sat at its limit (clipped)

    def as_dict(self) -> dict:
        return asdict(self)


def phase_durations(times: np.ndarray, phases: np.ndarray) -> dict[str, float]:
    """Seconds spent in each phase, from a sampled phase-index signal."""
    dt = np.diff(times, append=times[-1] + (times[-1] - times[-2] if len(times) > 1 else 0.0))
    out: dict[str, float] = {}
    for index, name in enumerate(PHASES):
        total = float(dt[np.round(phases) == index].sum())
        if total > 0:
            out[name] = round(total, 3)
    return out


def motion_report(times: np.ndarray, states: np.ndarray, phases: np.ndarray, clearances: np.ndarray,
                  grasp_pose, lower: np.ndarray, upper: np.ndarray, speed_cap: float,
                  torques: np.ndarray | None = None, effort_limits: np.ndarray | None = None) -> MotionReport:
    """`states` (12, T) q and v; `phases` (T,); `clearances` (3, T) table/person/object; grasp_pose(q) -> X_WG;
    `torques` (6, T') the controller's commands (sampled as the states), with the joints' `effort_limits`."""
    n = states.shape[0] // 2
    # A sample logged twice at one time (a simulator initialised again mid-run, after a live run's Ctrl+C) is
    # kept once: the rates below divide by the time between samples.
    if len(times) > 1 and np.any(np.diff(times) <= 0.0):
        keep = np.concatenate([[True], np.diff(times) > 0.0])

        def kept(a):
            return a if a is None or a.shape[-1] != keep.size else a[..., keep]

        times, states, phases, clearances, torques = (kept(a) for a in (times, states, phases, clearances, torques))
    q, v = states[:n], states[n:]
    dt = np.diff(times)
    accel = np.diff(v, axis=1) / dt if len(dt) else np.zeros((n, 0))
    jerk = np.diff(accel, axis=1) / dt[1:] if accel.shape[1] > 1 else np.zeros((n, 0))
    free = np.isin(np.round(phases[1:-1]).astype(int), [PHASES.index(p) for p in FREE_PHASES])
    free_jerk = np.abs(jerk[:, free[:jerk.shape[1]]]) if jerk.size else np.zeros((n, 0))
    positions = np.array([grasp_pose(q[:, k])[:3, 3] for k in range(0, q.shape[1], 5)])
    durations = phase_durations(times, phases)
    return MotionReport(
        phases_s=durations,
        pick_s=round(sum(durations.get(p, 0.0) for p in PICK_PHASES), 3),
        handover_s=round(sum(durations.get(p, 0.0) for p in HANDOVER_PHASES), 3),
        peak_joint_speed_rad_s=round(float(np.abs(v).max()), 4),
        peak_joint_accel_rad_s2=round(float(np.abs(accel).max()) if accel.size else 0.0, 3),
        peak_joint_jerk_rad_s3=round(float(np.abs(jerk).max()) if jerk.size else 0.0, 2),
        peak_free_jerk_rad_s3=round(float(free_jerk.max()) if free_jerk.size else 0.0, 2),
        path_length_m=round(float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()), 4),
        min_clearance_m={k: round(float(clearances[i].min()), 4) for i, k in enumerate(("table", "person", "object"))},
        joint_limits_held=bool(np.all(q >= lower[:, None] - 1e-6) and np.all(q <= upper[:, None] + 1e-6)),
        speed_cap_held=bool(np.abs(v).max() <= speed_cap * 1.02),
        final_phase=PHASES[int(round(phases[-1]))],
        peak_speed_phase=PHASES[int(round(phases[min(int(np.argmax(np.abs(v).max(axis=0))), len(phases) - 1)]))],
        **_torque_use(torques, effort_limits, times),
    )


def _torque_use(torques: np.ndarray | None, effort_limits: np.ndarray | None, times: np.ndarray) -> dict:
    """The peak commanded torque over its limit and how long some joint's command sat at the limit."""
    if torques is None or effort_limits is None or not np.size(torques):
        return {}
    ratio = np.abs(torques) / np.asarray(effort_limits, float)[:, None]
    dt = float(np.median(np.diff(times))) if len(times) > 1 else 0.0
    return {"peak_torque_ratio": round(float(ratio.max()), 3),
            "torque_limited_s": round(float((ratio.max(axis=0) >= 0.999).sum() * dt), 3)}


def report_from_loggers(motion, context) -> MotionReport:
    """The report of a `diagram.MotionDiagram` run, from its loggers in the root context."""
    logs = {k: logger.FindLog(context) for k, logger in motion.loggers.items()}
    state = logs["state"]
    policy = motion.controller.policy
    torques = logs["torque"].data() if "torque" in logs else None
    return motion_report(state.sample_times(), state.data(), logs["phase"].data()[0], logs["clearance"].data(),
                         motion.arm.grasp_pose, motion.arm.lower, motion.arm.upper, float(policy.cap.max()),
                         torques, motion.arm.effort_limits)
