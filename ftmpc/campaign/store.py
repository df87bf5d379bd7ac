"""Storage of a campaign directory: records, tables, manifest (:class:`CampaignStore`).

Layout: ``DIR/manifest.json`` (identity and provenance), ``DIR/campaign.json`` (normalized
spec), ``DIR/cases/case-NNNNNN.json`` (one record per finished case, written atomically:
temp file + ``os.replace``), ``DIR/results.parquet`` (one row per case and plant, rebuilt
from the records) and, for ``plant = "both"``, ``DIR/comparison.parquet``;
``DIR/baselines/`` caches fault-free nz traces; ``DIR/.lock`` is the OS lock a running
campaign holds (:meth:`CampaignStore.lock`); ``DIR/cases/corrupt/`` holds records set aside
as unreadable. A campaign killed at any moment resumes from its records: no finished case
is lost or repeated.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ftmpc.campaign.cases import PARAM_COLUMNS
from ftmpc.campaign.provenance import campaign_identity, code_version, environment, ftmpc_version
from ftmpc.campaign.spec import CampaignSpec
from ftmpc.campaign.stats import CASE_FIELDS, TIMING_FIELDS
from ftmpc.errors import ConfigError

RECORD_FORMAT = "ftmpc-campaign-case/1"
LOCK_NAME = ".lock"
"""The lock file of a campaign directory (:meth:`CampaignStore.lock`)."""


def check_output_dir(path: Path) -> None:
    """Refuse an output directory path that exists and is not a directory, before compute.

    Raises:
        ConfigError: naming the path.
    """
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                what = "it" if p == path else f"{p}"
                raise ConfigError(f"--out {path}: {what} is not a directory")
            if not os.access(p, os.W_OK | os.X_OK):
                raise ConfigError(f"--out {path}: {p} is not writable")
            return


def _record_problem(rec: Any, path: Path) -> str | None:
    """Why ``rec`` (read from ``path``) is not a usable case record; None if it is."""
    if not isinstance(rec, dict):
        return "not a JSON object"
    missing = [k for k in ("case", "status", "case_spec", "runs") if k not in rec]
    if missing:
        return f"missing {', '.join(missing)}"
    if not isinstance(rec["case"], int) or path.name != f"case-{rec['case']:06d}.json":
        return f"case {rec['case']!r} does not match the file name"
    return None


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same directory + os.replace)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _atomic_parquet(df: pd.DataFrame, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)


ID_COLUMNS: dict[str, str] = {
    "case": "Int64",
    "plant": "string",
    "status": "string",
    "error_type": "string",
    "error_message": "string",
}


def results_table(records: Mapping[int, Mapping[str, Any]] | Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """One row per case and plant, with a fixed schema, sorted by case then plant.

    Columns: :data:`ID_COLUMNS`, :data:`PARAM_COLUMNS`, the statistics of
    :data:`ftmpc.campaign.stats.CASE_FIELDS` and :data:`~ftmpc.campaign.stats.TIMING_FIELDS`.
    """
    recs = list(records.values()) if isinstance(records, Mapping) else list(records)
    rows = []
    for rec in recs:
        spec = rec["case_spec"]
        params = {k: spec.get(k) for k in PARAM_COLUMNS}
        params["surfaces"] = spec.get("surfaces_label")
        end = None
        if spec.get("fault_kind") == "stall_load" and spec.get("stall_duration_s") is not None:
            end = spec["fault_time_s"] + spec["stall_duration_s"]
        params["stall_end_s"] = end
        for plant, run in rec["runs"].items():
            err = run.get("error") or {}
            row = {
                "case": rec["case"],
                "plant": plant,
                "status": run["status"],
                "error_type": err.get("type"),
                "error_message": err.get("message"),
                **params,
            }
            row.update(run.get("stats") or {})
            row.update(run.get("timing") or {})
            rows.append(row)
    schema = {**ID_COLUMNS, **PARAM_COLUMNS, **CASE_FIELDS, **TIMING_FIELDS}
    df = pd.DataFrame(rows, columns=list(schema))
    for col, dtype in schema.items():
        df[col] = df[col].astype(dtype)
    return df.sort_values(["case", "plant"], kind="stable").reset_index(drop=True)


def comparison_table(records: Mapping[int, Mapping[str, Any]] | Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """One row per case run on both plants: the scalar differences of :mod:`ftmpc.compare`."""
    recs = list(records.values()) if isinstance(records, Mapping) else list(records)
    rows = [
        {"case": r["case"], "fault_kind": r["case_spec"]["fault_kind"], **r["comparison_flat"]}
        for r in recs
        if r.get("comparison_flat")
    ]
    if not rows:
        return pd.DataFrame({"case": pd.Series([], dtype="Int64")})
    df = pd.DataFrame(rows)
    return df.sort_values("case").reset_index(drop=True)


def deterministic_view(table: pd.DataFrame) -> pd.DataFrame:
    """The table without its wall-clock (``timing_*``) columns: equal across reruns."""
    return table.drop(columns=[c for c in table.columns if c.startswith("timing_")])


class CampaignStore:
    """A campaign directory (module docstring for its layout)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.cases_dir = self.root / "cases"
        self.baselines_dir = self.root / "baselines"
        self.manifest_path = self.root / "manifest.json"
        self.table_path = self.root / "results.parquet"
        self.comparison_path = self.root / "comparison.parquet"
        self.summary_path = self.root / "summary.json"
        self._lock_fd: int | None = None

    def open(self, spec: CampaignSpec, *, resume: bool) -> None:
        """Create the directory and lock it, or check that it holds this campaign when resuming.

        The lock (:meth:`lock`) is held until :meth:`close`. Stale temp files of a killed
        run are removed (under the lock: no other run writes here).

        Raises:
            ConfigError: ``root`` is not a directory; the directory holds another
                campaign, or holds one and ``resume`` is False, or is not empty and not a
                campaign directory; another run holds the lock.
        """
        check_output_dir(self.root)
        ident = campaign_identity(spec)
        fresh = not self.manifest_path.exists()
        if fresh and self.root.exists() and any(p.name != LOCK_NAME for p in self.root.iterdir()):
            raise ConfigError(f"{self.root} is not empty and is not a campaign directory")
        if not fresh and not resume:
            old = self._read_json(self.manifest_path)
            raise ConfigError(
                f"{self.root} already holds campaign {old.get('name')!r}; pass "
                f"--resume to continue it, or choose another --out"
            )
        self.root.mkdir(parents=True, exist_ok=True)
        self.lock()
        try:
            if fresh:
                atomic_write_text(self.root / "campaign.json", json.dumps(spec.as_dict(), indent=1) + "\n")
                atomic_write_text(
                    self.manifest_path,
                    json.dumps(
                        {
                            **ident,
                            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                            "ftmpc_version": ftmpc_version(),
                            "code": code_version(),
                            "environment": environment(),
                        },
                        indent=1,
                    )
                    + "\n",
                )
            else:
                old = self._read_json(self.manifest_path)
                old_src = (old.get("code") or {}).get("source_sha256")
                if old_src and old_src != code_version()["source_sha256"]:
                    print(
                        f"ftmpc: warning: {self.root} was started with other source code "
                        f"({old_src}); resumed cases will run the current code",
                        file=sys.stderr,
                    )
                if old.get("spec_hash") != ident["spec_hash"]:
                    raise ConfigError(
                        f"{self.root} holds campaign {old.get('name')!r} with another spec or other FD "
                        f"thresholds (hash {old.get('spec_hash')} vs {ident['spec_hash']}; thresholds "
                        f"{old.get('thresholds_deg')} vs {ident['thresholds_deg']}); it cannot be "
                        f"resumed with this one (a campaign begun before session 7 resumes with "
                        f"gust_feed_forward = false and redundancy_check = true in [controller])"
                    )
            self.cases_dir.mkdir(exist_ok=True)
            self.remove_temp_files()
        except BaseException:
            self.close()
            raise

    def _read_json(self, path: Path) -> dict[str, Any]:
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{path}: unreadable or corrupt ({exc})") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: corrupt (not a JSON object)")
        return data

    # --- the lock ------------------------------------------------------------------------
    def lock(self) -> None:
        """Take the directory's OS lock (``flock`` on ``DIR/.lock``, exclusive, not waiting).

        The kernel drops the lock when the process ends, however it ends (a SIGKILL leaves
        no stale lock). The file holds the owner's pid, for the refusal message.

        Raises:
            ConfigError: another process holds it (naming its pid).
        """
        if self._lock_fd is not None:
            return
        path = self.root / LOCK_NAME
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 200, 0).decode(errors="replace").split()
            os.close(fd)
            who = f"pid {owner[0]}" if owner else "another process"
            raise ConfigError(
                f"{self.root} is in use by another ftmpc run ({who}); wait for it to finish or stop it"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
        self._lock_fd = fd

    def close(self) -> None:
        """Release the lock (idempotent)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def remove_temp_files(self) -> list[Path]:
        """Delete temp files of interrupted writes (call with the lock held); the paths."""
        gone = []
        for d in (self.root, self.cases_dir, self.baselines_dir):
            if d.is_dir():
                for stale in d.glob(".*.tmp"):
                    stale.unlink(missing_ok=True)
                    gone.append(stale)
        return gone

    def spec(self) -> dict[str, Any]:
        """The normalized spec the directory was created with."""
        return self._read_json(self.root / "campaign.json")

    def manifest(self) -> dict[str, Any]:
        """The directory's identity."""
        return self._read_json(self.manifest_path)

    def record_path(self, index: int) -> Path:
        """Where case ``index``'s record lives."""
        return self.cases_dir / f"case-{index:06d}.json"

    def records(self, *, set_aside: bool = False) -> dict[int, dict[str, Any]]:
        """Every finished case's record, by index.

        A record that cannot be read, is empty or is not a case record (e.g. a file
        truncated by a full disk) is named on stderr and skipped; with ``set_aside`` it is
        moved to ``cases/corrupt/`` (so that a resume reruns its case). Temp files of a
        killed write are ignored.
        """
        out: dict[int, dict[str, Any]] = {}
        if not self.cases_dir.exists():
            return out
        for p in sorted(self.cases_dir.glob("case-*.json")):
            try:
                rec = json.loads(p.read_text())
                problem = _record_problem(rec, p)
            except (OSError, ValueError) as exc:
                problem = f"unreadable ({' '.join(str(exc).split()) or type(exc).__name__})"
            if problem is None:
                out[int(rec["case"])] = rec
                continue
            note = "skipped"
            if set_aside:
                dest = self.cases_dir / "corrupt" / f"{p.name}.{time.strftime('%Y%m%dT%H%M%S')}"
                dest.parent.mkdir(exist_ok=True)
                os.replace(p, dest)
                note = f"moved to {dest}; its case will be rerun"
            print(f"ftmpc: warning: {p}: corrupt case record ({problem}); {note}", file=sys.stderr)
        return out

    def write_record(self, record: Mapping[str, Any]) -> Path:
        """Write one finished case (atomically)."""
        p = self.record_path(int(record["case"]))
        atomic_write_text(p, json.dumps(record, indent=1, allow_nan=False) + "\n")
        return p

    def write_tables(self, records: Mapping[int, Mapping[str, Any]]) -> pd.DataFrame:
        """Rebuild ``results.parquet`` (and ``comparison.parquet``) from ``records``."""
        table = results_table(records)
        _atomic_parquet(table, self.table_path)
        cmp = comparison_table(records)
        if len(cmp):
            _atomic_parquet(cmp, self.comparison_path)
        return table

    def table(self) -> pd.DataFrame:
        """The results table, rebuilt from the records (always current)."""
        return results_table(self.records())
