"""Exception classes shared by every uuv package (one kind of error per layer)."""

from __future__ import annotations

__all__ = ["ConfigError", "SimulationError", "UUVError"]


class UUVError(Exception):
    """Base class of every error raised on purpose by the uuv packages."""


class ConfigError(UUVError):
    """A scenario or parameter file was rejected; the message names file, key, value and expectation."""


class SimulationError(UUVError):
    """A run was stopped because the state left the model's domain (e.g. pitch near +/-90 deg)."""
