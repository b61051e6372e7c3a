"""Before a resumed session moves the robot: what will happen, and the operator's yes.

Shown after `station.run.collection.check_resume` found the session may be continued
(read-only: a "no" leaves the file as it was): the poses stored and left, the next pose
by the plan's numbering with its target joints, and who moves the robot. Nothing moves
before `y`.
"""

from __future__ import annotations

from typing import Any

from rich.markup import escape
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Footer, Static


def resume_lines(check: Any, attended: bool) -> list[str]:
    """The dialog's lines for a `ResumeCheck` (plain text)."""
    total = len(check.plan_joints_deg)
    left = len(check.todo)
    lines = [f"{check.path.name}: {check.n_done} of {total} poses stored, {left} left."]
    if check.todo:
        index = check.todo[0]
        joints = " ".join(f"{v:.2f}" for v in check.plan_joints_deg[index])
        lines.append(f"Next: pose {index + 1} of {total} (plan index {index}), "
                     f"q {joints} deg.")
    if attended:
        lines.append("Attended: you move the robot to each pose and review it.")
    else:
        lines.append("Unattended: the station moves the robot to that pose as soon as you "
                     "say yes. Keep clear of the cell.")
    return lines


class ResumeConfirmScreen(ModalScreen[bool]):
    """Dismisses with True (y: resume) or False (n, Esc: leave the session as it is)."""

    BINDINGS = [
        Binding("y", "answer(True)", "Resume"),
        Binding("n,escape", "answer(False)", "Not now"),
    ]

    def __init__(self, check: Any, attended: bool) -> None:
        super().__init__()
        self.check = check
        self.attended = attended

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Static("Resume this session?", classes="dialog-title")
            yield Static(escape("\n".join(resume_lines(self.check, self.attended))),
                         classes="dialog-detail", id="resume-detail")
            yield Static("[b]y[/b] resume    [b]n[/b] not now (nothing is changed)",
                         classes="dialog-keys")
        yield Footer()

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)
