"""The memory allocator the simulations run on: jemalloc where the machine has it, glibc's otherwise.

A simulated step allocates and frees thousands of small blocks (Drake's contact pairs, Jacobians and
solver data, numpy's temporaries): under glibc's allocator `malloc`, `free` and their helpers were
12% of a warm episode's samples (`perf`), and the same episode ran in about 15% less CPU time with
jemalloc preloaded, every trial record the same field by field (`docs/EXPERIMENTS.md`). The allocator
must be in place before the process starts, so `handover-drake` starts itself again once with
``LD_PRELOAD`` naming it (`reexec_with_jemalloc`), and the processes it starts (evaluation workers, a
local Ray's) inherit it. Debian and Ubuntu ship it as ``libjemalloc2`` (`scripts/setup.sh` installs
it); without it everything runs as before on glibc's. ``HANDOVER_DRAKE_MALLOC=system`` keeps glibc's.
"""

from __future__ import annotations

import ctypes.util
import functools
import os
import sys
from pathlib import Path

CHOICE_VARIABLE = "HANDOVER_DRAKE_MALLOC"        # "jemalloc" (the default) or "system"
TRIED_VARIABLE = "HANDOVER_DRAKE_MALLOC_TRIED"   # set on the one restart: never a second
KNOWN_PATHS = ("/usr/lib/x86_64-linux-gnu/libjemalloc.so.2", "/usr/lib/aarch64-linux-gnu/libjemalloc.so.2",
               "/usr/lib64/libjemalloc.so.2", "/usr/local/lib/libjemalloc.so.2")


@functools.cache
def jemalloc_library() -> str | None:
    """The jemalloc shared library's path on this machine, None where there is none (or not on Linux)."""
    if not sys.platform.startswith("linux"):
        return None
    for path in KNOWN_PATHS:
        if Path(path).is_file():
            return path
    name = ctypes.util.find_library("jemalloc")
    return name or None


def wanted() -> bool:
    """Whether jemalloc is asked for (`CHOICE_VARIABLE` is not "system") and the machine has it."""
    return os.environ.get(CHOICE_VARIABLE, "jemalloc").strip().lower() != "system" and jemalloc_library() is not None


def in_use() -> str:
    """The allocator of this process: "jemalloc" if it is mapped in, else "system"."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return "system"
    return "jemalloc" if "jemalloc" in maps else "system"


def environment(env: dict[str, str] | None = None) -> dict[str, str]:
    """`env` (default this process's) with jemalloc first in ``LD_PRELOAD`` where it is wanted: what a
    process started from it runs on."""
    env = dict(os.environ if env is None else env)
    if not wanted():
        return env
    preload = [p for p in env.get("LD_PRELOAD", "").replace(":", " ").split() if p]
    if not any("jemalloc" in p for p in preload):
        env["LD_PRELOAD"] = " ".join([jemalloc_library(), *preload])
    return env


def reexec_with_jemalloc() -> None:
    """Start this process's command line again (`sys.orig_argv`: the interpreter's own options and the
    script or ``-m`` module kept), once, on jemalloc, where it is wanted and not already in use; returns only
    where it is not, and the command runs on on glibc's allocator."""
    if in_use() == "jemalloc" or not wanted() or os.environ.get(TRIED_VARIABLE):
        return
    env = {**environment(), TRIED_VARIABLE: "1"}
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execve(sys.executable, sys.orig_argv, env)
    except OSError:
        return
