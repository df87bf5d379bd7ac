"""The package's exceptions: one root, so callers can catch everything ftmpc raises."""

from __future__ import annotations


class FtmpcError(Exception):
    """Root of every error raised by :mod:`ftmpc`."""


class ConfigError(FtmpcError, ValueError):
    """A configuration has an unknown key or a bad value; the message names it."""


class SolverError(FtmpcError, RuntimeError):
    """The QP could not be set up, or failed in a way no documented fallback covers."""
