"""The collection screen's panels, each drawing itself from its reactive attributes
(textual's `reactive`: setting one repaints the widget; `watch_*` methods keep the parts
that are widgets of their own, the bar, in step), so the screen only sets values.

  ProgressPanel  pose k of the plan, stored / skipped / rejected, the bar and the time left
  PosePanel      the pose worked on (plan numbering, 1-based; its plan index) and the
                 target, actual and difference joints
  CableLength    the live cable length, its spread and the phase mark
  CollectLog     the run's log, one short line per stored, rejected or skipped pose

Poses are numbered as the plan numbers them, from 1: on a resumed session the first pose
collected is "pose 23 of 120", not "pose 1 of 98".
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rich.markup import escape
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.reactive import reactive
from textual.widgets import ProgressBar, RichLog, Static

PHASE_MARKS = {
    "idle": ("dim", "○", "waiting"),
    "moving": ("dim", "○", "robot moving"),
    "awaiting_move": ("yellow", "○", "waiting for the robot"),
    "settling": ("yellow", "◐", "settling"),
    "sampling": ("green", "●", "settled, sampling"),
    "review": ("green", "●", "settled, sampled"),
    "paused": ("dim", "‖", "paused"),
    "outage": ("red", "✖", "device not answering"),
    "done": ("dim", "○", "finished"),
}


def format_duration(seconds: float | None) -> str:
    """'about 3 min 20 s' style; None or NaN: 'estimating'."""
    if seconds is None or not math.isfinite(seconds):
        return "estimating"
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    minutes, s = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {s:02d} s"
    hours, m = divmod(minutes, 60)
    return f"{hours} h {m:02d} min"


def joints_table(target: Any, actual: Any) -> str:
    """Target, actual and their difference, deg, as aligned text rows."""
    head = "         " + "".join(f"{'q' + str(i + 1):>9}" for i in range(6)) + "   deg"
    rows = [f"[b]{head}[/b]"]

    def row(label: str, values: Any, style: str = "") -> str:
        if values is None:
            cells = "".join(f"{'-':>9}" for _ in range(6))
        else:
            cells = "".join(f"{float(v):9.3f}" for v in values)
        return f"[{style}]{label:<9}{cells}[/{style}]" if style else f"{label:<9}{cells}"

    rows.append(row("target", target))
    rows.append(row("actual", actual))
    diff = None
    if target is not None and actual is not None:
        diff = np.asarray(actual, float) - np.asarray(target, float)
    rows.append(row("diff", diff, "dim"))
    return "\n".join(rows)


def as_tuple(values: Any) -> tuple[float, ...] | None:
    """Joint values as a tuple (reactive attributes compare by ==, arrays cannot)."""
    return None if values is None else tuple(float(v) for v in values)


class PoseCounts(Static):
    """'Pose k of n (mode)  stored a, skipped s, rejected r'."""

    pose = reactive(0)
    total = reactive(0)
    attended = reactive(False)
    stored = reactive(0)
    skipped = reactive(0)
    rejected = reactive(0)

    def render(self) -> str:
        k = min(self.pose or 1, self.total or 1)
        mode = "attended" if self.attended else "unattended"
        return (f"[b]Pose {k} of {self.total}[/b]  ({mode})   stored {self.stored}, "
                f"skipped {self.skipped}, rejected attempts {self.rejected}")


class TimeLeft(Static):
    eta_s: reactive[float | None] = reactive(None)
    finished = reactive(False)
    ended = reactive("done")  # how the run ended: done, stopped, aborted, N not stored

    def render(self) -> str:
        if self.finished:
            return self.ended
        if self.eta_s is None:
            return "time left: estimating"
        return f"{format_duration(self.eta_s)} left"


class ProgressPanel(Vertical):
    """The counts line, the bar (poses stored or skipped of the plan) and the time left."""

    pose = reactive(0)
    total = reactive(0)
    attended = reactive(False)
    stored = reactive(0)
    skipped = reactive(0)
    rejected = reactive(0)
    eta_s: reactive[float | None] = reactive(None)
    finished = reactive(False)
    ended = reactive("done")  # how the run ended (TimeLeft shows it once finished)

    def compose(self) -> ComposeResult:
        yield PoseCounts(id="progress-line")
        with Horizontal(id="bar-row"):
            yield ProgressBar(total=100, show_eta=False, id="bar")
            yield TimeLeft(id="time-left")

    def on_mount(self) -> None:
        self._counts()
        self._bar()

    def _counts(self) -> None:
        counts = self.query_one(PoseCounts)
        counts.pose, counts.total, counts.attended = self.pose, self.total, self.attended
        counts.stored, counts.skipped, counts.rejected = self.stored, self.skipped, self.rejected

    def _bar(self) -> None:
        self.query_one(ProgressBar).update(total=self.total or 1,
                                           progress=self.stored + self.skipped)

    def watch_pose(self) -> None:
        self._counts()

    def watch_attended(self) -> None:
        self._counts()

    def watch_rejected(self) -> None:
        self._counts()

    def watch_total(self) -> None:
        self._counts()
        self._bar()

    def watch_stored(self) -> None:
        self._counts()
        self._bar()

    def watch_skipped(self) -> None:
        self._counts()
        self._bar()

    def watch_eta_s(self, value: float | None) -> None:
        self.query_one(TimeLeft).eta_s = value

    def watch_finished(self, value: bool) -> None:
        self.query_one(TimeLeft).ended = self.ended
        self.query_one(TimeLeft).finished = value


class PoseTitle(Static):
    """'Pose k of n (plan index i)' and a note; repaints only (one line, no relayout)."""

    pose = reactive(0)
    total = reactive(0)
    plan_index: reactive[int | None] = reactive(None)
    note = reactive("")  # e.g. "paused before pose 38"

    def render(self) -> str:
        if self.plan_index is None:
            return "Current pose" + (f"  ({escape(self.note)})" if self.note else "")
        # the plan's numbering, 1-based; the plan index (0-based) is what files hold
        return (f"Pose {self.pose} of {self.total} (plan index {self.plan_index})"
                + (f"  [b]{escape(self.note)}[/b]" if self.note else ""))


class JointsView(Static):
    """Target, actual and difference joints; repaints only (its height is fixed)."""

    target: reactive[tuple[float, ...] | None] = reactive(None)
    actual: reactive[tuple[float, ...] | None] = reactive(None)

    def render(self) -> str:
        return joints_table(self.target, self.actual)


class PosePanel(Vertical):
    """The pose worked on and its joints. The live joints change several times a second:
    its parts repaint without a new layout of the screen (which would cost the procedure's
    threads their share of the interpreter, and the collection its speed)."""

    pose = reactive(0)
    total = reactive(0)
    plan_index: reactive[int | None] = reactive(None)
    note = reactive("")
    target: reactive[tuple[float, ...] | None] = reactive(None)
    actual: reactive[tuple[float, ...] | None] = reactive(None)

    def compose(self) -> ComposeResult:
        yield PoseTitle(id="pose-title", classes="section-title")
        yield JointsView(id="joints")

    def _title(self) -> None:
        if self.is_mounted:
            title = self.query_one(PoseTitle)
            title.pose, title.total = self.pose, self.total
            title.plan_index, title.note = self.plan_index, self.note

    def watch_pose(self) -> None:
        self._title()

    def watch_total(self) -> None:
        self._title()

    def watch_plan_index(self) -> None:
        self._title()

    def watch_note(self) -> None:
        self._title()

    def watch_target(self, value: tuple[float, ...] | None) -> None:
        if self.is_mounted:
            self.query_one(JointsView).target = value

    def watch_actual(self, value: tuple[float, ...] | None) -> None:
        if self.is_mounted:
            self.query_one(JointsView).actual = value


class CableLength(Static):
    """The live cable length, its spread over the settle window and the phase mark."""

    length_mm: reactive[float | None] = reactive(None)
    std_mm: reactive[float | None] = reactive(None)
    phase = reactive("idle")
    outage = reactive("")

    def render(self) -> str:
        phase = "outage" if self.outage else self.phase
        style, mark, words = PHASE_MARKS.get(phase, PHASE_MARKS["idle"])
        length = "-" if self.length_mm is None else f"{self.length_mm:10.4f} mm"
        std = "" if self.std_mm is None else f"   std {self.std_mm:.4f} mm"
        return f"Cable length [b]{length}[/b]   [{style}]{mark} {words}[/{style}]{std}"


class CollectLog(RichLog):
    """The run's log: short lines, wrapped at the widget's own width (never cut: a RichLog
    renders at `min_width` when that is wider than the widget, 78 by default)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(wrap=True, markup=True, max_lines=500, min_width=20, **kwargs)

    def say(self, text: str, style: str = "") -> None:
        """A plain-text line (not markup), in `style` if given."""
        body = escape(text)
        self.write(f"[{style}]{body}[/{style}]" if style else body)

    def stored(self, pose: int, record: Any) -> None:
        self.write(f"[green]stored[/green] pose {pose}: {record.length_mm:.4f} mm, spread "
                   f"{record.length_spread_mm:.4f} mm, {record.n_samples} samples")

    def rejected(self, pose: int, attempt: int, why: str) -> None:
        self.write(f"[yellow]rejected[/yellow] pose {pose}, attempt {attempt}: {escape(why)}")

    def skipped(self, pose: int, reason: str) -> None:
        self.write(f"[red]skipped[/red] pose {pose}: {escape(reason)}")
