"""Provenance: which campaign a directory holds (its identity) and which code ran it;
the environment (:func:`ftmpc.environment.environment`) is recorded beside them."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path
from typing import Any

from ftmpc.campaign._json import jsonable
from ftmpc.campaign.spec import CampaignSpec
from ftmpc.environment import environment, format_environment

MANIFEST_FORMAT = "ftmpc-campaign/1"
_ROOT = Path(__file__).resolve().parent.parent.parent
"""The checkout (or install) root holding the ``ftmpc``, ``aircraft`` and ``trim`` packages."""


def campaign_identity(spec: CampaignSpec) -> dict[str, Any]:
    """What a campaign directory must match to be resumed: the spec, resolved thresholds."""
    d = spec.as_dict()
    # resolved: the thresholds, solver and back-off setting filled in. model_schedule is
    # kept when false: it has been part of this hash since it existed (issue 12)
    d["controller"] = jsonable(spec.controller.resolved().as_dict(keep=("model_schedule",)))
    digest = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]
    return {
        "format": MANIFEST_FORMAT,
        "name": spec.name,
        "cases": spec.n_cases,
        "spec_hash": digest,
        "thresholds_deg": d["controller"]["thresholds_deg"],
    }


def ftmpc_version() -> str:
    """The package version."""
    from ftmpc import __version__

    return __version__


def code_version() -> dict[str, Any]:
    """Which code runs: git commit, uncommitted changes, and a hash of the package sources.

    ``source_sha256`` hashes every ``.py``, ``.pyx``, ``.xml`` and ``.json`` file of ``ftmpc``,
    ``aircraft`` and ``trim`` (it identifies the code even with uncommitted changes; the
    git fields are None outside a git checkout). Informational (in ``manifest.json``), not
    part of a campaign's identity: resuming with other code only warns.
    """
    digest = hashlib.sha256()
    for pkg in ("ftmpc", "aircraft", "trim"):
        for f in sorted((_ROOT / pkg).rglob("*")):
            if f.suffix in (".py", ".pyx", ".xml", ".json") and f.is_file():
                digest.update(str(f.relative_to(_ROOT)).encode())
                digest.update(f.read_bytes())
    source = digest.hexdigest()[:16]
    try:
        head = subprocess.run(
            ["git", "-C", str(_ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(_ROOT), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "uncommitted_changes": None, "source_sha256": source}
    return {"git_commit": head, "uncommitted_changes": bool(dirty), "source_sha256": source}


__all__ = ["campaign_identity", "code_version", "environment", "format_environment", "ftmpc_version"]
