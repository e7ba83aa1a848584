"""A fitted model written as an equation, with sensible significant digits: Design-Expert's
"final equation in terms of coded / actual factors", factors by their letters."""

from __future__ import annotations

import math

SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def significant(value: float | None, digits: int = 4) -> str:
    """``value`` to ``digits`` significant digits, a power of ten written ×10ⁿ; a dash for
    none, and ``nan``/``inf`` as such."""
    if value is None:
        return "—"
    if not math.isfinite(value):
        return str(value)
    text = f"{value:.{digits}g}"
    if "e" not in text:
        return text
    mantissa, exponent = text.split("e")
    return f"{mantissa}×10{str(int(exponent)).translate(SUPERSCRIPT)}"


def term_text(term: str, letters: dict[str, str]) -> str:
    """``A:B`` → ``A·B``, ``A^2`` → ``A²``, ``log10(B)`` kept, each factor by its letter."""
    pieces = []
    for piece in term.split(":"):
        power = ""
        if piece.endswith("^2"):
            piece, power = piece[:-2], "²"
        if piece.startswith("log10(") and piece.endswith(")"):
            pieces.append(f"log10({letters.get(piece[6:-1], piece[6:-1])}){power}")
        else:
            pieces.append(f"{letters.get(piece, piece)}{power}")
    return "·".join(pieces)


def averaged_over_blocks(coefficients: list[dict]) -> list[dict]:
    """Coefficient records with the treatment-coded ``Block[…]`` terms folded into the
    intercept as their mean over every block (the base block's being 0): the model of the
    average block, as Design-Expert writes its equations."""
    blocks = [c["estimate"] for c in coefficients if c["term"].startswith("Block[")]
    if not blocks:
        return coefficients
    shift = sum(blocks) / (len(blocks) + 1)
    return [{**c, "estimate": c["estimate"] + shift} if c["term"] == "Intercept" else c
            for c in coefficients if not c["term"].startswith("Block[")]


def equation(response: str, coefficients: list[dict], letters: dict[str, str],
             digits: int = 4) -> str:
    """``response = b0 + b1·A − b2·B + …`` from coefficient records (``term``,
    ``estimate``), the intercept first, for the average block."""
    coefficients = averaged_over_blocks(coefficients)
    intercept = next((c["estimate"] for c in coefficients if c["term"] == "Intercept"), 0.0)
    text = f"{response} = {significant(intercept, digits)}"
    for c in coefficients:
        if c["term"] == "Intercept" or c["estimate"] is None:
            continue
        sign = "−" if c["estimate"] < 0 else "+"
        text += (f" {sign} {significant(abs(c['estimate']), digits)}"
                 f"·{term_text(c['term'], letters)}")
    return text
