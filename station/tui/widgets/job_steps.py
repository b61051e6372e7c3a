"""The job's steps in one line: identify › validate › certify › compensate › done.

Each step shows its key and how it stands: ✔ done (with what came of it, e.g. the
verdict), ▸ the screen the operator is on, · still to do, ✖ not possible yet (the key
then says why). It fits 80 columns.
"""

from __future__ import annotations

from textual.reactive import reactive
from textual.widgets import Static

from station.tui.job import Step, job_done


def steps_line(steps: list[Step], current: str = "") -> str:
    """The line's markup (pure, for tests)."""
    parts = []
    for s in steps:
        label = f"{s.key} {s.title}"
        if s.name == current:
            parts.append(f"[reverse b] ▸ {label} [/reverse b]")
        elif s.done:
            note = f" {s.note}" if s.note and s.name == "certify" else ""
            colour = "green" if not note or s.note == "PASS" else "yellow"
            parts.append(f"[{colour}]✔[/{colour}] {label}{note}")
        elif s.blocked:
            parts.append(f"[dim]✖ {label}[/dim]")
        else:
            parts.append(f"· {label}")
    done = "[green b]✔ done[/green b]" if job_done(steps) else "[dim]done[/dim]"
    return " › ".join([*parts, done])


class JobSteps(Static):
    """See the module docstring; set `steps` (and `current`) to redraw."""

    steps: reactive[tuple[Step, ...]] = reactive(())
    current = reactive("")

    def render(self) -> str:
        return steps_line(list(self.steps), self.current)
