"""Shared test helpers: paths to reference data and comparison to printed precision, the
databases, and dem_core's kernels compiled once for the whole run."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
from decimal import Decimal
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "service" / "seed_paper"
REFERENCE_DATA = ROOT / "tests" / "doe" / "data"
EMBEDDED_WORKERS = ("0", "1")  # the Dask worker names of the test servers' pools
WARM_UP = "from dem_core.simulate import warm_up; warm_up()"
ACCEPTANCE = ROOT / "tests" / "acceptance"


def pytest_addoption(parser):
    parser.addoption("--demo-output", metavar="FOLDER",
                     help="run the acceptance tests (tests/acceptance/) on the folder that "
                          "`make demo` wrote; without it they are not collected")


def pytest_ignore_collect(collection_path, config):
    """The acceptance tests run only on a demo's output (``make acceptance``)."""
    if collection_path == ACCEPTANCE and not config.getoption("--demo-output"):
        return True
    return None


def pytest_configure(config):
    """Compile dem_core's kernels once, before any test or xdist worker starts, into the
    numba cache that every test process, pool process and Dask worker then only reads.

    The cache is ``$BONDCAL_NUMBA_CACHE/tests`` (default ``~/.cache/bondcal/numba/tests``):
    ``kernels/`` for the test processes and their children (``NUMBA_CACHE_DIR``),
    ``workers/<name>/`` copies of it for the embedded Dask workers.  The warm-up packs a
    specimen of its own, so that the packing kernels are compiled too.  The acceptance
    tests only read a demo's output and need none of it.
    """
    if hasattr(config, "workerinput") or config.getoption("--demo-output"):
        return
    root = Path(os.environ.get("BONDCAL_NUMBA_CACHE",
                               Path.home() / ".cache" / "bondcal" / "numba")) / "tests"
    kernels = Path(os.environ.setdefault("NUMBA_CACHE_DIR", str(root / "kernels")))
    with tempfile.TemporaryDirectory() as packings:
        subprocess.run([sys.executable, "-c", WARM_UP], check=True, timeout=900,
                       env={**os.environ, "BONDCAL_SPECIMEN_CACHE": packings})
    for name in EMBEDDED_WORKERS:
        shutil.copytree(kernels, root / "workers" / name, dirs_exist_ok=True)
    os.environ["BONDCAL_NUMBA_CACHE"] = str(root / "workers")


def pytest_collection_modifyitems(items):
    """Modules with a test marked ``slow`` first (each keeping its order), so that parallel
    workers start on them and finish together."""
    slow = {item.module.__name__ for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.module.__name__ not in slow)


def printed_tolerance(printed: str) -> float:
    """Half a unit in the last printed digit of ``printed`` (e.g. '5.212e5' -> 50)."""
    exponent = Decimal(printed.strip()).as_tuple().exponent
    return 0.5 * 10.0**exponent


def assert_printed(value: float, printed: str, slack: float = 1.0001) -> None:
    """``value`` rounds to ``printed``; '<0.0001' style bounds are upper limits."""
    printed = str(printed).strip()
    if printed.startswith("<"):
        assert value < float(printed[1:]), f"{value} is not below {printed}"
        return
    tolerance = printed_tolerance(printed) * slack
    assert math.isfinite(value), f"{value} is not finite (printed {printed})"
    assert abs(value - float(printed)) <= tolerance, (
        f"{value!r} does not round to the printed {printed} (tolerance {tolerance:g})")


@pytest.fixture
def seed_table():
    """Loader of the seed paper's tables by file stem."""
    return lambda stem: pd.read_csv(SEED / f"{stem}.csv")


POSTGRES_URL = os.environ.get("BONDCAL_TEST_POSTGRES_URL")


def _postgres_database(name: str) -> str:
    """A new, empty PostgreSQL database on the test server; returns its URL."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url

    admin = create_engine(POSTGRES_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}"'))
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    admin.dispose()
    return make_url(POSTGRES_URL).set(database=name).render_as_string(hide_password=False)


def _drop_postgres_database(name: str) -> None:
    from sqlalchemy import create_engine, text

    admin = create_engine(POSTGRES_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    admin.dispose()


def migrated(url: str):
    """A Database at ``url`` with the schema migrated to head."""
    from storage.database import Database
    from storage.migrate import upgrade

    db = Database(url)
    upgrade(db)
    return db


@pytest.fixture
def sqlite_database(tmp_path):
    """A migrated SQLite database file (WAL) of its own for each test."""
    db = migrated(f"sqlite:///{tmp_path / 'bondcal.sqlite3'}")
    yield db
    db.dispose()


def _postgres_or_skip():
    if not POSTGRES_URL:
        message = "BONDCAL_TEST_POSTGRES_URL is not set"
        if os.environ.get("BONDCAL_REQUIRE_POSTGRES"):
            pytest.fail(message)
        pytest.skip(message)
    name = f"bondcal_test_{uuid.uuid4().hex[:12]}"
    db = migrated(_postgres_database(name))
    yield db
    db.dispose()
    _drop_postgres_database(name)


@pytest.fixture
def postgres_database():
    """A migrated PostgreSQL database of its own (see :func:`database`)."""
    yield from _postgres_or_skip()


@pytest.fixture(params=["sqlite", "postgresql"])
def database(request, tmp_path):
    """A migrated database of its own for each test, on SQLite and on PostgreSQL.

    PostgreSQL needs ``BONDCAL_TEST_POSTGRES_URL`` (an admin URL, see .ci/start-postgres);
    without it those cases are skipped, unless ``BONDCAL_REQUIRE_POSTGRES`` makes that a
    failure (as in CI).
    """
    if request.param == "postgresql":
        yield from _postgres_or_skip()
        return
    db = migrated(f"sqlite:///{tmp_path / 'bondcal.sqlite3'}")
    yield db
    db.dispose()
