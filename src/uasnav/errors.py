"""The one exception hierarchy of uasnav.

Every error a user can cause is a :class:`UasnavError`; its message names the offending value
and what would be right. The CLI turns these into one line on stderr and exit code 2, with no
traceback. Anything else escaping is a bug.
"""

from __future__ import annotations


class UasnavError(Exception):
    """Base class of all errors raised deliberately by uasnav."""


class ConfigError(UasnavError, ValueError):
    """A configuration, mission file, CLI value or spec is invalid (names key, value and file)."""


class WorldError(UasnavError):
    """A world folder, mosaic, sidecar or tile source is missing, malformed or inconsistent."""


class SimError(UasnavError):
    """The simulator cannot be built or run as asked (rates, renderer, assets)."""


class VisionError(UasnavError):
    """A frame or feature backend cannot be used (wrong size/dtype, missing weights)."""


class LinkError(UasnavError):
    """A MAVLink/MAVSDK connection or request failed (carries the MAVSDK result if any)."""

    def __init__(self, message: str, *, result: object | None = None) -> None:
        super().__init__(message)
        self.result = result


class MissionError(UasnavError):
    """A mission cannot start or could not complete (the results folder says why)."""


class CheckpointError(UasnavError):
    """A policy checkpoint is corrupted or does not match the config/world it is used with."""


__all__ = [
    "CheckpointError",
    "ConfigError",
    "LinkError",
    "MissionError",
    "SimError",
    "UasnavError",
    "VisionError",
    "WorldError",
]
