"""The screens of the job after the collection (identification, validation, certificate,
compensation): the steps line on top and one key per step in the footer.

A step key opens that step's screen (`StationApp.open_step`), or, when the step is not
possible yet, says why in the notice line. The screen's own step has no key (it is the
one shown). The steps are recomputed whenever the screen comes back on top.
"""

from __future__ import annotations

from textual.binding import Binding
from textual.screen import Screen

from station.tui.widgets.job_steps import JobSteps


def step_bindings(*, priority: bool = False) -> list[Binding]:
    """The step keys; priority True on a screen whose only text field takes digits (the
    keys then act while it has the focus)."""
    return [
        Binding("v", "step('validate')", "Validate", priority=priority),
        Binding("c", "step('certify')", "Certify", priority=priority),
        Binding("k", "step('compensate')", "Compensate", priority=priority),
    ]


STEP_BINDINGS = step_bindings()


class StepScreen(Screen):
    """A screen of the job; subclasses set STEP and yield `self.steps_line()` first."""

    STEP = ""

    def steps_line(self) -> JobSteps:
        return JobSteps(id="job-steps")

    def refresh_steps(self) -> None:
        """Redraw the steps line and the footer from the app's state."""
        for line in self.query(JobSteps):
            line.current = self.STEP
            line.steps = tuple(self.app.job_steps())
        self.refresh_bindings()

    def on_mount(self) -> None:
        self.refresh_steps()

    def on_screen_resume(self) -> None:
        self.refresh_steps()

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "step":
            return parameters[0] != self.STEP
        return True

    def action_step(self, name: str) -> None:
        self.app.open_step(name)
