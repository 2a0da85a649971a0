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
