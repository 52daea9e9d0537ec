"""``python -m vexcite.cli``: the same as the ``vexcite`` command."""

from vexcite.cli.commands import main

raise SystemExit(main())
