"""``bondcal analyze`` and ``bondcal optimize``: the statistics of a run table (CSV)."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence

import pandas as pd

from doe.analysis import DESIGN_KINDS, MODELS, analyze_table, optimize_table
from doe.dataset import block_labels, numeric_table, split_columns
from doe.tables import read_levels, read_raw_csv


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


def add_commands(sub) -> None:
    """Register ``analyze`` and ``optimize`` on the ``bondcal`` parser."""
    def common(p):
        p.add_argument("file", help="run table (CSV)")
        p.add_argument("--response", required=True, help="response column")
        p.add_argument("--factors", help="comma-separated factor columns (default: all "
                                         "columns except the response and 'run')")
        p.add_argument("--levels", help="levels CSV: code,low,[center,]high[,scale]")
        p.add_argument("--blocks", help="column of block labels (response-surface designs)")
        p.add_argument("--units", choices=("auto", "coded", "actual"), default="auto",
                       help="units of the factor columns (auto: decided per column)")
        p.add_argument("--format", choices=("table", "json"), default="table",
                       help="table: text on stdout; json: the API's JSON (default table)")

    analyze = sub.add_parser("analyze", help="design check, ANOVA and model of a run table")
    common(analyze)
    analyze.add_argument("--design", choices=DESIGN_KINDS, default="auto",
                         help="the design the table holds (auto: detected from its runs)")
    analyze.add_argument("--model", choices=MODELS, default=None,
                         help="the model to fit (default: the design's: linear for a "
                              "screening, quadratic for a response surface)")
    analyze.add_argument("--target", type=float, help="measured target (steepest ascent: "
                                                      "relative error, seed Eq. 5)")
    analyze.add_argument("--alpha", type=float, default=0.05,
                         help="significance level of the tests (default 0.05)")
    analyze.add_argument("--dummies", help="comma-separated dummy columns of a screening "
                                           "design (kept out of the model, shown in the "
                                           "half-normal data)")
    analyze.set_defaults(handler=cmd_analyze)

    opt = sub.add_parser("optimize", help="fit a response surface and optimise desirability")
    common(opt)
    opt.add_argument("--design", choices=[d for d in DESIGN_KINDS
                                          if d not in ("plackett-burman", "steepest-ascent")],
                     default="auto",
                     help="the design the table holds (auto: detected from its runs)")
    opt.add_argument("--model", choices=MODELS, default=None,
                     help="default: quadratic (linear for a factorial)")
    goal = opt.add_mutually_exclusive_group(required=True)
    goal.add_argument("--target", type=float, help="goal: the response at this value")
    goal.add_argument("--maximize", action="store_true", help="goal: the largest response")
    goal.add_argument("--minimize", action="store_true", help="goal: the smallest response")
    opt.add_argument("--lower", type=float, help="lower desirability limit")
    opt.add_argument("--upper", type=float, help="upper desirability limit")
    opt.add_argument("--seed", type=int, default=0, help="seed of the multistart")
    opt.set_defaults(handler=cmd_optimize)

