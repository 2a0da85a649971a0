"""Run one handover Diagram to its end: the supervisor done or failed, or a time cap.

`simulate_episode` is the robot's side only; what an evaluation records while it runs (the pads'
contacts, where the object lay as each try began) comes in as `observers`, and the judgement of the
result is `evaluation/episode.py`'s (it reads ground truth).
"""

from __future__ import annotations

from typing import Protocol

from handover_drake.diagram import HandoverDiagram

MAX_EPISODE_S = 45.0


class EpisodeObserver(Protocol):
    """Looks at the simulation every 0.1 s (`observe`) and once at its end (`finish`)."""

    def observe(self, context, state) -> None: ...

    def finish(self, context, state) -> None: ...


def simulate_episode(handover: HandoverDiagram, realtime_rate: float = 0.0, progress=None,
                     max_s: float = MAX_EPISODE_S, observers: tuple[EpisodeObserver, ...] = (), on_interrupt=None):
    """Run until the supervisor is done or failed (or `max_s`); returns the simulator. `progress(t, phase)`
    is called every 0.1 s; so is each observer, with the supervisor's state. `on_interrupt()`: what a first
    Ctrl+C does instead of ending the run (a live run asks the supervisor to stop, then runs on until it
    has); a second one ends it."""
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(handover.diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    simulator.Initialize()
    context = simulator.get_context()
    sup_context = handover.supervisor.GetMyContextFromRoot(context)
    state = handover.supervisor.state(sup_context)
    while context.get_time() < max_s:
        try:
            simulator.AdvanceTo(context.get_time() + 0.1)
        except KeyboardInterrupt:
            if on_interrupt is None:
                raise
            on_interrupt()
            on_interrupt = None
            simulator.Initialize()          # the interrupted step left the simulator's clock behind its context
        state = handover.supervisor.state(sup_context)
        for observer in observers:
            observer.observe(context, state)
        if progress is not None:
            progress(context.get_time(), state.phase)
        if state.phase in ("done", "failed"):
            simulator.AdvanceTo(context.get_time() + 0.5)          # the person settles with the object
            break
    for observer in observers:
        observer.finish(context, state)
    return simulator
