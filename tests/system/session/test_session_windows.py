"""Resume after a kill in the narrow window between HDF5's block writes and its superblock.

In SWMR mode a flush that grows the file writes the new blocks (extensible-array headers
and index blocks, data chunks) and the object headers pointing to them first, and the
superblock with the new end-of-file address last. A writer SIGKILLed in between leaves
object headers that point past the recorded end; HDF5 then refused to resume the file
("addr overflow") and, closing it, cut the file back to the stale end. Found by killing
the writer at every one of its pwrite calls in turn (strace fault injection); here the
same on-disk state is made deterministically: a writer is killed after some poses, and
its superblock's end address is set back to what it was before those poses were written
(status flags still set, checksum valid), as if the last superblock write had not
happened.
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from station.session import PoseRecord, read_session
from station.session.superblock import lookup3, read_superblock
from tests.system.session.session_kill_writer import make_plan, make_record

SCRIPT = Path(__file__).with_name("session_kill_writer.py")
ROOT = Path(__file__).resolve().parents[3]
N_PLAN = 8
FIELDS = tuple(PoseRecord.__dataclass_fields__)

pytestmark = pytest.mark.system

# Creates the session, prints the recorded end address, writes poses 0 and 1, dies.
KILLED_WRITER = """
import os, signal, sys
from pathlib import Path
from station.session import SessionWriter
from station.session.superblock import read_superblock
from tests.system.session.session_kill_writer import CONFIG, IDENTITY, make_plan, make_record
path = Path(sys.argv[1])
writer = SessionWriter.create(path, IDENTITY, CONFIG, make_plan(int(sys.argv[2])))
print(read_superblock(path).eof_address, flush=True)
writer.append_pose(make_record(0))
writer.append_pose(make_record(1))
os.kill(os.getpid(), signal.SIGKILL)
"""


def _set_eof_address(path: Path, eof: int) -> None:
    """Rewrite the superblock's end-of-file address (and its checksum), nothing else."""
    block = read_superblock(path)
    assert block is not None
    with path.open("r+b") as handle:
        body = bytearray(handle.read(block.size))
        size = body[9]
        body[12 + 2 * size : 12 + 3 * size] = eof.to_bytes(size, "little")
        struct.pack_into("<I", body, block.size - 4, lookup3(bytes(body[: block.size - 4])))
        handle.seek(0)
        handle.write(body)


def test_resume_after_a_kill_before_the_superblock_recorded_the_new_end(tmp_path: Path) -> None:
    path = tmp_path / "window.h5"
    proc = subprocess.run(
        [sys.executable, "-c", KILLED_WRITER, str(path), str(N_PLAN)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode < 0, proc.stderr
    old_eof = int(proc.stdout.split()[0])
    block = read_superblock(path)
    assert block is not None and block.swmr_write
    assert path.stat().st_size >= block.eof_address > old_eof  # the poses grew the file
    _set_eof_address(path, old_eof)
    stale = read_superblock(path)
    assert stale is not None and stale.eof_address == old_eof and stale.swmr_write

    assert read_session(path).poses.plan_index.tolist() == [0, 1]  # readable as it is
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), str(path), str(N_PLAN)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "done"
    session = read_session(path)
    assert session.complete
    assert session.poses.plan_index.tolist() == list(range(N_PLAN))
    assert np.array_equal(session.plan_joints_deg, make_plan(N_PLAN))
    for row in range(N_PLAN):  # poses 0 and 1 came through the resume bit for bit
        got, want = session.record(row), make_record(row)
        for name in FIELDS:
            a, b = getattr(got, name), getattr(want, name)
            if a is None or b is None:
                assert a is None and b is None, (row, name)
            else:
                assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), (row, name)
    assert [e.kind for e in session.events].count("resume") == 1
