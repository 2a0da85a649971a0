"""`python -m handover_drake <verb>` and the `handover-drake` command: the command-line interface, started
again once on jemalloc where the machine has it (`allocator`), before the verbs are imported."""


def run() -> int:
    from handover_drake import allocator

    allocator.reexec_with_jemalloc()
    from handover_drake.cli import main

    return main()


if __name__ == "__main__":
    raise SystemExit(run())
