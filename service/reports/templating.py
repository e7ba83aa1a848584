"""The Jinja2 environments of the web pages and the reports: one set of filters and the
shared section templates (:file:`service/reports/templates/sections.html.j2`)."""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

import jinja2
from plotly.offline import get_plotlyjs

from service.reports.equations import significant

UNIT_SUFFIXES = (("_n_per_m", "N/m"), ("_m_s", "m/s"), ("_percent", "%"), ("_pa", "Pa"),
                 ("_n", "N"), ("_j", "J"), ("_m", "m"), ("_s", "s"))
REPORT_TEMPLATES = Path(str(resources.files("service.reports") / "templates"))


@cache
def plotly_js() -> str:
    """plotly.js as the plotly package ships it (4.6 MB), read once per process, for the
    reports to inline."""
    return get_plotlyjs()


def number(value) -> str:
    """A value as a page shows it: an integer (a seed, a count) in full, any other number
    to four significant digits (powers of ten as ×10ⁿ), an em dash for none, anything else
    as text."""
    if isinstance(value, bool | int) or not isinstance(value, float | None):
        return str(value)
    return significant(value)


def cell(value) -> str:
    """A table cell: a number as :func:`number` writes it, a section as ``key: value``
    pairs, a list comma-separated."""
    if isinstance(value, dict):
        return "; ".join(f"{k}: {cell(v)}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return ", ".join(cell(v) for v in value)
    return number(value)


def heading(key: str, letters: dict[str, str] | None = None) -> str:
    """A table column's heading: a factor by its letter (``<name>_actual`` and
    ``<name>_coded`` as the letter with the units), a response's name as it is, any other
    snake_case name in words with its unit suffix (``_s``, ``_percent``) in brackets."""
    letters = letters or {}
    for suffix, words in (("_actual", " (actual)"), ("_coded", " (coded)")):
        if key.endswith(suffix) and key[:-len(suffix)] in letters:
            return letters[key[:-len(suffix)]] + words
    if key in letters:
        return letters[key]
    if key != key.lower():  # a response's own name, such as Fb_N
        return key
    for suffix, unit in UNIT_SUFFIXES:
        if key.endswith(suffix):
            return f"{key[:-len(suffix)].replace('_', ' ')} ({unit})"
    return key.replace("_", " ")


def environment(*folders: Path, strict: bool = True) -> jinja2.Environment:
    """An autoescaping environment over ``folders`` then the report templates, with the
    filters ``number``, ``significant``, ``heading`` and ``cell``; ``strict`` makes an
    undefined name an error."""
    loader = jinja2.FileSystemLoader([str(f) for f in (*folders, REPORT_TEMPLATES)])
    env = jinja2.Environment(loader=loader, autoescape=True, trim_blocks=True,
                             lstrip_blocks=True,
                             undefined=jinja2.StrictUndefined if strict else jinja2.Undefined)
    env.filters |= {"number": number, "significant": significant, "heading": heading,
                    "cell": cell}
    return env
