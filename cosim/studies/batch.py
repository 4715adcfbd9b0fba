"""Monte Carlo batches: scenarios x planners x grid values x runs, resumable, fault isolated.

A batch expands into :class:`RunSpec` s with deterministic seeds (``seed + k`` for the k-th run of
every scenario, planner and grid point, so the same seeds meet every planner and every grid
value).  Each spec runs in a worker process (:mod:`cosim.studies.worker`) on one of two executors:

- ``process``: ``workers`` local child processes;
- ``dask``: the workers of a ``distributed`` cluster (``scheduler`` address), or of a local
  cluster of ``workers`` processes it starts itself.  Each Dask task still runs its simulation in
  a child process of the Dask worker, so a libsumo crash or a hung run never takes a Dask
  worker down.

Every finished run's row (its spec columns and its ``summary.json`` fields, the nested
configuration left out) and path are appended to the folder's journal ``runs.jsonl`` as the run
finishes, at a cost that does not grow with the batch; when the batch ends the journal is folded
into ``results.parquet`` and ``paths.parquet`` (:class:`cosim.studies.store.ResultStore`).  A
batch killed at any moment loses no finished run: the next one, ``cosim report`` and
:func:`cosim.studies.store.read_results` read the journal after the tables.
Rows are keyed by ``run_key`` (scenario, planner, seed and a digest of the
resolved configuration), so rerunning a command runs only the specs without a row, and two specs
that resolve to the same configuration (``sensors.localization_scale=1`` and the default, say)
run once.  ``paths.parquet`` holds each run's ego path in the road frame (for the report).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import queue
import time
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from cosim.runner import check_out_dir
from cosim.safe_files import describe, open_own
from cosim.studies.runs import RunSpec, error_row
from cosim.studies.store import (
    HISTORY,
    LOCK,
    LOG,
    MARKERS,
    OWN_FILES,
    BatchWriteError,
    ResultStore,
)  # fmt: skip

log = logging.getLogger("cosim.batch")
EXECUTORS = ("process", "dask")
DEFAULT_RUN_TIMEOUT = 600.0  # [s] wall clock per run; a normal run takes 2-20 s here


class BatchLocked(RuntimeError):
    """Another batch is writing into the same folder."""


class SchedulerLost(RuntimeError):
    """The Dask scheduler went away during the batch (the rows stored before are intact)."""


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    try:
        fh = open_own(out / LOCK, "lock")  # never through a link, never truncating
    except OSError as exc:
        raise ValueError(describe(exc, out / LOCK)) from None
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BatchLocked(f"another cosim batch is writing into {str(out)!r}") from None
        yield


def _check_own_files(out: Path) -> None:
    """``ValueError`` if a symbolic link sits where the batch writes (anything else that cannot
    be written there ends the batch when it is written, with the rows stored so far)."""
    for name in OWN_FILES:
        if (out / name).is_symlink():
            raise ValueError(describe(OSError(errno.ELOOP, "link"), out / name))


def _process_results(
    specs: list[RunSpec], workers: int, timeout: float, log: Path
) -> Iterator[tuple[RunSpec, tuple[dict, pd.DataFrame | None]]]:
    from cosim.studies.worker import WorkerSlot

    slots = [WorkerSlot(log) for _ in range(workers)]
    free: queue.SimpleQueue = queue.SimpleQueue()
    for slot in slots:
        free.put(slot)

    def task(spec: RunSpec):
        slot = free.get()
        try:
            return spec, slot.run(spec, timeout)
        finally:
            free.put(slot)

    pool = ThreadPoolExecutor(max_workers=workers)
    pending = {pool.submit(task, s) for s in specs}
    try:
        # Wake up twice a second: a Ctrl-C that the kernel hands to one of the pool's threads
        # only reaches Python when the main thread next runs, and blocked in a plain wait
        # that would be the end of the next run, minutes later on a loaded machine.
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        for slot in slots:  # ends the runs still going; their threads then return
            slot.stop()
        pool.shutdown(wait=True)
        for slot in slots:
            slot.close()


def _dask_client(workers: int, scheduler: str | None):
    """A connected ``distributed`` client (and the local cluster it owns, or None).

    ``ValueError`` naming the address when the scheduler cannot be reached."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
    )
    return Client(cluster), cluster


def _dask_results(
    specs: list[RunSpec], timeout: float, client
) -> Iterator[tuple[RunSpec, tuple[dict, pd.DataFrame | None]]]:
    from distributed import as_completed as dask_completed

    from cosim.studies.worker import close_all_slots, run_in_local_slot

    futures = {
        client.submit(run_in_local_slot, s, timeout, key=f"cosim-run-{s.key}", pure=False): s
        for s in specs
    }
    try:
        for fut in dask_completed(futures):
            spec = futures[fut]
            try:
                yield spec, fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the run failed
                if fut.cancelled() or client.status != "running":
                    # not the run's failure: the scheduler went away with it (no row, so
                    # that a rerun runs it)
                    raise SchedulerLost(
                        f"lost the Dask scheduler ({type(exc).__name__}); the rows stored so "
                        "far are intact, rerun the same command to resume"
                    ) from None
                yield spec, (error_row(spec, f"dask: {type(exc).__name__}: {exc}"), None)
    finally:
        client.cancel(list(futures))
        with contextlib.suppress(Exception):  # the workers' simulation children end too
            client.run(close_all_slots)


def run_batch(
    specs: list[RunSpec],
    out: Path,
    workers: int = 2,
    executor: str = "process",
    scheduler: str | None = None,
    run_timeout: float = DEFAULT_RUN_TIMEOUT,
    retry_errors: bool = False,
    command: str = "",
) -> pd.DataFrame:
    """Run every spec without a row in ``out / results.parquet``; return the specs' rows.

    Raises ``ValueError`` for a bad folder or executor, :class:`BatchLocked` if another batch
    holds the folder.  ``retry_errors`` also reruns specs whose row is an ``error``.  Each
    invocation appends a line to ``out / history.jsonl`` (``command``, the runs it did, its
    wall time), which the report quotes.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}")
    out = check_out_dir(out, (*MARKERS, LOCK))
    keys: dict[str, RunSpec] = {}
    for spec in specs:  # several specs may resolve to one configuration: run it once
        keys.setdefault(spec.key, spec)
    key_of = {spec: key for key, spec in keys.items()}
    client = cluster = None
    if executor == "dask":  # connect before anything is written
        client, cluster = _dask_client(workers, scheduler)
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"cannot create --out {str(out)!r}: {exc.strerror}") from None
        with _locked(out):
            _check_own_files(out)
            store = ResultStore(out)
            done = store.done(retry_errors)
            todo = [s for k, s in keys.items() if k not in done]
            if len(todo) < len(keys):
                print(f"resuming: {len(keys) - len(todo)} of {len(keys)} runs already in {out}")
            if client is None:
                results = _process_results(todo, workers, run_timeout, out / LOG)
            else:
                results = _dask_results(todo, run_timeout, client)
            _consume(results, todo, store, key_of, out, command, executor, workers)
            return pd.DataFrame([store.rows[k] for k in keys])
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _consume(results, todo, store, key_of, out, command, executor, workers) -> None:
    """Store each finished run (progress bar), then append the invocation to the history."""
    failed = 0
    started = time.time()
    bar = tqdm(total=len(todo), unit="run", dynamic_ncols=True, disable=not todo)

    def stored(write) -> None:
        try:
            write()
        except OSError as exc:  # the folder became unwritable (permissions, disk full...)
            why = exc.strerror or type(exc).__name__
            raise BatchWriteError(
                f"cannot write into the batch folder {str(out)!r} ({why}); "
                "the rows stored so far are intact, rerun to resume"
            ) from None

    try:
        for spec, (row, path) in results:
            row["run_key"] = key_of[spec]  # the parent's key, whatever the worker computed
            stored(lambda row=row, path=path: store.add(row, path))
            failed += row["outcome"] == "error"
            first = (row.get("detail") or "").splitlines()[:1]
            log.info("%s: %s %s", row["run_key"], row["outcome"], "".join(first))
            bar.update(1)
            bar.set_postfix(done=bar.n, failed=failed, remaining=len(todo) - bar.n)
    finally:
        bar.close()
        results.close()
        try:
            stored(store.flush)
        finally:
            entry = {
                "started": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)),
                "command": command, "specs": len(key_of), "ran": bar.n, "failed": failed,
                "wall_s": round(time.time() - started, 1), "executor": executor,
                "workers": workers, "complete": bar.n == len(todo),
            }  # fmt: skip
            try:
                with open_own(out / HISTORY, "append") as fh:
                    fh.write(json.dumps(entry) + "\n")
            except OSError as exc:
                log.warning("history not written: %s", describe(exc, out / HISTORY))


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """The printed summary of a batch: the report's Table I (:func:`cosim.studies.report.table_one`)
    cut to runs, success / collision / timeout / error % and the mean times [s], indexed by
    planner, scenario and any varied parameter."""
    from cosim.studies.report import table_one, varied_columns  # matplotlib only when asked for

    t1 = table_one(df)
    names = {"success": "success_%", "collision": "collision_%", "timeout": "timeout_%",
             "error": "error_%", "time": "time_s", "merge": "merge_s"}  # fmt: skip
    index = ["planner", "scenario", *varied_columns(df)]
    return t1.set_index(index)[["runs", *names]].rename(columns=names).round(2)
