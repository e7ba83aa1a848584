"""Reading run tables and level tables from CSV text, for the CLI and the API."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pandas as pd

from doe.coding import Factor, factors_from_levels
from doe.errors import DataError, Problem


def read_raw_csv(path: str | Path) -> pd.DataFrame:
    """All cells of a CSV file as text (see :func:`parse_csv_text`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError([Problem(None, None, f"file not found: {path}")]) from None
    except UnicodeDecodeError:
        raise DataError([Problem(None, None, f"{path} is not a UTF-8 text file")]) from None
    return parse_csv_text(text, str(path))


def parse_csv_text(text: str, label: str = "the CSV", delimiter: str = ",") -> pd.DataFrame:
    """All cells as text, duplicate header names kept (so that they can be reported).

    Blank lines are skipped; a row whose cell count differs from the header's, an
    empty table and a header without rows are refused.
    """
    rows = [r for r in csv.reader(io.StringIO(text), delimiter=delimiter)
            if any(cell.strip() for cell in r)]
    if not rows:
        raise DataError([Problem(None, None, f"{label} is empty")])
    header = [h.strip() for h in rows[0]]
    problems = [Problem(i, None, f"has {len(r)} cells, the header has {len(header)}")
                for i, r in enumerate(rows[1:], start=1) if len(r) != len(header)]
    if problems:
        raise DataError(problems)
    if len(rows) < 2:
        raise DataError([Problem(None, None, f"{label} has a header but no runs")])
    return pd.DataFrame(rows[1:], columns=header, dtype=object)


def read_levels(path: str | Path) -> list[Factor]:
    """Factors from a levels CSV (``code,low,[center,]high[,scale,unit,...]``)."""
    raw = read_raw_csv(path)
    table = raw.copy()
    for column in ("low", "center", "high"):
        if column in table.columns:
            table[column] = pd.to_numeric(table[column].str.strip().replace("", None),
                                          errors="coerce")
    bad = [Problem(None, c, f"levels file {Path(path).name}, row {i + 1}: "
                            f"{raw.at[i, c]!r} is not a number")
           for c in ("low", "center", "high") if c in table.columns
           for i in range(len(table))
           if pd.isna(table.at[i, c]) and str(raw.at[i, c]).strip()]
    if bad:
        raise DataError(bad)
    try:
        return factors_from_levels(table)
    except DataError as err:
        raise DataError([Problem(None, p.column, f"levels file {Path(path).name}"
                                 + (f", row {p.run}" if p.run else "") + f": {p.message}")
                         for p in err.problems]) from None
