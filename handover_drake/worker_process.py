"""A worker in a process of its own: an object built in a child interpreter from a picklable recipe, answering
one request at a time over a pipe. The live front end's heavy per-frame work runs there beside the simulation
(the gaze estimator, `perception.gaze_worker`; the monitor page's pictures, `monitor.picture_worker`), so the
simulation's interpreter only sends the request.

`WorkerProcess(recipe, method)`: the child runs `recipe()` and answers each request with
`getattr(built, method)(request)`. `call(request)` gives ("ok", answer) or ("failed", the traceback) when
the answer raised (the child goes on with the next request), and None once the child has gone or hangs
(`stopped` says why; it is killed). A child that cannot build its object is `WorkerError` with its reason at
`start()` (or the first call).
"""

from __future__ import annotations

import os
import pickle
import signal
import socket
import subprocess
import sys
import traceback
from multiprocessing.connection import Connection

# The child's niceness above its parent's: on two cores the simulation's own thread runs first when they
# contend and the worker takes what is left (a whole live handover 0.87-0.89 x realtime with the workers at
# 10, 0.77 at the parent's priority, interleaved).
NICE = int(os.environ.get("HANDOVER_DRAKE_WORKER_NICE", "10"))


class WorkerError(RuntimeError):
    """The worker process could not build what it serves."""


def _serve(conn: Connection) -> None:   # pragma: no cover (runs in the child; tested through the pipe)
    """The child: the parent's import path, then the recipe and the method; build, then answer each request
    until the parent closes the pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl+C is the parent's to handle: it stops the handover
    try:
        sys.path[:] = conn.recv()
        recipe, method, nice = pickle.loads(conn.recv_bytes())
        os.nice(nice)
        built = recipe()
        answer = getattr(built, method)
    except BaseException as error:                   # noqa: BLE001 - any failure is reported, not raised here
        conn.send(("error", f"{type(error).__name__}: {error}"))
        return
    conn.send(("ready", None))
    try:
        while True:
            request = conn.recv()
            if isinstance(request, str) and request == "close":
                break
            try:
                conn.send(("ok", answer(request)))
            except Exception:                        # noqa: BLE001 - the parent decides what a failure means
                conn.send(("failed", traceback.format_exc(limit=3)))
    except (EOFError, OSError):                      # the parent is gone
        pass
    finally:
        close = getattr(built, "close", None)
        if close is not None:
            close()


class WorkerProcess:
    """See the module's docstring. `start_timeout_s` bounds the child's start (its imports and models),
    `reply_timeout_s` each answer."""

    def __init__(self, recipe, method: str, start_timeout_s: float, reply_timeout_s: float, nice: int = NICE):
        # A fresh interpreter (`python -m` this module) on one end of a socket pair, not multiprocessing's
        # spawn: that would run the caller's own script again in the child when it has no `__main__` guard.
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen([sys.executable, "-m", __name__, str(theirs.fileno())],
                                         pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self._conn = Connection(ours.detach())
        self._conn.send(list(sys.path))
        self._conn.send_bytes(pickle.dumps((recipe, method, nice)))
        self._start_timeout_s, self._reply_timeout_s = start_timeout_s, reply_timeout_s
        self._ready = False
        self.stopped: str | None = None               # why the child no longer answers

    @property
    def pid(self) -> int:
        return self._process.pid

    @property
    def alive(self) -> bool:
        """Whether the child still answers."""
        return self.stopped is None and self._process.poll() is None

    @property
    def exited(self) -> bool:
        """Whether the child process has ended (closed, killed or crashed)."""
        return self._process.poll() is not None

    def _reply(self, timeout_s: float):
        if not self._conn.poll(timeout_s):
            return None
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            return None

    def start(self) -> None:
        """Wait until the child has built its object; WorkerError with the child's reason if it could not."""
        if self._ready:
            return
        reply = self._reply(self._start_timeout_s)
        if reply is None or reply[0] != "ready":
            self._process.kill()
            self.stopped = reply[1] if reply is not None else (
                f"no answer in {self._start_timeout_s:.0f} s" if self._process.poll() is None
                else f"it exited with code {self._process.returncode}")
            raise WorkerError(self.stopped)
        self._ready = True

    def started(self) -> bool:
        """Whether the child has built its object, without waiting; WorkerError if it could not."""
        if not self._ready and (self._conn.poll(0) or self._process.poll() is not None):
            self.start()
        return self._ready

    def call(self, request):
        """("ok", answer), ("failed", traceback), or None: the child has gone or hangs (`stopped` says which)."""
        self.start()
        if self.stopped is not None:
            return None
        try:
            self._conn.send(request)
        except (BrokenPipeError, OSError):
            self._stop(f"exited (code {self._process.poll()})")
            return None
        reply = self._reply(self._reply_timeout_s)
        if reply is None:
            self._stop(f"stopped answering (exit code {self._process.poll()})")
        return reply

    def _stop(self, why: str) -> None:
        """The child no longer answers: why, and it is killed if it still runs."""
        self.stopped = why
        if self._process.poll() is None:
            self._process.kill()

    def close(self) -> None:
        """Stop the child after its request (it releases what it built)."""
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
    # What it built is released (`_serve`): the interpreter's own teardown (freeing Drake's, numba's and
    # MediaPipe's modules, 0.4-0.7 s) would only keep the parent's `close` waiting.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
