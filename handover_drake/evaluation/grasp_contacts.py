"""What the gripper's pads actually touch, read from the plant's contact results (evaluation only).

Why a grasp failed is in its contacts: where on the pads the object is pinched, which way the
contact pushes it, how hard, over how big a patch, and how the object moved in the fingers while
they closed and while it was lifted. `grip_contacts` reads one instant; `pose_change` compares two
poses of the object in the gripper. Both read ground truth and are for the judge's records.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import HydroelasticContactRepresentation

FINGERS = {"left_finger": "left", "right_finger": "right", "gripper_base": "palm"}


def _mesh_vertices(surface) -> np.ndarray:
    mesh = surface.tri_mesh_W() if surface.is_triangle() else surface.poly_mesh_W()
    return np.array([mesh.vertex(i) for i in range(mesh.num_vertices())]).reshape(-1, 3)


def grip_contacts(plant, plant_context, contact_results, object_body, X_WG: np.ndarray) -> dict:
    """The contacts between the gripper and `object_body` now, in the grasp frame G (x closing, y along
    the pads' width, z along the approach, mm and N), and the object's other contacts (the table, other
    objects) by what they touch.

    Each gripper contact: finger, kind (hydroelastic or point), the patch's centroid and its extent
    along G's z and y (where on the pad it is pinched: the pads span z -18..18 mm), the mean normal,
    the force on the object, the patch's area."""
    R_GW = X_WG[:3, :3].T
    p_WG = X_WG[:3, 3]
    scene_inspector = plant.EvalSceneGraphInspector(plant_context)
    object_index = object_body.index()

    def body_of(geometry_id):
        return plant.GetBodyFromFrameId(scene_inspector.GetFrameId(geometry_id))

    def to_G(p_W):
        return R_GW @ (np.asarray(p_W, float) - p_WG)

    gripper, others = [], []
    for i in range(contact_results.num_hydroelastic_contacts()):
        info = contact_results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        body_M, body_N = body_of(surface.id_M()), body_of(surface.id_N())
        if object_index not in (body_M.index(), body_N.index()):
            continue
        other = body_N if body_M.index() == object_index else body_M
        # F_Ac_W acts on body A (M's body) at the centroid: the force on the object is it or its opposite.
        force_W = np.asarray(info.F_Ac_W().translational())
        if body_M.index() != object_index:
            force_W = -force_W
        vertices = _mesh_vertices(surface)
        local = (vertices - p_WG) @ R_GW.T if len(vertices) else np.zeros((0, 3))
        entry = {"with": FINGERS.get(other.name(), other.name()), "kind": "hydroelastic",
                 "p_G_mm": np.round(1000 * to_G(surface.centroid()), 1).tolist(),
                 "z_span_mm": np.round(1000 * np.array([local[:, 2].min(), local[:, 2].max()]), 1).tolist()
                 if len(local) else None,
                 "y_span_mm": np.round(1000 * np.array([local[:, 1].min(), local[:, 1].max()]), 1).tolist()
                 if len(local) else None,
                 "f_G_n": np.round(R_GW @ force_W, 2).tolist(),
                 "area_mm2": round(1e6 * float(surface.total_area()), 1)}
        (gripper if other.name() in FINGERS else others).append(entry)
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = info.bodyA_index(), info.bodyB_index()
        if object_index not in (a, b):
            continue
        other = plant.get_body(b if a == object_index else a)
        force_W = np.asarray(info.contact_force()) * (1.0 if b == object_index else -1.0)
        entry = {"with": FINGERS.get(other.name(), other.name()), "kind": "point",
                 "p_G_mm": np.round(1000 * to_G(info.contact_point()), 1).tolist(),
                 "f_G_n": np.round(R_GW @ force_W, 2).tolist()}
        (gripper if other.name() in FINGERS else others).append(entry)
    squeeze = {finger: sum(abs(c["f_G_n"][0]) for c in gripper if c["with"] == finger) for finger in ("left", "right")}
    return {"gripper": gripper, "others": [{"with": c["with"], "f_n": round(float(np.linalg.norm(c["f_G_n"])), 2)}
                                           for c in others],
            "squeeze_n": {finger: round(float(f), 2) for finger, f in squeeze.items()}}


def robot_touches(plant, plant_context, contact_results, robot_instances, ignore_instances=()) -> list[tuple[str, str]]:
    """(robot body, what it touches as "instance/body") for every contact now between a body of
    `robot_instances` and anything but the robot itself and `ignore_instances` (the table)."""
    inspector = plant.EvalSceneGraphInspector(plant_context)
    robot, ignored = set(robot_instances), set(ignore_instances) | set(robot_instances)

    def pair(body_a, body_b):
        if body_a.model_instance() not in robot:
            body_a, body_b = body_b, body_a
        if body_a.model_instance() not in robot or body_b.model_instance() in ignored:
            return None
        return body_a.name(), f"{plant.GetModelInstanceName(body_b.model_instance())}/{body_b.name()}"

    found = []
    for i in range(contact_results.num_hydroelastic_contacts()):
        surface = contact_results.hydroelastic_contact_info(i).contact_surface()
        found.append(pair(plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_M())),
                          plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_N()))))
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        found.append(pair(plant.get_body(info.bodyA_index()), plant.get_body(info.bodyB_index())))
    return sorted({f for f in found if f is not None})


def what_touches(plant, plant_context, body) -> list[str]:
    """Every body whose geometry overlaps `body`'s now, as "instance/body", sorted: the scene's own query
    on the present state (the plant's contact results of a discrete plant are sampled at its last step)."""
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    surfaces, points = query.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kPolygon)
    pairs = [(s.id_M(), s.id_N()) for s in surfaces] + [(p.id_A, p.id_B) for p in points]
    touching = set()
    for a, b in pairs:
        body_a, body_b = (plant.GetBodyFromFrameId(inspector.GetFrameId(g)) for g in (a, b))
        if body.index() in (body_a.index(), body_b.index()):
            other = body_b if body_a.index() == body.index() else body_a
            touching.add(f"{plant.GetModelInstanceName(other.model_instance())}/{other.name()}")
    return sorted(touching)


def pose_change(X_GO_before, X_GO_after) -> dict:
    """How the object moved in the gripper between two of its poses there: mm and degrees."""
    delta = X_GO_before.inverse() @ X_GO_after
    angle = float(np.degrees(np.arccos(np.clip((np.trace(delta.rotation().matrix()) - 1) / 2, -1.0, 1.0))))
    return {"moved_mm": round(1000 * float(np.linalg.norm(X_GO_after.translation() - X_GO_before.translation())), 1),
            "turned_deg": round(angle, 2)}


class GripRecorder:
    """Per try at a grasp: what the robot touched on the approach (`approach_touches`: its body, "target"
    or the other "instance/body", how many 0.1 s samples; a blocked approach), the pads' contacts when they
    had closed (`at_close`), the object's motion in the fingers while they closed and while it was lifted,
    and the contacts at the end (`finish`).
    `observe` is called as the simulation goes (it notes phase changes); poses are ground truth."""

    def __init__(self, plant, object_body, gripper_body, grasp_frame_in_gripper_m: float,
                 robot_instances=(), table_instances=()):
        self.plant, self.object_body, self.gripper_body = plant, object_body, gripper_body
        self.offset_m = grasp_frame_in_gripper_m
        self.robot_instances = tuple(robot_instances) or (gripper_body.model_instance(),)
        self.table_instances = tuple(table_instances)
        self.records: dict[int, dict] = {}
        self._approach: dict[int, dict] = {}      # per try: (robot body, what it touched) -> 0.1 s samples
        self._closing: dict[int, object] = {}
        self._closed: dict[int, object] = {}

    @classmethod
    def for_station(cls, station, object_body, grasp_frame_in_gripper_m: float) -> GripRecorder:
        """The recorder of a station's gripper on `object_body`, the arm and gripper its robot, the table ignored."""
        plant = station.plant
        return cls(plant, object_body, plant.GetBodyByName("gripper_base", station.gripper), grasp_frame_in_gripper_m,
                   (station.ur5e, station.gripper), (plant.GetModelInstanceByName("table"),))

    def _poses(self, context):
        plant_context = self.plant.GetMyContextFromRoot(context)
        X_WB = self.plant.EvalBodyPoseInWorld(plant_context, self.gripper_body)
        X_WO = self.plant.EvalBodyPoseInWorld(plant_context, self.object_body)
        return plant_context, X_WB, X_WB.inverse() @ X_WO

    def _contacts(self, plant_context, X_WB) -> dict:
        X_WG = X_WB.GetAsMatrix4()
        X_WG[:3, 3] += self.offset_m * X_WG[:3, 2]
        results = self.plant.get_contact_results_output_port().Eval(plant_context)
        return grip_contacts(self.plant, plant_context, results, self.object_body, X_WG)

    def observe(self, context, phase: str, attempt: int = 0) -> None:
        record = self.records.setdefault(attempt, {})
        if phase == "approach":                 # what the robot touches on the way down (a blocked approach)
            plant_context = self.plant.GetMyContextFromRoot(context)
            touching = self._approach.setdefault(attempt, {})
            for touch in robot_touches(self.plant, plant_context,
                                       self.plant.get_contact_results_output_port().Eval(plant_context),
                                       self.robot_instances, self.table_instances):
                touching[touch] = touching.get(touch, 0) + 1
        if phase == "grasp" and attempt not in self._closing:
            self._closing[attempt] = self._poses(context)[2]
        elif phase == "lift" and attempt not in self._closed:
            plant_context, X_WB, X_BO = self._poses(context)
            self._closed[attempt] = X_BO
            record["at_close"] = self._contacts(plant_context, X_WB)
            if attempt in self._closing:
                record["while_closing"] = pose_change(self._closing[attempt], X_BO)
        elif phase in ("transport", "present") and attempt in self._closed and "while_lifting" not in record:
            record["while_lifting"] = pose_change(self._closed[attempt], self._poses(context)[2])

    def _approach_touches(self, attempt: int) -> list[dict]:
        """The try's four most touched (robot body, what) pairs on the approach, the target named "target"."""
        target = f"{self.plant.GetModelInstanceName(self.object_body.model_instance())}/"
        return [{"robot": robot, "with": "target" if other.startswith(target) else other, "samples": n}
                for (robot, other), n in sorted(self._approach[attempt].items(), key=lambda item: -item[1])[:4]]

    def finish(self, context, attempt: int = 0) -> dict:
        """The record of `attempt`, with the contacts at the end (and the lift's motion, if it never ended);
        every try's record gets what the robot touched on its approach."""
        for tried in self._approach:
            if self._approach[tried]:
                self.records.setdefault(tried, {})["approach_touches"] = self._approach_touches(tried)
        record = self.records.setdefault(attempt, {})
        if attempt in self._closed:
            plant_context, X_WB, X_BO = self._poses(context)
            record["at_end"] = self._contacts(plant_context, X_WB)
            record.setdefault("while_lifting", pose_change(self._closed[attempt], X_BO))
        return record
