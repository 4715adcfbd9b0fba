"""Worker processes for batches: each runs one simulation at a time and is reused across runs.

libsumo allows one simulation per process, and a libsumo crash takes its process down, so every
run happens in a child process that holds nothing but that run.  Starting a fresh interpreter
per run costs about 3 s (imports, the Social-GAN weights, CasADi functions), as much as a run
itself, so a :class:`WorkerSlot` keeps its child between runs and starts a new one only after a
crash, a per-run time limit or :data:`RECYCLE_RUNS` runs.  A child that dies before it is
ready (killed while importing, say) never ran the spec: it is replaced once, and only a second
failure makes the run an ``error`` row, naming each exit status.

The child is ``python -m cosim.studies.worker IN_FD OUT_FD``; specs and result rows travel as
pickles on two private pipes (stdout stays free for SUMO's own messages).  The child dies with
its parent (``PR_SET_PDEATHSIG`` on Linux, and end-of-file on its input pipe everywhere).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from cosim.safe_files import open_own
from cosim.studies.runs import error_row, run_one

# Runs per child before a fresh one: bounds any slow leak in SUMO or torch (none seen: a child
# held 574-579 MB over 120 runs), rarely enough that restarts (about 3 s each) cost little.
RECYCLE_RUNS = 200
STARTUP_TIMEOUT = 300.0  # [s] for a child's imports; not counted against the per-run limit
STARTUP_ATTEMPTS = 2  # a child that dies while starting is replaced once before the run fails
READY = "ready"
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (a no-op elsewhere)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def serve(in_fd: int, out_fd: int) -> None:
    """Child loop: import, say :data:`READY`, then answer each spec with ``run_one(spec)``.

    Ends at end-of-file on the input pipe.
    """
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    inbox, outbox = Connection(in_fd, writable=False), Connection(out_fd, readable=False)

    import cosim.planners  # noqa: F401 - the heavy imports happen before the first run's clock
    import nnmpc.sgan  # noqa: F401

    outbox.send(READY)
    while True:
        try:
            spec = inbox.recv()
        except EOFError:
            return
        outbox.send(run_one(spec))


def describe_exit(code: int | None) -> str:
    """``"exit code 3"`` or ``"killed by SIGSEGV"`` for a ``Popen.returncode``."""
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class WorkerSlot:
    """One reusable child process; :meth:`run` returns ``(row, path)`` and never raises.

    A run that does not answer within ``timeout`` seconds, or whose child dies, comes back as an
    ``error`` row naming the reason; the next run gets a fresh child.  ``log`` receives the
    children's stderr (None: inherit this process's).
    """

    def __init__(self, log: Path | None = None) -> None:
        self.log = log
        self._proc: subprocess.Popen | None = None
        self._send: Connection | None = None
        self._recv: Connection | None = None
        self._runs = 0
        self._lock = threading.Lock()
        self._stopped = False

    def _start(self) -> None:
        child_in, parent_out = os.pipe()
        parent_in, child_out = os.pipe()
        try:
            stderr = open_own(self.log, "append", binary=True) if self.log is not None else None
            try:
                proc = subprocess.Popen(
                    [sys.executable, "-m", "cosim.studies.worker", str(child_in), str(child_out)],
                    pass_fds=(child_in, child_out),
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=stderr,
                )
            finally:
                if stderr is not None:
                    stderr.close()
        except BaseException:
            os.close(parent_out)
            os.close(parent_in)
            raise
        finally:
            os.close(child_in)
            os.close(child_out)
        with self._lock:
            self._proc = proc
            self._send = Connection(parent_out, readable=False)
            self._recv = Connection(parent_in, writable=False)
            self._runs = 0
            if self._stopped:  # stopped while starting: do not leave the child running
                proc.kill()
        if not self._recv.poll(STARTUP_TIMEOUT) or self._recv.recv() != READY:
            raise OSError("no answer")

    def run(self, spec: Any, timeout: float) -> tuple[dict, Any]:
        """Run ``spec`` on the child (starting one if needed): ``(row, path)``, never raising.

        Call it from one thread at a time; :meth:`stop` may be called from any thread.
        """

        if self._stopped:
            return error_row(spec, "batch stopped before this run"), None
        if self._proc is None or self._proc.poll() is not None or self._runs >= RECYCLE_RUNS:
            failures = []
            for _ in range(STARTUP_ATTEMPTS):  # a child that never started never ran the spec
                self.close()
                try:
                    self._start()
                    break
                except (EOFError, OSError):
                    failures.append(self._startup_failure())
                    self.close()
                    if self._stopped:
                        break
            else:
                where = f"; see {self.log}" if self.log is not None else ""
                tried = f"{len(failures)} times: {', '.join(failures)}"
                return error_row(spec, f"worker process failed to start {tried}{where}"), None
            if self._proc is None:
                return error_row(spec, "batch stopped before this run"), None
        self._runs += 1
        try:
            self._send.send(spec)
            if not self._recv.poll(timeout):
                self.close()
                return error_row(
                    spec, f"exceeded the per-run wall-clock limit of {timeout:g} s"
                ), None
            return self._recv.recv()
        except (EOFError, OSError):
            code = self._proc.wait() if self._proc is not None else None
            self.close()
            return error_row(spec, f"worker process died ({describe_exit(code)})"), None

    def _startup_failure(self) -> str:
        """Why the child did not start: its exit status (it has just closed its pipe, so wait
        briefly for it), else "no answer" (it hangs: killed by :meth:`close`)."""
        proc = self._proc
        if proc is None:
            return "no answer"
        try:
            return describe_exit(proc.wait(timeout=5.0))
        except subprocess.TimeoutExpired:
            return "no answer"

    def stop(self) -> None:
        """From any thread: kill the child, and refuse further runs.  The thread inside
        :meth:`run` sees end-of-file, returns, and closes the pipes itself."""
        with self._lock:
            self._stopped = True
            if self._proc is not None and self._proc.poll() is None:
                self._proc.kill()

    def close(self) -> None:
        """Kill the child (if any) and close the pipes (from the thread that runs, or after)."""
        with self._lock:
            proc, conns = self._proc, (self._send, self._recv)
            self._proc, self._send, self._recv = None, None, None
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
        for conn in conns:
            if conn is not None:
                with contextlib.suppress(OSError):
                    conn.close()


_local = threading.local()
_local_lock = threading.Lock()
_local_slots: list[WorkerSlot] = []  # every thread's slot of this (Dask worker) process


def run_in_local_slot(spec: Any, timeout: float) -> tuple[dict, Any]:
    """Run ``spec`` on this thread's own :class:`WorkerSlot` (used by Dask workers)."""
    slot = getattr(_local, "slot", None)
    if slot is None:
        slot = _local.slot = WorkerSlot()
        with _local_lock:
            _local_slots.append(slot)
    return slot.run(spec, timeout)


def close_all_slots() -> int:
    """Close the slots of :func:`run_in_local_slot` (their children end); how many.

    A closed slot starts a fresh child if it is asked to run again."""
    with _local_lock:
        slots = list(_local_slots)
    for slot in slots:
        slot.close()
    return len(slots)


if __name__ == "__main__":
    serve(int(sys.argv[1]), int(sys.argv[2]))
