"""Write access on the fake controller: mastership, and RMMP in manual mode.

The rules, as ABB documents them:

- One client at a time may change the controller: "If a remote client has taken
  mastership of a domain other remote clients will not be allowed write access" (PC SDK
  manual, "Mastership"). RWS 1.0 answers FORBIDDEN(403) (3HAC050973, "Mastership
  request"; "Update RAPID variable current value").
- A write that needs mastership takes it for the call when nobody holds it: "Mastership
  is taken internally on behalf of the client, if not already taken" (3HAC050973, "Update
  RAPID variable current value"); RWS 2.0 says so with `mastership=implicit`.
- In manual mode the FlexPendant has the write access: "Mastership will not be given to a
  remote client unless an operator explicitly allows this through the FlexPendant" (PC
  SDK, "Mastership"). A remote client asks with RMMP: `POST /users/rmmp` with
  `privilege=modify|exec` answers ACCEPTED(202) ("Request RMMP"); the pendant's operator
  grants or denies it within 10 s, and a client that polls `GET /users/rmmp/poll` keeps
  its request alive past that ("Operations on RMMP", "Poll for RMMP grant status");
  `POST /users/rmmp?action=cancel` gives it back ("Cancel held or requested RMMP"). "In
  manual mode, mastership can be gained after getting RMMP" ("Mastership request"), and
  RAPID data needs "RMMP Privilege and RAPID mastership in MANUAL mode" ("Update RAPID
  variable current value"). RobotWare 7 keeps the rule: the FlexPendant holds edit
  mastership in manual mode, and the same RMMP request, under RWS 2.0's media types,
  lets a remote client have it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from drivers.abb.rws.fake_faults import Faults
from drivers.abb.rws.fake_wire import CODE_BAD_VALUE, CODE_NO_MASTERSHIP, CODE_NO_RMMP, HttpError

RMMP_REQUEST_LIFETIME_S = 10.0  # "Operations on RMMP": the request is deleted after 10 s
PRIVILEGES = ("modify", "exec")
MANUAL_MODES = ("MANR", "MANF")


@dataclass
class _Rmmp:
    privilege: str
    requested: float
    polled: float
    state: str = "pending"  # pending, granted, denied


class Access:
    """Mastership and RMMP, per session token."""

    def __init__(self, faults: Faults, *, clock: Callable[[], float] = time.monotonic) -> None:
        self._faults = faults
        self._clock = clock
        self._lock = threading.RLock()
        self.master: str | None = None
        self._rmmp: dict[str, _Rmmp] = {}
        self.rmmp_requests = 0

    # --- RMMP --------------------------------------------------------------------------
    def request_rmmp(self, session: str, privilege: str) -> None:
        """A remote client asks the pendant for manual-mode privileges (202 follows)."""
        if privilege not in PRIVILEGES:
            raise HttpError(400, "privilege must be modify or exec", CODE_BAD_VALUE)
        now = self._clock()
        with self._lock:
            self._rmmp[session] = _Rmmp(privilege, now, now)
            self.rmmp_requests += 1

    def poll_rmmp(self, session: str) -> str:
        """PENDING, GRANTED, DENIED or NO SUCH REQUEST; a poll keeps a request alive."""
        with self._lock:
            entry = self._current(session)
            if entry is None:
                return "NO SUCH REQUEST"
            entry.polled = self._clock()
            return {"pending": "PENDING", "granted": "GRANTED", "denied": "DENIED"}[entry.state]

    def rmmp_state(self, session: str) -> tuple[str, bool]:
        """(privilege: none, pending modify, modify, exec; held by this session)."""
        with self._lock:
            entry = self._current(session)
            if entry is None or entry.state == "denied":
                return "none", False
            if entry.state == "pending":
                return f"pending {entry.privilege}", True
            return entry.privilege, True

    def cancel_rmmp(self, session: str) -> None:
        with self._lock:
            self._rmmp.pop(session, None)
            if self.master == session:
                self.master = None

    def has_rmmp(self, session: str) -> bool:
        with self._lock:
            entry = self._current(session)
            return entry is not None and entry.state == "granted"

    def drop_all_rmmp(self) -> None:
        """The mode left manual: every privilege granted for it ends."""
        with self._lock:
            self._rmmp.clear()

    def _current(self, session: str) -> _Rmmp | None:
        """The session's request as the pendant has answered it by now; a pending one
        nobody polled for 10 s is gone."""
        entry = self._rmmp.get(session)
        if entry is None:
            return None
        now = self._clock()
        pendant = self._faults.pendant
        if entry.state == "pending":
            if pendant.answer != "ignore" and now - entry.requested >= pendant.answer_after_s:
                entry.state = "granted" if pendant.answer == "grant" else "denied"
            elif now - entry.polled > RMMP_REQUEST_LIFETIME_S:
                del self._rmmp[session]
                return None
        return entry

    # --- mastership --------------------------------------------------------------------
    def request(self, session: str, mode: str) -> None:
        """Explicit mastership request (RWS 1.0 action=request, RWS 2.0 .../request)."""
        with self._lock:
            self._need_rmmp_in_manual(session, mode)
            self._not_held_by_other(session)
            self.master = session

    def release(self, session: str) -> None:
        with self._lock:
            if self.master == session:
                self.master = None

    def need_write(self, session: str, mode: str) -> None:
        """A write that takes mastership for itself when it is free: refused when another
        session holds it, and in manual mode without RMMP."""
        with self._lock:
            self._need_rmmp_in_manual(session, mode)
            self._not_held_by_other(session)

    def need_held(self, session: str, mode: str, what: str) -> None:
        """A write that needs this session to hold mastership itself (RWS 1.0 loadmod)."""
        with self._lock:
            self._need_rmmp_in_manual(session, mode)
            if self.master != session:
                raise HttpError(403, f"{what} needs edit mastership: request it first "
                                "(POST /rw/mastership?action=request)", CODE_NO_MASTERSHIP)

    def session_ended(self, session: str) -> None:
        with self._lock:
            self._rmmp.pop(session, None)
            if self.master == session:
                self.master = None

    def _not_held_by_other(self, session: str) -> None:
        if self.master not in (None, session):
            raise HttpError(403, "mastership is held by another client", CODE_NO_MASTERSHIP)

    def _need_rmmp_in_manual(self, session: str, mode: str) -> None:
        if mode in MANUAL_MODES and not self.has_rmmp(session):
            raise HttpError(403, f"the controller is in manual mode ({mode}): the FlexPendant "
                            "holds write access; request RMMP (POST /users/rmmp) and accept "
                            "it on the FlexPendant", CODE_NO_RMMP)
