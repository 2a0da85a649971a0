"""Running many trials: one JSON line per finished trial, resume, parallel workers, or a Ray cluster.

`run_trials(specs, run_one, log_path)` skips the specs whose key already has a line in
`log_path` (an interrupted run resumes where it stopped, nothing repeated or lost),
appends each result as soon as it is done, and with `workers > 1` runs trials in
separate processes (each trial is seeded by its spec, so the results do not depend on
how many workers ran them). Results come back in the order of `specs`.

`with engine(ProcessEngine(workers)):` runs every trial inside on one pool of worker processes kept for the
block (`evaluate` does), `with engine(RayEngine(address)):` every trial as a Ray task instead (`evaluate --engine ray`):
the same records, written as each task finishes; a task that raises or whose worker dies is tried once
more, then recorded as an error with its traceback.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import sys
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Self

RAY_EXTRA = "Ray is not installed: pip install '.[cluster]' (ray==2.60.0), or run with --workers N"
# A worker process runs one trial at a time on one core: left to themselves OpenBLAS, torch (OpenMP), Open3D,
# numba and Mesa's llvmpipe each start a thread a core in every worker, and N workers on N cores then fight
# over them. A variable the user set is kept.
WORKER_THREADS = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                         "NUMBA_NUM_THREADS", "LP_NUM_THREADS")}


def worker_environment(allocator_path: bool = True) -> dict[str, str]:
    """The thread limits a worker starts with (`WORKER_THREADS`), but for what the user set, and (with
    `allocator_path`: a worker of this machine) its allocator, jemalloc where the machine has it
    (`allocator.environment`: ``LD_PRELOAD``)."""
    from handover_drake import allocator

    preload = allocator.environment().get("LD_PRELOAD") if allocator_path else None
    return {**{name: os.environ.get(name, value) for name, value in WORKER_THREADS.items()},
            **({"LD_PRELOAD": preload} if preload else {})}


@contextlib.contextmanager
def _workers_single_threaded():
    """Within the block, processes started here inherit `worker_environment()`; this process's own is put back
    after (its libraries read theirs at import, long before)."""
    saved = {name: os.environ.get(name) for name in (*WORKER_THREADS, "LD_PRELOAD")}
    os.environ.update(worker_environment())
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class RayEngine:
    """Trials as Ray tasks on a local Ray (`address` None: started here with `num_cpus`) or a cluster
    (`auto`, ``ray://host:port``). Local workers get this process's ``sys.path`` (the package as installed or
    checked out here); on a cluster, install the package on every machine (a shared install)."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None):
        try:
            import ray
        except ImportError:
            raise RuntimeError(RAY_EXTRA) from None
        self._ray = ray
        self.address, self.num_cpus = address, num_cpus

    def __enter__(self) -> Self:
        ray = self._ray
        if not ray.is_initialized():
            env = {"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p), **worker_environment()}} \
                if self.address is None else {"env_vars": worker_environment(allocator_path=False)}
            ray.init(address=self.address, num_cpus=self.num_cpus if self.address is None else None,
                     include_dashboard=False, log_to_driver=False, runtime_env=env)
            self._started = True
        else:
            self._started = False
        return self

    def __exit__(self, *exc) -> None:
        if self._started:
            self._ray.shutdown()

    def map(self, run_one: Callable[[dict], dict], todo: list[dict]) -> Iterator[tuple[dict, dict]]:
        """(spec, result) as each task finishes; a task that fails twice gives an error record."""
        ray = self._ray
        task = ray.remote(max_retries=1, retry_exceptions=True)(_run_guarded)
        pending = {task.remote(run_one, spec): spec for spec in todo}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            spec = pending.pop(ready[0])
            try:
                result = ray.get(ready[0])
            except Exception as error:                # noqa: BLE001 - Ray wraps what the task raised or died of
                cause = getattr(error, "cause", None)   # a RayTaskError carries the task's own exception
                result = error_record(cause if isinstance(cause, BaseException) else error,
                                      _plain(str(error)) or traceback.format_exc())
            yield spec, result


class ProcessEngine:
    """Trials in `workers` processes of this machine, kept for the whole block: `evaluate --protocol all` runs
    every protocol on the one pool, so a worker imports and loads its models once, not once a protocol. Each
    worker single-threaded (`WORKER_THREADS`) and on jemalloc where the machine has it; results as each trial
    finishes."""

    def __init__(self, workers: int, start_method: str = "spawn"):
        self.workers, self.start_method = workers, start_method

    def __enter__(self) -> Self:
        with _workers_single_threaded():
            self._pool = multiprocessing.get_context(self.start_method).Pool(self.workers)
        return self

    def __exit__(self, error_type, *exc) -> None:
        if error_type is None:
            self._pool.close()
        else:                                   # an interruption: the workers stop with it
            self._pool.terminate()
        self._pool.join()

    def map(self, run_one: Callable[[dict], dict], todo: list[dict]) -> Iterator[tuple[dict, dict]]:
        yield from self._pool.imap_unordered(_paired, [(run_one, spec) for spec in todo])


def _paired(job: tuple[Callable[[dict], dict], dict]) -> tuple[dict, dict]:
    run_one, spec = job
    return spec, run_one(spec)


def _plain(text: str) -> str:
    """Ray's messages without their terminal colours."""
    import re

    return re.sub(r"\x1b\[[0-9;]*m", "", text)


def _run_guarded(run_one: Callable[[dict], dict], spec: dict) -> dict:
    return run_one(spec)


def error_record(error: BaseException, trace: str) -> dict:
    """What a trial that could not run leaves on record: a failure, why, and where."""
    return {"success": False, "outcome": f"error: {type(error).__name__}: {str(error).splitlines()[0][:300]}",
            "traceback": trace[-4000:], "stages_s": {}, "request": {}, "motion": {}}


_ENGINE: list = []


@contextlib.contextmanager
def engine(runner):
    """Within the block, `run_trials` runs on `runner` (a `RayEngine` or a `ProcessEngine`); None: each
    `run_trials` on its own `workers`."""
    if runner is None:
        yield None
        return
    with runner:
        _ENGINE.append(runner)
        try:
            yield runner
        finally:
            _ENGINE.pop()


def trial_key(spec: dict) -> str:
    return json.dumps(spec, sort_keys=True)


def load_done(log_path: Path) -> dict[str, dict]:
    done: dict[str, dict] = {}
    if log_path.exists():
        for line in log_path.read_text().splitlines():
            if line.strip():
                try:
                    record = json.loads(line)
                except json.JSONDecodeError:         # a line cut short by an interruption: run it again
                    continue
                done[trial_key(record["spec"])] = record["result"]
    return done


def run_logged(specs: list[dict], run_one: Callable[[dict], dict], out_dir: Path | None, name: str,
               workers: int = 1, progress: bool = True) -> list[dict]:
    """`run_trials` logging to OUT/<name>.trials.jsonl (resumed from there), or, with no `out_dir`, to a
    temporary folder removed after."""
    import tempfile

    with tempfile.TemporaryDirectory() as scratch:
        return run_trials(specs, run_one, Path(out_dir or scratch) / f"{name}.trials.jsonl", workers, progress, name)


def run_trials(specs: list[dict], run_one: Callable[[dict], dict], log_path: Path, workers: int = 1,
               progress: bool = True, desc: str = "trials", start_method: str = "spawn") -> list[dict]:
    from tqdm import tqdm

    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    done = load_done(log_path)
    todo = [s for s in specs if trial_key(s) not in done]
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), desc=desc, disable=not progress, unit="trial")
    if log_path.exists() and log_path.stat().st_size and not log_path.read_bytes().endswith(b"\n"):
        with log_path.open("a") as log:            # a line cut short by an interruption: close it off
            log.write("\n")
    with log_path.open("a") as log:
        def record(spec: dict, result: dict) -> None:
            done[trial_key(spec)] = result
            log.write(json.dumps({"spec": spec, "result": result}) + "\n")
            log.flush()
            bar.update(1)

        if _ENGINE:
            for spec, result in _ENGINE[-1].map(run_one, todo):
                record(spec, result)
        elif workers <= 1 or len(todo) <= 1:
            for spec in todo:
                record(spec, run_one(spec))
        else:
            with ProcessEngine(workers, start_method) as pool:
                for spec, result in pool.map(run_one, todo):
                    record(spec, result)
    bar.close()
    return [done[trial_key(s)] for s in specs]
