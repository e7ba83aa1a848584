"""``bondcal watch`` and ``bondcal submit``: a running service's designs."""

from __future__ import annotations

import argparse
import json
import sys

from service.cli.options import add_client_options, add_interval_option, client_command


def _follow(client, design_id: int, args) -> int:
    """Watch a design with a progress bar on stderr; exit 0 if all runs succeeded, else 1."""
    from service.cli.client import ProgressBar, all_succeeded, watch_design

    bar = ProgressBar(design_id, file=sys.stderr)
    try:
        design = watch_design(client, design_id, bar, interval_s=args.interval)
    finally:
        bar.close()
    if args.json:
        json.dump(design, sys.stdout, indent=2)
        print()
    if all_succeeded(design):
        return 0
    print(f"design {design_id}: not every run succeeded {design['counts']}", file=sys.stderr)
    return 1

@client_command
def cmd_watch(client, args) -> int:
    """``bondcal watch``: a running service's design, until it finishes."""
    return _follow(client, args.design_id, args)


def _pairs(text: str) -> dict[str, float]:
    """``A=1,B=-1`` as a dict of floats."""
    pairs = {}
    for item in filter(None, (p.strip() for p in text.split(","))):
        name, _, value = (part.strip() for part in item.partition("="))
        try:
            pairs[name] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{item!r} is not NAME=NUMBER") from None
        if not name:
            raise argparse.ArgumentTypeError(f"{item!r} is not NAME=NUMBER")
    return pairs


DESIGN_OPTIONS = ("kind", "factors", "n_runs", "center_points", "replicates", "effects",
                  "n_steps", "hold", "seed", "randomize", "external", "max_attempts")


@client_command
def cmd_submit(client, args) -> int:
    """``bondcal submit``: create a design in a study; with ``--wait``, watch it."""
    from service.cli.client import ClientError, create_design

    body = {}
    if args.body:
        try:
            with open(args.body, encoding="utf-8") as handle:
                body = json.load(handle)
        except (OSError, ValueError) as err:
            raise ClientError(f"cannot read the body {args.body}: {err}") from None
        if not isinstance(body, dict):
            raise ClientError(f"the body {args.body} is not a JSON object")
    body |= {k: getattr(args, k) for k in DESIGN_OPTIONS if getattr(args, k) is not None}
    if "kind" not in body:
        raise ClientError("--kind is needed (or a --body with a 'kind')")
    design = create_design(client, args.study_id, body)
    if not args.wait:
        if args.json:
            json.dump(design, sys.stdout, indent=2)
            print()
        else:
            print(f"design {design['id']} created with {design['runs']} runs")
        return 0
    print(f"design {design['id']} created with {design['runs']} runs", file=sys.stderr)
    return _follow(client, design["id"], args)



def add_commands(sub) -> None:
    """Register ``watch`` and ``submit`` on the ``bondcal`` parser."""
    watch = sub.add_parser("watch", help="follow a design of a running service with a "
                                         "progress bar until it finishes")
    watch.add_argument("design_id", type=int, help="the design to follow")
    add_client_options(watch)
    add_interval_option(watch)
    watch.add_argument("--json", action="store_true",
                       help="print the final design status as JSON on stdout")
    watch.set_defaults(handler=cmd_watch)

    submit = sub.add_parser("submit", help="create a design in a study of a running service",
                            description="Options are the fields of the API's design body; "
                                        "those given override --body.")
    submit.add_argument("study_id", type=int, help="the study to create the design in")
    submit.add_argument("--body", help="JSON file with the design body")
    submit.add_argument("--kind", choices=("plackett-burman", "box-behnken", "steepest-ascent",
                                           "user"), help="the kind of design")
    submit.add_argument("--factors", type=lambda t: [f.strip() for f in t.split(",")],
                        help="comma-separated factors of the design (default: all)")
    submit.add_argument("--n-runs", type=int, help="Plackett-Burman runs")
    submit.add_argument("--center-points", type=int,
                        help="Box-Behnken centre points (default 3)")
    submit.add_argument("--replicates", type=int,
                        help="Box-Behnken replicates of every point (default 1)")
    submit.add_argument("--effects", type=_pairs, help="steepest ascent: NAME=SIGN,...")
    submit.add_argument("--n-steps", type=int, help="steepest ascent: steps of the path")
    submit.add_argument("--hold", type=_pairs, help="NAME=VALUE,... for factors left out")
    submit.add_argument("--seed", type=int,
                        help="seed of the run order and the runs' packings (default 0)")
    submit.add_argument("--no-randomize", dest="randomize", action="store_const",
                        const=False, help="keep the standard run order")
    submit.add_argument("--external", action="store_const", const=True,
                        help="the runs are simulated elsewhere; results are posted")
    submit.add_argument("--max-attempts", type=int,
                        help="tries of a run before it is marked failed (default 3)")
    submit.add_argument("--wait", action="store_true", help="watch the design until it "
                                                             "finishes")
    add_client_options(submit)
    add_interval_option(submit)
    submit.add_argument("--json", action="store_true",
                        help="print the design (with --wait, its final status) as JSON")
    submit.set_defaults(handler=cmd_submit)
