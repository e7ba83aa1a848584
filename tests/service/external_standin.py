"""A stand-in for a user's own DEM code, as a separate process that knows the service only
through its run sheets and its upload endpoint.

``python -m tests.service.external_standin BASE_URL CAMPAIGN_ID [--stop-at STAGE]`` follows
a campaign: whenever it awaits results, it downloads each waiting design's sheet, fills
the responses from :func:`tests.service.standin.campaign_surface` evaluated at the sheet's
actual factor values and seed (with the design's rig overrides: a validation test), and
uploads the file as a spreadsheet user would save it.
The format rotates with the stage, as different users' spreadsheets would: comma CSV,
semicolon CSV with decimal commas, .xlsx, and a CSV as Excel saves it (its General format:
factors and responses rounded to 11 characters, decimal commas). It exits when the
campaign ends (0 if it succeeded), or, with ``--stop-at``, as soon as that stage awaits
results (uploading nothing for it). It rides out a service restart by retrying for up to 120 s.
"""

from __future__ import annotations

import argparse
import csv
import io
import re
import sys
import time

import httpx
import openpyxl

from service.runner.simulation import SimulationRequest
from tests.service.excel import saved_by_excel
from tests.service.standin import campaign_surface

FORMATS = {"screening": "comma", "ascent": "semicolon", "box-behnken": "xlsx",
           "verification": "excel"}
EXCEL_WIDTH = 11  # characters of a column as Excel's General format fills it
UNIT = re.compile(r"^(?P<name>.+?) \[.*\]$")
RETRY_S = 120.0


def patient(method: str, url: str, **kwargs) -> httpx.Response:
    """One request, retried while the service does not answer (a restart)."""
    deadline = time.monotonic() + RETRY_S
    while True:
        try:
            response = httpx.request(method, url, timeout=30, **kwargs)
            if response.status_code != 503:
                response.raise_for_status()
                return response
        except httpx.TransportError:
            pass
        if time.monotonic() > deadline:
            raise SystemExit(f"{url}: the service did not answer for {RETRY_S:.0f} s")
        time.sleep(0.5)


def factor_name(header: str) -> str | None:
    """The factor an actual-value column holds (``A [N/m^3]`` → ``A``), else None."""
    match = UNIT.match(header)
    return match["name"] if match else None


def simulate_rows(header: list, rows: list[list], responses: list[str], overrides: dict
                  ) -> list[list]:
    """The rows of runs without results filled in from the stand-in surface, run with
    the design's overrides (a validation test's rig); the stand-in specimen always
    breaks, in the mode the surface reports (the sheet's ``failure_mode``). A run whose
    responses are stored stays as it is."""
    names = [factor_name(str(h)) or str(h) for h in header]  # a response's unit dropped
    factors = {j: name for j, (h, name) in enumerate(zip(header, names, strict=True))
               if factor_name(str(h)) and name not in responses}
    seed_column = header.index("seed")
    filled = []
    for row in rows:
        actual = {name: float(row[j]) for j, name in factors.items()}
        request = SimulationRequest(0, 1, {}, actual, int(row[seed_column]), overrides)
        output = campaign_surface(request, lambda fraction: None)
        values = {**output.responses, "failed": 1.0,
                  "failure_mode": output.curve["diagnostics"]["failure"]["mode"]}
        new = all(cell in ("", None) for h, cell in zip(names, row, strict=True)
                  if h in responses)
        filled.append([values[h] if new and h in [*responses, "failure_mode"] else cell
                       for h, cell in zip(names, row, strict=True)])
    return filled


def decimal_comma(cell) -> str:
    """A cell as a European spreadsheet writes it: decimal numbers with a comma."""
    text = repr(cell) if isinstance(cell, float) else str(cell)
    try:
        float(text)
    except ValueError:
        return text
    return text.replace(".", ",")


def filled_csv(text: str, responses: list[str], overrides: dict, semicolons: bool) -> bytes:
    """The downloaded CSV with its responses filled; with ``semicolons`` written as a
    European spreadsheet saves it (semicolons, every decimal number with a comma)."""
    header, *rows = list(csv.reader(io.StringIO(text)))
    rows = simulate_rows(header, rows, responses, overrides)
    out = io.StringIO()
    if semicolons:
        writer = csv.writer(out, delimiter=";")
        writer.writerow(header)
        writer.writerows([[decimal_comma(c) for c in row] for row in rows])
    else:
        csv.writer(out).writerows([header, *rows])
    return out.getvalue().encode()


def filled_xlsx(content: bytes, responses: list[str], overrides: dict) -> bytes:
    """The downloaded workbook with its responses filled in."""
    book = openpyxl.load_workbook(io.BytesIO(content))
    sheet = book.active
    header, *rows = [list(r) for r in sheet.iter_rows(values_only=True)]
    for i, row in enumerate(simulate_rows(header, rows, responses, overrides), start=2):
        for j, value in enumerate(row, start=1):
            sheet.cell(i, j, value)
    out = io.BytesIO()
    book.save(out)
    return out.getvalue()


def fill_and_upload(base: str, waiting: dict, stage: str) -> None:
    """Download one waiting design's sheet, fill it, upload it unchanged otherwise."""
    form = FORMATS[stage]
    if form == "xlsx":
        sheet = patient("GET", base + waiting["sheet_xlsx_url"]).content
        body = filled_xlsx(sheet, waiting["responses"], waiting["overrides"])
    elif form == "excel":
        sheet = patient("GET", base + waiting["sheet_url"]).text
        filled = filled_csv(sheet, waiting["responses"], waiting["overrides"], semicolons=False)
        body = saved_by_excel(filled.decode(), EXCEL_WIDTH).encode()
    else:
        sheet = patient("GET", base + waiting["sheet_url"]).text
        body = filled_csv(sheet, waiting["responses"], waiting["overrides"],
                          semicolons=form == "semicolon")
    patient("POST", base + waiting["upload_url"], content=body)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("base")
    parser.add_argument("campaign_id", type=int)
    parser.add_argument("--stop-at")
    args = parser.parse_args(argv)
    while True:
        campaign = patient("GET", f"{args.base}/api/v1/campaigns/{args.campaign_id}").json()
        if campaign["state"] in ("succeeded", "failed", "cancelled"):
            print(campaign["state"], campaign["error"] or "")
            return 0 if campaign["state"] == "succeeded" else 1
        if campaign["state"] == "awaiting_results":
            if campaign["stage"] == args.stop_at:
                print(f"stopped at {args.stop_at}")
                return 0
            for waiting in campaign["awaiting_results"]:
                fill_and_upload(args.base, waiting, campaign["stage"])
        time.sleep(0.2)


if __name__ == "__main__":
    sys.exit(main())
