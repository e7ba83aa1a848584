"""The ``bondcal`` command line: statistics (``analyze``, ``optimize``, ``demo``), the service
(``serve``, ``watch``, ``submit``, ``calibrate``, ``discrepancy``, ``report``), its cluster roles
(``scheduler``, ``worker``, ``health``) and the DEM engine (``simulate``, ``bench dem``)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from doe.analysis import DESIGN_KINDS, MODELS, analyze_table, optimize_table
from doe.dataset import block_labels, numeric_table, split_columns
from doe.errors import DataError, DoeError
from service import cli_cluster, cli_dem
from service.tables import read_levels, read_raw_csv

EXIT_BAD_INPUT = 2
DEFAULT_SIMULATOR = "service.dem_simulator:simulate"
DEFAULT_URL = "http://127.0.0.1:8000"


def dummies_of(args) -> list[str]:
    """The ``--dummies`` columns (analyze only)."""
    text = getattr(args, "dummies", None)
    return [d.strip() for d in text.split(",")] if text else []


def _load(args) -> tuple[pd.DataFrame, list[str], list | None]:
    raw = read_raw_csv(args.file)
    named = [f.strip() for f in args.factors.split(",")] if args.factors else None
    dummies = dummies_of(args)
    factors = split_columns(list(raw.columns), args.response, named, args.blocks, dummies)
    table = numeric_table(raw, [*factors, *dummies, args.response])
    if args.blocks:
        table[args.blocks] = block_labels(raw, args.blocks)
    levels = read_levels(args.levels) if args.levels else None
    return table, factors, levels


def _print_frame(title: str, rows: list[dict], columns: Sequence[str] | None = None) -> None:
    if not rows:
        return
    frame = pd.DataFrame(rows)
    if columns:
        frame = frame[[c for c in columns if c in frame.columns]]
    print(f"\n{title}")
    print(frame.to_string(index=False, float_format=lambda v: f"{v:.6g}"))


def _print_check(check: dict) -> None:
    status = "ok" if check["ok"] else f"{len(check['problems'])} problem(s)"
    print(f"design check ({check['kind']}): {status}  {check.get('summary', {})}")
    for p in check["problems"]:
        where = ", ".join(x for x in (f"run {p['run']}" if p["run"] else "",
                                      f"column {p['column']}" if p["column"] else "") if x)
        print(f"  - {where + ': ' if where else ''}{p['message']}")
    for note in check.get("notes", []):
        print(f"  note: {note}")


def print_analysis(result: dict) -> None:
    """Human-readable rendering of an :func:`analyze_table` result."""
    print(f"design: {result['design']}   response: {result['response']}")
    _print_check(result["design_check"])
    if result["design"] == "steepest-ascent":
        _print_frame("steepest-ascent path", result["steps"])
        print(f"\nbest step: {result['best_step']}")
        _print_frame("levels for the next design", result["next_levels"])
        for note in result["notes"]:
            print(f"note: {note}")
        return
    _print_frame("sequential model sums of squares (Type I)", result.get("sequential", []))
    _print_frame("ANOVA (Type III)", result["anova"])
    print("\nfit: " + ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                                for k, v in result["fit"].items()))
    if "effects" in result:
        _print_frame("effects", result["effects"], ["term", "effect", "coefficient", "t_value",
                                                     "p_value", "percent_contribution"])
        pareto = result["pareto"]
        print(f"\nPareto limits: t = {pareto['t_limit']:.4f}, "
              f"Bonferroni = {pareto['bonferroni_limit']:.4f} (alpha {pareto['alpha']})")
        for rule, names in result["significant"].items():
            print(f"significant by {rule}: {', '.join(names) or 'none'}")
    _print_frame("coefficients (coded)", result["coefficients"]["coded"],
                 ["term", "estimate", "std_error", "ci_low", "ci_high", "p_value", "vif"])
    if "actual" in result["coefficients"]:
        _print_frame("equation in actual units", result["coefficients"]["actual"])
    if "canonical" in result:
        c = result["canonical"]
        print(f"\nstationary point ({c['nature']}): {c['stationary_point']}, "
              f"predicted {c['predicted_at_stationary']:.6g}; eigenvalues {c['eigenvalues']}")
    if result.get("eliminated"):
        print(f"\nremoved by backward elimination: {result['eliminated']}")


def print_optimization(result: dict) -> None:
    """Human-readable rendering of an :func:`optimize_table` result."""
    print(f"goal: {result['goal']} {result['response']}"
          + (f" = {result['target']:g}" if result["target"] is not None else "")
          + f"  limits {result['limits']}")
    _print_check(result["design_check"])
    for note in result["notes"]:
        print(f"note: {note}")
    rows = []
    for rank, s in enumerate(result["solutions"], start=1):
        row = {"rank": rank, **{f"{k} (coded)": v for k, v in s["coded"].items()}}
        row.update({k: v for k, v in (s.get("actual") or {}).items()})
        row.update({"predicted": s["predicted"], "desirability": s["desirability"]})
        if s["prediction_interval"]:
            row["PI low"], row["PI high"] = s["prediction_interval"]
        rows.append(row)
    _print_frame("solutions (best first)", rows)


def _emit(result: dict, fmt: str, printer) -> None:
    if fmt == "json":
        json.dump(result, sys.stdout, indent=2, allow_nan=False)
        print()
    else:
        printer(result)


def cmd_analyze(args) -> int:
    """``bondcal analyze``."""
    table, factors, levels = _load(args)
    result = analyze_table(table, args.response, factors, args.design, args.model, levels,
                           target=args.target, alpha=args.alpha, blocks=args.blocks,
                           units=args.units, dummies=dummies_of(args))
    _emit(result, args.format, print_analysis)
    return 0


def cmd_optimize(args) -> int:
    """``bondcal optimize``."""
    table, factors, levels = _load(args)
    goal = "target" if args.target is not None else "maximize" if args.maximize else "minimize"
    result = optimize_table(table, args.response, factors, goal, args.target, args.design,
                            args.model, levels, args.lower, args.upper, seed=args.seed,
                            blocks=args.blocks, units=args.units)
    _emit(result, args.format, print_optimization)
    return 0


def cmd_demo(args) -> int:
    """``bondcal demo``: the paper's tables replayed, then its campaign run on dem_core."""
    from service.demo import run_campaign_demo, run_demo

    run_demo(Path(args.output) / "paper")
    if not args.paper_only:
        run_campaign_demo(args.output, workers=args.workers)
    return 0


def cmd_serve(args) -> int:
    """``bondcal serve``: the REST API with the dispatcher and its worker pool."""
    import uvicorn

    from service.app import Settings, create_app
    from storage.database import default_url

    settings = Settings(
        database_url=args.database or os.environ.get("BONDCAL_DATABASE_URL") or default_url(),
        simulator=args.simulator or os.environ.get("BONDCAL_SIMULATOR", DEFAULT_SIMULATOR),
        workers=args.workers or _int_env("BONDCAL_WORKERS"),
        scheduler=args.scheduler or os.environ.get("BONDCAL_SCHEDULER") or None,
        api_token=os.environ.get("BONDCAL_API_TOKEN") or None,
        lease_s=float(os.environ.get("BONDCAL_LEASE_S", "30")))
    from service.executor import is_loopback

    if not is_loopback(args.host) and not settings.api_token:
        print(f"error: serving on {args.host} (beyond loopback) needs BONDCAL_API_TOKEN",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if settings.scheduler:
        from service.executor import InsecureSchedulerError, security_for

        try:
            security_for(settings.scheduler)
        except InsecureSchedulerError as err:
            print(f"error: {err}", file=sys.stderr)
            return EXIT_BAD_INPUT
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level="warning")
    return 0


def _int_env(name: str) -> int | None:
    value = os.environ.get(name)
    return int(value) if value else None


def _follow(client, design_id: int, args) -> int:
    """Watch a design with a progress bar on stderr; exit 0 if all runs succeeded, else 1."""
    from service.client import ProgressBar, all_succeeded, watch_design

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


def _client_command(run):
    """Run ``run(client, args)`` against the service; client errors exit 2 in one line."""
    def command(args) -> int:
        from service.client import ClientError, connect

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


@_client_command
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


@_client_command
def cmd_submit(client, args) -> int:
    """``bondcal submit``: create a design in a study; with ``--wait``, watch it."""
    from service.client import ClientError, create_design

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


@_client_command
def cmd_calibrate(client, args) -> int:
    """``bondcal calibrate``: run a campaign file's campaign and write its reports."""
    from service.cli_campaign import calibrate, print_summary

    output = Path(args.output) if args.output else None
    campaign, report = calibrate(client, args.file, output, args.interval)
    print_summary(report)
    if output is not None:
        print(f"reports written to {output.resolve()}")
    return 0 if campaign["state"] == "succeeded" else 1


@_client_command
def cmd_discrepancy(client, args) -> int:
    """``bondcal discrepancy``: where a calibrated model misses more measurements, and why."""
    from service.cli_campaign import discrepancy, print_discrepancy

    output = Path(args.output) if args.output else None
    campaign, report = discrepancy(client, args.study_id, args.file, output, args.interval)
    print_discrepancy(report)
    if output is not None:
        print(f"reports written to {output.resolve()}")
    return 0 if campaign["state"] == "succeeded" else 1


@_client_command
def cmd_report(client, args) -> int:
    """``bondcal report``: a campaign's report as HTML, JSON or CSV tables."""
    from service.cli_campaign import write_report

    for path in write_report(client, args.campaign_id, args.format, Path(args.output)):
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``bondcal``."""
    parser = argparse.ArgumentParser(prog="bondcal", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p):
        p.add_argument("file", help="run table (CSV)")
        p.add_argument("--response", required=True, help="response column")
        p.add_argument("--factors", help="comma-separated factor columns (default: all "
                                         "columns except the response and 'run')")
        p.add_argument("--levels", help="levels CSV: code,low,[center,]high[,scale]")
        p.add_argument("--blocks", help="column of block labels (response-surface designs)")
        p.add_argument("--units", choices=("auto", "coded", "actual"), default="auto",
                       help="units of the factor columns (auto: decided per column)")
        p.add_argument("--format", choices=("table", "json"), default="table")

    analyze = sub.add_parser("analyze", help="design check, ANOVA and model of a run table")
    common(analyze)
    analyze.add_argument("--design", choices=DESIGN_KINDS, default="auto")
    analyze.add_argument("--model", choices=MODELS, default=None)
    analyze.add_argument("--target", type=float, help="measured target (steepest ascent: "
                                                      "relative error, seed Eq. 5)")
    analyze.add_argument("--alpha", type=float, default=0.05)
    analyze.add_argument("--dummies", help="comma-separated dummy columns of a screening "
                                           "design (kept out of the model, shown in the "
                                           "half-normal data)")
    analyze.set_defaults(handler=cmd_analyze)

    opt = sub.add_parser("optimize", help="fit a response surface and optimise desirability")
    common(opt)
    opt.add_argument("--design", choices=[d for d in DESIGN_KINDS
                                          if d not in ("plackett-burman", "steepest-ascent")],
                     default="auto")
    opt.add_argument("--model", choices=MODELS, default=None,
                     help="default: quadratic (linear for a factorial)")
    goal = opt.add_mutually_exclusive_group(required=True)
    goal.add_argument("--target", type=float)
    goal.add_argument("--maximize", action="store_true")
    goal.add_argument("--minimize", action="store_true")
    opt.add_argument("--lower", type=float, help="lower desirability limit")
    opt.add_argument("--upper", type=float, help="upper desirability limit")
    opt.add_argument("--seed", type=int, default=0, help="seed of the multistart")
    opt.set_defaults(handler=cmd_optimize)

    serve = sub.add_parser("serve", help="run the REST API and the worker pool")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--database", help="SQLAlchemy URL (env BONDCAL_DATABASE_URL; "
                                          "default: ./bondcal.sqlite3)")
    serve.add_argument("--workers", type=int, help="local worker processes (env "
                                                   "BONDCAL_WORKERS; default: one per core)")
    serve.add_argument("--scheduler", help="an existing Dask scheduler: tls://HOST:PORT, or "
                                           "tcp://127.0.0.1:PORT on loopback (env "
                                           "BONDCAL_SCHEDULER)")
    serve.add_argument("--simulator", help="module:function of the simulator (env "
                                           f"BONDCAL_SIMULATOR; default {DEFAULT_SIMULATOR})")
    serve.set_defaults(handler=cmd_serve)

    demo = sub.add_parser("demo", help="run the seed paper's statistics workflow")
    demo.add_argument("--output", default="demo-output", help="folder for the results")
    demo.add_argument("--workers", type=int, default=2, help="local worker processes")
    demo.add_argument("--paper-only", action="store_true",
                      help="replay the paper's tables only (no DEM campaign)")
    demo.set_defaults(handler=cmd_demo)

    def client(p):
        p.add_argument("--url", default=DEFAULT_URL, help=f"the service (default {DEFAULT_URL})")
        p.add_argument("--token", help="bearer token (default: env BONDCAL_API_TOKEN)")
        p.add_argument("--interval", type=float, default=0.5, metavar="S",
                       help="seconds between status updates (default 0.5)")
        p.add_argument("--json", action="store_true",
                       help="print the final design status as JSON on stdout")

    watch = sub.add_parser("watch", help="follow a design of a running service with a "
                                         "progress bar until it finishes")
    watch.add_argument("design_id", type=int)
    client(watch)
    watch.set_defaults(handler=cmd_watch)

    submit = sub.add_parser("submit", help="create a design in a study of a running service",
                            description="Options are the fields of the API's design body; "
                                        "those given override --body.")
    submit.add_argument("study_id", type=int)
    submit.add_argument("--body", help="JSON file with the design body")
    submit.add_argument("--kind", choices=("plackett-burman", "box-behnken", "steepest-ascent",
                                           "user"))
    submit.add_argument("--factors", type=lambda t: [f.strip() for f in t.split(",")],
                        help="comma-separated factors of the design (default: all)")
    submit.add_argument("--n-runs", type=int, help="Plackett-Burman runs")
    submit.add_argument("--center-points", type=int)
    submit.add_argument("--replicates", type=int)
    submit.add_argument("--effects", type=_pairs, help="steepest ascent: NAME=SIGN,...")
    submit.add_argument("--n-steps", type=int, help="steepest ascent: steps of the path")
    submit.add_argument("--hold", type=_pairs, help="NAME=VALUE,... for factors left out")
    submit.add_argument("--seed", type=int)
    submit.add_argument("--no-randomize", dest="randomize", action="store_const",
                        const=False, help="keep the standard run order")
    submit.add_argument("--external", action="store_const", const=True,
                        help="the runs are simulated elsewhere; results are posted")
    submit.add_argument("--max-attempts", type=int)
    submit.add_argument("--wait", action="store_true", help="watch the design until it "
                                                             "finishes")
    client(submit)
    submit.set_defaults(handler=cmd_submit)
    calibrate = sub.add_parser("calibrate", help="run a calibration campaign from a YAML file "
                                                 "on a running service")
    calibrate.add_argument("file", help="campaign file: a 'study' and a 'campaign' mapping")
    calibrate.add_argument("--output", help="folder for report.html, report.json and CSVs")
    client(calibrate)
    calibrate.set_defaults(handler=cmd_calibrate, interval=2.0)
    found = sub.add_parser("discrepancy", help="find where a calibrated model disagrees with "
                                               "more measurements, name the missing effect, "
                                               "add it (on a running service)")
    found.add_argument("study_id", type=int, help="the study of the calibrated model")
    found.add_argument("file", help="YAML or JSON: 'model' and 'measurements' (the body of "
                                    "POST /studies/{id}/discrepancies)")
    found.add_argument("--output", help="folder for report.html, report.json and CSVs")
    client(found)
    found.set_defaults(handler=cmd_discrepancy, interval=2.0)
    report = sub.add_parser("report", help="a campaign's report")
    report.add_argument("campaign_id", type=int)
    report.add_argument("--format", choices=("html", "json", "csv"), default="html")
    report.add_argument("--output", default=".", help="folder to write into (default .)")
    client(report)
    report.set_defaults(handler=cmd_report)
    cli_dem.add_commands(sub)
    cli_cluster.add_commands(sub, DEFAULT_URL)
    return parser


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


if __name__ == "__main__":
    sys.exit(main())
