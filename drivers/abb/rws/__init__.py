"""ABB Robot Web Services client for RobotWare 6 (RWS 1.0) and RobotWare 7 (RWS 2.0).

    from drivers.abb import rws
    with rws.connect("http://192.168.125.1", rw=6) as robot:     # "Default User"/"robotics"
        robot.joints_deg(), robot.cartesian_mm(), robot.controller_state()
        rws.RapidMover(robot).move_to([0, 0, 0, 0, 30, 0], timeout_s=60)

`connect(url, rw, user, password, verify_tls, timeout_s)` returns an `RwsClient`;
`RapidMover` drives the StationMove RAPID module; `fake.FakeController` serves either
dialect on loopback for tests and the virtual cell. Errors are `drivers.errors` subclasses
(see `errors`), one line each, never containing credentials.
"""

from drivers.abb.rws.client import RwsClient, connect, default_credentials, infer_rw
from drivers.abb.rws.errors import (
    RapidBusy,
    RapidError,
    RapidMoveError,
    RapidMoveTimeout,
    RapidNotRunning,
    RwsAccessRefused,
    RwsAuthError,
    RwsConnectionError,
    RwsHttpError,
    RwsTimeout,
    RwsTlsError,
    RwsUnavailable,
    RwsUsageError,
)
from drivers.abb.rws.mover import RapidMover

__all__ = [
    "RapidBusy",
    "RapidError",
    "RapidMover",
    "RapidMoveError",
    "RapidMoveTimeout",
    "RapidNotRunning",
    "RwsAccessRefused",
    "RwsAuthError",
    "RwsClient",
    "RwsConnectionError",
    "RwsHttpError",
    "RwsTimeout",
    "RwsTlsError",
    "RwsUnavailable",
    "RwsUsageError",
    "connect",
    "default_credentials",
    "infer_rw",
]
