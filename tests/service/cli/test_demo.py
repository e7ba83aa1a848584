"""``bondcal demo`` end to end on the seed paper's tables."""

import json

import pytest

from service.cli.demo import run_demo


def test_demo_writes_the_summary_and_reaches_the_target(tmp_path, capsys):
    run_demo(tmp_path)
    printed = capsys.readouterr().out
    assert "Table 4 as printed" in printed and "run 2, column 'D'" in printed
    summary = json.loads((tmp_path / "summary.json").read_text())
    for name in ("table5_comparison.csv", "table7_comparison.csv", "eq6_solutions.csv",
                 "bbd_coefficients_coded.csv", "bbd_equation_actual.csv"):
        assert (tmp_path / name).stat().st_size > 0
    assert summary["screening"]["significant"]["p-value"] == ["D", "B", "A", "E"]
    assert summary["steepest_ascent"]["best_step"] == 4
    eq6 = summary["eq6_optimisation"]
    assert eq6["published_optimum_prediction_N"] == pytest.approx(573.0, abs=0.5)
    assert eq6["solutions"][0]["predicted"]["Fb_N"] == pytest.approx(628, rel=1e-3)
    own = summary["table4_optimisation"]["solutions"][0]
    assert own["predicted"] == pytest.approx(628, rel=1e-3)
