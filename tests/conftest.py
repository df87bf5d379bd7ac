"""Shared fixtures. The linear model is trimmed and linearized once per session (~10 ms)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def linear_model():  # type: ignore[no-untyped-def]
    from trim import linearize

    return linearize()
