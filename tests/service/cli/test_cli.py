"""The ``bondcal analyze`` / ``optimize`` contract: through the real console script in a
subprocess (the JSON contract and an error's exit status), and the rest through the
console script's ``main`` in this process, with its exit status and its two streams (a
subprocess per case spent its seconds importing the statistics stack)."""

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from service.cli.main import main
from tests.conftest import SEED

BONDCAL = [sys.executable, "-m", "service.cli"]


def console(*args):
    """``bondcal args`` as the console script, in a subprocess."""
    return subprocess.run([*BONDCAL, *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def run(*args):
    """``bondcal args`` through the console script's ``main`` in this process: its exit
    status (or argparse's) and what it wrote to stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exit_:
            code = exit_.code
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def test_analyze_plackett_burman_json_contract():
    result = console("analyze", SEED / "table2_pb_runs_as_printed.csv", "--design",
                     "plackett-burman", "--response", "Fb_N", "--format", "json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert set(out) >= {"design_check", "anova", "fit", "coefficients", "effects"}
    check = out["design_check"]
    assert check["ok"] is False
    cells = sorted((p["run"], p["column"]) for p in check["problems"] if p["run"])
    assert cells == [(8, "B"), (10, "B"), (12, "B")]
    assert {"source", "sum_sq", "df", "mean_sq", "f_value", "p_value"} == set(out["anova"][0])
    assert set(out["fit"]) >= {"r2", "adj_r2", "pred_r2", "adeq_precision", "cv_percent"}
    assert "coded" in out["coefficients"] and "actual" not in out["coefficients"]
    assert {e["term"] for e in out["effects"]} == set("ABCDEFGH")


def test_analyze_box_behnken_with_levels_gives_actual_coefficients(tmp_path):
    table = pd.read_csv(SEED / "table4_bbd_runs_as_printed.csv")
    table.loc[table["run"] == 2, "D"] = 0
    path = tmp_path / "bbd.csv"
    table.to_csv(path, index=False)
    result = run("analyze", path, "--design", "auto", "--response", "Fb_N", "--levels",
                 SEED / "table3_bbd_factor_levels.csv", "--format", "json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["design"] == "box-behnken"
    assert out["design_check"]["ok"] is True
    sources = [row["source"] for row in out["anova"]]
    assert sources[0] == "Model" and sources[-3:] == ["Lack of Fit", "Pure Error", "Cor Total"]
    assert "A:B" in sources and "E^2" in sources
    coded = {c["term"]: c["estimate"] for c in out["coefficients"]["coded"]}
    actual = {c["term"]: c["estimate"] for c in out["coefficients"]["actual"]}
    assert coded["A:B"] == pytest.approx(76.0)
    # A:B in actual units is the coded coefficient over the half-ranges of A and B.
    assert actual["A:B"] == pytest.approx(76.0 / (2.0e11 * 2.0e10))
    assert out["factor_units"] == dict.fromkeys("ABDE", "coded")


def test_analyze_steepest_ascent_with_target():
    result = run("analyze", SEED / "table6_steepest_ascent.csv", "--design", "steepest-ascent",
                 "--response", "Fb_N", "--factors", "A,B,D,E", "--target", "628",
                 "--format", "json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["best_step"] == 4
    assert out["design_check"]["ok"]


def test_table_format_prints_the_anova():
    result = run("analyze", SEED / "table2_pb_runs_as_printed.csv", "--response", "Fb_N")
    assert result.returncode == 0, result.stderr
    assert "ANOVA (Type III)" in result.stdout and "Bonferroni" in result.stdout


def test_optimize_to_target_returns_ranked_solutions_with_actual_values(tmp_path):
    table = pd.read_csv(SEED / "table4_bbd_runs_as_printed.csv")
    table.loc[table["run"] == 2, "D"] = 0
    path = tmp_path / "bbd.csv"
    table.to_csv(path, index=False)
    result = run("optimize", path, "--design", "box-behnken", "--response", "Fb_N",
                 "--target", "628", "--levels", SEED / "table3_bbd_factor_levels.csv",
                 "--format", "json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    solutions = out["solutions"]
    assert len(solutions) >= 3
    first = solutions[0]
    assert set(first) >= {"coded", "actual", "predicted", "prediction_interval", "desirability"}
    assert abs(first["predicted"] - 628) < 0.628
    assert first["prediction_interval"][0] < 628 < first["prediction_interval"][1]
    assert 5.81e11 <= first["actual"]["A"] <= 9.81e11


def test_optimize_maximize(tmp_path):
    path = tmp_path / "bbd.csv"
    table = pd.read_csv(SEED / "table4_bbd_runs_as_printed.csv")
    table.loc[table["run"] == 2, "D"] = 0
    table.to_csv(path, index=False)
    result = run("optimize", path, "--response", "Fb_N", "--maximize", "--format", "json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["design"] == "box-behnken"
    assert out["solutions"][0]["predicted"] >= max(table["Fb_N"]) - 1e-6
    refused = run("optimize", path, "--response", "Fb_N", "--target", "628", "--lower", "650")
    assert refused.returncode == 2 and "outside the limits given" in refused.stderr


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "runs.csv"
    path.write_text(text)
    return path


GOOD = "run,A,B,C,y\n" + "\n".join(
    f"{i + 1},{a},{b},{c},{y}" for i, (a, b, c, y) in enumerate(
        [(-1, -1, 0, 1), (1, -1, 0, 2), (-1, 1, 0, 3), (1, 1, 0, 4), (-1, 0, -1, 5),
         (1, 0, -1, 6), (-1, 0, 1, 7), (1, 0, 1, 8), (0, -1, -1, 9), (0, 1, -1, 1),
         (0, -1, 1, 2), (0, 1, 1, 3), (0, 0, 0, 4), (0, 0, 0, 5), (0, 0, 0, 6)]))


@pytest.mark.parametrize(("text", "args", "expected"), [
    (GOOD.replace("\n5,-1,0,-1,5", "\n5,-1,0,-1,abc"), [], "run 5, column 'y': 'abc' is not"),
    (GOOD.replace("\n3,-1,1,0,3", "\n3,-1,,0,3"), [], "run 3, column 'B': empty cell"),
    (GOOD.replace("\n3,-1,1,0,3", "\n3,-1,nan,0,3"), [], "run 3, column 'B': 'nan' is not a "
                                                         "finite"),
    (GOOD.replace("\n3,-1,1,0,3", "\n3,-1,inf,0,3"), [], "run 3, column 'B': 'inf' is not a "
                                                         "finite"),
    (GOOD.replace("run,A,B,C,y", "run,A,B,B,y"), [], "column 'B': column name appears more"),
    (GOOD, ["--response", "Fb"], "column 'Fb': response column not found"),
    (GOOD.replace(",", ";"), [], "column 'y': response column not found"),
    ("A,B,y\n-1,-1,3\n1,-1,3\n-1,1,3\n1,1,3\n", [], "column 'y': the response has the same"),
    (GOOD, ["--alpha", "0"], "column 'alpha': the significance level must lie between"),
    (GOOD, ["--alpha", "1.5"], "column 'alpha': the significance level must lie between"),
    (GOOD, ["--factors", "A,A"], "column 'A': factor named more than once"),
    (GOOD, ["--factors", "A,Z"], "column 'Z': factor column not found"),
    ("run,y\n1,2\n2,3\n", [], "the table has no factor columns"),
    (GOOD.replace("run,A,B,C,y", "run,A,B,C:D,y"), [], "column 'C:D': factor names must"),
    (GOOD.replace("run,A,B,C,y", "run,A,B,blk,y"), ["--blocks", "blk", "--design",
                                                     "plackett-burman"],
     "blocks are supported for response-surface designs"),
    (GOOD, ["--blocks", "y"], "column 'y': the response cannot also be the block column"),
    ("\n".join(GOOD.splitlines()[:6]), ["--design", "box-behnken"], "but only 5 runs"),
    ("A,B,y\n-1,1,1\n1,1,2\n-1,1,3\n1,1,4\n", [], "column 'B': factor has a single level"),
])
def test_bad_input_gives_a_clear_error_and_no_traceback(tmp_path, text, args, expected):
    path = write(tmp_path, text)
    response = [] if "--response" in args else ["--response", "y"]
    result = run("analyze", path, *response, *args)
    assert result.returncode == 2
    assert expected in result.stderr
    assert "Traceback" not in result.stderr


def test_missing_file_is_reported(tmp_path):
    result = console("analyze", tmp_path / "nope.csv", "--response", "y")
    assert result.returncode == 2 and "file not found" in result.stderr


def test_actual_units_are_coded_per_column_and_ambiguity_is_refused(tmp_path):
    levels = tmp_path / "levels.csv"
    levels.write_text("code,low,high,scale\nA,80,90,linear\nB,10,1000,LOG10\nC,0.2,0.8,\n")
    rows = [(-1, -1, 0), (1, -1, 0), (-1, 1, 0), (1, 1, 0), (-1, 0, -1), (1, 0, -1),
            (-1, 0, 1), (1, 0, 1), (0, -1, -1), (0, 1, -1), (0, -1, 1), (0, 1, 1),
            (0, 0, 0), (0, 0, 0), (0, 0, 0)]
    body = "\n".join(f"{85 + 5 * a},{10 ** (2 + b)},{c},{a + b + c + i % 3}"
                     for i, (a, b, c) in enumerate(rows))
    path = write(tmp_path, "A,B,C,y\n" + body)
    result = run("analyze", path, "--response", "y", "--levels", levels, "--format", "json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["factor_units"] == {"A": "actual", "B": "actual", "C": "coded"}
    assert out["design"] == "box-behnken" and out["design_check"]["ok"]
    on_levels = body.replace(",0,", ",0.5,").replace(",-1,", ",0.2,").replace(",1,", ",0.8,")
    other = tmp_path / "actual_c.csv"
    other.write_text("A,B,C,y\n" + on_levels)
    out = json.loads(run("analyze", other, "--response", "y", "--levels", levels,
                         "--format", "json").stdout)
    assert out["factor_units"]["C"] == "actual" and out["design_check"]["ok"]
    ambiguous = tmp_path / "ambiguous.csv"
    ambiguous.write_text("C,y\n0.3,1\n0.4,2\n0.45,4\n0.6,3\n")
    refused = run("analyze", ambiguous, "--response", "y", "--levels", levels)
    assert refused.returncode == 2
    assert "column 'C': values could be coded or actual units" in refused.stderr
    forced = run("analyze", path, "--response", "y", "--levels", levels, "--units", "actual",
                 "--design", "box-behnken", "--format", "json")
    assert forced.returncode == 0, forced.stderr
    out = json.loads(forced.stdout)
    assert out["factor_units"]["C"] == "actual"
    assert not out["design_check"]["ok"]
    assert {p["column"] for p in out["design_check"]["problems"]
            if p["run"] and p["column"]} == {"C"}


def test_a_non_positive_value_of_a_log_factor_is_named(tmp_path):
    levels = tmp_path / "levels.csv"
    levels.write_text("code,low,high,scale\nA,10,1000,log10\n")
    path = write(tmp_path, "A,y\n10,1\n100,2\n-5,3\n1000,4\n")
    result = run("analyze", path, "--response", "y", "--levels", levels, "--units", "actual")
    assert result.returncode == 2
    assert "run 3, column 'A': a log10-scaled factor needs values > 0" in result.stderr


def test_levels_file_errors_name_the_levels_row(tmp_path):
    levels = tmp_path / "levels.csv"
    levels.write_text("code,low,high\nA,1,2\nB,5,3\n")
    result = run("analyze", SEED / "table2_pb_runs_as_printed.csv", "--response", "Fb_N",
                 "--levels", levels)
    assert result.returncode == 2
    assert "levels.csv, row 2: high (3) must exceed low (5)" in result.stderr


def test_run_sheet_columns_are_not_taken_for_factors(tmp_path):
    from doe.designs import box_behnken

    sheet = box_behnken(list("ABC"), center_points=3).run_sheet(seed=4)
    sheet["y"] = range(len(sheet))
    path = tmp_path / "sheet.csv"
    sheet.to_csv(path, index=False)
    out = json.loads(run("analyze", path, "--response", "y", "--format", "json").stdout)
    assert out["factors"] == ["A", "B", "C"]


def test_dummy_columns_stay_out_of_the_model_but_enter_the_half_normal_data(tmp_path):
    import numpy as np

    from doe.designs import plackett_burman

    design = plackett_burman(list("ABCDEFGH")).coded.reset_index(drop=True)
    design["y"] = 500 + 100 * design.A - 60 * design.D + \
        np.random.default_rng(0).normal(0, 10, len(design))
    path = tmp_path / "pb.csv"
    design.to_csv(path, index=False)
    result = run("analyze", path, "--response", "y", "--dummies", "dummy1,dummy2,dummy3",
                 "--format", "json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["factors"] == list("ABCDEFGH") and out["design_check"]["ok"]
    assert next(r for r in out["anova"] if r["source"] == "Residual")["df"] == 3
    assert sum(h["is_dummy"] for h in out["half_normal"]) == 3
    assert out["significant"]["bonferroni"] == ["A", "D"]
