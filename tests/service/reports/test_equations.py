"""Equations written as equations, with four significant digits and powers of ten."""

import pytest

from service.reports.equations import equation, significant, term_text


@pytest.mark.parametrize("value, text", [
    (628.0, "628"), (-0.012345, "-0.01235"), (6.02214e23, "6.022×10²³"),
    (1.5e-28, "1.5×10⁻²⁸"), (None, "—"), (float("nan"), "nan"), (0.0, "0")])
def test_significant_digits_and_powers_of_ten(value, text):
    assert significant(value) == text


def test_terms_use_letters_products_squares_and_logs():
    letters = {"core_core_normal_stiffness": "A", "skin_shear": "B"}
    assert term_text("core_core_normal_stiffness:skin_shear", letters) == "A·B"
    assert term_text("core_core_normal_stiffness^2", letters) == "A²"
    assert term_text("log10(skin_shear)^2", letters) == "log10(B)²"
    assert term_text("unknown", letters) == "unknown"


def test_an_equation_starts_with_the_intercept_and_signs_each_term():
    coefficients = [{"term": "A", "estimate": 51.191}, {"term": "Intercept", "estimate": 596.21},
                    {"term": "B", "estimate": -20.0}, {"term": "A^2", "estimate": -1.2e-9}]
    assert equation("Fb_N", coefficients, {"A": "A", "B": "B"}) == \
        "Fb_N = 596.2 + 51.19·A − 20·B − 1.2×10⁻⁹·A²"


def test_an_equation_is_written_for_the_average_block():
    """Treatment-coded blocks 0, 3 and 6 over the base: the average block's intercept is
    10 + (0 + 3 + 6)/3 = 13, and no block term is written."""
    coefficients = [{"term": "Intercept", "estimate": 10.0}, {"term": "A", "estimate": 2.0},
                    {"term": "Block[b]", "estimate": 3.0}, {"term": "Block[c]", "estimate": 6.0}]
    assert equation("y", coefficients, {"A": "A"}) == "y = 13 + 2·A"
