"""``python -m auvctl``: the command line (as the ``auvctl`` console script)."""

from auvctl.cli import main

raise SystemExit(main())
