"""Collection: the `station.collect.procedure` procedure, pose by pose, as the operator sees it.

The screen runs `CollectionRun.run()` in a worker and shows what the procedure's events
say in its panels (`station.tui.widgets.collect_status`): plan progress (pose k of the
plan, a bar, time left), the pose's target and actual joints, the live cable length with
a stability mark (grey while moving, yellow while settling, green once the procedure
found it settled), what to do next in plain words, and a log. Poses are numbered as the
plan numbers them, from 1, on a resumed session too.

The keys only call the procedure's hooks (accept, retake, skip with a reason, pause,
stop); attended, the operator moves the robot, or lets the station move it (g), and
confirms (m). The abort question pauses the run while it is open: the pose under way
finishes, no other starts until the operator answers. A device that stops answering is a
notice; the pose waits for it and goes on when it is back.

Each event's payload type has its handler in `SHOW` (a table, not names built from
strings); a handler only sets panel values. The dialogue with the operator (what the
procedure waits for, whether it had its answer, how far the session is, which keys make
sense) is one value, `station.tui.collect_dialogue.Dialogue`, whose changes redraw the
footer; the threads that run the collection and move the robot are
`station.tui.collect_worker.CollectionWorker`'s, and end in its messages.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.reactive import var
from textual.screen import Screen
from textual.widgets import Footer, Header

from station import plan as plans
from station.collect.events import (
    Accepted,
    AwaitingMove,
    AwaitingReview,
    CollectEvent,
    DeviceBack,
    DeviceFailed,
    DeviceLost,
    Moving,
    Paused,
    PoseStarted,
    Progress,
    Rejected,
    Resumed,
    RunFinished,
    RunStarted,
    Sampled,
    Sampling,
    Settling,
    Skipped,
    Stopped,
)
from station.collect.procedure import Wait
from station.errors import StationError
from station.tui.collect_dialogue import Dialogue, Ending, ending
from station.tui.collect_worker import CollectionWorker
from station.tui.screen_worker import ScreenWorker
from station.tui.screens.confirm import ConfirmScreen
from station.tui.screens.skip_reason import SkipReasonScreen
from station.tui.widgets.collect_status import (
    CableLength,
    CollectLog,
    PosePanel,
    ProgressPanel,
    as_tuple,
)
from station.tui.widgets.next_step import NextStep
from station.tui.widgets.notice_line import NoticeLine

if TYPE_CHECKING:
    from station import run as steps
    from station.collect.procedure import CollectSummary
    from station.config.cell import CellConfig
    from station.plan.motion import TimeLeft

LIVE_PERIOD_S = 0.25  # the live length and joints, four times a second
UNATTENDED_NEXT = ("the station moves the robot through the plan: keep clear of the cell "
                   "and do not touch the cable (p pauses, x aborts)")


STILL_PHASES = ("settling", "sampling", "review")  # the robot stands: a spread means something


def still_spread_mm(lengths: list, since: object, last: int) -> float | None:
    """The sample std of the newest `last` readings taken after the reading `since` (the
    last one before the robot stopped; None: all are), mm; None with fewer than two."""
    after = lengths
    for i in range(len(lengths) - 1, -1, -1):
        if lengths[i] is since:
            after = lengths[i + 1:]
            break
    window = [r.length_mm for r in after[-last:]]
    return round(float(np.std(window, ddof=1)), 4) if len(window) > 1 else None


def time_left_model(run: steps.CollectionRun, config: CellConfig | None,
                    time_scale: float) -> TimeLeft | None:
    """The motion-time model of the run's remaining poses (unattended runs: attended,
    the operator's pace decides), or None."""
    if config is None or run.attended:
        return None
    try:
        settings = config.plan_settings()
        collect = config.collect_settings()
        settle, sample = plans.motion.dwell_s(collect.settle_window_s, collect.n_samples,
                                              collect.sample_interval_s)
        return plans.motion.TimeLeft(plans.design.motion_profile(settings), run.plan,
                                     run.collector.todo, dwell_estimate_s=settle + sample,
                                     start_deg=settings.start_deg, time_scale=time_scale)
    except StationError:  # a robot file without [motion]: the procedure's own estimate
        return None


class CollectScreen(Screen):
    """See the module docstring."""

    TITLE = "Collection"
    BINDINGS = [
        Binding("a", "accept", "Accept"),
        Binding("r", "retake", "Retake"),
        Binding("s", "skip", "Skip"),
        Binding("g", "go", "Go there"),
        Binding("m", "moved", "Moved"),
        Binding("p", "pause", "Pause"),
        Binding("p", "resume", "Continue"),  # instead of Pause while paused (check_action)
        Binding("x", "abort", "Abort"),
        Binding("t", "again", "Try skipped"),
        Binding("f", "finish", "Finish"),
        Binding("i", "identify", "Identify"),
        Binding("escape", "setup", "Setup"),
    ]

    # the operator's dialogue: the footer is redrawn when it changes, and only then (it
    # is rebuilt each time, and a collection has many events per pose)
    dialogue: var[Dialogue] = var(Dialogue, bindings=True)

    def __init__(self, *, run: steps.CollectionRun | None = None, start: bool = True,
                 attended: bool = False) -> None:
        """run: the CollectionRun (default the app's). start False: show only what
        handle_event() is given (snapshots); attended: the mode shown then."""
        super().__init__()
        self._run = run
        self.start = start
        self.dialogue = Dialogue(attended=attended)
        self.worker = CollectionWorker(self)
        self.pose = 0  # the plan's number (1-based) of the pose worked on
        self.plan_index: int | None = None
        self.target: tuple[float, ...] | None = None
        self.last_check: Sampled | None = None  # the Sampled payload of the current attempt
        self.time_left: TimeLeft | None = None  # the motion-time model of an unattended run
        self.stored_before = 0  # poses the session held when this run started

    @property
    def run(self) -> steps.CollectionRun | None:
        return self._run if self._run is not None else self.app.run_

    @property
    def attended(self) -> bool:
        return self.dialogue.attended

    # -- layout ------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Header(icon="")
        with Vertical(id="collect-body"):
            yield ProgressPanel(id="progress")
            yield PosePanel(id="pose")
            yield CableLength(id="length")
            yield NextStep(id="next-step")
            yield CollectLog(id="log")
        yield NoticeLine(id="notice")
        yield Footer()

    @property
    def progress(self) -> ProgressPanel:
        return self.query_one(ProgressPanel)

    @property
    def pose_panel(self) -> PosePanel:
        return self.query_one(PosePanel)

    @property
    def cable(self) -> CableLength:
        return self.query_one(CableLength)

    @property
    def log_view(self) -> CollectLog:
        return self.query_one(CollectLog)

    @property
    def phase(self) -> str:
        return self.cable.phase

    @phase.setter
    def phase(self, value: str) -> None:
        if value in STILL_PHASES and self.cable.phase not in STILL_PHASES:
            # the spread is of the readings since the robot stopped, not of the move's
            run = self.run
            lengths = run.live.lengths if run is not None else ()
            self._still_since = lengths[-1] if lengths else None
        self.cable.phase = value

    def on_mount(self) -> None:
        self.app.collect_screen = self
        run = self.run
        if run is not None:
            self.sub_title = str(run.path.name)
            self.dialogue = Dialogue(attended=run.attended)
            self.set_total(len(run.plan))
            self.stored_before = run.writer.n_poses
            self.progress.stored = self.stored_before
            self.time_left = time_left_model(run, getattr(self.app.state, "config", None),
                                             self.app.time_scale)
            if self.time_left is not None:  # the estimate, before the first pose is done
                self.progress.eta_s = self.time_left.total_s()
        self.progress.attended = self.attended
        if run is not None and self.start:
            self.set_interval(LIVE_PERIOD_S, self.poll_live)
            self.worker.start(run)
        self.update_controls()

    def on_unmount(self) -> None:
        if self.app.collect_screen is self:
            self.app.collect_screen = None

    # -- the run's end: the worker's messages ------------------------------------------------
    def on_collection_worker_failed(self, message: CollectionWorker.Failed) -> None:
        self.finish_view("stopped")
        self.log_view.say(f"collection stopped: {message.error}", "red")
        self.notify(f"collection stopped: {message.error}", severity="error", timeout=15)
        self.close_session(complete=False)
        self.dialogue = self.dialogue.failed()
        self.next_step("the session keeps every pose stored so far: resume it from Setup, F3")
        self.update_controls()

    def on_collection_worker_ended(self, message: CollectionWorker.Ended) -> None:
        self.run_ended(message.summary)

    def run_ended(self, summary: CollectSummary) -> None:
        """Close the session when the run's end says so (`ending`), else offer the
        operator the choice."""
        run = self.run
        missing = run.missing
        end, label = ending(summary, len(missing))
        self.finish_view(label)
        if end is not Ending.MISSING:
            self.close_session(complete=end is Ending.COMPLETE)
        self.dialogue = self.dialogue.run_over(end)
        if end is Ending.ABORTED:
            self.next_step(f"collection aborted with {run.writer.n_poses} poses stored. The "
                           "session is saved and can be resumed (Setup, F3)")
        elif end is Ending.COMPLETE:
            self.next_step(f"all {len(run.plan)} poses are stored and the session is closed. "
                           "Press i to identify the robot's parameters")
            self.notify("collection complete", timeout=4)
        else:
            why = f" ({summary.stop_reason})" if summary.stopped else ""
            self.next_step(f"{len(missing)} plan pose(s) are not stored{why}. Press t to try "
                           "them again, f to finish without them, or x to leave the session "
                           "resumable")
        self.update_controls()

    def close_session(self, *, complete: bool) -> None:
        try:
            self.run.close(complete=complete)
        except Exception as exc:  # the file keeps what was committed; say so
            self.log_view.say(f"closing the session: {exc}", "red")

    def on_screen_worker_fatal(self, message: ScreenWorker.Fatal) -> None:
        self.app.stop_fatally(message.error)

    def finish_view(self, ended: str = "done") -> None:
        """The run is over: `ended` says how (done, stopped, aborted, N not stored)."""
        self.phase = "done"
        self.progress.ended = ended
        self.progress.finished = True

    # -- events from the procedure: one handler per payload type -----------------------------
    def handle_event(self, event: CollectEvent) -> None:
        """Show one event: where it happened, then its payload's handler."""
        if not self.query(ProgressPanel):  # popped, its widgets gone: a late event of its run
            return
        if self.run is None and event.n:
            self.set_total(event.n)  # snapshots: no run, the events' plan
        if event.plan_index is not None:
            # a pause comes before the next pose: the header stays on the pose worked on
            self.pose = self.progress.pose = self.pose_panel.pose = event.plan_index + 1
            self.plan_index = self.pose_panel.plan_index = event.plan_index
        self.dialogue = self.dialogue.hearing(event.payload)
        self.SHOW[type(event.payload)](self, event)
        self.update_controls()

    def plan_number(self, event: CollectEvent) -> int:
        """The plan's 1-based number of the pose an event is about (a pause names the next
        pose by its place in the run only)."""
        if event.plan_index is not None:
            return event.plan_index + 1
        todo = self.run.collector.todo if self.run is not None else ()
        return todo[event.k - 1] + 1 if 1 <= event.k <= len(todo) else event.k

    def show_run_started(self, event: CollectEvent) -> None:
        self.log_view.say(f"started: {event.message}")

    def show_pose_started(self, event: CollectEvent) -> None:
        self.pose_panel.note = ""
        self.target = self.pose_panel.target = as_tuple(event.payload.target_deg)
        self.last_check = None
        self.phase = "moving"
        # unattended, one sentence for the whole run (the mark beside the cable length
        # tells the phase): a new sentence per phase would lay the screen out anew
        self.next_step(UNATTENDED_NEXT if not self.attended
                       else f"pose {self.pose}: see the target above")

    def show_moving(self, event: CollectEvent) -> None:
        self.phase = "moving"

    def show_awaiting_move(self, event: CollectEvent) -> None:
        self.phase = "awaiting_move"
        self.next_step("move the robot to the target joints above (or press g to let the "
                       "station move it), then press m; s skips the pose")

    def show_settling(self, event: CollectEvent) -> None:
        self.phase = "settling"
        if self.attended:
            self.next_step("waiting for the robot and the cable to settle; do not touch the "
                           "cable")

    def show_sampling(self, event: CollectEvent) -> None:
        self.phase = "sampling"
        if self.attended:
            self.next_step("settled: taking the samples")

    def show_sampled(self, event: CollectEvent) -> None:
        self.last_check = event.payload
        self.cable.length_mm = event.payload.check.length_mm
        for reason in event.payload.problems:
            self.log_view.say(f"pose {self.pose}: {reason}", "yellow")

    def show_awaiting_review(self, event: CollectEvent) -> None:
        review = event.payload
        self.phase = "review"
        check = review.check
        n_samples = self.last_check.n_samples if self.last_check is not None else 0
        figures = (f"L = {check.length_mm:.4f} mm, spread {check.length_spread_mm:.4f} mm, "
                   f"{n_samples} samples")
        where, problems = f"pose {self.pose}", "; ".join(review.problems)
        if not review.problems:
            self.next_step(f"review {where}: {figures}. Press a to accept, r to retake, "
                           "s to skip")
        elif review.overridable:
            self.next_step(f"review {where}: {figures}; {problems}. a accepts it anyway "
                           "(flagged), r retakes, s skips")
        else:
            self.next_step(f"{where} cannot be accepted: {problems}. Press r to retake or s "
                           "to skip")

    def show_accepted(self, event: CollectEvent) -> None:
        self.progress.stored += 1
        self.log_view.stored(self.pose, event.payload.record)

    def show_rejected(self, event: CollectEvent) -> None:
        self.progress.rejected += 1
        why = "; ".join(event.payload.reasons) or event.message
        self.log_view.rejected(self.pose, event.attempt, why)

    def show_skipped(self, event: CollectEvent) -> None:
        self.progress.skipped += 1
        self.log_view.skipped(self.pose, event.payload.reason)
        self.notify(f"pose {self.pose} skipped: {event.payload.reason}", severity="warning")

    def show_device_error(self, event: CollectEvent) -> None:
        self.log_view.say(f"device error, pose {self.pose}: {event.message}", "red")
        self.notify(event.message, title="Device error; retrying", severity="error", timeout=8)

    def show_device_lost(self, event: CollectEvent) -> None:
        text = f"{event.payload.device}: {event.payload.error}"
        self.app.notify(text + "; the pose waits: reconnect the device",
                        title="Device not answering", severity="error", timeout=10)
        self.cable.outage = text
        self.log_view.say(f"{text}; the pose waits for it", "red")
        self.next_step("a device stopped answering: check its cable and power. The pose goes "
                       "on by itself when it answers again (x aborts)")

    def show_device_back(self, event: CollectEvent) -> None:
        self.app.notify(event.message + "; collection continues", title="Device back", timeout=6)
        self.cable.outage = ""
        self.log_view.say(event.message, "green")

    def show_progress(self, event: CollectEvent) -> None:
        p = event.payload
        panel = self.progress
        panel.stored = self.stored_before + p.accepted
        panel.skipped, panel.rejected = p.skipped, p.rejected
        left = p.eta_s
        if self.time_left is not None and not self.attended:  # the moves' own times
            left = self.time_left.left_s(p.accepted + p.skipped, p.elapsed_s)
        panel.eta_s = left

    def show_paused(self, event: CollectEvent) -> None:
        self.phase = "paused"
        following = self.plan_number(event)
        note = "paused" if following == self.pose else f"done; paused before pose {following}"
        self.pose_panel.note = note
        self.next_step("paused. Press p to continue or x to abort (the session is saved)")
        self.log_view.say("paused")

    def show_resumed(self, event: CollectEvent) -> None:
        self.pose_panel.note = ""
        self.log_view.say("resumed")

    def show_stopped(self, event: CollectEvent) -> None:
        self.log_view.say(event.message, "yellow")

    def show_run_finished(self, event: CollectEvent) -> None:
        self.log_view.say(f"finished: {event.message}")

    # the method that shows each payload type (every one: tests/unit/tui checks)
    SHOW: ClassVar[dict[type, Callable[[CollectScreen, CollectEvent], None]]] = {
        RunStarted: show_run_started, PoseStarted: show_pose_started, Moving: show_moving,
        AwaitingMove: show_awaiting_move, Settling: show_settling, Sampling: show_sampling,
        Sampled: show_sampled, AwaitingReview: show_awaiting_review, Accepted: show_accepted,
        Rejected: show_rejected, Skipped: show_skipped, DeviceFailed: show_device_error,
        DeviceLost: show_device_lost, DeviceBack: show_device_back, Progress: show_progress,
        Paused: show_paused, Resumed: show_resumed, Stopped: show_stopped,
        RunFinished: show_run_finished,
    }

    def set_total(self, n: int) -> None:
        self.progress.total = self.pose_panel.total = n

    # -- live values -------------------------------------------------------------------------
    def poll_live(self) -> None:
        run = self.run
        if run is None:
            return
        lengths = list(run.live.lengths)
        if lengths:
            self.cable.length_mm = round(float(lengths[-1].length_mm), 4)
            self.cable.std_mm = still_spread_mm(lengths, getattr(self, "_still_since", None),
                                                run.settings.settle_min_readings) \
                if self.phase in STILL_PHASES else None
        egm = getattr(self.app.bench, "egm", None)
        sample = egm.latest() if egm is not None else None  # memory only: no device I/O
        if sample is not None:
            self.show_actual(sample.joints_deg)
        elif run.live.joints is not None:
            self.show_actual(run.live.joints.joints_deg)

    def show_actual(self, joints_deg: object) -> None:
        # to the 0.001 deg shown: a repaint only when a figure on screen changes
        self.pose_panel.actual = as_tuple(np.round(np.asarray(joints_deg, float), 3))

    def next_step(self, text: str) -> None:
        self.query_one(NextStep).text = text

    # -- keys --------------------------------------------------------------------------------
    def update_controls(self) -> None:
        """The dialogue follows the run's pause (the footer is redrawn if that changed)."""
        self.dialogue = self.dialogue.with_paused(self.paused)

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """Only the keys that make sense now are shown (and work)."""
        return self.dialogue.allows(action)

    def _waits_for(self, wait: Wait) -> bool:
        """The procedure waits for `wait` and has had no answer to this wait."""
        run = self.run
        return run is not None and self.dialogue.can_answer(wait, run.collector.waiting_for)

    def _answer(self, wait: Wait) -> bool:
        """True when the procedure waits for `wait` and has had no answer to this wait
        (which is then answered)."""
        if not self._waits_for(wait):
            return False
        self.dialogue = self.dialogue.answering()
        return True

    def action_accept(self) -> None:
        if self.dialogue.overridable:
            if self._answer(Wait.REVIEW):
                self.run.collector.accept()
        elif self._waits_for(Wait.REVIEW):
            self.notify("this pose cannot be accepted: retake or skip it", severity="error")

    def action_retake(self) -> None:
        if self._answer(Wait.REVIEW):
            self.run.collector.retake()

    def action_skip(self) -> None:
        wait = self.dialogue.wait
        if wait is None or self.dialogue.answered:
            return

        def chosen(reason: str | None) -> None:
            if reason and self._answer(wait):
                self.run.collector.skip(reason)

        self.app.push_screen(SkipReasonScreen(f"pose {self.pose} (plan index {self.plan_index})"),
                             chosen)

    def action_moved(self, arrived: bool = False) -> None:
        if self.dialogue.moving_robot and not arrived:
            self.notify("the station is still moving the robot", severity="warning")
            return
        if self._answer(Wait.MOVE):
            self.run.collector.confirm_moved()

    def action_go(self) -> None:
        d = self.dialogue
        if d.wait is not Wait.MOVE or d.answered or d.moving_robot:
            return
        mover = getattr(self.app.bench, "rapid_mover", None)
        if mover is None:
            self.notify("no controller connection to move the robot with", severity="error")
            return
        self.dialogue = d.robot_moving(True)
        self.next_step("the station moves the robot to the target: keep clear of the cell")
        self.worker.move(mover, [float(v) for v in self.target],
                         timeout_s=self.run.settings.move_timeout_s)

    def on_collection_worker_move_failed(self, message: CollectionWorker.MoveFailed) -> None:
        self.dialogue = self.dialogue.robot_moving(False)
        self.notify(f"move failed: {message.error}", severity="error", timeout=10)
        self.next_step("the move failed (see the message): press g to try again, move the "
                       "robot yourself and press m, or s to skip")

    def on_collection_worker_arrived(self, message: CollectionWorker.Arrived) -> None:
        self.dialogue = self.dialogue.robot_moving(False)
        self.action_moved(arrived=True)

    @property
    def paused(self) -> bool:
        """Paused, or pausing after the current pose (p then continues)."""
        run = self.run
        return bool(run.collector.paused) if run is not None else self.phase == "paused"

    def action_resume(self) -> None:
        self.action_pause()

    def action_pause(self) -> None:
        collector = self.run.collector
        if collector.paused:
            collector.resume()
            self.phase = "idle" if self.phase == "paused" else self.phase
            self.next_step("continuing with the next pose")
        else:
            collector.pause()
            self.next_step("pausing after the current pose ... (p again continues)")
        self.update_controls()

    def hold_for_question(self) -> Callable[[], None]:
        """Pause the run while a question is open (the pose under way finishes, no other
        starts); returns what undoes it when the answer is no."""
        run = self.run
        if run is None or self.dialogue.finished or run.collector.paused:
            return lambda: None
        run.collector.pause()
        self.update_controls()

        def release() -> None:
            if not self.dialogue.finished:
                run.collector.resume()
                self.phase = "idle" if self.phase == "paused" else self.phase
                self.update_controls()

        return release

    def action_abort(self) -> None:
        release = self.hold_for_question()

        def answered(yes: bool | None) -> None:
            if not yes:
                release()
                return
            if self.dialogue.finished:
                self.run.close(complete=False)
                self.dialogue = self.dialogue.aborted()
                self.next_step("the session is saved and can be resumed (Setup, F3)")
            else:
                self.run.stop()
                self.next_step("stopping after the current pose ...")
            self.update_controls()

        self.app.push_screen(ConfirmScreen(
            "Abort the collection?",
            "The collection is paused while you decide. Every stored pose stays in the "
            "session file, which can be resumed later."), answered)

    def action_again(self) -> None:
        new = self.run.again()
        new.subscribe(self.app.collect_events.post)
        self.app.run_ = new
        self._run = None
        self.dialogue = self.dialogue.again()
        self.phase = "idle"
        self.progress.finished = False
        self.progress.eta_s = None
        self.progress.skipped = 0
        self.stored_before = new.writer.n_poses
        self.log_view.say(f"trying the {len(new.collector.todo)} missing pose(s) again")
        self.update_controls()
        self.worker.start(new)

    def action_finish(self) -> None:
        run = self.run
        missing = run.missing
        run.writer.log_event("note", f"collection finished by the operator without "
                             f"{len(missing)} plan pose(s): {missing[:20]}")
        run.close(complete=True)
        self.dialogue = self.dialogue.finished_without_missing()
        self.next_step(f"session closed with {run.writer.n_poses} poses. Press i to identify")

    def action_setup(self) -> None:
        """Back to setup (a new session, or another one to resume)."""
        self.app.pop_screen()

    def action_identify(self) -> None:
        self.app.open_identification(self.run.path)
