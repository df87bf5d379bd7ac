"""The environment results depend on: package versions, the aircraft XML, Python, platform.

Recorded in a campaign's ``manifest.json`` and in every saved run's ``meta.json``
(:meth:`ftmpc.results.RunResult.save`), so that a published figure can be tied to it.
"""

from __future__ import annotations

import hashlib
import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

PROVENANCE_PACKAGES = ("jsbsim", "osqp", "numpy", "scipy", "control", "pandas", "daqp", "clarabel")
"""Distributions whose versions :func:`environment` records (None if not installed)."""
AIRCRAFT_XML = Path(__file__).resolve().parent.parent / "aircraft" / "A320-split" / "A320-split.xml"
"""The JSBSim aircraft definition the nonlinear plant loads."""


def environment() -> dict[str, Any]:
    """The environment results depend on: package versions, the aircraft XML, Python, platform.

    Returns:
        ``packages`` (distribution -> version, None if not installed: see
        :data:`PROVENANCE_PACKAGES`), ``aircraft_xml_sha256`` (first 16 hex digits; None
        if the file is missing), ``python`` (version), ``platform``
        (:func:`platform.platform`), ``machine``, ``kernels`` (per compiled kernel,
        ``"compiled"`` or ``"python"``: :func:`ftmpc._kernels.status`; the two give the
        same bits, so this is informational), ``kernel_builds`` (per kernel, the compiled
        one's build fingerprint: its source's SHA-256, C flags, Cython directives and
        Cython version, :func:`ftmpc._kernels.builds`; None where Python runs).
    """
    from ftmpc import _kernels

    packages: dict[str, str | None] = {}
    for name in PROVENANCE_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    try:
        xml: str | None = hashlib.sha256(AIRCRAFT_XML.read_bytes()).hexdigest()[:16]
    except OSError:
        xml = None
    return {
        "packages": packages,
        "aircraft_xml_sha256": xml,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "kernels": _kernels.status(),
        "kernel_builds": _kernels.builds(),
    }


def format_environment(env: dict[str, Any]) -> str:
    """One line: ``jsbsim 1.3.3, osqp 0.6.7, ...; aircraft XML <hash>; Python 3.11.7 on ...``."""
    pk = ", ".join(f"{k} {v}" for k, v in (env.get("packages") or {}).items() if v)
    kernels = env.get("kernels") or {}
    compiled = sorted(k for k, v in kernels.items() if v == "compiled")
    kn = f"; compiled kernels: {', '.join(compiled) or 'none'}" if kernels else ""
    return (
        f"{pk}; aircraft XML {env.get('aircraft_xml_sha256')}; Python {env.get('python')} "
        f"on {env.get('platform')}{kn}"
    )
