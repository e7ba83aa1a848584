"""The findings in words: headline, evidence, detection limit, and the verdict of the tests."""

from __future__ import annotations

import math

from scipy import stats

from doe.discrepancy import HoldOut
from service.workflows.discrepancy.catalogue import candidates_of
from service.workflows.discrepancy.settings import DiscrepancySettings, parameter_change

FEW_PACKING_DF = 5  # below it the finding says how uncertain the packing scatter is


def headline(out: dict) -> str:
    """The finding's first line: what the analysis can say, in a few words."""
    if out.get("added") and not out.get("tested"):
        return (f"testing: {out['added']} is calibrated to see whether it explains the "
                "disagreement")
    if out["named"]:
        change = out.get("parameter_change")
        what = (f"{out['named']} is the most likely missing effect" if change is None else
                f"the model's parameter {out['named']} is off, by about {100 * change:+.0f} %")
        how = ("re-calibrating" if change is not None else "adding and calibrating")
        return f"named: {what}" + (f", confirmed by {how} it" if out.get("tested") else "")
    if out["indistinguishable"]:
        return (f"indistinguishable: {' and '.join(out['indistinguishable'])} each explain "
                "the disagreement; these data cannot tell them apart")
    if out["significant"]:
        return "not explained: no candidate explains the disagreement"
    d = out["detection"]
    return (f"no significant discrepancy: none beyond the detection limits, "
            f"{d['lowest']['percent']:.0f}–{d['highest']['percent']:.0f} % by measured "
            "value, could be seen")


def finding(out: dict, settings: DiscrepancySettings) -> str:
    """The headline, then the evidence behind it and the detection limit, in one
    paragraph."""
    return f"{out['headline']}. {geometry_words(out['geometry'])}" \
        f"{_sentence(_evidence(out, settings))} {detection_words(out, settings)}"


def _sentence(text: str) -> str:
    """``text`` ending with one full stop."""
    return text.rstrip(". ") + "."


def _evidence(out: dict, settings: DiscrepancySettings) -> str:
    """What the headline rests on: the disagreement, the candidates' verdict and, when it
    is not explained, its pattern and the measurements that would help."""
    where = (f"{out['significant']} of {out['points']} measured values disagree with the "
             f"model beyond measurement error (Holm, α = {settings.alpha})")
    if out["named"] and out.get("tested"):
        # the signatures' verdict spoke of linear probes, not of the calibrated candidate
        rank = [r["name"] for r in out["ranking"]].index(out["named"]) + 1
        return (f"{where}; by its linear signature {out['named']} ranked {rank} of "
                f"{len(out['ranking'])} candidates by AIC, and calibrated it is confirmed")
    if out["named"]:
        return f"{where}; {out['verdict']}"
    if out["indistinguishable"]:
        tip = ""
        if out["separating"]:
            best = out["separating"][0]
            tip = (f"; measuring {best['feature']} in {best['condition']} would separate "
                   f"them ({best['separation']:.1f} standard errors apart)")
        return f"{where}; {out['verdict']}{tip}"
    if out.get("added") and not out.get("tested"):
        chosen = ("the signatures explain the disagreement with it"
                  if out.get("signatures_named") else out["verdict"])
        return f"{where}; {chosen}"
    if out["significant"]:
        pattern = "; ".join(f"{p['condition']} {p['feature']} {p['residual_percent']:+.1f} %"
                            for p in out["pattern"][:6])
        helps = ", ".join(f"{h['feature']} in {h['condition']}" for h in out["would_help"][:4])
        advice = (f"measuring {helps} would show the disagreement's shape across features"
                  if helps else "every feature of the disagreeing tests is measured already: "
                  "a test in another rig or condition, or another candidate, is needed")
        return f"{where}: {pattern}; {out['verdict']}. {advice[0].upper()}{advice[1:]}"
    return (f"Every measured value lies within measurement error of the model (Holm, "
            f"α = {settings.alpha}): {out['verdict']}")


def geometry_words(differences: list[dict]) -> str:
    """The geometry differences, in words, or nothing."""
    if not differences:
        return ""
    parts = "; ".join(
        f"in {d['condition']} the specimens' {d['size'].removesuffix('_m')} is "
        f"{1e3 * d['measured']:.3g} mm against the model's {1e3 * d['model']:.3g} mm "
        f"({100 * d['difference']:+.0f} %)" for d in differences)
    return (f"The measured specimens are not the model's: {parts}. A size difference, not a "
            "bond parameter, may explain the disagreement: simulate the measured size (the "
            "condition's specimen) to test it. ")


def detection_words(found: dict, settings: DiscrepancySettings) -> str:
    """The detection limit, in words, for every finding."""
    d = found["detection"]
    low, high = d["lowest"], d["highest"]
    words = (f"With these specimens and {settings.specimens} model packing(s) a move is "
             f"seen (80 % power) from {low['percent']:.0f} % ({low['feature']} in "
             f"{low['condition']}) to {high['percent']:.0f} % ({high['feature']} in "
             f"{high['condition']}); smaller ones cannot be seen")
    helps = []
    for h in d["helps"]:
        ways = [f"{h['specimens']} specimens (now {h['specimens_now']})" if h["specimens"]
                else None,
                f"{h['packings']} model packings (now {h['packings_now']})" if h["packings"]
                else None]
        ways = [w for w in ways if w]
        helps.append(f"{h['feature']} in {h['condition']}: "
                     + (" or ".join(ways) if ways else "both more specimens and more model "
                        "packings, or a finer resolution"))
    if helps:
        words += (f". To see a {settings.detect_percent:g} % move: " + "; ".join(helps))
    df = d["packing_df"]
    if 0 < df < FEW_PACKING_DF:
        factor = math.sqrt(df / stats.chi2.ppf(0.05, df))
        words += (f". The model's packing scatter rests on {df + 1} packings ({df} degrees "
                  f"of freedom): the true scatter may be up to {factor:.1f} times the "
                  "estimate (95 %), so more model packings would sharpen every test")
    return words + "."


def confirms(after: dict) -> bool:
    """Whether a calibrated candidate explains the disagreement: its confirmation
    (:func:`doe.discrepancy.confirmation`) under one error model, its value inside its
    range, and every condition predicted by its calibration on the others
    (:func:`doe.discrepancy.hold_out`)."""
    return bool(after["confirmation"]["confirmed"] and hold_out_of(after)["passed"])


def hold_out_of(after: dict) -> dict:
    """A tested candidate's hold-out (none tested in one verified before it existed)."""
    return after.get("hold_out") or HoldOut((), (), (), (), ()).as_dict()


def tested(found: dict, tests: list[dict], settings: DiscrepancySettings) -> dict:
    """The finding once the candidates have been calibrated in turn (``tests``: each
    {"candidate", "calibration", "after"}): the first that :func:`confirms` is named;
    otherwise the disagreement is not explained, and the one that left the smallest gap
    is the best partial candidate."""
    chosen = next((t for t in tests if confirms(t["after"])), None)
    best = chosen or min(tests, key=lambda t: t["after"]["weighted_rms"])
    added = best["candidate"]
    summary = [{"candidate": t["candidate"], "weighted_rms": t["after"]["weighted_rms"],
                "noise_floor": t["after"]["noise_floor"],
                **{k: t["after"]["confirmation"][k] for k in
                   ("improvement_f", "improvement_p", "consistency_p", "at_bound")},
                "interval_at_bound": t["after"]["interval_at_bound"],
                "hold_out": hold_out_of(t["after"]),
                "significant": t["after"]["significant"],
                "parameter_change": parameter_change(settings, t["candidate"],
                                                     t["calibration"]["coded"].get(
                                                         t["candidate"], 0.0))}
               for t in tests]
    out = {**found, "named": added if chosen else None, "partial": None if chosen
           else added, "explained": chosen is not None, "tested": added, "tests": summary,
           "parameter_change": next(t["parameter_change"] for t in summary
                                    if t["candidate"] == added)}
    out["headline"] = headline(out)
    left = "; ".join(
        f"{_adding(settings, t['candidate'])}, the weighted RMS gap went from "
        f"{100 * found['weighted_rms']:.2f} % to {100 * t['weighted_rms']:.2f} % "
        f"(noise floor {100 * t['noise_floor']:.2f} %; {_tests_in_words(t, settings)}"
        f") and {t['significant']} of {found['points']} points still disagree"
        for t in (summary if not chosen else [s for s in summary if s["candidate"] == added]))
    evidence = (f"{geometry_words(out['geometry'])}{_sentence(_evidence(out, settings))} "
                f"{detection_words(out, settings)}")
    rule = (f"a significant improvement (p < {settings.alpha}), what is left "
            "consistent with the error, a value inside its range and every condition "
            "predicted from the others would have named")
    if chosen:
        out["finding"] = f"{out['headline']}: {left}. {evidence}"
    elif len(tests) == 1:
        out["finding"] = (f"{out['headline']}. {added}, the best candidate, is only "
                          f"partial: {left} ({rule} it). {evidence}")
    else:
        out["finding"] = (f"{out['headline']}. None of the {len(tests)} candidates tested "
                          f"is more than partial: {left} ({rule} one); {added} came "
                          f"closest. {evidence}")
    return out


def _tests_in_words(test: dict, settings: DiscrepancySettings) -> str:
    """A tested candidate's confirmation, in words."""
    alpha = settings.alpha
    words = (f"improvement F = {test['improvement_f']:.3g}, p = {test['improvement_p']:.2g}"
             + ("" if test["improvement_p"] < alpha else ", not significant")
             + f"; what is left against the error: p = {test['consistency_p']:.2g}"
             + (", consistent" if test["consistency_p"] > alpha else ", more than error"))
    held = test["hold_out"]
    outside = held["outside"]
    missed = [c for c, r, o in zip(held["tested"], held["rejected"], outside, strict=True)
              if r and not o]
    left = [c for c, o in zip(held["tested"], outside, strict=True) if o]
    if missed or left:
        p_values = dict(zip(held["tested"], held["p_values"], strict=True))
        parts = []
        if missed:
            parts.append("mispredicts " + ", ".join(f"{c} (p = {p_values[c]:.2g})"
                                                    for c in missed))
        if left:
            parts.append("leaves its calibration region without " + ", ".join(left))
        words += ("; calibrated on the other conditions it " + " and ".join(parts)
                  + ", so it stands in for something else there and is not confirmed")
    elif held["tested"]:
        words += (f"; each of {len(held['tested'])} condition(s) is predicted from its "
                  "calibration on the others")
    else:
        words += ("; no condition could be predicted from the others (a hold-out needs "
                  "two other conditions that place the parameters)")
    if test["at_bound"]:
        words += "; it is calibrated at the bound of its range, so it is not confirmed"
    elif test["interval_at_bound"]:
        words += ("; its 95 % interval reaches the bound of its range (the range may not "
                  "hold the value)")
    return words


def _adding(settings: DiscrepancySettings, name: str) -> str:
    """How a candidate is tested, in words: an effect is added, a parameter re-calibrated."""
    if candidates_of(settings)[name].kind == "parameter":
        return f"re-calibrating the model's {name}"
    return f"adding {name} and calibrating it"
