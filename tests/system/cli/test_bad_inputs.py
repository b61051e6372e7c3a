"""Every bad input the newcomer of issue 15 tried: one clear line on stderr and exit 2.

Most cases run the CLI in-process (`station.cli.main`, the same code path as the
`station` script, without a subprocess's start-up time); the ones about stdin and a
device run it as a subprocess.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drivers.indicator import GENERIC_FLOAT32, FakeIndicator
from station.cli import main
from station.session import SessionWriter
from tests.cli import ROOT
from tests.system.session.session_kill_writer import CONFIG, IDENTITY, make_plan, make_record

pytestmark = pytest.mark.system
RECORDING = ROOT / "recordings" / "robotcali_120.h5"


def cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(result: tuple[int, str, str], *needles: str) -> str:
    code, _, err = result
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("station: error: "), err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def _csv_head(source: Path, n: int, path: Path) -> Path:
    path.write_text("".join(source.read_text().splitlines(keepends=True)[: n + 1]))
    return path


@pytest.fixture(scope="module")
def calibration(tmp_path_factory: pytest.TempPathFactory, robotcali_csv: Path) -> dict:
    from station.identify.calibrate import Settings, calibrate
    from station.session.pose_files import load_poses

    out = tmp_path_factory.mktemp("cal") / "cal.json"
    calibrate(load_poses(robotcali_csv), Settings(method="lm", cv_folds=0)).write(out)
    return json.loads(out.read_text())


def _edited(calibration: dict, path: Path, **changes: object) -> Path:
    doc = dict(calibration, **changes)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("n", [2, 3])
def test_identify_on_two_or_three_poses(capsys, tmp_path: Path, robotcali_csv: Path,
                                        n: int) -> None:
    csv = _csv_head(robotcali_csv, n, tmp_path / f"p{n}.csv")
    result = cli(capsys, "identify", csv, "--cv", "0", "--out", tmp_path / "c.json")
    one_line(result, f"{n} poses are too few", "at least 5")
    assert not (tmp_path / "c.json").exists()


def test_certify_on_a_three_pose_session(capsys, tmp_path: Path) -> None:
    session = tmp_path / "s3.h5"
    with SessionWriter.create(session, IDENTITY, CONFIG, make_plan(3)) as writer:
        for i in range(3):
            writer.append_pose(make_record(i))
        writer.close(complete=True)
    one_line(cli(capsys, "certify", session, "--out", tmp_path / "cert"), "3 poses are too few")


def test_too_few_for_the_parameters_says_what_to_do(capsys, tmp_path: Path,
                                                    robotcali_csv: Path) -> None:
    csv = _csv_head(robotcali_csv, 10, tmp_path / "p10.csv")
    line = one_line(cli(capsys, "identify", csv, "--cv", "0", "--out", tmp_path / "c.json"))
    assert "more poses than parameters" in line and "measure more poses" in line


def test_out_in_a_missing_folder_is_refused_before_any_work(
    capsys, tmp_path: Path, robotcali_csv: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import station.identify.calibrate
    import station.run.evaluate

    def no_work(*args: object, **kwargs: object) -> None:
        raise AssertionError("the computation ran before the output path was checked")

    monkeypatch.setattr(station.identify.calibrate, "calibrate", no_work)
    monkeypatch.setattr(station.run.evaluate, "evaluate_poses", no_work)
    missing = tmp_path / "no" / "such" / "folder"
    one_line(cli(capsys, "identify", robotcali_csv, "--out", missing / "c.json"),
             "does not exist")
    one_line(cli(capsys, "evaluate", tmp_path / "cal.json", robotcali_csv, "--out",
                 missing / "e.json"), "does not exist")
    one_line(cli(capsys, "identify", robotcali_csv, "--out", tmp_path), "is a folder")


def test_short_values_array(capsys, tmp_path: Path, calibration: dict,
                            robotcali_csv: Path) -> None:
    cal = _edited(calibration, tmp_path / "short.json", values=calibration["values"][:5])
    one_line(cli(capsys, "evaluate", cal, robotcali_csv, "--out", tmp_path / "e.json"),
             f"values has 5 numbers, expected {len(calibration['parameters'])}")
    one_line(cli(capsys, "certify", RECORDING, "--cal", cal, "--out", tmp_path / "cert"),
             "values has 5 numbers")
    assert not (tmp_path / "e.json").exists() and not (tmp_path / "cert").exists()


def test_nan_calibration_is_refused_and_nothing_written(capsys, tmp_path: Path,
                                                        calibration: dict,
                                                        robotcali_csv: Path) -> None:
    values = list(calibration["values"])
    values[3] = float("nan")
    cal = _edited(calibration, tmp_path / "nan.json", values=values)
    one_line(cli(capsys, "evaluate", cal, robotcali_csv, "--out", tmp_path / "e.json"),
             "values[3] = nan is not a finite number")
    assert not (tmp_path / "e.json").exists()


@pytest.mark.parametrize("anchor", ["x", [1.0, 2.0], [1.0, 2.0, 3.0]])
def test_calibration_anchor_mm_checked(capsys, tmp_path: Path, calibration: dict,
                                       robotcali_csv: Path, anchor: object) -> None:
    cal = _edited(calibration, tmp_path / "anchor.json", anchor_mm=anchor)
    one_line(cli(capsys, "evaluate", cal, robotcali_csv, "--out", tmp_path / "e.json"),
             "anchor_mm")


def test_cell_toml_anchor_mm_x(capsys, tmp_path: Path) -> None:
    cell = tmp_path / "cell.toml"
    cell.write_text('[geometry]\nanchor_mm = "x"\n')
    one_line(cli(capsys, "plan", "--config", cell, "--n", "30", "--out", tmp_path / "p.csv"),
             "[geometry] anchor_mm: expected a list of 3 numbers, got 'x'")
    cell.write_text("[geometry]\ncable_zero_mm = nan\n")
    one_line(cli(capsys, "plan", "--config", cell, "--out", tmp_path / "p.csv"),
             "cable_zero_mm: nan is not a finite number")


def test_720_degree_joint(capsys, tmp_path: Path, robotcali_csv: Path) -> None:
    lines = robotcali_csv.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[3].split(",")
    row[header.index("q6")] = "720"
    lines[3] = ",".join(row)
    csv = tmp_path / "j720.csv"
    csv.write_text("\n".join(lines) + "\n")
    needle = "pose 3 (line 4): q6 = 720 deg is outside the ABB IRB 120 limits -400..400 deg"
    one_line(cli(capsys, "identify", csv, "--out", tmp_path / "c.json"), needle)
    one_line(cli(capsys, "import", csv, "--out", tmp_path / "s.h5"), needle)
    assert not (tmp_path / "s.h5").exists()


def test_two_pose_csv_is_not_imported_as_a_complete_session(capsys, tmp_path: Path,
                                                           robotcali_csv: Path) -> None:
    csv = _csv_head(robotcali_csv, 2, tmp_path / "p2.csv")
    one_line(cli(capsys, "import", csv, "--out", tmp_path / "s.h5"),
             "2 poses are too few for a complete session")
    assert not (tmp_path / "s.h5").exists()


def test_cv_message_fits_the_command(capsys, tmp_path: Path, robotcali_csv: Path) -> None:
    csv = _csv_head(robotcali_csv, 8, tmp_path / "p8.csv")
    line = one_line(cli(capsys, "identify", csv, "--cv", "9", "--out", tmp_path / "c.json"),
                    "--cv 9: 8 poses allow 2 to 8 cross-validation folds")
    assert "0" not in line.split("--cv 9")[1]  # certify refuses 0: the message must not offer it


def test_verify_given_the_pdf_asks_for_the_json(capsys, tmp_path: Path) -> None:
    pdf = tmp_path / "certificate.pdf"
    pdf.write_bytes(b"%PDF-1.7\n%\xe2\xe3\xcf\xd3\n1 0 obj\n")
    line = one_line(cli(capsys, "verify", pdf, RECORDING), "PDF", "certificate.json")
    assert "codec" not in line


@pytest.mark.timeout(20)
def test_map_from_a_device_or_fifo_is_refused_at_once(capsys, tmp_path: Path) -> None:
    one_line(cli(capsys, "read-indicator", "--map", "/dev/urandom", "--port", "/dev/null"),
             "not a regular file")
    fifo = tmp_path / "map.fifo"
    os.mkfifo(fifo)
    one_line(cli(capsys, "read-indicator", "--map", fifo, "--port", "/dev/null"),
             "not a regular file")
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * 100_000 + "\n")
    one_line(cli(capsys, "read-indicator", "--map", big, "--port", "/dev/null"), "larger than")


def test_map_generic_float32_is_the_built_in_map() -> None:
    with FakeIndicator(lambda: 432.25, GENERIC_FLOAT32) as fake:
        result = subprocess.run(
            [sys.executable, "-m", "station.cli", "read-indicator", "--map", "generic-float32",
             "--port", fake.device_path],
            capture_output=True, text=True, cwd=ROOT, timeout=60,
        )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "432.250"


def test_export_has_no_float_noise(capsys, tmp_path: Path) -> None:
    session = tmp_path / "s.h5"
    record = make_record(1)
    record = type(record)(**{**record.__dict__, "length_mm": -110.47000000000001 + 700.0,
                             "cartesian_mm": np.array([-110.47000000000001, 0.1 + 0.2, 5.0])})
    with SessionWriter.create(session, IDENTITY, CONFIG, make_plan(2)) as writer:
        writer.append_pose(record)
        writer.close(complete=False)
    code, _, err = cli(capsys, "export", session, "--out", tmp_path / "s.csv")
    assert code == 0, err
    row = (tmp_path / "s.csv").read_text().splitlines()[1].split(",")
    assert row[:3] == ["-110.47", "0.3", "5"]
    assert row[-1] == "589.53"


def test_attended_collect_at_end_of_input_exits_1(tmp_path: Path) -> None:
    plan = tmp_path / "plan.csv"
    plan.write_text("index,q1,q2,q3,q4,q5,q6\n" + "".join(
        f"{i},{10 * i},0,0,0,30,0\n" for i in range(5)))
    result = subprocess.run(
        [sys.executable, "-m", "station.cli", "collect", "--sim", "--plan", str(plan),
         "--out", str(tmp_path / "s.h5")],
        stdin=subprocess.DEVNULL, capture_output=True, text=True, cwd=ROOT, timeout=120,
    )
    assert result.returncode == 1, (result.stdout, result.stderr)
    assert "0 poses stored" in result.stdout and "--resume" in result.stdout
