"""A slow step's stages as they pass: ✔ done (with its time), ▸ running (with the time so
far), · to come. The plan (candidate pool, parameters, selection, ordering) and the
certificate (reproduction, PDF, history) show their work with it."""

from __future__ import annotations

import time
from dataclasses import dataclass

from rich.markup import escape
from textual.reactive import reactive
from textual.widgets import Static


@dataclass(frozen=True)
class Stage:
    text: str
    started_s: float  # time.monotonic()
    ended_s: float | None = None


def stages_text(stages: list[Stage], now_s: float, *, clock: bool = True) -> str:
    """The list's markup; clock False leaves the times out (snapshots)."""
    lines = []
    for s in stages:
        took = (s.ended_s if s.ended_s is not None else now_s) - s.started_s
        when = f"  [dim]{took:.1f} s[/dim]" if clock else ""
        if s.ended_s is None:
            lines.append(f"[b]▸[/b] {escape(s.text)} ...{when}")
        else:
            lines.append(f"[green]✔[/green] {escape(s.text)}{when}")
    return "\n".join(lines)


class StageList(Static):
    """Call `begin(text)` as each stage starts and `finish()` at the end."""

    stages: reactive[tuple[Stage, ...]] = reactive((), layout=True)

    def __init__(self, *, clock: bool = True, **kwargs) -> None:
        super().__init__("", **kwargs)
        self.clock = clock

    def on_mount(self) -> None:
        self.set_interval(0.5, self._tick)

    def _tick(self) -> None:
        if self.stages and self.stages[-1].ended_s is None:
            self.refresh()

    def begin(self, text: str) -> None:
        now = time.monotonic()
        done = tuple(s if s.ended_s is not None else Stage(s.text, s.started_s, now)
                     for s in self.stages)
        self.stages = (*done, Stage(text, now))

    def finish(self) -> None:
        now = time.monotonic()
        self.stages = tuple(s if s.ended_s is not None else Stage(s.text, s.started_s, now)
                            for s in self.stages)

    def reset(self) -> None:
        self.stages = ()

    def render(self) -> str:
        return stages_text(list(self.stages), time.monotonic(), clock=self.clock)
