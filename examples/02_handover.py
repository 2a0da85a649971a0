"""A whole handover in a few lines: the Diagram of Algorithm 3, run to the end, judged.

    python examples/02_handover.py [--seed 3] [--target banana]

The simulated person looks at the object and asks for it; the robot selects it from
gaze and words, plans a grasp that leaves the person's part free, picks it and hands it
over. Prints what each stage decided; see `handover-drake simulate --help` for Meshcat,
the replay and the summary picture.
"""

import argparse

from handover_drake.diagram import default_request, request_for_target
from handover_drake.evaluation.episode import run_episode
from handover_drake.person.scene_truth import render_view
from handover_drake.scenario import load_scenario, with_overrides


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, help="a randomized scene instead of the default one")
    parser.add_argument("--target", help="the object's class, e.g. banana (default: one with parts)")
    args = parser.parse_args()
    scenario = with_overrides(load_scenario(), seed=args.seed)
    view = render_view(scenario)                      # what the monitor shows
    request = default_request(scenario, view)
    if args.target:
        request = request_for_target(view, args.target, scenario)
    print(f'The person says "{request.command}" looking at {request.target}.')
    result, handover, _ = run_episode(scenario, request)
    print(f"selected {result.selected} (correct: {result.selected_correct}); grasp found: {result.grasp_ok}")
    print(f"outcome: {result.outcome}; stage times: {result.stages_s}")


if __name__ == "__main__":
    main()
