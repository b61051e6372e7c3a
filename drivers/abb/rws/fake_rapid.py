"""The fake controller's RAPID side: its data, its execution, its task, and the main loop
of StationMove.

The data are RAPID text per (task, module, name), typed as declared; a write is checked
against the type as the controller would (a num parses, a string is quoted and at most 80
characters). The loop runs only while RAPID "runs": when a client bumps sm_req_seq it
checks the target against the module's axis limits, calls `move_fn`, and sets sm_status,
sm_error and sm_ack_seq exactly as StationMove.mod does.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from drivers.abb import rapid
from drivers.abb.robot_state import RobotState, as_state
from drivers.abb.rws import rapid_values as rv
from drivers.abb.rws.fake_faults import Faults
from drivers.abb.rws.fake_wire import CODE_BAD_VALUE, CODE_MOTORS_OFF, CODE_NOT_FOUND, HttpError

StateFn = Callable[[], RobotState | Sequence[Any]]
MoveFn = Callable[[Sequence[float]], None]


class Rapid:
    """RAPID data, execution state, controller state and operating mode."""

    def __init__(self, cond: threading.Condition, state_fn: StateFn, move_fn: MoveFn | None,
                 faults: Faults, *, task: str, module: str, running: bool) -> None:
        self._cond = cond
        self._state_fn, self._move_fn = state_fn, move_fn
        self._faults = faults
        self.task, self.module = task, module
        self.running = running
        self.moving = False
        self.ctrlstate = "motoron"
        self.opmode = "AUTO"
        self.moves = 0
        self.stopping = False
        self.vars: dict[tuple[str, str, str], list[str]] = {}
        for name, (dattyp, value) in rapid.DECLARATIONS.items():
            self.vars[(task, module, name)] = [dattyp, value]

    # --- reads -------------------------------------------------------------------------
    def read_state(self) -> RobotState:
        return as_state(self._state_fn())

    def value(self, key: tuple[str, str, str]) -> str:
        with self._cond:
            entry = self.vars.get(key)
        if entry is None:
            raise HttpError(400, f"no RAPID symbol {'/'.join(key)}", CODE_NOT_FOUND)
        return entry[1]

    # --- writes ------------------------------------------------------------------------
    def declare(self, key: tuple[str, str, str], value: str, dattyp: str) -> None:
        with self._cond:
            self.vars[key] = [dattyp, value]
            self._cond.notify_all()

    def write(self, key: tuple[str, str, str], value: str | None) -> None:
        """Set a variable from RAPID text, checked against its declared type."""
        with self._cond:
            entry = self.vars.get(key)
            if entry is None:
                raise HttpError(400, f"no RAPID symbol {'/'.join(key)}", CODE_NOT_FOUND)
            if value is None:
                raise HttpError(400, "missing form field 'value'", CODE_BAD_VALUE)
            try:
                value = _checked(entry[0], value)
            except ValueError as exc:
                raise HttpError(400, f"bad {entry[0]} value: {exc}", CODE_BAD_VALUE) from None
            entry[1] = value
            self._cond.notify_all()

    def start(self, form: dict[str, str], required: Sequence[str]) -> None:
        missing = [k for k in required if k not in form]
        if missing:
            raise HttpError(400, f"start needs {', '.join(missing)}", CODE_BAD_VALUE)
        with self._cond:
            if self.ctrlstate != "motoron":
                raise HttpError(400, "motors are off: switch them on to start RAPID",
                                CODE_MOTORS_OFF)
            self.running = True
            self._cond.notify_all()

    def stop(self, form: dict[str, str]) -> None:
        if "stopmode" not in form:  # 3HAC050973 "Stop RAPID Execution": stopmode required
            raise HttpError(400, "stop needs stopmode", CODE_BAD_VALUE)
        self.set_running(False)

    def set_running(self, running: bool) -> None:
        with self._cond:
            self.running = bool(running)
            self._cond.notify_all()

    # --- the StationMove loop ------------------------------------------------------------
    def pending(self) -> bool:
        return self._var(rapid.REQ_SEQ) != self._var(rapid.ACK_SEQ)

    def wait_idle(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self.moving or (self.running and self.pending()):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    def shutdown(self) -> None:
        with self._cond:
            self.stopping = True
            self._cond.notify_all()

    def loop(self) -> None:
        """StationMove's main loop (a thread of the fake)."""
        while True:
            with self._cond:
                while not self.stopping and not (self.running and self.pending()):
                    self._cond.wait()
                if self.stopping:
                    return
                seq = self._var(rapid.REQ_SEQ)
                target_text = self._var(rapid.TARGET)
                failure = self._faults.take_move_failure()
                self._set_var(rapid.ERROR, '""')
                self.moves += 1
                try:
                    target = rv.parse_jointtarget(target_text)
                    why = rapid.check_target(target)
                except ValueError as exc:
                    target, why = (), f"bad sm_target: {exc}"[:80]
                if why or failure:
                    self._set_var(rapid.ERROR, rv.format_string((why or failure or "")[:80]))
                    self._set_var(rapid.STATUS, str(rapid.STATUS_ERROR))
                    self._set_var(rapid.ACK_SEQ, seq)
                    self._cond.notify_all()
                    continue
                self._set_var(rapid.STATUS, str(rapid.STATUS_MOVING))
                self.moving = True
            status, error = rapid.STATUS_IDLE, ""
            try:
                if self._move_fn is not None:
                    self._move_fn(target)
            except Exception as exc:  # the virtual cell refused or failed the move
                status, error = rapid.STATUS_ERROR, f"MoveAbsJ failed: {exc}"[:80]
            with self._cond:
                self._set_var(rapid.ERROR, rv.format_string(error))
                self._set_var(rapid.STATUS, str(status))
                self._set_var(rapid.ACK_SEQ, seq)
                self.moving = False
                self._cond.notify_all()

    def _var(self, name: str) -> str:
        return self.vars[(self.task, self.module, name)][1]

    def _set_var(self, name: str, value: str) -> None:
        self.vars[(self.task, self.module, name)][1] = value


def _checked(dattyp: str, value: str) -> str:
    """`value` as the controller stores it, or ValueError naming what is wrong."""
    if dattyp == "num":
        return rv.format_num(rv.parse_num(value))
    if dattyp == "jointtarget":
        rv.parse_jointtarget(value)
    elif dattyp == "string":
        if not (value.startswith('"') and value.endswith('"') and len(value) >= 2):
            raise ValueError("a string value must be in double quotes")
        if len(rv.parse_string(value)) > 80:
            raise ValueError("RAPID strings hold at most 80 characters")
    elif dattyp == "bool" and value not in ("TRUE", "FALSE"):
        raise ValueError("a bool is TRUE or FALSE")
    return value
