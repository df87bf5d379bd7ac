"""The controller's comparison baselines (SPEC: the paper's scheme and two without its
active reconfiguration), in a module of its own so that a campaign spec can validate a
baseline name without importing the controller (python-control, the QP solvers)."""

from __future__ import annotations

BASELINES = ("none", "no-reconfiguration", "passive")
"""``none``: the paper's active scheme. ``no-reconfiguration``: FD runs and detections
are recorded, the bounds never change. ``passive``: detection only; a detected surface is
assumed stuck (the conservative case, no active diagnosis) and pinned at δf."""
