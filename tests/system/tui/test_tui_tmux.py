"""`station tui --sim` in a real terminal (tmux), used as an operator would: keys in,
`capture-pane` out, every screen looked at in 80x24 and in 200x50.

For each screen the capture must show the screen's title in the header line, its key
labels in the footer line (the last line), and the phrases that carry its content
unbroken; the window is then resized to 200x50 and the same must hold. The captures are
written to `tmux-captures/` under the test's tmp directory (printed on failure).
Skipped when tmux is not installed (`make system-deps` installs it).
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [
    pytest.mark.system,
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed"),
]

SIZES = ((80, 24), (200, 50))


class Tmux:
    """One tmux server (own socket) running one program in one window."""

    def __init__(self, tmp_path: Path, command: str, env: dict[str, str]) -> None:
        self.socket = f"station-tui-{os.getpid()}"
        self.out = tmp_path / "tmux-captures"
        self.out.mkdir()
        # COLUMNS/LINES (pytest sets them) would pin the app's size and defeat the resize.
        exports = " ".join(f"{k}={shlex.quote(v)}" for k, v in env.items())
        self.tmux("new-session", "-d", "-s", "tui", "-x", "80", "-y", "24",
                  f"env -u COLUMNS -u LINES {exports} {command}; sleep 600")

    def tmux(self, *args: str) -> str:
        done = subprocess.run(["tmux", "-L", self.socket, *args], capture_output=True,
                              text=True, timeout=20, check=True)
        return done.stdout

    def keys(self, *keys: str) -> None:
        self.tmux("send-keys", "-t", "tui", *keys)

    def capture(self) -> list[str]:
        return self.tmux("capture-pane", "-p", "-t", "tui").split("\n")[:-1]

    def wait(self, *phrases: str, timeout_s: float = 60.0) -> list[str]:
        deadline = time.monotonic() + timeout_s
        while True:
            lines = self.capture()
            text = "\n".join(lines)
            if all(p in text for p in phrases):
                return lines
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {phrases!r}; screen:\n{text}")
            time.sleep(0.2)

    def resize(self, width: int, height: int) -> None:
        self.tmux("resize-window", "-t", "tui", "-x", str(width), "-y", str(height))

    def close(self) -> None:
        subprocess.run(["tmux", "-L", self.socket, "kill-server"], capture_output=True,
                       timeout=20)


def check_screen(tmux: Tmux, name: str, title: str, footer: tuple[str, ...],
                 phrases: tuple[str, ...]) -> None:
    """The screen at both sizes: header title, footer keys, phrases whole, right size."""
    for width, height in SIZES:
        tmux.resize(width, height)
        deadline = time.monotonic() + 10
        while True:  # until the app has redrawn at the new size
            lines = tmux.capture()
            text = "\n".join(lines)
            problems = []
            if len(lines) != height:
                problems.append(f"{len(lines)} lines")
            if any(len(line) > width for line in lines):
                problems.append("a line wider than the window")
            if not lines or title not in lines[0]:
                problems.append(f"header {lines[0] if lines else ''!r} without {title!r}")
            problems += [f"{key!r} not in the footer" for key in footer
                         if not lines or key not in lines[-1]]
            problems += [f"{p!r} missing or cut" for p in phrases if p not in text]
            if not problems:
                break
            if time.monotonic() > deadline:
                raise AssertionError(f"{name} {width}x{height}: {'; '.join(problems)}\n{text}")
            time.sleep(0.2)
        (tmux.out / f"{name}-{width}x{height}.txt").write_text(text + "\n")
    tmux.resize(80, 24)


def test_tui_in_tmux_80x24_and_200x50(tmp_path):
    command = (f"{shlex.quote(sys.executable)} -m station.cli tui --sim --time-scale 0.01 "
               f"--poses 32 --sessions-dir {shlex.quote(str(tmp_path / 'sessions'))} "
               f"--operator 'T. Operator'")
    env = {"XDG_STATE_HOME": str(tmp_path / "state"), "TERM": "xterm-256color",
           "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    tmux = Tmux(tmp_path, command, env)
    try:
        tmux.wait("every device answers", timeout_s=60)
        # every field's whole value (sim.toml's), none cut at 80 columns
        check_screen(tmux, "setup", "Setup", ("f2 Test", "f5 Start new", "f6 History", "^q Quit"),
                     ("Indicator port", "Operator", "● Indicator", "● Controller", "● EGM",
                      "Next: every device answers", "generic-float32",
                      "Sensor model virtual drawstring sensor", "T. Operator",
                      "Sensor serial virtual-0", "Plan poses 32", "Joints from egm"))
        tmux.keys("F5")
        tmux.wait("Pose ", "target", "Cable length", timeout_s=30)
        check_screen(tmux, "collection", "Collection", ("p Pause", "x Abort", "^q Quit"),
                     ("target", "actual", "Cable length", "Next:", "(plan index "))
        tmux.wait("all 32 poses are stored", timeout_s=120)
        check_screen(tmux, "collection-done", "Collection", ("i Identify",),
                     ("Pose 32 of 32", "all 32 poses are stored"))
        tmux.keys("i")
        tmux.wait("Identification", "32 of 32 poses", timeout_s=20)
        tmux.keys("r")
        tmux.wait("wrote", "calibration.json", timeout_s=60)
        check_screen(tmux, "identify-figures", "Identification",
                     ("r Run", "v Validate", "c Certify", "k Compensate"),
                     ("before (nominal)", "after (in-sample)", "cross-validated",
                      "condition number", "1 Figures", "2 Residuals", "3 Parameters",
                      "› · v Validate ›"))
        tmux.keys("2")
        check_screen(tmux, "identify-residuals", "Identification", ("r Run", "v Validate"),
                     ("before (nominal), RMSE", "after, RMSE", "0 mm"))
        tmux.keys("3")
        check_screen(tmux, "identify-parameters", "Identification",
                     ("↓/PgDn Rows", "c Certify", "^q Quit"),
                     ("parameter", "deviation", "sigma", "theta1", "identified", "status"))
        tmux.keys("c")
        tmux.wait("Writes to", timeout_s=10)
        tmux.keys("w")
        tmux.wait("Verdict", timeout_s=90)
        check_screen(tmux, "certificate", "Certificate", ("w Write", "o Open PDF", "^q Quit"),
                     ("Verdict", "INCOMPLETE", "certificate.pdf", "certificate.json",
                      "not met  validation", "press v to validate"))
        for screen in ("Identification", "Collection", "Setup"):
            tmux.keys("Escape")
            tmux.wait(screen, timeout_s=10)
        tmux.keys("F3")
        tmux.wait("Calibration sessions", "32/32 poses  complete", timeout_s=10)
        check_screen(tmux, "sessions", "Sessions", ("o Open", "i Identify", "u Up a folder"),
                     ("Calibration sessions", "Validation and check sessions",
                      "32/32 poses  complete", "Files under"))
        tmux.keys("C-q")
    except BaseException:
        for f in sorted(tmux.out.glob("*.txt")):
            print(f"--- {f.name}\n{f.read_text()}")
        raise
    finally:
        tmux.close()
    sessions = list((tmp_path / "sessions").glob("*.h5"))
    assert len(sessions) == 1
    certificate = sessions[0].with_name(sessions[0].stem + ".certificate") / "certificate.pdf"
    assert certificate.is_file()
