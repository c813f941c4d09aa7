"""The letac error hierarchy.

Every error raised at a boundary (user input, files, devices, solvers) is a subclass of
:class:`LetacError` whose message is one line that names the fix. The CLI prints that line
without a traceback and exits with status 2.
"""

from __future__ import annotations

__all__ = [
    "CheckpointError",
    "ConfigError",
    "DataError",
    "DeviceError",
    "DeviceTimeoutError",
    "InputError",
    "LetacError",
    "ProtocolError",
    "RunInterrupted",
    "SolverError",
    "TrackingLostError",
]


class LetacError(Exception):
    """Base class of every error letac raises on purpose."""


class ConfigError(LetacError, ValueError):
    """A configuration value or file is invalid (unknown key, impossible value, wrong type)."""


class InputError(LetacError, ValueError):
    """An argument or a data item has the wrong shape, dtype, range or content."""


class TrackingLostError(InputError):
    """Marker tracking could not follow the grid in a frame; the frame must not be used."""


class DataError(LetacError):
    """A data set on disk is missing, malformed, or would be overwritten without ``--force``."""


class CheckpointError(LetacError):
    """A checkpoint file is missing, tampered with, foreign, or incompatible with this code."""


class SolverError(LetacError):
    """A numerical solver failed (infeasible, not converged, non-finite result)."""


class DeviceError(LetacError):
    """A device (gripper, camera, arm) failed, refused a command or is unreachable."""


class DeviceTimeoutError(DeviceError, TimeoutError):
    """A device did not answer within its timeout."""


class ProtocolError(DeviceError):
    """A device spoke something that does not follow its wire protocol (bad CRC, framing, ids)."""


class RunInterrupted(KeyboardInterrupt):
    """The user stopped a long command (Ctrl-C); the message says how far it got and how to resume.

    A KeyboardInterrupt, not a :class:`LetacError`: code that catches letac's errors to carry on
    must not swallow the user's stop.
    """
