"""Errors of the RWS client and the RAPID mover, each a `drivers.errors` subclass.

Every message is one line that names the controller URL and what went wrong. None of
them ever carries a password: the client never formats credentials into text.
"""

from __future__ import annotations

from drivers.errors import AuthenticationError, DeviceError, DeviceTimeout, ProtocolError


class RwsUsageError(DeviceError, ValueError):
    """A bad argument: URL, RobotWare version, RAPID name or value."""


class RwsConnectionError(DeviceError):
    """The controller could not be reached (refused, unreachable, TLS handshake failed)."""


class RwsTlsError(RwsConnectionError):
    """The controller's TLS certificate was not trusted."""


class RwsTimeout(DeviceTimeout):
    """The controller accepted the connection but did not answer in time."""


class RwsAuthError(AuthenticationError):
    """The controller rejected the credentials (HTTP 401 after re-authenticating)."""


class RwsHttpError(ProtocolError):
    """The controller answered a request with an HTTP error status (4xx/5xx).

    `status` is the HTTP status; `code` and `detail` are the controller's own return code
    and message when the body carried them.
    """

    def __init__(self, message: str, status: int, code: int | None = None, detail: str = ""):
        super().__init__(message)
        self.status = status
        self.code = code
        self.detail = detail


class RwsAccessRefused(DeviceError):
    """The controller gives no write access: in manual mode the FlexPendant did not grant
    RMMP (denied, not answered in time, or the request lapsed)."""


class RwsUnavailable(RwsHttpError):
    """HTTP 503 after all retries: the controller is busy or out of sessions."""


class RapidError(DeviceError):
    """The RAPID side of the move handshake is not in a state that allows the request."""


class RapidNotRunning(RapidError):
    """RAPID execution is stopped, so nobody on the controller serves move requests."""


class RapidBusy(RapidError):
    """A previous move request has not been acknowledged yet."""


class RapidMoveError(RapidError):
    """The RAPID module reported an error for this move (sm_status = error)."""


class RapidMoveTimeout(DeviceTimeout):
    """The robot did not report arrival within the caller's timeout."""
