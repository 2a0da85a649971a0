"""What the verbs share: the scenario flags, a run of a Diagram with a progress bar, Meshcat."""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from handover_drake.scenario import Scenario, load_scenario, with_overrides


def scenario_of(args) -> Scenario:
    """The scenario the flags name (`--scenario`), its objects replaced by the seeded randomizer's (`--seed`)."""
    scenario = load_scenario(args.scenario)
    return with_overrides(scenario, seed=args.seed, count=args.count)


def add_scenario_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", metavar="FILE", help="scenario YAML (default: the shipped default.yaml)")
    parser.add_argument("--seed", type=int, help="scene randomizer seed (replaces the scenario's objects)")
    parser.add_argument("--count", type=int, help="number of objects for the randomizer (8-10 in the paper)")


@contextmanager
def meshcat_recording(meshcat, record: Path | None):
    """Record what Meshcat shows while the block runs and save it as a static HTML replay to `record`
    (nothing without Meshcat or a file)."""
    recording = meshcat is not None and record is not None
    if recording:
        meshcat.StartRecording(set_visualizations_while_recording=True)
    yield
    if recording:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record.parent.mkdir(parents=True, exist_ok=True)
        record.write_text(meshcat.StaticHtml())


def run_simulation(diagram, duration_s: float, realtime_rate: float, progress: bool,
                   meshcat=None, record: Path | None = None):
    """Simulate `diagram` for `duration_s` (progress bar in 0.1 s steps); (simulator, wall seconds)."""
    from pydrake.systems.analysis import Simulator
    from tqdm import tqdm

    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    with meshcat_recording(meshcat, record):
        simulator.Initialize()
        start = time.perf_counter()
        steps = max(1, int(round(duration_s / 0.1)))
        bar = tqdm(range(1, steps + 1), desc=f"simulating {duration_s:g} s", unit="step", disable=not progress,
                   leave=False)
        for k in bar:
            simulator.AdvanceTo(duration_s * k / steps)
        wall = time.perf_counter() - start
    return simulator, wall


class MonitorSinks:
    """Where a run's monitor picture goes: the page (`--page`) and a recording (`--monitor-record DIR`)."""

    def __init__(self, server=None, recorder=None):
        from handover_drake.monitor.recording import Tee

        self.server, self.recorder = server, recorder
        present = [s for s in (server, recorder) if s is not None]
        self.sink = None if not present else present[0] if len(present) == 1 else Tee(*present)

    def close(self) -> None:
        if self.server is not None:
            self.server.close()
        if self.recorder is not None:
            self.recorder.close()
            print(f"monitor recording: {self.recorder.frames} pictures in {self.recorder.folder} "
                  f"(live --replay {self.recorder.folder})")


def monitor_sinks(args, **handlers) -> MonitorSinks:
    """The page (with the person's `handlers`: on_command, on_cancel) and the recording the flags ask for;
    the page's URL printed. Port `args.page_port` (8600 by default), a free one if it is taken."""
    server = recorder = None
    if getattr(args, "page", False):
        from handover_drake.monitor.server import MonitorServer

        try:
            server = MonitorServer(port=getattr(args, "page_port", 8600), **handlers)
        except OSError:
            server = MonitorServer(port=0, **handlers)
        print(f"monitor page: {server.url}")
    if getattr(args, "monitor_record", None):
        from handover_drake.monitor.recording import MonitorRecorder

        recorder = MonitorRecorder(args.monitor_record)
    return MonitorSinks(server, recorder)


class PhaseProgress:
    """A progress bar in simulated seconds with the supervisor's phase beside it; remembers when each
    phase began (`phases`). Call it as `progress(t, phase)` (`episode.simulate_episode`'s callback)."""

    def __init__(self, total_s: float, quiet: bool, desc: str = "handover"):
        from tqdm import tqdm

        self.phases: list[tuple[float, str]] = []
        self._bar = tqdm(total=round(total_s, 1), desc=desc, unit="sim s", disable=quiet, leave=False,
                         bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s {postfix}")

    def __call__(self, t: float, phase: str) -> None:
        if not self.phases or self.phases[-1][1] != phase:
            self.phases.append((t, phase))
            self._bar.set_postfix_str(phase)
        self._bar.n = round(t, 1)
        self._bar.refresh()

    def close(self) -> None:
        self._bar.close()

    def print_phases(self, end_s: float) -> None:
        for (t0, phase), (t1, _) in zip(self.phases, self.phases[1:] + [(end_s, "")]):
            print(f"  {phase:<10} {t0:5.1f} -> {t1:5.1f} s (sim)")


def write_run(out: Path, handover, context, result, record: Path | None, meshcat, args) -> int:
    """A finished run's summary picture and result.json in `out` (printed), Meshcat kept up if asked; the
    exit status (0: handed over)."""
    import json

    from handover_drake.evaluation.summary_figure import save_summary

    picture = save_summary(out / "summary.png", handover, context, result)
    (out / "result.json").write_text(json.dumps(result.as_dict(), indent=1, default=float))
    print(f"summary picture: {picture}; result: {out / 'result.json'}" + (f"; replay: {record}" if record else ""))
    keep_meshcat_up(meshcat, args)
    return 0 if result.success else 1


def keep_meshcat_up(meshcat, args) -> None:
    """With --meshcat, keep the server up until Ctrl+C (--wait, or by default from a terminal)."""
    if meshcat is not None and args.meshcat and (args.wait or (args.wait is None and sys.stdin.isatty())):
        print("Meshcat stays up; press Ctrl+C to quit.")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
