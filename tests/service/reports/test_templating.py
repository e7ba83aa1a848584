"""How report tables write their headings and cells."""

import pytest

from service.reports.templating import cell, heading, number

LETTERS = {"core_core_normal_stiffness": "A", "H": "D"}


@pytest.mark.parametrize(("key", "expected"), [
    ("core_core_normal_stiffness", "A"), ("core_core_normal_stiffness_actual", "A (actual)"),
    ("H_coded", "D (coded)"), ("Fb_N", "Fb_N"), ("peak_force_n", "peak force (N)"),
    ("initial_stiffness_n_per_m", "initial stiffness (N/m)"), ("wall_s", "wall (s)"),
    ("relative_error_percent", "relative error (%)"), ("loading_speed_m_s",
                                                       "loading speed (m/s)"),
    ("work_to_failure_j", "work to failure (J)"), ("failure_mode", "failure mode")])
def test_a_heading_is_a_letter_a_response_or_words_with_the_unit(key, expected):
    assert heading(key, LETTERS) == expected


def test_a_cell_writes_integers_in_full_and_other_numbers_to_four_digits():
    assert number(2902887791) == "2902887791"
    assert number(2.5e-7) == "2.5×10⁻⁷" and number(None) == "—" and number(True) == "True"
    assert cell({"kind": "tension", "span_m": 0.024}) == "kind: tension; span_m: 0.024"
    assert cell([1, 2.0]) == "1, 2"
