"""``python -m auvctl``: the command line (as the ``auvctl`` console script)."""

from auvctl.cli import main

if __name__ == "__main__":  # importing the module (documentation tools do) runs nothing
    raise SystemExit(main())
