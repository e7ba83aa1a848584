"""The demo's output folder, given by ``--demo-output`` (tests/conftest.py)."""

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def demo_output(request) -> Path:
    """The folder ``make demo`` wrote; the tests fail, naming it, if its report is missing."""
    given = request.config.getoption("--demo-output")
    if not given:
        pytest.fail("give the demo's output folder: --demo-output demo-output "
                    "(`make acceptance` does)")
    folder = Path(given).resolve()
    if not (folder / "report.json").is_file():
        pytest.fail(f"{folder} holds no report.json: run `make demo` first")
    return folder
