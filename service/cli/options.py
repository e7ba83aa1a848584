"""What the command groups share: exit statuses, and the options and error handling of the
commands that talk to a running service (``--url``, ``--token``)."""

from __future__ import annotations

import os
import sys

EXIT_BAD_INPUT = 2
DEFAULT_URL = "http://127.0.0.1:8000"


def add_client_options(p) -> None:
    """The options of a command that talks to a running service."""
    p.add_argument("--url", default=DEFAULT_URL, help=f"the service (default {DEFAULT_URL})")
    p.add_argument("--token", help="bearer token (default: env BONDCAL_API_TOKEN)")


def add_interval_option(p) -> None:
    """The polling interval of a command that follows a design or a campaign."""
    p.add_argument("--interval", type=float, default=0.5, metavar="S",
                   help="seconds between status updates (default 0.5)")


def client_command(run):
    """Run ``run(client, args)`` against the service; client errors exit 2 in one line."""
    def command(args) -> int:
        from service.cli.client import ClientError, connect

        try:
            with connect(args.url, args.token or os.environ.get("BONDCAL_API_TOKEN")) as client:
                return run(client, args)
        except ClientError as err:
            print(f"error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            return 130
    command.__doc__ = run.__doc__
    return command


