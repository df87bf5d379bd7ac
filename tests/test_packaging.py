"""The installed distribution holds every module and data file the repository has.

An editable install maps the source tree, so a packaging gap shows only in a regular
``pip install .``: a fixed ``packages`` list once left out ``ftmpc.campaign`` and
``ftmpc.control.mpc.backends``. These tests read ``pyproject.toml`` and apply setuptools'
own package finder to the tree, the same call the build makes.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from setuptools import find_namespace_packages

ROOT = Path(__file__).resolve().parents[1]
TOP_LEVEL = ("ftmpc", "aircraft", "trim")


def _config() -> dict:
    with open(ROOT / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["tool"]["setuptools"]


def _packages_on_disk() -> set[str]:
    found = set()
    for top in TOP_LEVEL:
        for init in (ROOT / top).rglob("__init__.py"):
            found.add(".".join(init.parent.relative_to(ROOT).parts))
    return found


def test_every_package_is_distributed() -> None:
    packages = _config()["packages"]
    if isinstance(packages, list):  # an explicit list: exactly those
        distributed = set(packages)
    else:
        distributed = set(find_namespace_packages(where=str(ROOT), include=packages["find"]["include"]))
    missing = _packages_on_disk() - distributed
    assert not missing, f"packages absent from the distribution: {sorted(missing)}"


def test_every_data_file_is_distributed() -> None:
    package_data = _config()["package-data"]
    data_files = [
        *(ROOT / "ftmpc" / "data").glob("*.json"),
        *(ROOT / "aircraft" / "A320-split").glob("*.xml"),
    ]
    assert data_files, "no data files found: the test would check nothing"
    for path in data_files:
        rel = path.relative_to(ROOT)
        package, name = ".".join(rel.parts[:-1]), rel.parts[-1]
        covered = False
        # a file belongs to the deepest listed package that is a prefix of its directory
        for owner, patterns in package_data.items():
            owner_parts = owner.split(".")
            if list(rel.parts[: len(owner_parts)]) != owner_parts:
                continue
            inner = Path(*rel.parts[len(owner_parts) :])
            covered |= any(inner.match(p) for p in patterns)
        assert covered, f"{rel} (package {package}, file {name}) is not in package-data"
