"""Errors of the plant package (aircraft model, faults, sensors)."""

from __future__ import annotations


class PlantError(ValueError):
    """Bad plant input: unknown surface or property, bad fault schedule, bad delay."""


class TrimError(RuntimeError):
    """A flight point did not trim; the message names the flight point."""
