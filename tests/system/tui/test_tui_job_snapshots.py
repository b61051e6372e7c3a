"""Snapshots of the job's screens (issue 25) at 80x24 and 120x40, from the fixed data of
`snapshot_apps`. Update with `--snapshot-update` after a deliberate change, and look at
the report before committing the new SVGs."""

from __future__ import annotations

import pytest

from tests.system.tui.snapshot_apps import JOB_SCREENS, SIZES

pytestmark = pytest.mark.system


@pytest.mark.parametrize("size", list(SIZES))
@pytest.mark.parametrize("screen", list(JOB_SCREENS))
def test_job_screen(snap_compare, tmp_path, monkeypatch, screen, size):
    app, run_before = JOB_SCREENS[screen](tmp_path, monkeypatch)
    assert snap_compare(app, run_before=run_before, terminal_size=SIZES[size])
