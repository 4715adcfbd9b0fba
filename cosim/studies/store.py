"""A study folder's tables: ``results.parquet`` (one row per run) and ``paths.parquet`` (each
run's ego path in the road frame), the journal ``runs.jsonl`` that a batch appends to as runs
finish, and the names of the folder's files.

Adding a run appends one line to the journal (its row and its path as JSON) and rewrites
nothing, so it costs the same at 20 000 stored runs as at 100.  When a batch ends (finished,
interrupted or failed) the journal is folded into the two parquet tables, each written to a
temporary file and renamed over the old one, and then removed; a batch killed outright leaves
the journal, which the next batch in the folder (and :func:`read_results`, :func:`read_paths`)
reads after the tables.  A journal's last line cut off by the kill is dropped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from cosim.safe_files import open_own

RESULTS = "results.parquet"
PATHS = "paths.parquet"
JOURNAL = "runs.jsonl"  # the runs since the tables were last written, one JSON line each
LOG = "batch.log"
LOCK = ".batch.lock"
HISTORY = "history.jsonl"  # one line per invocation: command, runs done, wall time
OWN_FILES = (RESULTS, PATHS, JOURNAL, LOG, LOCK, HISTORY)  # what a batch writes into its folder
MARKERS = (RESULTS, JOURNAL)  # a folder holding one of these is a batch folder


class BatchWriteError(RuntimeError):
    """The batch folder stopped accepting writes (the rows stored before are intact)."""


def _plain(value):
    """JSON for the numpy scalars a row may hold (``np.int64``, ``np.bool_``)."""
    return value.item() if hasattr(value, "item") else str(value)


def read_journal(folder: Path, repair: bool = False) -> list[dict]:
    """The journal's entries ``{"row": {...}, "path": {column: [...]} | None}``, oldest first.
    A last line without its newline (a batch killed while appending) is dropped, and with
    ``repair`` cut off the file, so that the next append starts a line of its own."""
    path = Path(folder) / JOURNAL
    if not path.is_file():
        return []
    data = path.read_bytes()
    complete = data[: data.rfind(b"\n") + 1]
    if repair and len(complete) < len(data):
        os.truncate(path, len(complete))
    entries = []
    kinds: dict[str, str] = {}  # column -> the kind of value the lines so far gave it
    for number, line in enumerate(complete.splitlines(), 1):
        try:
            entry = json.loads(line)
        except (ValueError, RecursionError):
            entry = None
        problem = entry_problem(entry, kinds)
        if problem:
            raise ValueError(
                f"{str(path)!r} line {number} is not a cosim journal entry: {problem} (remove "
                "the line, or the file to lose the runs it holds)"
            )
        entries.append(entry)
    return entries


OUTCOMES = ("success", "collision", "timeout", "error")
_KIND = {bool: "bool", int: "number", float: "number", str: "text"}


def entry_problem(entry: object, kinds: dict[str, str] | None = None) -> str:
    """What makes ``entry`` not a journal entry (empty if nothing): ``{"row": {...}, "path":
    {column: [numbers]} | None}``, the row flat (JSON scalars), its ``run_key``
    ``scenario/planner/seed/digest`` agreeing with its own ``scenario``, ``planner`` and
    ``seed`` (an integer in [0, 2^31)), ``outcome`` one of ``OUTCOMES``; with ``kinds``, each
    column's values of one kind (number, text, bool) across the entries seen, updated."""
    if not isinstance(entry, dict) or not isinstance(entry.get("row"), dict):
        return "not an object with a row"
    if set(entry) - {"row", "path"}:
        return f"unknown fields {sorted(set(entry) - {'row', 'path'})}"
    row = entry["row"]
    for name, value in row.items():
        if type(value) is list and all(v is None or type(v) in _KIND for v in value):
            value = None  # a --set list (planner.add=a,b): plain values, kind unchecked
        if value is not None and type(value) not in _KIND:
            return f"{name!r} is not a plain value"
        if type(value) is int and not -(2**63) <= value < 2**63:
            return f"{name!r} = {value} is out of range"
        if kinds is not None and value is not None:
            kind = kinds.setdefault(name, _KIND[type(value)])
            if kind != _KIND[type(value)]:
                return f"{name!r} is {_KIND[type(value)]} where earlier lines have {kind}"
    seed = row.get("seed")
    if type(seed) is not int or not 0 <= seed < 2**31:
        return f"seed {seed!r} is not an integer in [0, 2^31)"
    key = row.get("run_key")
    if not isinstance(key, str) or key.rsplit("/", 3)[:3] != [
        str(row.get("scenario")), str(row.get("planner")), str(seed),
    ]:  # fmt: skip
        return f"run_key {key!r} is not this row's scenario/planner/seed"
    if row.get("outcome") not in OUTCOMES:
        return f"outcome {row.get('outcome')!r} is not one of {', '.join(OUTCOMES)}"
    path = entry.get("path")
    if path is not None:
        if not isinstance(path, dict) or not all(isinstance(c, list) for c in path.values()):
            return "path is not columns of numbers"
        if len({len(c) for c in path.values()}) > 1 or not all(
            v is None or type(v) in (int, float) for c in path.values() for v in c
        ):
            return "path is not columns of numbers of one length"
    return ""


class ResultStore:
    """``results.parquet``, ``paths.parquet`` and the journal of a batch folder, one row per
    ``run_key``; the batch holds the folder's lock while it uses one."""

    def __init__(self, out: Path) -> None:
        self.out = out
        for tmp in out.glob(".*.tmp-*"):  # left by a batch killed while writing
            tmp.unlink(missing_ok=True)
        self.rows: dict[str, dict] = {}
        # the stored paths as one table (not a frame per run: opening 20 000 runs stays fast)
        self._stored_paths = pd.read_parquet(out / PATHS) if (out / PATHS).is_file() else None
        self.paths: dict[str, pd.DataFrame] = {}  # the journal's paths, by run_key
        if (out / RESULTS).is_file():
            table = _checked(_read_table(out / RESULTS), out / RESULTS)
            self.rows = {r["run_key"]: r for r in table.to_dict("records")}
        journal = read_journal(out, repair=True)
        for entry in journal:
            self._remember(entry["row"], _frame(entry.get("path")))
        self._unfolded = bool(journal)  # the journal holds runs the tables do not
        self._fh = None

    def done(self, retry_errors: bool = False) -> set[str]:
        return {k for k, r in self.rows.items() if not (retry_errors and r["outcome"] == "error")}

    def _remember(self, row: dict, path: pd.DataFrame | None) -> None:
        key = row["run_key"]
        self.rows[key] = row
        if path is not None and len(path):
            self.paths[key] = path

    def add(self, row: dict, path: pd.DataFrame | None) -> None:
        """Record one run: one line appended to the journal (flushed to the OS), nothing
        rewritten."""
        entry = {"row": row, "path": path.to_dict("list") if path is not None else None}
        line = json.dumps(entry, default=_plain) + "\n"
        if self._fh is None:
            self._fh = open_own(self.out / JOURNAL, "append")
        self._fh.write(line)
        self._fh.flush()
        self._unfolded = True
        self._remember(row, path)

    def flush(self) -> None:
        """Fold the journal into the tables (the paths first, so that every row's path is
        already on disk when its row is), then remove it.  The cost grows with the tables
        (``cosim bench``'s ``store``): the batch calls it once, when it ends."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if not self._unfolded:
            return
        if self.paths:
            self._stored_paths = _merged_paths(self._stored_paths, self.paths)
            _write_atomic(self._stored_paths, self.out / PATHS)
            self.paths = {}
        _write_atomic(pd.DataFrame(list(self.rows.values())), self.out / RESULTS)
        (self.out / JOURNAL).unlink(missing_ok=True)
        self._unfolded = False


def _frame(columns: dict | None) -> pd.DataFrame | None:
    return None if columns is None else pd.DataFrame(columns)


def _merged_paths(stored: pd.DataFrame | None, new: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The stored paths table (with ``run_key``) and the ``new`` paths by run key, as one
    table: a rerun run's new path replaces its old one."""
    frames = [p.assign(run_key=k) for k, p in new.items()]
    if stored is not None:
        frames.insert(0, stored[~stored["run_key"].isin(new)])
    return pd.concat(frames, ignore_index=True)


def _write_atomic(df: pd.DataFrame, path: Path) -> None:
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}"
    tmp.unlink(missing_ok=True)  # a stale one (or a link planted there: unlinked, not followed)
    with open_own(tmp, "new", binary=True) as fh:
        df.to_parquet(fh, index=False)
    tmp.replace(path)  # replaces a link at ``path`` itself, never its target


def _read_table(path: Path) -> pd.DataFrame:
    try:
        return pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is the user's to fix
        raise ValueError(f"{str(path)!r} is not a readable parquet file: {exc}") from None


def read_results(folder: Path) -> pd.DataFrame:
    """The folder's runs, ``results.parquet`` and then the journal of a running or killed
    batch (a later row of a run replaces an earlier one), or ``ValueError`` naming what is
    wrong."""
    folder = Path(folder)
    path = folder / RESULTS
    journal = read_journal(folder)
    if not path.is_file() and not journal:
        raise ValueError(f"{str(path)!r} does not exist (run cosim batch --out {folder} first)")
    df = _read_table(path) if path.is_file() else pd.DataFrame()
    if journal:
        rows = {r["run_key"]: r for r in df.to_dict("records")} if len(df) else {}
        rows.update({e["row"]["run_key"]: e["row"] for e in journal})
        df = pd.DataFrame(list(rows.values()))
    return _checked(df, path)


def _checked(df: pd.DataFrame, path: Path) -> pd.DataFrame:
    if len(df) == 0:
        raise ValueError(f"{str(path)!r} holds no runs")
    missing = {"run_key", "scenario", "planner", "seed", "outcome"} - set(df.columns)
    if missing:
        raise ValueError(
            f"{str(path)!r} is not a cosim batch table: no {', '.join(sorted(missing))}"
        )
    return df


def read_paths(folder: Path) -> pd.DataFrame:
    """Every run's ego path (``paths.parquet``, then the journal's), with a ``run_key``
    column; empty when there are none."""
    folder = Path(folder)
    stored = pd.read_parquet(folder / PATHS) if (folder / PATHS).is_file() else None
    new = {e["row"]["run_key"]: pd.DataFrame(e["path"]) for e in read_journal(folder)
           if e.get("path")}  # fmt: skip
    if not new:
        return stored if stored is not None else pd.DataFrame()
    return _merged_paths(stored, new)
