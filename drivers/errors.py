"""Errors raised by the drivers. Each one is a device problem with a one-line message.

`ActionableError` is the root of every error a user can act on, the station's as well
(`station.errors.StationError` derives from it; the drivers never import the station):
the CLI prints one as one line on stderr with exit code 2, never as a traceback.
"""


class ActionableError(Exception):
    """A problem the user can act on (input, files, devices), told in one line."""


class DeviceError(ActionableError):
    """A device did not answer, answered wrongly, or refused us."""


class DeviceTimeout(DeviceError):
    """No reply within the configured time (after retries)."""


class ProtocolError(DeviceError):
    """A reply that is not valid for the protocol: bad CRC, exception code, bad payload."""


class AuthenticationError(DeviceError):
    """Wrong credentials or a session the device no longer accepts."""


class FakeFailed(DeviceError):
    """A loopback fake failed inside (a bug, or a dependency that changed under it).

    Not a device fault: no retry or outage hold can help, so whoever meets it stops at once
    with its message, which names the fake's own exception (`drivers.loopback`)."""
