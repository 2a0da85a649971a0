"""`simulate`: a whole handover (the demo), or the station holding its pose; Meshcat live or recorded."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from handover_drake.cli.common import (
    PhaseProgress,
    add_scenario_flags,
    keep_meshcat_up,
    meshcat_recording,
    monitor_sinks,
    run_simulation,
    scenario_of,
    write_run,
)
from handover_drake.scenario import Scenario


def add(verbs) -> None:
    """The `simulate` verb's flags."""
    sim = verbs.add_parser("simulate", help="run a whole handover (the demo); watch it in Meshcat",
                           description="Simulate one handover: a simulated person looks at an object on the "
                                       "monitor and asks for it; the robot selects it, plans a grasp that leaves "
                                       "the person's part free, picks it and hands it over. Prints each stage's "
                                       "result and time; writes OUT/summary.png and OUT/result.json. With "
                                       "--meshcat, watch it live (the URL is printed); with --record FILE, save "
                                       "Meshcat's static HTML replay. --hold: only the station, the arm holding "
                                       "its observation pose.")
    add_scenario_flags(sim)
    sim.add_argument("--command", help='what the person says (default: e.g. "Hand me the mug, I want to hold '
                                       'the handle.")')
    sim.add_argument("--target", help="which object the person looks at: a class (mug) or an instance "
                                      "(obj3_mug); default: one with parts")
    sim.add_argument("--hold-part", help="the part the person takes it by (default: its usual part)")
    sim.add_argument("--unwilling", action="store_true", help="a person who never takes the object")
    sim.add_argument("--out", default="out/demo", help="folder for summary.png and result.json (default out/demo)")
    sim.add_argument("--hold", action="store_true", help="only the station holding its pose (no handover)")
    sim.add_argument("--duration", type=float, help="simulated seconds at most (default 45; 5 with --hold)")
    sim.add_argument("--meshcat", action="store_true", help="start Meshcat and show the simulation live")
    sim.add_argument("--record", metavar="OUT.html", help="save a static HTML replay (implies Meshcat)")
    sim.add_argument("--realtime-rate", type=float, help="target realtime rate (default 1 with --meshcat, "
                                                          "else as fast as possible)")
    sim.add_argument("--wait", action=argparse.BooleanOptionalAction, default=None,
                     help="keep Meshcat up after the run until Ctrl+C (default: when run from a terminal)")
    sim.add_argument("--page", action="store_true", help="serve the monitor page (what the person sees) on "
                                                          "localhost while it runs; its URL is printed")
    sim.add_argument("--monitor-record", metavar="DIR", help="keep the monitor page's pictures in DIR "
                                                             "(replay with `live --replay DIR`)")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=run)



def run(args) -> int:
    from pydrake.geometry import StartMeshcat

    scenario = scenario_of(args)
    meshcat = StartMeshcat() if (args.meshcat or args.record) else None
    if args.hold:
        from handover_drake.station import build_holding_diagram

        diagram, station = build_holding_diagram(scenario, meshcat)
        print(f"station: UR5e + gripper, {len(station.objects)} objects: "
              + ", ".join(f"{o.colour} {o.class_name}" for o in station.objects))
        if meshcat is not None:
            print(f"Meshcat: {meshcat.web_url()}")
        rate = args.realtime_rate if args.realtime_rate is not None else (1.0 if args.meshcat else 0.0)
        record = Path(args.record) if args.record else None
        _, wall = run_simulation(diagram, args.duration or 5.0, rate, not args.quiet, meshcat, record)
        print(f"simulated {args.duration or 5.0:.2f} s in {wall:.2f} s wall "
              f"(realtime factor {(args.duration or 5.0) / wall:.2f})")
        if record is not None:
            print(f"replay: {record}")
        keep_meshcat_up(meshcat, args)
        return 0
    return _simulate_handover(args, scenario, meshcat)


def _simulate_handover(args, scenario: Scenario, meshcat) -> int:
    """The whole handover (the demo): stage by stage results and times, a replay and a summary picture."""
    from handover_drake.diagram import (
        HandoverRequest,
        build_handover_diagram,
        default_request,
        request_for_target,
    )
    from handover_drake.episode import MAX_EPISODE_S, simulate_episode
    from handover_drake.evaluation.episode import EpisodeRecorder, judge
    from handover_drake.person.scene_truth import render_view
    from handover_drake.station import build_station

    start = time.perf_counter()
    station = build_station(scenario, meshcat)
    view = render_view(scenario, station)
    request = default_request(scenario, view)
    if args.target:
        try:
            request = request_for_target(view, args.target, scenario)
        except ValueError as error:
            print(f"error: --target {error}", file=sys.stderr)
            return 2
    if args.command is not None:
        request = HandoverRequest(args.command, request.target, args.hold_part or request.hold_part)
    elif args.hold_part:
        request = HandoverRequest(request.command, request.target, args.hold_part)
    if args.unwilling:
        request = HandoverRequest(request.command, request.target, request.hold_part, willing=False)
    print(f'the person looks at {request.target} and says: "{request.command}"')
    sinks = monitor_sinks(args)
    handover = build_handover_diagram(scenario, request, meshcat, monitor=sinks.sink, view=view, station=station)
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}")
    record = Path(args.record) if args.record else None
    rate = args.realtime_rate if args.realtime_rate is not None else (1.0 if args.meshcat else 0.0)
    progress = PhaseProgress(args.duration or MAX_EPISODE_S, args.quiet)
    recorder = EpisodeRecorder(handover)
    with meshcat_recording(meshcat, record):
        try:
            simulator = simulate_episode(handover, rate, progress, args.duration or MAX_EPISODE_S, (recorder,))
        finally:
            sinks.close()
    progress.close()
    context = simulator.get_context()
    result = judge(handover, context, time.perf_counter() - start, recorder)
    selection = handover.selector.GetOutputPort("selection").Eval(handover.selector.GetMyContextFromRoot(context))
    grasp = handover.planner.GetOutputPort("grasp").Eval(handover.planner.GetMyContextFromRoot(context))
    command = handover.parser.GetOutputPort("command").Eval(handover.parser.GetMyContextFromRoot(context))
    stages = result.stages_s
    print(f"  parse      object={command.object!r} part={command.part!r} holder={command.holder!r}")
    print(f"  select     {selection.object_label or '-'}: {selection.reason}  [{stages['selection_s']:.2f} s]")
    print(f"  grasp      {'ok' if grasp.ok else 'none'}: {grasp.reason}  [{stages['grasp_prediction_s']:.2f} s]")
    progress.print_phases(context.get_time())
    for note in result.notes:                    # grasps blocked or missed, a second look
        print(f"  note       {note}")
    tries = f"; {result.attempts} tries" if result.attempts > 1 else ""
    print(f"  result     {result.outcome}  (pick {stages['pick_s']:.1f} s, handover {stages['handover_s']:.1f} s "
          f"simulated; {result.wall_s:.1f} s wall{tries})")
    return write_run(Path(args.out), handover, context, result, record, meshcat, args)


