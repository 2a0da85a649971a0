"""Running many trials: one JSON line per finished trial, resume, parallel workers.

`run_trials(specs, run_one, log_path)` skips the specs whose key already has a line in
`log_path` (an interrupted run resumes where it stopped, nothing repeated or lost),
appends each result as soon as it is done, and with `workers > 1` runs trials in
separate processes (each trial is seeded by its spec, so the results do not depend on
how many workers ran them). Results come back in the order of `specs`.
"""

from __future__ import annotations

import json
import multiprocessing
from collections.abc import Callable
from pathlib import Path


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

        if workers <= 1 or len(todo) <= 1:
            for spec in todo:
                record(spec, run_one(spec))
        else:
            context = multiprocessing.get_context(start_method)
            with context.Pool(workers) as pool:
                for spec, result in zip(todo, pool.imap(run_one, todo)):
                    record(spec, result)
    bar.close()
    return [done[trial_key(s)] for s in specs]
