"""Errors the user can act on.

A `StationError` is printed by the CLI as one line on stderr with exit code 2, never as a
traceback. Raise it with a message that names the file, device or value and the problem.
It shares its root, `drivers.errors.ActionableError`, with the drivers' `DeviceError`.
"""

from drivers.errors import ActionableError


class StationError(ActionableError):
    """A problem with the user's input, files or devices: one line, exit code 2."""
