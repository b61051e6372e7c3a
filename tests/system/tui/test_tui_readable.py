"""No screen cuts a line mid-word at its edge (issue 25: readable at 80x24): every screen
of the snapshot tests, at 80x24 and 120x40, rendered to text and checked row by row
(`screen_text.cut_at_the_edge`) and widget by widget (`screen_text.clipped_widgets`).
The planted cases show that both checks can fail."""

from __future__ import annotations

import asyncio

import pytest
from textual.app import App, ComposeResult
from textual.containers import Horizontal
from textual.widgets import DataTable, Label, Static

from tests.system.tui import test_tui_snapshots as snapshots
from tests.system.tui.screen_text import clipped_widgets, cut_at_the_edge, screen_lines
from tests.system.tui.snapshot_apps import JOB_SCREENS, SIZES

pytestmark = pytest.mark.system


def earlier_screens() -> dict:
    """The screens the first snapshot tests cover, as (app, run_before) factories."""

    def collection(attended):
        return lambda tmp_path, monkeypatch: (
            snapshots.collect_app(attended),
            lambda pilot: snapshots.feed_collection(pilot, attended))

    def identify(keys):
        def factory(tmp_path, monkeypatch):
            app = snapshots.identify_app(tmp_path, monkeypatch,
                                         snapshots.robotcali_calibration.__wrapped__())

            async def shown(pilot):
                await snapshots.settle(pilot)
                for key in keys:
                    await pilot.press(key)
                await pilot.pause()

            return app, shown
        return factory

    def setup_missing(tmp_path, monkeypatch):
        app = snapshots.broken_cell_app(tmp_path)

        async def connected(pilot):
            while app.bench is None or app.screen.busy:
                await pilot.pause(0.05)
            await pilot.pause()

        return app, connected

    return {"setup_devices_missing": setup_missing,
            "collection_unattended": collection(False),
            "collection_attended_review": collection(True),
            "identify_figures": identify([]), "identify_residuals": identify(["2"]),
            "identify_parameters": identify(["3"])}


SCREENS = {**earlier_screens(), **JOB_SCREENS}


@pytest.mark.parametrize("size", list(SIZES))
@pytest.mark.parametrize("screen", list(SCREENS))
def test_no_line_is_cut_at_the_edge(tmp_path, monkeypatch, screen, size):
    asyncio.run(_check(SCREENS[screen], tmp_path, monkeypatch, SIZES[size]))


async def _check(factory, tmp_path, monkeypatch, size):
    app, run_before = factory(tmp_path, monkeypatch)
    async with app.run_test(size=size) as pilot:
        await run_before(pilot)
        await pilot.pause()
        lines = screen_lines(app)
        shown = "\n".join(lines)
        assert cut_at_the_edge(lines) == [], shown
        assert clipped_widgets(app) == [], shown


class Planted(App):
    """Text that runs into the edge, a label pushed past its row, a table too wide."""

    CSS = "Horizontal { height: 1; } #long { width: auto; }"

    def compose(self) -> ComposeResult:
        yield Static("x" * 200, markup=False, shrink=False, expand=False, id="edge")
        with Horizontal():
            yield Label("a label of some width " * 3)
            yield Label("pushed past the edge", id="long")
        table = DataTable()
        table.add_columns(*(f"column {k}" for k in range(12)))
        table.add_row(*(f"value {k}" for k in range(12)))
        yield table


def test_the_checks_find_what_is_cut():
    async def run():
        app = Planted()
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause()
            rows = cut_at_the_edge(screen_lines(app))
            clipped = clipped_widgets(app)
        assert rows and rows[0].startswith("row 1:")
        assert any("long" in c for c in clipped) and any("DataTable" in c for c in clipped)

    asyncio.run(run())


def test_a_scrollbar_cuts_but_a_dialog_border_does_not():
    """Text against a scrollbar (one or two block columns) is cut there; the screen below
    a dialog, ending where the dialog's bottom border (a long run of blocks) starts, is
    not cut by the screen's edge."""
    width = 80
    against_scrollbar = ("   the cable length " + "x" * 58 + "▐").ljust(width)
    under_a_dialog = ("   EGM U█" + "▄" * 62 + "█").ljust(width)
    assert cut_at_the_edge([against_scrollbar]) == [f"row 1: {against_scrollbar.rstrip()!r}"]
    assert cut_at_the_edge([under_a_dialog]) == []
