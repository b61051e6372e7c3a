"""Sessions: pick an interrupted session to resume, or a finished one to identify.

Two ways to find it: the recent-sessions lists (the sessions directory and the sessions
opened before, newest first, each with its pose count and status) and a file picker
showing directories and .h5 files, starting in the sessions folder; `u` (or Backspace)
goes up a folder and `~` to the home folder, so a recording or a USB stick anywhere can
be opened. Calibration sessions and the sessions that measured a calibration
(validations, drift checks) are listed apart, and only calibration sessions are offered
for identification. Enter on an incomplete calibration session resumes its collection
(the devices must be connected on the setup screen; it asks first); on a complete one it
opens the identification. `i` identifies the selected calibration session whatever its
state.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import Screen
from textual.widgets import DirectoryTree, Footer, Header, OptionList, Static
from textual.widgets.option_list import Option

from station.session.schema import SESSION_SUFFIXES
from station.tui.screens.setup import SetupScreen
from station.tui.sessions import recent_sessions, remember, session_info, state_dir
from station.tui.widgets.notice_line import NoticeLine


class SessionTree(DirectoryTree):
    """A file picker that shows directories and session files only."""

    def filter_paths(self, paths: Iterable[Path]) -> Iterable[Path]:
        return [p for p in paths if not p.name.startswith(".")
                and (p.is_dir() or p.suffix.lower() in SESSION_SUFFIXES)]


class ResumeScreen(Screen):
    """See the module docstring."""

    TITLE = "Sessions"
    BINDINGS = [
        Binding("o", "open", "Open"),
        Binding("i", "identify", "Identify"),
        Binding("tab", "app.focus_next", "List/Files", show=True),
        Binding("u,backspace", "up", "Up a folder"),
        Binding("tilde", "home", "Home", show=False),
        Binding("escape", "back", "Back"),
    ]

    def __init__(self, *, root: Path | None = None) -> None:
        super().__init__()
        self.root = root
        self.infos: dict[str, Any] = {}
        self.selected: Path | None = None

    def compose(self) -> ComposeResult:
        o = self.app.state.options
        root = self.root or (o.sessions_dir if o.sessions_dir.is_dir() else Path.cwd())
        yield Header(icon="")
        with Vertical(id="resume-body"):
            yield Static("Calibration sessions  [dim](Enter or o: an incomplete one resumes, "
                         "a complete one is identified)[/dim]", classes="section-title")
            yield OptionList(id="recent")
            yield Static("Validation and check sessions  [dim](they measured a calibration: "
                         "not for identification)[/dim]", classes="section-title")
            yield OptionList(id="measured")
            yield Static(self._files_title(root), id="files-title", classes="section-title")
            yield SessionTree(root, id="files")
            yield Static("", id="selected")
        yield NoticeLine(id="notice")
        yield Footer()

    @staticmethod
    def _files_title(folder: Path) -> str:
        return (f"Files under {escape(str(folder))}  [dim](u: up a folder, ~: home)[/dim]")

    def browse(self, folder: Path) -> None:
        """Show `folder` in the file picker."""
        tree = self.query_one("#files", SessionTree)
        tree.path = folder
        self.query_one("#files-title", Static).update(self._files_title(folder))

    def action_up(self) -> None:
        current = Path(self.query_one("#files", SessionTree).path).resolve()
        self.browse(current.parent)

    def action_home(self) -> None:
        self.browse(Path.home())

    def on_mount(self) -> None:
        self.query_one("#recent", OptionList).focus()
        self.load_recent()

    @work(thread=True, exclusive=True, group="recent", exit_on_error=False)
    def load_recent(self) -> None:
        o = self.app.state.options
        infos = [session_info(p) for p in recent_sessions(o.sessions_dir, state_dir(o.state_dir))]
        self.app.call_from_thread(self._recent, infos)

    def _recent(self, infos: list) -> None:
        self.infos = {str(i.path): i for i in infos}
        created = not self.app.state.options.frozen_clock
        for list_id, wanted, empty in (
                ("#recent", True, "no calibration session yet: use the file picker below"),
                ("#measured", False, "none")):
            shown = self.query_one(list_id, OptionList)
            shown.clear_options()
            chosen = [i for i in infos if (not i.ok or i.for_identification) == wanted]
            if not chosen:
                shown.add_option(Option(empty, disabled=True))
                continue
            shown.add_options([Option(escape(i.line(created)), id=str(i.path))
                               for i in chosen])
            shown.highlighted = 0
        if any(not i.ok or i.for_identification for i in infos):
            self.query_one("#recent", OptionList).focus()

    def on_option_list_option_highlighted(self, event: OptionList.OptionHighlighted) -> None:
        if event.option.id:
            self.select(Path(event.option.id))

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        if event.option.id:
            self.select(Path(event.option.id))
            self.action_open()

    def on_directory_tree_file_selected(self, event: DirectoryTree.FileSelected) -> None:
        self.select(event.path)
        self.action_open()

    def select(self, path: Path) -> None:
        self.selected = path
        info = self.infos.get(str(path))
        created = not self.app.state.options.frozen_clock
        text = escape(info.line(created)) if info is not None else escape(str(path))
        self.query_one("#selected", Static).update(f"Selected: {text}")

    # -- opening -----------------------------------------------------------------------------
    def action_open(self, identify: bool = False) -> None:
        if self.selected is None:
            self.notify("choose a session first", severity="warning")
            return
        self.open_session(self.selected, identify)

    def action_identify(self) -> None:
        self.action_open(identify=True)

    @work(thread=True, exclusive=True, group="open", exit_on_error=False)
    def open_session(self, path: Path, identify: bool) -> None:
        info = session_info(path)
        if info.ok:
            remember(state_dir(self.app.state.options.state_dir), path)
        self.app.call_from_thread(self._open, info, identify)

    def _open(self, info: Any, identify: bool) -> None:
        if not info.ok:
            self.notify(f"{info.path.name}: {info.error}", severity="error", timeout=10)
            return
        if not info.for_identification:
            self.notify(f"{info.path.name} is a {info.purpose} session: it measured a "
                        "calibration and is not identified; pick a calibration session",
                        severity="warning", timeout=8)
            return
        if info.n_poses == 0 and (identify or info.complete):
            self.notify(f"{info.path.name} has no poses to identify", severity="error")
            return
        app = self.app
        if identify or info.complete:
            app.state.new_calibration(None, None, None)
            app.pop_screen()
            app.open_identification(info.path)
            return
        app.pop_screen()
        setup = app.screen
        if isinstance(setup, SetupScreen):
            setup.start_collection(resume_path=info.path)

    def action_back(self) -> None:
        self.app.pop_screen()
