"""The face gaze estimator in a process of its own: MediaPipe's detection and its 478 landmarks turned into
Python objects run beside the simulation, not in its interpreter.

`ProcessGazeCore(recipe)` is a `GazeEstimatorCore` to its caller (`estimate(rgb)`, `close()`): each frame
goes down a pipe to a child process that built the real core from `recipe` (a picklable callable, e.g.
`live.GazeRecipe`: the scenario, the gaze net's name, the person's calibration) and comes back as its
`GazeEstimate`. The `GazeEstimator` system's asynchronous mode waits on the pipe from its worker thread, so
the simulation's interpreter only copies the frame (a 640 x 480 picture: under a millisecond); the same
frames give the same estimates as the core in-process (the synchronous mode stays repeatable).

A child that cannot build its core (MediaPipe or the net missing) raises `GazeWorkerError` with its reason
at the first estimate (or `start()`); one that dies or hangs later makes every later estimate "no face"
with the reason, and a frame whose estimate raises is that frame's "no face" (the estimator holds its last
ray, as with a face out of view): the robot is never left with a crashed Diagram.
"""

from __future__ import annotations

import pickle
import signal
import socket
import subprocess
import sys
import traceback
from multiprocessing.connection import Connection

import numpy as np

from handover_drake.perception.face_gaze import GazeEstimate

START_TIMEOUT_S = 120.0     # the child imports MediaPipe (and torch for a gaze net) and loads its models
FRAME_TIMEOUT_S = 5.0       # a frame the child has not answered by then: it is taken as hung and stopped


class GazeWorkerError(RuntimeError):
    """The gaze worker process could not build its estimator."""


def _serve(conn: Connection) -> None:   # pragma: no cover (runs in the child; tested through the pipe)
    """The child: the parent's import path, then the recipe; build the core, then answer each frame with its
    estimate until the parent closes the pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl+C is the parent's to handle: it stops the handover
    try:
        sys.path[:] = conn.recv()
        core = pickle.loads(conn.recv_bytes())()
    except BaseException as error:                   # noqa: BLE001 - any failure is reported, not raised here
        conn.send(("error", f"{type(error).__name__}: {error}"))
        return
    conn.send(("ready", None))
    try:
        while True:
            frame = conn.recv()
            if isinstance(frame, str):               # "close"
                break
            try:
                conn.send(("estimate", core.estimate(frame)))
            except Exception:                        # noqa: BLE001 - the parent holds its last ray and says why
                conn.send(("failed", traceback.format_exc(limit=3)))
    except (EOFError, OSError):                      # the parent is gone
        pass
    finally:
        core.close()


class ProcessGazeCore:
    """A `GazeEstimatorCore` run in a child process (see the module's docstring). `recipe()` builds the
    real core in the child; `start_timeout_s` bounds its start, `frame_timeout_s` each frame."""

    def __init__(self, recipe, start_timeout_s: float = START_TIMEOUT_S, frame_timeout_s: float = FRAME_TIMEOUT_S):
        # A fresh interpreter (`python -m` this module) on one end of a socket pair, not multiprocessing's
        # spawn: that would run the caller's own script again in the child when it has no `__main__` guard.
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen([sys.executable, "-m", __name__, str(theirs.fileno())],
                                         pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())
        self._conn.send(list(sys.path))
        self._conn.send_bytes(pickle.dumps(recipe))
        self._start_timeout_s, self._frame_timeout_s = start_timeout_s, frame_timeout_s
        self._ready = False
        self._stopped: str | None = None              # why the child no longer answers
        self._last: GazeEstimate | None = None
        self._failed = False                           # a frame's estimate has failed (said once)

    @property
    def alive(self) -> bool:
        """Whether the child still answers frames."""
        return self._stopped is None and self._process.poll() is None

    def _reply(self, timeout_s: float):
        if not self._conn.poll(timeout_s):
            return None
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            return None

    def start(self) -> None:
        """Wait until the child has built its estimator (the first estimate does, if this is not called);
        GazeWorkerError with the child's reason if it could not."""
        if not self._ready:
            self._start()

    def _start(self) -> None:
        reply = self._reply(self._start_timeout_s)
        if reply is None or reply[0] != "ready":
            self._process.kill()
            why = reply[1] if reply is not None else (
                f"no answer in {self._start_timeout_s:.0f} s" if self._process.poll() is None
                else f"it exited with code {self._process.returncode}")
            raise GazeWorkerError(f"the gaze worker process could not start its estimator: {why}")
        self._ready = True

    def _stop(self, why: str) -> None:
        self._stopped = why
        if self._process.poll() is None:
            self._process.kill()
        print(f"handover-drake: {why}; the gaze holds its last ray", file=sys.stderr)

    def estimate(self, rgb: np.ndarray | None) -> GazeEstimate:
        self.start()
        reply = self._exchange(rgb) if self._stopped is None else None
        if reply is None:
            return self._held(self._stopped)
        if reply[0] == "estimate":
            self._last = reply[1]
            return reply[1]
        if not self._failed:                          # this frame failed; the child goes on with the next
            print(f"handover-drake: a gaze estimate failed, the frame taken as no face:\n{reply[1]}", file=sys.stderr)
        self._failed = True
        return self._held("the gaze estimate of this frame failed")

    def _exchange(self, rgb: np.ndarray | None):
        """The child's reply to one frame; None, the worker stopped with why, when it has gone or hangs."""
        try:
            self._conn.send(None if rgb is None else np.ascontiguousarray(rgb))
        except (BrokenPipeError, OSError):
            self._stop(f"the gaze worker process exited (code {self._process.poll()})")
            return None
        reply = self._reply(self._frame_timeout_s)
        if reply is None:
            self._stop(f"the gaze worker process stopped answering (exit code {self._process.poll()})")
        return reply

    def _held(self, why: str) -> GazeEstimate:
        """No face this frame: the last ray held, with why."""
        if self._last is None:
            raise GazeWorkerError(f"the gaze worker process gave no estimate: {why}")
        return GazeEstimate(False, self._last.gaze_direction.copy(), self._last.head_position.copy(), reason=why)

    def close(self) -> None:
        """Stop the child after its frame (it releases MediaPipe's resources)."""
        if self._process.poll() is None:
            try:
                self._conn.send("close")
            except (BrokenPipeError, OSError):
                pass
            try:
                self._process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        self._conn.close()


if __name__ == "__main__":
    _serve(Connection(int(sys.argv[1])))
