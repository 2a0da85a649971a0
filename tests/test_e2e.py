"""The whole handover: one episode end to end, a request for an object that is not there, and the
trial runner of the evaluations (resume without repeats or losses; workers give the same results)."""

import json
import os

import numpy as np
import pytest

from handover_drake.diagram import HandoverRequest
from handover_drake.evaluation.episode import run_episode
from handover_drake.evaluation.trials import WORKER_THREADS, ProcessEngine, engine, run_trials
from handover_drake.scenario import with_overrides


@pytest.fixture(scope="module")
def small_scene(default_scenario):
    return with_overrides(default_scenario, seed=3, count=6)


def test_one_whole_handover_puts_the_requested_object_in_the_persons_hand(small_scene):
    result, handover, _ = run_episode(small_scene)          # "Please give me the banana."
    assert result.selected_correct and result.grasp_ok
    assert result.success, result.outcome
    assert result.in_hand and result.phase == "done"
    assert result.clearance_ok and result.limits_held
    assert result.stages_s["perception_planning_s"] > 0 and result.stages_s["pick_s"] > 0
    # The grasp it closed on, as planned and as closed: a banana ~3.5 cm across, the fingers within 6 mm of
    # the planned width (the planner's 4 mm margin and the pads' give), and its weight holds in the pads.
    planned, closed = result.grasp["planned_width_mm"], result.grasp["closed_width_mm"]
    assert 10.0 < closed <= planned and planned - closed < 8.0, result.grasp
    assert 0.0 <= result.grasp["twist_ratio"] < 1.0


def test_an_object_that_is_not_there_ends_safely_with_the_reason(small_scene):
    # A class the robot knows, not on the table (a word it does not know is chosen by gaze instead).
    request = HandoverRequest("Hand me the hammer please.", "obj0_banana")
    result, handover, simulator = run_episode(small_scene, request)
    assert not result.success and result.phase == "failed"
    assert "no 'hammer' in view" in result.outcome
    state = handover.diagram.GetOutputPort("ur5e.state").Eval(simulator.get_context())
    assert np.abs(state[:6] - np.asarray(small_scene.robot.observation_q)).max() < 0.01   # the arm never left
    assert result.motion["pick_s"] == 0.0


calls = []


def square(spec: dict) -> dict:
    calls.append(spec["k"])
    return {"value": spec["k"] ** 2}


def test_an_interrupted_evaluation_resumes_without_repeating_or_losing_trials(tmp_path):
    specs = [{"k": k} for k in range(6)]
    log = tmp_path / "t.trials.jsonl"
    run_trials(specs[:3], square, log, progress=False)               # stopped after three
    with log.open("a") as f:
        f.write('{"spec": {"k": 3}, "res')                             # and a line cut short by the stop
    calls.clear()
    results = run_trials(specs, square, log, progress=False)
    assert calls == [3, 4, 5]                                          # only what was missing
    assert [r["value"] for r in results] == [0, 1, 4, 9, 16, 25]
    lines = log.read_text().splitlines()
    assert lines[3] == '{"spec": {"k": 3}, "res'                       # the cut line stays apart ...
    assert sorted(json.loads(line)["spec"]["k"] for line in lines[:3] + lines[4:]) == list(range(6))   # ... all in


def test_two_workers_give_the_same_results_as_one(tmp_path):
    specs = [{"k": k} for k in range(8)]
    one = run_trials(specs, square, tmp_path / "one.jsonl", workers=1, progress=False)
    two = run_trials(specs, square, tmp_path / "two.jsonl", workers=2, progress=False, start_method="fork")
    assert one == two


def threads_and_worker(spec: dict) -> dict:
    import numpy  # noqa: F401 - its OpenBLAS reads the limit at import

    return {"pid": os.getpid(), "threads": {name: os.environ.get(name) for name in WORKER_THREADS},
            "value": spec["k"] ** 2}


def test_one_pool_of_single_threaded_workers_runs_every_protocol_of_a_block(tmp_path, monkeypatch):
    # `evaluate --protocol all --workers 2`: the same two processes run the first protocol's trials and the
    # next's (their imports and models loaded once), each with one thread a library; a limit the user set stays.
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    specs = [{"k": k} for k in range(6)]
    with engine(ProcessEngine(2)):
        first = run_trials(specs, threads_and_worker, tmp_path / "a.jsonl", workers=2, progress=False)
        second = run_trials(specs, threads_and_worker, tmp_path / "b.jsonl", workers=2, progress=False)
    assert [r["value"] for r in first] == [r["value"] for r in second] == [k * k for k in range(6)]
    pids = {r["pid"] for r in first + second}
    assert len(pids) <= 2 and os.getpid() not in pids
    assert all(r["threads"] == {**WORKER_THREADS, "OMP_NUM_THREADS": "3"} for r in first + second)
    assert "OPENBLAS_NUM_THREADS" not in os.environ            # this process's own environment is put back
    assert sorted(json.loads(line)["spec"]["k"] for line in (tmp_path / "b.jsonl").read_text().splitlines()) == \
        list(range(6))


def test_an_e2e_episode_builds_one_station_and_renders_the_persons_view_on_it(monkeypatch):
    # The request is chosen from the person's view of the scene; that view is rendered on the station the
    # episode's Diagram then runs, not on a second one built for it (0.2 s an episode).
    from handover_drake import diagram
    from handover_drake import station as station_module
    from handover_drake.evaluation import episode
    from handover_drake.evaluation.e2e_protocol import episode_specs, run_e2e_episode

    built, handed = [], {}
    real_build = station_module.build_station

    def counting_build(*args, **kwargs):
        built.append(real_build(*args, **kwargs))
        return built[-1]

    def diagram_only(scenario, request, monitor=None, view=None, station=None):
        handed.update(view=view, station=station)
        diagram.build_handover_diagram(scenario, request, view=view, station=station)
        raise RuntimeError("stopped before the simulation")
    monkeypatch.setattr(station_module, "build_station", counting_build)
    monkeypatch.setattr(diagram, "build_station", counting_build)
    monkeypatch.setattr(episode, "run_episode", diagram_only)
    record = run_e2e_episode(episode_specs(1, 1, seed=0)[0])
    assert record["outcome"] == "error: RuntimeError: stopped before the simulation"
    assert len(built) == 1 and handed["station"] is built[0]
    assert {o.name for o in handed["view"].objects} <= {o.name for o in built[0].objects}


def test_an_object_the_hand_holds_out_past_the_tables_edge_is_in_its_hand_and_one_standing_on_the_table_is_not(
        default_scenario):
    """The judge's "in the person's hand": held where the hand took hold and touching nothing else. A spray
    bottle held by its trigger past the table's edge hangs with its base below the table top (e2e 70017/0
    with a better template fit, judged not handed over by the old 3 cm height rule); the same bottle
    where the hand holds it but standing on the table (settled 1 mm into it) is not handed over."""
    import dataclasses

    from pydrake.math import RigidTransform

    from handover_drake.diagram import hand_model_for
    from handover_drake.evaluation.episode import in_persons_hand
    from handover_drake.person.hand import HandState
    from handover_drake.scenario import ObjectPlacement
    from handover_drake.station import build_station

    scenario = dataclasses.replace(default_scenario, objects=[
        ObjectPlacement("spray_bottle", "blue", 1.0, [0.0, 0.0], 0.0)]).validate()
    station = build_station(scenario)
    plant, target = station.plant, station.objects[0].name
    model, body_index = hand_model_for(station, scenario, target, "trigger")
    body = plant.get_body(body_index)
    context = plant.GetMyMutableContextFromRoot(station.diagram.CreateDefaultContext())

    def held_at(p_WO, hand_offset=(0.0, 0.0, 0.0)):
        """The bottle upright at `p_WO`, the hand holding it `hand_offset` from where it took hold."""
        plant.SetFreeBodyPose(context, body, RigidTransform(np.asarray(p_WO, float)))
        X_WO = plant.EvalBodyPoseInWorld(context, body).GetAsMatrix4()
        grip = X_WO[:3, :3] @ model.p_O_hold + X_WO[:3, 3]
        hand = HandState("hold", 0.0, grip + hand_offset, None, grip.copy())
        hand = dataclasses.replace(hand, X_HO=np.linalg.inv(model.X_WH(dataclasses.replace(hand, p_WH=grip))) @ X_WO)
        return in_persons_hand(plant, context, body, model, hand)

    assert held_at([0.35, 0.61, -0.006])                     # past the edge (the table ends at y 0.25)
    assert not held_at([0.45, 0.0, -0.001])                  # on the table
    assert not held_at([0.35, 0.61, 0.05], (0.05, 0.0, 0.0))  # the hand 5 cm from where it took hold
