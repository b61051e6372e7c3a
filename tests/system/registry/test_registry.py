"""The calibration registry on both back ends: SQLite and a real PostgreSQL server (started
by the `postgres_server` fixture). The same tests run against each: recording a certificate,
listing, showing, exporting, the current calibration, a writer killed inside its transaction,
two writers at once, and a failure to record being reported."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import psycopg
import pytest

from station.certificate import write_certificate
from station.errors import StationError
from station.identify.calibrate import Settings
from station.model.digest import sha256_file
from station.registry import Registry, parse, resolve
from station.registry.dialects import connect
from tests.cli import ROOT
from tests.system.certificate.test_certificate_cli import write_rich_session

pytestmark = pytest.mark.system

FAST = Settings(method="slm", model="cartesian", cv_folds=2, seed=0)
WRITER = [sys.executable, str(ROOT / "tests" / "system" / "registry" / "registry_writer.py")]


def pg_connect(url: str, **options) -> psycopg.Connection:
    """A plain psycopg connection to a test registry (the password as the station finds it)."""
    location = resolve(url)
    return psycopg.connect(location.url, password=location.password, **options)


def registry_url_for(server) -> str:
    """A new, empty database on the test server."""
    name = f"t_{uuid.uuid4().hex[:12]}"
    with pg_connect(server.url, autocommit=True) as admin:
        admin.execute(f"CREATE DATABASE {name}")
    return server.url.rsplit("/", 1)[0] + "/" + name


@pytest.fixture(params=["sqlite", "postgresql"])
def registry_url(request, tmp_path) -> str:
    """A fresh, empty registry: an SQLite file, or a new database on the test server."""
    if request.param == "sqlite":
        return str(tmp_path / "history.sqlite")
    return registry_url_for(request.getfixturevalue("postgres_server"))


@pytest.fixture(scope="module")
def session_file(tmp_path_factory, robotcali_csv) -> Path:
    path = tmp_path_factory.mktemp("registry") / "session.h5"
    write_rich_session(robotcali_csv, path)
    return path


@pytest.fixture(scope="module")
def issued(session_file, tmp_path_factory):
    """One certificate, not yet recorded (each back end records it as certify does)."""
    return write_certificate(session_file, None, tmp_path_factory.mktemp("cert"),
                             settings=FAST)


def cli(capsys, *args) -> tuple[int, str, str]:
    """`station ARGS` in this process: (exit code, stdout, stderr)."""
    from station.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def record_in_process(url: str, tag: str, n: int) -> None:
    from tests.system.registry.registry_writer import entry, files

    with Registry.open(resolve(url)) as registry:
        for k in range(n):
            registry.record(entry(tag, k), files(k))


def writer(url: str, tag: str, n: int, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([*WRITER, url, tag, str(n), *extra], cwd=ROOT, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_certify_records_the_certificate_and_history_shows_it(registry_url, session_file,
                                                               issued, tmp_path, capsys):
    from station.run.certify import record_certificate  # what the certify step calls last

    assert issued.registry_id is None
    issued = record_certificate(issued, session_file, registry_url)
    assert issued.registry_id == 1
    code, listed, err = cli(capsys, "history", "--registry", registry_url)
    assert code == 0, err
    assert issued.certificate["identity"]["robot"]["serial"] in listed
    assert "slm/cartesian" in listed and issued.verdict in listed
    with Registry.open(resolve(registry_url)) as registry:
        entry = registry.entry(1)
    assert entry["certificate_id"] == issued.certificate_id
    assert entry["rmse_mm"] == issued.certificate["acceptance"]["value_mm"]
    assert entry["calibration_digest"] == issued.certificate["calibration"]["digest"]
    hashes = {f["name"]: f["sha256"] for f in entry["files"]}
    assert hashes == {"certificate.json": sha256_file(issued.json_path),
                      "certificate.pdf": sha256_file(issued.pdf_path),
                      "calibration.json": sha256_file(issued.calibration_path),
                      "session": sha256_file(session_file)}
    code, shown, _ = cli(capsys, "history", "--registry", registry_url, "--show", "1")
    assert code == 0 and issued.certificate_id in shown
    out = tmp_path / "history.csv"
    assert cli(capsys, "history", "--registry", registry_url, "--export", out)[0] == 0
    rows = list(csv.DictReader(out.open()))
    assert [r["certificate_id"] for r in rows] == [issued.certificate_id]
    assert f"certificate.pdf={issued.pdf_path.resolve()} sha256:{hashes['certificate.pdf']}" \
        in rows[0]["files"]


def test_make_current_chooses_the_calibration(registry_url, capsys):
    record_in_process(registry_url, "a", 3)
    with Registry.open(resolve(registry_url)) as registry:
        assert registry.current("robot-a")["id"] == 3  # latest PASS
        registry.make_current(2)  # roll back
        assert registry.current("robot-a")["id"] == 2
        assert [e["current"] for e in registry.entries("robot-a")] == [False, True, False]
        assert registry.current("robot-none") is None
    code, out, _ = cli(capsys, "history", "--registry", registry_url, "--make-current", "1")
    assert code == 0 and "current calibration of robot robot-a" in out
    code, _, err = cli(capsys, "history", "--registry", registry_url, "--make-current", "99")
    assert code == 2 and "no entry 99" in err


def test_writer_killed_inside_its_transaction_leaves_no_half_entry(registry_url):
    proc = writer(registry_url, "k", 1, "hold")
    for line in proc.stdout:
        if line.strip() == "holding":  # the entry and its files are inserted, not committed
            break
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    record_in_process(registry_url, "after", 1)
    with Registry.open(resolve(registry_url)) as registry:
        rows = registry.entries()
        assert [r["certificate_id"] for r in rows] == ["SC-after-0"]
        assert len(registry.entry(rows[0]["id"])["files"]) == rows[0]["n_files"] == 2
    conn, _ = connect(resolve(registry_url), 10.0)
    try:  # no orphaned file rows of the killed entry either
        assert conn.execute("SELECT count(*) FROM entry_files").fetchone()[0] == 2
    finally:
        conn.close()


def test_two_writers_at_once_both_land(registry_url):
    n = 15
    procs = [writer(registry_url, tag, n) for tag in ("x", "y")]
    for proc in procs:
        assert proc.wait(120) == 0, proc.stderr.read()
    with Registry.open(resolve(registry_url)) as registry:
        rows = registry.entries()
        assert len(rows) == 2 * n and len({r["id"] for r in rows}) == 2 * n
        for tag in ("x", "y"):
            mine = [r["detail"]["k"] for r in rows if r["robot_serial"] == f"robot-{tag}"]
            assert mine == list(range(n))  # each writer's entries in its order
        assert all(r["n_files"] == 2 for r in rows)


def test_a_failure_to_record_is_reported(session_file, issued):
    from station.run.certify import record_certificate  # what the certify step calls last

    with pytest.raises(StationError) as caught:
        record_certificate(issued, session_file, "postgresql://station@127.0.0.1:1/none")
    message = str(caught.value)
    assert message.startswith(f"certificate {issued.certificate_id} was written to ")
    assert "NOT recorded in the history" in message and "127.0.0.1:1" in message
    assert "\n" not in message
    assert issued.json_path.is_file()  # the files stay


def test_registry_urls():
    assert parse("some/file.sqlite").dialect == "sqlite"
    pg = parse("postgresql://u@db.example/history", password_env="NO_SUCH_VARIABLE_X")
    assert pg.dialect == "postgresql" and pg.url == "postgresql://u@db.example/history"
    assert parse("postgresql+psycopg2://u@db:5433/h").shown == "postgresql://u@db:5433/h"
    assert parse("sqlite:////tmp/h.sqlite").shown == "/tmp/h.sqlite"
    with pytest.raises(StationError, match="not a database URL"):
        parse("postgresql://u@db:port/history")
    with pytest.raises(StationError, match="never put the password"):
        parse("postgresql://u:secret@db/history")
    with pytest.raises(StationError, match="only SQLite"):
        parse("mysql://u@db/history")


def test_certify_killed_inside_its_registry_transaction(postgres_server, session_file, tmp_path):
    """The real `station certify`, SIGKILLed after its entry row is inserted and while its
    file rows wait on a lock another session holds: the server rolls the entry back."""
    import time

    url = registry_url_for(postgres_server)
    with Registry.open(resolve(url)):
        pass  # the schema exists before the lock is taken
    blocker = pg_connect(url)  # its transaction holds the lock
    blocker.execute("LOCK TABLE entry_files IN ACCESS EXCLUSIVE MODE")
    proc = subprocess.Popen([sys.executable, "-m", "station.cli", "certify", str(session_file),
                             "--method", "slm", "--cv", "2", "--out", str(tmp_path / "cert"),
                             "--registry", url], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        with pg_connect(url, autocommit=True) as watch:
            while time.monotonic() < deadline:  # certify's INSERT into entry_files waits
                waiting = watch.execute(
                    "SELECT count(*) FROM pg_stat_activity WHERE wait_event_type = 'Lock' "
                    "AND query ILIKE 'INSERT INTO entry_files%'").fetchone()[0]
                if waiting:
                    break
                assert proc.poll() is None, "certify ended before it reached the registry"
                time.sleep(0.1)
            else:
                pytest.fail("certify never reached its registry transaction")
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        blocker.rollback()
        blocker.close()
    assert (tmp_path / "cert" / "certificate.json").is_file()  # written before recording
    with Registry.open(resolve(url)) as registry:
        assert registry.entries() == []  # no half entry
