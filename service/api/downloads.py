"""Downloads of the API: spreadsheet-safe CSV and other files, with a file name to save them
under."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from fastapi.responses import PlainTextResponse, Response

from service.reports.spreadsheet import csv_text


def csv_text_download(text: str, filename: str) -> PlainTextResponse:
    """``text`` (CSV already made safe) as an attachment named ``filename``."""
    return PlainTextResponse(text, media_type="text/csv",
                             headers={"Content-Disposition": f'attachment; filename="{filename}"'})


def csv_download(rows: Iterable[Sequence], filename: str) -> PlainTextResponse:
    """Rows (header first) as a spreadsheet-safe CSV attachment named ``filename``."""
    return csv_text_download(csv_text(rows), filename)


def file_download(content: bytes, media_type: str, filename: str) -> Response:
    """``content`` as an attachment named ``filename``."""
    return Response(content, media_type=media_type,
                    headers={"Content-Disposition": f'attachment; filename="{filename}"'})
