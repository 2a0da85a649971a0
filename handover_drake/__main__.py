"""`python -m handover_drake <verb>`: the command-line interface."""

from handover_drake.cli import main

raise SystemExit(main())
