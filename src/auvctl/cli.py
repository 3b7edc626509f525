"""The ``auvctl`` command line.

Subcommands are found by name in :data:`COMMANDS` and imported only when used, so
``auvctl --help`` stays fast and the core never imports the controllers or the
harness.  User mistakes end with one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

from auvctl.errors import UserError

#: name -> (help line, "module:function" that adds the subcommand's arguments and
#: returns the function that runs it)
COMMANDS: dict[str, tuple[str, str]] = {
    "compare": (
        "run methods through the same episodes; tables, figures, report",
        "auvctl.evaluation.cli:register_compare",
    ),
    "report": (
        "regenerate tables and figures from a compare folder",
        "auvctl.evaluation.cli:register_report",
    ),
    "show": (
        "replay one compare episode from its seed as a GIF or MP4",
        "auvctl.evaluation.show:register",
    ),
    "leaderboard": (
        "rank your compare runs with the committed methods, on the same episodes",
        "auvctl.evaluation.leaderboard:register",
    ),
    "confirm": (
        "the confirmatory protocol on sealed episodes: verdicts, Holm, power (make confirm)",
        "auvctl.evaluation.confirm:register",
    ),
    "robustness": (
        "every method under graded faults and sensing: degradation tables and figures",
        "auvctl.evaluation.cli:register_robustness",
    ),
    "tune": (
        "equal-budget hyperparameter search on Optuna (resumable studies, tuning ledger)",
        "auvctl.evaluation.tune:register",
    ),
    "train": (
        "train a learned method (resumable, safe checkpoints)",
        "auvctl.commands.train:register",
    ),
    "ship": (
        "pick one training run by the fixed rule; copy its policy and all curves to models/",
        "auvctl.evaluation.ship:register",
    ),
    "export": (
        "write a learned policy as an ONNX graph, checked with onnxruntime",
        "auvctl.evaluation.onnx_export:register",
    ),
    "models": (
        "list the shipped weights: seeds, training steps and time, selection",
        "auvctl.commands.models:register",
    ),
    "plot": (
        "plot curves DIR...: training curves (Fig. 5 style)",
        "auvctl.hdao.curves:register_plot",
    ),
    "simulate": (
        "open-loop simulation with constant inputs, written as CSV",
        "auvctl.commands.simulate:register",
    ),
    "params": (
        "list the model parameters with units and sources",
        "auvctl.commands.params:register",
    ),
    "scenarios": ("list the scenarios and their parameters", "auvctl.commands.scenarios:register"),
    "bench": ("print performance figures (sim, env, mpc, train)", "auvctl.commands.bench:register"),
    "demo": (
        "built-in demo: REMUS 100 turning circles, CSV and a figure",
        "auvctl.commands.demo:register",
    ),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage block
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (the first word not an option), or None."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word
    return None


def build_parser(
    argv: Sequence[str] | None = None,
) -> tuple[argparse.ArgumentParser, dict[str, Callable[[argparse.Namespace], int]]]:
    """The top-level parser and the run function of each subcommand that ``argv`` names.

    Only the subcommand named in ``argv`` is imported and gets its arguments (all of them
    with ``argv`` None); the others are listed by their help line alone, so
    ``auvctl --help`` and ``auvctl COMMAND --help`` import no more than they need."""
    from auvctl import __version__

    parser = _Parser(
        prog="auvctl",
        description="auvctl: compare AUV controllers on 3D "
        "dynamic obstacle avoidance in ocean currents.",
    )
    parser.add_argument("--version", action="version", version=f"auvctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    wanted = None if argv is None else _command_of(argv)
    runners: dict[str, Callable[[argparse.Namespace], int]] = {}
    for name, (help_line, target) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_line, description=help_line)
        if argv is None or name == wanted:
            mod, func = target.split(":")
            runners[name] = getattr(importlib.import_module(mod), func)(sp)
    return parser, runners


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``auvctl`` console script; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser, runners = build_parser(argv)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(runners[args.command](args) or 0)
    except UserError as exc:
        sys.stderr.write(f"auvctl {args.command}: error: {exc}\n")
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        sys.stderr.write(f"auvctl {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
