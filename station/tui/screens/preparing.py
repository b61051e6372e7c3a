"""A dialog that shows a slow preparation as it happens: making the plan (the candidate
pool, the identifiable parameters, the choice of poses, the visiting order) and opening
the session, each stage with its time. It closes itself when the work is done; a failure
stays on it, with Esc to close."""

from __future__ import annotations

from rich.markup import escape
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Footer, Static

from station.tui.widgets.stage_list import StageList

PLAN_STAGE_TITLES = {
    "pool": "candidate pool",
    "base": "identifiable parameters",
    "choose": "choosing the poses",
    "order": "visiting order",
}


class PreparingScreen(ModalScreen[None]):
    """See the module docstring: `begin(text)` per stage, `done()` or `failed(message)`."""

    BINDINGS = [Binding("escape", "close", "Close", show=False)]

    def __init__(self, title: str, *, clock: bool = True) -> None:
        super().__init__()
        self.title_text = title
        self.clock = clock
        self.closable = False

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Static(escape(self.title_text), classes="dialog-title")
            yield StageList(clock=self.clock, id="stages")
            yield Static("", id="preparing-result", classes="dialog-detail")
        yield Footer()

    def begin(self, text: str) -> None:
        self.query_one(StageList).begin(text)

    def plan_stage(self, stage: str, text: str) -> None:
        """A stage of `station.plan.design.make_plan` (its progress callback)."""
        title = PLAN_STAGE_TITLES.get(stage, stage)
        self.begin(f"{title}: {text}")

    def done(self) -> None:
        self.query_one(StageList).finish()
        self.dismiss(None)

    def failed(self, message: str) -> None:
        self.query_one(StageList).finish()
        self.query_one("#preparing-result", Static).update(
            f"[red]{escape(message)}[/red]\n[b]Esc[/b] closes")
        self.closable = True

    def action_close(self) -> None:
        if self.closable:
            self.dismiss(None)
