"""`station certify` and `station verify` on real session files, through the CLI and the API.

Sessions: the RobotCali poses imported with `station import`, and a "rich" session written
with the SessionWriter (timestamps, raw samples, an outlier pose, a rejected plan pose).
The default path (ukf-slm, 10-fold CV) runs once; the other tests use slm with 2 folds,
which none of the checked properties depend on.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import re
import shutil
import subprocess
from pathlib import Path

import h5py
import jsonschema
import numpy as np
import pytest

from station.certificate import read_certificate, verify_certificate, write_certificate
from station.certificate.figures import format_figure
from station.certificate.model import certificate_id, content_digest
from station.errors import StationError
from station.identify.calibrate import Settings
from station.model.data import read_csv, write_csv
from station.session import PoseRecord, SessionWriter
from station.session.schema import pose_crc
from tests.cli import ROOT, assert_clean_error, station

pytestmark = pytest.mark.system

SCHEMA = ROOT / "station" / "certificate" / "schema" / "certificate.schema.json"
FAST = ("--method", "slm", "--cv", "2")
FAST_SETTINGS = Settings(method="slm", model="cartesian", cv_folds=2, seed=0)
OUTLIER_ROW = 30
T0_S = 1_778_312_125.0  # 2026-05-09T07:35:25Z
SKIP = "plan pose 120: rejected 3 times; last: cable length unstable (spread 0.80 mm)"
REJECT = "plan pose 12: joints moved 0.3 deg during sampling"
IDENTITY = {
    "robot": {"model": "IRB 120", "serial": "120-501234", "controller": "IRC5 Compact",
              "robotware": "6.15.01"},
    "sensor": {"model": "SX50-1000", "serial": "S-77"},
    "indicator": {"model": "Lumel N31U", "serial": "N-9",
                  "register_map": {"device": {"name": "lumel-n31u"},
                                   "modbus": {"unit": 1, "register": 7000}}},
    "operator": "A. Tester",
}


def cli(capsys, *args) -> tuple[int, str, str]:
    """`station ARGS` in this process (fast, for the many error paths): (exit, out, err)."""
    from station.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(result: tuple[int, str, str], *needles: str) -> None:
    code, _out, err = result
    assert code == 2, result
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], lines[0]


def pdf_text(path: Path, extractor: str = "") -> str:
    """The PDF's text with whitespace runs collapsed, by pdftotext (poppler-utils; the
    default when present) or pypdf."""
    extractor = extractor or ("pdftotext" if shutil.which("pdftotext") else "pypdf")
    if extractor == "pdftotext":
        text = subprocess.run(["pdftotext", "-layout", str(path), "-"], capture_output=True,
                              text=True, check=True).stdout
    else:
        from pypdf import PdfReader

        text = "\n".join(page.extract_text() for page in PdfReader(path).pages)
    return " ".join(text.split())


def write_rich_session(csv_path: Path, path: Path) -> None:
    """The RobotCali poses as a recorded session: 10 s per pose, 3 raw samples each, pose
    OUTLIER_ROW 4 mm too long, one rejected attempt, a 121st plan pose skipped (logged),
    closed complete."""
    data = read_csv(csv_path)
    plan = np.vstack([data.joints_deg, data.joints_deg[:1] + 1.0])
    with SessionWriter.create(path, IDENTITY, {"note": "test"}, plan) as writer:
        for i in range(data.n_poses):
            t = T0_S + 10.0 * i
            length = float(data.length_mm[i]) + (4.0 if i == OUTLIER_ROW else 0.0)
            writer.append_pose(PoseRecord(
                plan_index=i, t_start_s=t, t_end_s=t + 2.0, joints_deg=data.joints_deg[i],
                joints_spread_deg=np.zeros(6), cartesian_mm=data.cartesian_mm[i],
                cartesian_spread_mm=np.zeros(3), length_mm=length, length_spread_mm=0.01,
                n_samples=3, flags=0, raw_time_s=t + np.array([0.0, 1.0, 2.0]),
                raw_length_mm=length + np.array([-0.01, 0.0, 0.01]),
            ))
        writer.log_event("reject", REJECT, time_s=T0_S + 118.0)
        writer.log_event("skipped", SKIP, time_s=T0_S + 1300.0)
        writer.close(complete=True)


def tamper_length(path: Path, row: int, delta_mm: float, fix_crc: bool) -> None:
    """Change one pose's cable length in place; optionally recompute its CRC so the file
    passes the session's own checksum (a careful forger)."""
    with h5py.File(path, "r+", locking=False) as f:
        poses, raw = f["poses"], f["raw"]
        poses["length_mm"][row] = poses["length_mm"][row] + delta_mm
        if fix_crc:
            values = {name: poses[name][row] for name in poses}
            start, count = int(values["raw_start"]), int(values["raw_count"])
            samples = {name: raw[name][start : start + count] for name in raw}
            poses["crc32"][row] = np.uint32(pose_crc(values, samples))


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("certificate")


@pytest.fixture(scope="module")
def imported(work, robotcali_csv) -> Path:
    path = work / "imported.h5"
    result = station("import", robotcali_csv, "--out", path, "--robot-serial", "120-500123",
                     "--controller", "IRC5 Compact", "--robotware", "6.15.01",
                     "--sensor-model", "SX50", "--sensor-serial", "S-1", "--operator", "B. Op")
    assert result.returncode == 0, result.stderr
    return path


@pytest.fixture(scope="module")
def rich(work, robotcali_csv) -> Path:
    path = work / "rich.h5"
    write_rich_session(robotcali_csv, path)
    return path


@pytest.fixture(scope="module")
def rich_cert(work, rich) -> Path:
    """A fast certificate of the rich session, through the CLI."""
    out = work / "rich-cert"
    result = station("certify", rich, *FAST, "--out", out)
    # no validation session attached: never PASS, and the exit code says so (1)
    assert result.returncode == 1, result.stderr
    assert re.search(r"certificate SC-\d{8}-[0-9A-F]{10}: (FAIL|INCOMPLETE)", result.stdout), \
        result.stdout
    assert "validation  not met" in result.stdout
    return out


def copy_pair(cert_dir: Path, session: Path, dest: Path) -> tuple[Path, Path]:
    """Copy a certificate directory and its session to `dest` (same session file name)."""
    shutil.copytree(cert_dir, dest / "cert")
    shutil.copy(session, dest / session.name)
    return dest / "cert" / "certificate.json", dest / session.name


# ----------------------------------------------------------------- default path


def test_default_path_certifies_and_verifies(work, imported):
    out = work / "default"
    result = station("certify", imported, "--out", out)
    assert result.returncode == 1, result.stderr  # see the verdict below
    doc = json.loads((out / "certificate.json").read_text())
    settings = doc["method"]["settings"]
    assert (settings["method"], settings["model"], settings["cv_folds"], settings["seed"]) == (
        "ukf-slm", "cartesian", 10, 0)
    acc = doc["acceptance"]
    # an imported CSV has no timestamps (no date of measurement) and no validation is attached
    assert acc["threshold_mm"] == 0.3 and acc["verdict"] in ("FAIL", "INCOMPLETE")
    assert {"identity", "validation"} <= set(acc["incomplete"])
    identity_rule = next(r for r in acc["rules"] if r["id"] == "identity")
    assert identity_rule["detail"] == "not recorded: date and time of measurement"
    # The default is the MAP fit (--prior tolerance, issue 11): CV <= 0.30 mm on RobotCali
    # (the unregularised fit reached 0.12 in the narrow region, but not beyond it).
    assert acc["value_mm"] == doc["results"]["metrics"]["cv"]["rmse_mm"] <= 0.30
    assert doc["identity"]["robot"]["serial"] == "120-500123"
    assert doc["provenance"]["source"]["kind"] == "csv-import"
    assert doc["provenance"]["time_span"]["start_utc"] is None
    assert f"{acc['value_mm']:.4f} mm" in result.stdout
    checked = station("verify", out / "certificate.json", imported)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "matches" in checked.stdout and doc["certificate_id"] in checked.stdout


def test_unregularised_fit_fails_naming_the_implausible_parameters(work, imported):
    out = work / "prior-none"
    result = station("certify", imported, "--prior", "none", *FAST, "--out", out)
    assert result.returncode == 1, result.stderr
    acc = json.loads((out / "certificate.json").read_text())["acceptance"]
    assert acc["verdict"] == "FAIL" and "parameters" in acc["failed"]
    rule = next(r for r in acc["rules"] if r["id"] == "parameters")
    names = rule["detail"].split(": ", 1)[1].split(", ")
    assert len(names) >= 5 and {"a2", "alpha2"} <= set(names), rule["detail"]
    assert f"parameters  FAILED  {rule['detail']}" in result.stdout
    assert "identity    missing not recorded: date and time of measurement" in result.stdout


# ----------------------------------------------------------------- content of the files


def test_json_validates_against_the_project_schema(rich_cert):
    doc = json.loads((rich_cert / "certificate.json").read_text())
    jsonschema.Draft202012Validator(json.loads(SCHEMA.read_text())).validate(doc)
    assert doc["digest_sha256"] == content_digest(doc)


@pytest.mark.parametrize("extractor", ["pdftotext", "pypdf"])
def test_pdf_text_holds_every_figure_of_the_json(rich_cert, extractor):
    if extractor == "pdftotext" and not shutil.which("pdftotext"):
        pytest.skip("pdftotext not installed (make system-deps installs poppler-utils)")
    doc = read_certificate(rich_cert / "certificate.json")
    text = pdf_text(rich_cert / "certificate.pdf", extractor)
    L = lambda v: format_figure(v, "length_mm")  # noqa: E731
    expected = [doc["certificate_id"], doc["date"], doc["provenance"]["session_sha256"],
                "A. Tester", "120-501234", "IRC5 Compact", "6.15.01", "SX50-1000", "S-77",
                "Lumel N31U", "N-9", "lumel-n31u", "modbus.register=7000",
                doc["provenance"]["time_span"]["start_utc"],
                doc["provenance"]["time_span"]["end_utc"], "1192.0 s", SKIP, REJECT,
                f"session row {OUTLIER_ROW} (plan pose {OUTLIER_ROW})",
                L(doc["provenance"]["outliers"][0]["residual_mm"]),
                doc["acceptance"]["verdict"], L(doc["acceptance"]["threshold_mm"]),
                L(doc["acceptance"]["value_mm"]),
                format_figure(doc["method"]["condition_number"], "ratio"),
                doc["method"]["estimator"], doc["method"]["model"]]
    res = doc["results"]
    for stage in ("before", "after", "cv"):
        expected += [L(v) for v in res["metrics"][stage].values()]
    for p in res["parameters"]:
        kind = "length_mm" if p["unit"] == "mm" else "angle_deg"
        line = [p["name"], p["unit"], format_figure(p["nominal"], kind),
                format_figure(p["deviation"], kind), format_figure(p["sigma"], kind)]
        assert " ".join(line) in text, line  # one table row, in order
    expected += [L(v) for v in res["anchor_mm"]["position"] + res["anchor_mm"]["sigma"]]
    expected += [L(res["cable_zero_mm"]["value"]), L(res["cable_zero_mm"]["sigma"])]
    expected += [L(v) for v in res["hook_mm"]]
    for c in doc["provenance"]["joint_coverage"]:
        expected.append(" ".join([c["joint"]] + [format_figure(c[k], "joint_deg") for k in (
            "min_deg", "max_deg", "limit_min_deg", "limit_max_deg")]
            + [format_figure(c["coverage_percent"], "percent")]))
    for held in doc["method"]["held_at_nominal"]:
        expected.append(f"{held['name']}: {held['reason']}")
    missing = [e for e in expected if e not in text]
    assert not missing, missing
    residuals = res["residuals_mm"]
    for row in range(len(residuals["before"])):  # annex A: row, before, after, cv
        cells = [str(row), L(residuals["before"][row]), L(residuals["after"][row])]
        if residuals["cv"][row] is not None:
            cells.append(L(residuals["cv"][row]))
        assert " ".join(cells) in text, cells


def test_pdf_is_a_few_a4_pages_with_metadata(rich_cert):
    from pypdf import PdfReader

    reader = PdfReader(rich_cert / "certificate.pdf")
    doc = json.loads((rich_cert / "certificate.json").read_text())
    assert 4 <= len(reader.pages) <= 8
    for page in reader.pages:
        width_pt, height_pt = float(page.mediabox.width), float(page.mediabox.height)
        assert abs(width_pt - 595.3) < 1 and abs(height_pt - 841.9) < 1
    assert doc["certificate_id"] in reader.metadata.title
    text = pdf_text(rich_cert / "certificate.pdf")
    assert f"Page {len(reader.pages)} of {len(reader.pages)}" in text
    for heading in ("Item calibrated", "Measurement data", "Verdict", "Method", "Parameters",
                    "Plots", "Signatures", "Annex A"):
        assert heading in text


# ----------------------------------------------------------------- verify


def test_untampered_copy_verifies(rich_cert, rich, tmp_path):
    cert, session = copy_pair(rich_cert, rich, tmp_path)
    result = station("verify", cert, session)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stderr == ""


def test_tampered_json_figure_fails(rich_cert, rich, tmp_path):
    cert, session = copy_pair(rich_cert, rich, tmp_path)
    doc = json.loads(cert.read_text())
    doc["results"]["metrics"]["after"]["rmse_mm"] += 0.0001
    cert.write_text(json.dumps(doc, indent=2))
    result = station("verify", cert, session)
    assert result.returncode == 1, result.stdout + result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith("DIFFERS")]
    assert len(lines) == 2, result.stdout
    assert lines[0].startswith("DIFFERS digest_sha256")
    assert lines[1].startswith("DIFFERS results.metrics.after.rmse_mm: certificate ")
    assert "does NOT match" in result.stdout


def test_tampered_figure_with_a_recomputed_digest_still_fails(rich_cert, rich, tmp_path):
    cert, session = copy_pair(rich_cert, rich, tmp_path)
    doc = json.loads(cert.read_text())
    a2 = next(p for p in doc["results"]["parameters"] if p["name"] == "a2")
    a2["deviation"] = round(a2["deviation"] - 0.0001, 4)
    doc["acceptance"]["verdict"] = "PASS"
    doc["digest_sha256"] = content_digest(doc)
    cert.write_text(json.dumps(doc, indent=2))
    result = verify_certificate(cert, session)
    assert not result.ok
    assert [line.split(":")[0] for line in result.differences] == [
        "results.parameters[a2].deviation", "acceptance.verdict"]


@pytest.mark.parametrize("fix_crc", [False, True], ids=["raw-edit", "crc-recomputed"])
def test_tampered_session_pose_fails(rich_cert, rich, tmp_path, fix_crc):
    cert, session = copy_pair(rich_cert, rich, tmp_path)
    tamper_length(session, row=7, delta_mm=0.05, fix_crc=fix_crc)
    result = station("verify", cert, session)
    assert result.returncode == 1, result.stdout + result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith("DIFFERS")]
    assert lines[0].startswith("DIFFERS provenance.session_sha256: certificate ")
    if not fix_crc:
        assert lines[1:] == [
            f"DIFFERS session: {session}: corrupt session: pose row 7 (plan pose 7) fails its "
            "checksum"]
    else:
        fields = [line.split(":")[0].removeprefix("DIFFERS ") for line in lines[1:]]
        assert "certificate_id" in fields
        assert "results.residuals_mm.before" in fields
        # Which after-figure moves at the certificate's rounding depends on the fit (the
        # MAP fit of the default prior spreads a 0.05 mm change over all poses).
        assert any(field.startswith("results.metrics.after.") for field in fields), fields


def test_replaced_pdf_fails(rich_cert, rich, tmp_path):
    cert, session = copy_pair(rich_cert, rich, tmp_path)
    pdf = cert.with_name("certificate.pdf")
    pdf.write_bytes(pdf.read_bytes() + b"%appended\n")
    result = verify_certificate(cert, session)
    assert [line.split(":")[0] for line in result.differences] == ["pdf_sha256"]


def test_missing_pdf_is_a_note_not_a_failure(rich_cert, rich, tmp_path):
    cert, session = copy_pair(rich_cert, rich, tmp_path)
    cert.with_name("certificate.pdf").unlink()
    result = verify_certificate(cert, session)
    assert result.ok and any("not found" in note for note in result.notes)


def test_malformed_certificate_is_one_line_exit_2(rich_cert, rich, tmp_path, capsys):
    bad = tmp_path / "certificate.json"
    bad.write_text("{not json")
    assert_clean_error(station("verify", bad, rich), str(bad), "not JSON")  # a real process
    doc = json.loads((rich_cert / "certificate.json").read_text())
    del doc["results"]["metrics"]
    bad.write_text(json.dumps(doc))
    assert_one_line_error(cli(capsys, "verify", bad, rich), "not a valid certificate", "metrics")
    bad.write_text(json.dumps({"format": "station-calibration"}))
    assert_one_line_error(cli(capsys, "verify", bad, rich), "this is a calibration (CAL.json)")
    assert_one_line_error(cli(capsys, "verify", tmp_path / "none.json", rich), "no such file")


def test_unreadable_session_is_one_line_exit_2(rich_cert, tmp_path, capsys):
    cert = rich_cert / "certificate.json"
    assert_one_line_error(cli(capsys, "verify", cert, tmp_path / "none.h5"), "no such file")
    text = tmp_path / "text.h5"
    text.write_text("hello\n")
    assert_one_line_error(cli(capsys, "verify", cert, text), "not an HDF5 file")


# ----------------------------------------------------------------- --cal


@pytest.fixture(scope="module")
def cal_json(work, rich) -> Path:
    path = work / "cal.json"
    result = station("identify", rich, "--model", "cartesian", "--method", "slm", "--cv", "2",
                     "--out", path)
    assert result.returncode == 0, result.stderr
    return path


def test_certify_a_given_calibration(work, rich, cal_json):
    out = work / "from-cal"
    result = station("certify", rich, "--cal", cal_json, "--cv", "2", "--out", out)
    assert result.returncode == 1, result.stderr  # no validation: not PASS
    doc = json.loads((out / "certificate.json").read_text())
    cal = json.loads(cal_json.read_text())
    assert doc["method"]["settings"]["method"] == "slm"
    assert doc["results"]["metrics"]["cv"]["rmse_mm"] == round(cal["metrics"]["cv"]["rmse_mm"], 4)
    assert doc["provenance"]["outliers"][0]["row"] == cal["outliers"][0] == OUTLIER_ROW
    assert verify_certificate(out / "certificate.json", rich).ok


def test_calibration_of_other_poses_is_refused(
    work, rich, imported, robotcali_csv, tmp_path, capsys
):
    subset = tmp_path / "subset.csv"
    data = read_csv(robotcali_csv)
    write_csv(data.subset(np.arange(100)), subset)
    cal = tmp_path / "cal100.json"
    assert cli(capsys, "identify", subset, "--model", "cartesian", "--method", "slm", "--cv",
               "2", "--out", cal)[0] == 0
    assert_one_line_error(cli(capsys, "certify", rich, "--cal", cal, "--cv", "2", "--out",
                              tmp_path), "made from 100 poses", "120")
    # same pose count, other lengths: the imported session has no +4 mm outlier
    cal = work / "cal.json"
    assert_one_line_error(
        cli(capsys, "certify", imported, "--cal", cal, "--cv", "2", "--out", tmp_path / "x"),
        "identified from another file")


def test_calibration_that_does_not_reproduce_is_refused(rich, cal_json, tmp_path, capsys):
    assert_one_line_error(cli(capsys, "certify", rich, "--cal", cal_json, "--cv", "3", "--out",
                              tmp_path), "does not reproduce", "cv 3")
    assert not (tmp_path / "certificate.json").exists()


# ----------------------------------------------------------------- API and bad input


def test_api_issue_has_a_stable_id_and_a_fail_verdict(rich, tmp_path):
    issued = dt.datetime(2026, 5, 9, 12, 0, tzinfo=dt.UTC)
    a = write_certificate(rich, None, tmp_path / "a", settings=FAST_SETTINGS, issued=issued,
                          accept_rmse_mm=0.01)
    assert a.verdict == "FAIL" and a.json_path.is_file() and a.pdf_path.is_file()
    # the id derives from the content and the date (issue 24)
    assert a.certificate_id == certificate_id(a.certificate, "2026-05-09")
    assert a.certificate["issued_utc"] == "2026-05-09T12:00:00Z"
    assert "cv_rmse" in a.certificate["acceptance"]["failed"]
    text = pdf_text(a.pdf_path)
    assert "FAIL" in text and "threshold 0.0100 mm" in text and "cv_rmse: FAILED" in text
    # another certificate into the same directory is refused unless asked for, and so is
    # the same one again: a certificate is never replaced (issue 24)
    for threshold in (0.02, 0.01):
        with pytest.raises(StationError, match="already holds certificate " + a.certificate_id):
            write_certificate(rich, None, tmp_path / "a", settings=FAST_SETTINGS,
                              issued=issued, accept_rmse_mm=threshold)


def test_incomplete_session_needs_the_flag(rich, tmp_path, capsys):
    data_path = tmp_path / "open.h5"
    plan = np.zeros((3, 6))
    with SessionWriter.create(data_path, IDENTITY, {}, plan) as writer:
        writer.log_event("note", "left open")
    assert_one_line_error(cli(capsys, "certify", data_path, *FAST, "--out", tmp_path),
                          "no poses")
    partial = tmp_path / "partial.h5"
    shutil.copy(rich, partial)
    with h5py.File(partial, "r+", locking=False) as f:
        f.attrs.modify("complete", False)
    assert_one_line_error(cli(capsys, "certify", partial, *FAST, "--out", tmp_path / "p"),
                          "incomplete", "--allow-incomplete")
    issued = write_certificate(partial, None, tmp_path / "p", settings=FAST_SETTINGS,
                               allow_incomplete=True)
    assert issued.certificate["provenance"]["session_complete"] is False
    assert "INCOMPLETE" in pdf_text(issued.pdf_path)


def test_bad_certify_arguments_are_one_line_errors(rich, tmp_path, capsys):
    assert_one_line_error(cli(capsys, "certify", rich, "--cv", "1", "--out", tmp_path), "--cv")
    assert_one_line_error(
        cli(capsys, "certify", rich, *FAST, "--accept-rmse", "-1", "--out", tmp_path),
        "--accept-rmse")
    assert_one_line_error(cli(capsys, "certify", tmp_path / "none.h5", "--out", tmp_path),
                          "no such file")
    with pytest.raises(StationError, match="cv"):
        no_cv = dataclasses.replace(FAST_SETTINGS, cv_folds=0)
        write_certificate(rich, None, tmp_path, settings=no_cv)


def test_api_refuses_settings_that_disagree_with_the_calibration(rich, cal_json, tmp_path):
    from station.model.calibration import read_calibration

    cal = read_calibration(cal_json)
    wrong = dataclasses.replace(FAST_SETTINGS, method="lm")
    with pytest.raises(StationError, match="made with method slm, not lm"):
        write_certificate(rich, cal, tmp_path, settings=wrong)
    wrong = dataclasses.replace(FAST_SETTINGS, hook_mm=(0.0, 0.0, 5.0))
    with pytest.raises(StationError, match="hook"):
        write_certificate(rich, cal, tmp_path, settings=wrong)
    issued = write_certificate(rich, cal, tmp_path, settings=FAST_SETTINGS,
                               check_reproducible=False)
    assert issued.certificate["method"]["settings"]["cv_folds"] == 2
