"""A study folder's tables: ``results.parquet`` (one row per run) and ``paths.parquet`` (each
run's ego path in the road frame), written atomically, and the names of the folder's files.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import pandas as pd

from cosim.safe_files import open_own

RESULTS = "results.parquet"
PATHS = "paths.parquet"
LOG = "batch.log"
LOCK = ".batch.lock"
HISTORY = "history.jsonl"  # one line per invocation: command, runs done, wall time
OWN_FILES = (RESULTS, PATHS, LOG, LOCK, HISTORY)  # what a batch writes into its folder
WRITE_SHARE = 10.0  # the tables are rewritten at most once per this many times a write's cost


class BatchWriteError(RuntimeError):
    """The batch folder stopped accepting writes (the rows stored before are intact)."""


class ResultStore:
    """``results.parquet`` and ``paths.parquet`` of a batch folder, one row per ``run_key``."""

    def __init__(self, out: Path) -> None:
        self.out = out
        for tmp in out.glob(".*.tmp-*"):  # left by a batch killed while writing
            tmp.unlink(missing_ok=True)
        self.rows: dict[str, dict] = {}
        self.paths: dict[str, pd.DataFrame] = {}
        if (out / RESULTS).is_file():
            old = read_results(out)
            self.rows = {r["run_key"]: r for r in old.to_dict("records")}
        if (out / PATHS).is_file():
            old_paths = pd.read_parquet(out / PATHS)
            self.paths = {k: g.drop(columns="run_key") for k, g in old_paths.groupby("run_key")}
        self._unwritten, self._paths_changed = 0, False
        self._written_at, self._write_s = -math.inf, 0.0

    def done(self, retry_errors: bool = False) -> set[str]:
        return {k for k, r in self.rows.items() if not (retry_errors and r["outcome"] == "error")}

    def add(self, row: dict, path: pd.DataFrame | None) -> None:
        """Record one run, and write the tables when they are due (:meth:`flush`)."""
        key = row["run_key"]
        if path is not None and len(path):
            self.paths[key] = path
            self._paths_changed = True
        self.rows[key] = row
        self._unwritten += 1
        if time.monotonic() - self._written_at >= WRITE_SHARE * self._write_s:
            self.flush()

    def flush(self) -> None:
        """Write what :meth:`add` recorded: the paths first, so that every row's path is
        already on disk.  Rewriting both tables costs time that grows with the batch (0.2 s at
        800 runs), in the process that also feeds the workers; so ``add`` writes at most once
        per ``WRITE_SHARE`` times the last write's duration: every run while the tables are
        small, every few seconds in a long batch (a killed batch then reruns those runs)."""
        if not self._unwritten:
            return
        t0 = time.monotonic()
        if self._paths_changed:
            frames = [p.assign(run_key=k) for k, p in self.paths.items()]
            _write_atomic(pd.concat(frames, ignore_index=True), self.out / PATHS)
            self._paths_changed = False
        _write_atomic(pd.DataFrame(list(self.rows.values())), self.out / RESULTS)
        self._unwritten = 0
        self._written_at = time.monotonic()
        self._write_s = self._written_at - t0


def _write_atomic(df: pd.DataFrame, path: Path) -> None:
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    tmp.unlink(missing_ok=True)  # a stale one (or a link planted there: unlinked, not followed)
    with open_own(tmp, "new", binary=True) as fh:
        df.to_parquet(fh, index=False)
    tmp.replace(path)  # replaces a link at ``path`` itself, never its target


def read_results(folder: Path) -> pd.DataFrame:
    """``folder / results.parquet``, or ``ValueError`` naming what is wrong with it."""
    path = Path(folder) / RESULTS
    if not path.is_file():
        raise ValueError(f"{str(path)!r} does not exist (run cosim batch --out {folder} first)")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the user's to fix
        raise ValueError(f"{str(path)!r} is not a readable parquet file: {exc}") from None
    if len(df) == 0:
        raise ValueError(f"{str(path)!r} holds no runs")
    missing = {"run_key", "scenario", "planner", "seed", "outcome"} - set(df.columns)
    if missing:
        raise ValueError(
            f"{str(path)!r} is not a cosim batch table: no {', '.join(sorted(missing))}"
        )
    return df
