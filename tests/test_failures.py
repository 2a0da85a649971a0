"""The failure taxonomy names what a failed trial's contact record says."""

import json

from handover_drake.evaluation.failures import failure_class, main


def pad(finger, z_span, force=40.0):
    return {"with": finger, "kind": "hydroelastic", "p_G_mm": [0, 0, sum(z_span) / 2], "z_span_mm": z_span,
            "y_span_mm": [-11, 11], "f_G_n": [force, 0, 0], "area_mm2": 100.0}


def test_a_clamp_pinched_at_the_pads_tips_that_turned_on_the_lift():
    result = {"success": False, "reason": "the object slipped or dropped during lift",
              "contacts": {"at_close": {"gripper": [pad("left", [11.7, 18.1]), pad("right", [14.5, 18.1])],
                                        "others": []},
                           "while_closing": {"moved_mm": 4.1, "turned_deg": 4.3},
                           "while_lifting": {"moved_mm": 31.8, "turned_deg": 48.4}}}
    assert failure_class(result) == "pinched at the pads' tips; turned in the pads on the lift"


def test_an_object_on_one_pad_against_the_table_and_a_can_too_wide():
    one_pad = {"success": False, "reason": "slipped 2.4 cm",
               "contacts": {"at_close": {"gripper": [pad("left", [-1.4, 18.0])],
                                         "others": [{"with": "table_top", "f_n": 3.0}]},
                            "while_lifting": {"moved_mm": 12.0, "turned_deg": 2.0}}}
    assert failure_class(one_pad) == "on one pad; touching table_top; slid in the pads on the lift"
    can = {"success": False, "reason": "no grasp: the fish can is 8.7 cm across, the gripper opens 8.5 cm"}
    assert failure_class(can) == "no grasp: wider than the stroke"


def test_an_episodes_last_try_is_classified_and_the_counts_printed(tmp_path, capsys):
    episode = {"success": False, "outcome": "the object slipped or dropped during transport",
               "contacts": {"0": {"at_close": {"gripper": [pad("left", [0, 18]), pad("right", [0, 18])],
                                               "others": []}, "while_lifting": {"moved_mm": 1, "turned_deg": 0}},
                            "1": {"at_close": {"gripper": [pad("left", [0, 18]), pad("right", [0, 18])],
                                               "others": []}, "while_lifting": {"moved_mm": 2, "turned_deg": 30}}}}
    assert failure_class(episode) == "turned in the pads on the lift"
    log = tmp_path / "e2e.trials.jsonl"
    log.write_text("\n".join(json.dumps({"spec": {"k": k}, "result": r})
                             for k, r in enumerate([episode, {"success": True}, episode])) + "\n")
    assert main([str(log)]) == 0
    out = capsys.readouterr().out
    assert "1 of 3 succeeded" in out and "  2  turned in the pads on the lift" in out


def test_a_blocked_approach_says_what_the_robot_touched_on_the_way_down():
    blocked = {"success": False, "outcome": "every grasp was blocked on the approach (4 tried)",
               "contacts": {"0": {"approach_touches": [{"robot": "left_finger", "with": "obj3_frying_pan/body",
                                                        "samples": 31}]}}}
    assert failure_class(blocked) == ("never closed: every grasp was blocked on the approach; the left_finger "
                                      "touched a neighbour on the approach")
    missed = {"success": False, "outcome": "the object slipped or dropped during lift",
              "contacts": {"0": {"approach_touches": [{"robot": "gripper_base", "with": "target", "samples": 3}],
                                 "at_close": {"gripper": [pad("left", [0, 18]), pad("right", [0, 18])], "others": []},
                                 "while_lifting": {"moved_mm": 20.0, "turned_deg": 2.0}}}}
    assert failure_class(missed) == "slid in the pads on the lift; the gripper_base touched the target on the approach"


def test_the_robots_touches_name_its_body_and_what_it_touches_but_the_table():
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
    from pydrake.multibody.tree import SpatialInertia
    from pydrake.systems.framework import DiagramBuilder

    from handover_drake.evaluation.grasp_contacts import robot_touches

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)          # continuous: contacts reported at once
    bodies = {}
    for name, z in (("robot", 0.0), ("mug", 0.09), ("table", -0.09)):        # each 10 cm, 1 cm overlaps
        instance = plant.AddModelInstance(name)
        body = plant.AddRigidBody("link", instance, SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
        plant.RegisterCollisionGeometry(body, RigidTransform(), Box(0.1, 0.1, 0.1), "box", CoulombFriction(0.5, 0.5))
        bodies[name] = (instance, body, z)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    for instance, body, z in bodies.values():
        plant.SetFreeBodyPose(plant_context, body, RigidTransform([0.0, 0.0, z]))
    results = plant.get_contact_results_output_port().Eval(plant_context)
    robot, table = bodies["robot"][0], bodies["table"][0]
    assert robot_touches(plant, plant_context, results, (robot,), (table,)) == [("link", "mug/link")]
    assert robot_touches(plant, plant_context, results, (robot,)) == [("link", "mug/link"), ("link", "table/link")]
