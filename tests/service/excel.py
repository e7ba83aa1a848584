"""Sheets as Excel writes them: its General number format, and a CSV saved in a
decimal-comma locale."""

import csv
import io


def excel_general(cell: str, width: int) -> str:
    """A number as Excel's General format shows it in a column ``width`` characters wide,
    which is what Excel writes when it saves the sheet as CSV: as it is if it fits, else
    rounded to fit (scientific, ``4.52318E+12``, for a number too long either way)."""
    value = float(cell)
    integer = str(round(value))
    if len(integer) <= width:
        decimals = max(0, width - len(integer) - 1)
        return f"{value:.{decimals}f}".rstrip("0").rstrip(".") if decimals else integer
    for decimals in range(width, -1, -1):
        mantissa, exponent = f"{value:.{decimals}E}".split("E")
        mantissa = mantissa.rstrip("0").rstrip(".") if "." in mantissa else mantissa
        text = f"{mantissa}E{exponent[0]}{int(exponent[1:]):02d}"
        if len(text) <= width:
            return text
    raise ValueError(f"{cell} does not fit {width} characters")


def saved_by_excel(text: str, width: int, coded: bool = True) -> str:
    """The filled CSV sheet as Excel in a decimal-comma locale saves it: semicolons, each
    value in units (a factor's or a response's: a ``[unit]`` in its header) shown as its
    General format shows it in a column ``width`` wide, the ids, seeds and coded values
    in full; without the coded columns if ``coded`` is false."""
    header, *rows = list(csv.reader(io.StringIO(text)))
    keep = [j for j, name in enumerate(header) if coded or not name.endswith("(coded)")]
    in_units = {j for j, name in enumerate(header) if "[" in name}
    out = io.StringIO()
    writer = csv.writer(out, delimiter=";", lineterminator="\r\n")
    writer.writerow([header[j] for j in keep])
    for row in rows:
        writer.writerow([(excel_general(row[j], width) if j in in_units and row[j] else row[j]
                          ).replace(".", ",") for j in keep])
    return out.getvalue()
