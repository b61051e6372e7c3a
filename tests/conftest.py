"""Shared test fixtures: paths to the project's fixtures and recordings."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# One BLAS thread, as `station` sets for itself (station/cli.py ONE_BLAS_THREAD), before any
# test loads numpy: what a test computes in its own process then has the same bits as what
# the CLI it starts computes (a certificate issued in one and verified in the other).
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures"
RECORDINGS = ROOT / "recordings"


@pytest.fixture(scope="session")
def robotcali_csv() -> Path:
    """The 120 real IRB 120 poses of the RobotCali data set (see fixtures/robotcali/README.md)."""
    return FIXTURES / "robotcali" / "robotcali_120.csv"


@pytest.fixture(scope="session", autouse=True)
def scratch_registry(tmp_path_factory) -> Path:
    """Every certificate and check the tests write is recorded in a scratch SQLite registry
    (STATION_REGISTRY, inherited by subprocesses), never in the user's data folder."""
    path = tmp_path_factory.mktemp("registry") / "registry.sqlite"
    os.environ["STATION_REGISTRY"] = str(path)
    return path


@pytest.fixture(scope="session")
def postgres_server():
    """A throw-away PostgreSQL server (tests/pg_server.py), started once for the session and
    stopped afterwards; skipped with the reason when the server is not installed."""
    import os

    from tests.pg_server import PASSWORD, PostgresServer, find_bin_dir

    bin_dir = find_bin_dir()
    if bin_dir is None:
        pytest.skip("PostgreSQL server not installed (make system-deps installs Debian's "
                    "postgresql package)")
    server = PostgresServer.start(bin_dir)
    os.environ["STATION_REGISTRY_PASSWORD"] = PASSWORD  # subprocesses inherit it
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="session")
def kinds(tmp_path_factory):
    """A small file of every kind the station writes, built once (tests/kinds.py)."""
    from tests.kinds import build_kinds

    folder = tmp_path_factory.mktemp("kinds")
    return build_kinds(folder)
