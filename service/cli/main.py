"""The ``bondcal`` command line: statistics (``analyze``, ``optimize``, ``demo``), the service
(``serve``, ``watch``, ``submit``, ``calibrate``, ``discrepancy``, ``report``), its cluster roles
(``scheduler``, ``worker``, ``health``) and the DEM engine (``simulate``, ``bench dem``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from doe.errors import DataError, DoeError
from service.cli import campaigns, cluster, dem, demo, designs, serve, statistics
from service.cli.options import EXIT_BAD_INPUT


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``bondcal``: every command group's commands."""
    parser = argparse.ArgumentParser(prog="bondcal", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    statistics.add_commands(sub)
    serve.add_commands(sub)
    demo.add_commands(sub)
    designs.add_commands(sub)
    campaigns.add_commands(sub)
    dem.add_commands(sub)
    cluster.add_commands(sub)
    describe(parser)
    return parser


def describe(parser: argparse.ArgumentParser) -> None:
    """Give every command without a description its one-line help as one, so that
    ``bondcal COMMAND -h`` says what the command does."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, child in action.choices.items():
                if not child.description and helps.get(name):
                    child.description = helps[name][0].upper() + helps[name][1:] + "."
                describe(child)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bondcal`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except DataError as err:
        print("error: the input cannot be used:", file=sys.stderr)
        for problem in err.problems:
            print(f"  - {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except DoeError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
