"""The simulations' allocator: the command starts itself again once on jemalloc where the machine has it,
its worker processes inherit it, and ``HANDOVER_DRAKE_MALLOC=system`` keeps glibc's."""

import os
import subprocess
import sys

import pytest
from conftest import optional_missing

from handover_drake import allocator
from handover_drake.evaluation.trials import ProcessEngine, engine, run_trials

PROBE = ("import os; from handover_drake import allocator; print('started', os.getpid()); "
         "allocator.reexec_with_jemalloc(); "
         "print(allocator.in_use(), os.getpid(), os.environ.get('HANDOVER_DRAKE_MALLOC_TRIED'))")


@pytest.fixture
def jemalloc():
    if allocator.jemalloc_library() is None:
        optional_missing("no jemalloc on this machine (scripts/setup.sh installs libjemalloc2)")
    return allocator.jemalloc_library()


def run_probe(**env) -> list[str]:
    environment = {k: v for k, v in os.environ.items()
                   if k not in ("LD_PRELOAD", allocator.CHOICE_VARIABLE, allocator.TRIED_VARIABLE)}
    done = subprocess.run([sys.executable, "-c", PROBE], env={**environment, **env}, capture_output=True, text=True,
                          check=True, timeout=60)
    return done.stdout.split()[-3:], done.stdout.count("started")


def test_a_command_starts_itself_again_once_on_jemalloc_in_the_same_process(jemalloc):
    (kind, pid, tried), starts = run_probe()
    assert kind == "jemalloc" and tried == "1" and starts == 2 and int(pid) > 0


def test_system_keeps_glibcs_allocator_and_a_library_that_will_not_load_is_tried_once(jemalloc, tmp_path):
    (kind, _, _), starts = run_probe(HANDOVER_DRAKE_MALLOC="system")
    assert kind == "system" and starts == 1
    (kind, _, _), starts = run_probe(HANDOVER_DRAKE_MALLOC_TRIED="1")      # tried already: no second restart
    assert kind == "system" and starts == 1


def test_the_preload_puts_jemalloc_first_and_keeps_what_the_user_preloads(jemalloc, monkeypatch):
    monkeypatch.delenv(allocator.CHOICE_VARIABLE, raising=False)
    env = allocator.environment({"LD_PRELOAD": "/opt/libmine.so", "PATH": "/bin"})
    assert env["LD_PRELOAD"].split() == [jemalloc, "/opt/libmine.so"] and env["PATH"] == "/bin"
    assert allocator.environment({"LD_PRELOAD": jemalloc})["LD_PRELOAD"] == jemalloc      # not twice
    monkeypatch.setenv(allocator.CHOICE_VARIABLE, "system")
    assert "LD_PRELOAD" not in allocator.environment({"PATH": "/bin"})


def allocator_of_worker(spec: dict) -> dict:
    return {"allocator": allocator.in_use(), "pid": os.getpid()}


def test_the_evaluations_worker_processes_run_on_jemalloc(jemalloc, tmp_path, monkeypatch):
    monkeypatch.delenv(allocator.CHOICE_VARIABLE, raising=False)
    monkeypatch.delenv("LD_PRELOAD", raising=False)
    with engine(ProcessEngine(2)):
        results = run_trials([{"k": k} for k in range(4)], allocator_of_worker, tmp_path / "a.jsonl", workers=2,
                             progress=False)
    assert {r["allocator"] for r in results} == {"jemalloc"} and os.getpid() not in {r["pid"] for r in results}
    assert "LD_PRELOAD" not in os.environ                # this process's own environment is put back
