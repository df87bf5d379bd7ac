"""Trim and linearization of the derived four-elevator A320 (SPEC Section 3)."""

from trim.linearize import LinearModel, actuator_models, linearize, trim

__all__ = ["LinearModel", "actuator_models", "linearize", "trim"]
