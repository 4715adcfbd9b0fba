"""CasADi functions compiled to machine code once per machine, loaded from a cache after that.

CasADi evaluates an SX function in its virtual machine, a few nanoseconds per instruction; the
spirals' warm-start Newton function has some 16 000 instructions per spiral, a tenth of a
planning step.  :func:`compiled` writes the function's C code (CasADi's code generator),
compiles it with the C compiler (``cc -O2``, floating-point contraction and builtins off, so
that every operation rounds as the virtual machine's does: the same numbers,
``tests/test_nnmpc.py``) and loads the library with ``casadi.external``: about 4x faster.

The library is stored under the hash of its source, the compiler, its flags and the machine
type in the cache (``$LANECHANGE_CACHE/casadi``, by default ``~/.cache/lanechange/casadi``), so
it is compiled once per machine (about 5 s, a minute on a loaded machine; a progress line on
stderr shows the time it takes) and a changed function gets a new one (old files stay; the
folder can be emptied at any time); processes that compile at the same time each
write theirs under a temporary name and rename it into place, and a cached library that does
not load is compiled again.  Without a C compiler (``CC``, default ``cc``), when compiling
fails, where the cache is not writable, or with ``LANECHANGE_COMPILE=0``, the function runs in
CasADi's virtual machine: the same numbers, slower.
"""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

log = logging.getLogger("nnmpc.compiled")

# No fused multiply-adds, and every libm call as written (no sin + cos folded into sincos): the
# same operations, rounded the same way, as the virtual machine.
FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-builtin")
COMPILE_TIMEOUT = 300.0  # [s]


def cache_dir() -> Path | None:
    """``$LANECHANGE_CACHE/casadi`` (default ``~/.cache/lanechange/casadi``), created; None if it
    cannot be written (or there is no home folder to put it in)."""
    try:
        root = os.environ.get("LANECHANGE_CACHE") or Path.home() / ".cache" / "lanechange"
        folder = Path(root) / "casadi"
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, RuntimeError):
        return None
    return folder if os.access(folder, os.W_OK) else None


def _build(source: str, target: Path, compiler: str) -> None:
    """Compile ``source`` into the shared library ``target``, written under a temporary name,
    flushed to disk and renamed into place (a crash never leaves a truncated library there)."""
    fd, src = tempfile.mkstemp(suffix=".c", dir=target.parent)
    lib = src[:-2] + ".so"
    try:
        with os.fdopen(fd, "w") as f:
            f.write(source)
        # A first compile takes 5 s on a quiet machine and a minute on a loaded one: say so,
        # with the time it has taken, rather than leave a silent pause.
        from tqdm import tqdm

        name = target.name.rsplit("-", 1)[0]
        desc = f"compiling {name} for this machine (once; cached in {target.parent})"
        with (
            # (on a terminal only: a log or a pipe gets no ticking line)
            tqdm(desc=desc, bar_format="{desc}: {elapsed}", file=sys.stderr, disable=None) as bar,
            subprocess.Popen(
                [compiler, *FLAGS, "-o", lib, src, "-lm"],
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            ) as proc,
        ):  # fmt: skip
            deadline = time.monotonic() + COMPILE_TIMEOUT
            while True:
                try:
                    proc.wait(timeout=0.5)
                    break
                except subprocess.TimeoutExpired:
                    bar.refresh()
                    if time.monotonic() > deadline:
                        proc.kill()
                        raise
            err = proc.stderr.read().decode(errors="replace")
            if proc.returncode:
                raise subprocess.CalledProcessError(proc.returncode, compiler, stderr=err)
        with open(lib, "rb") as f:
            os.fsync(f.fileno())
        os.replace(lib, target)
    finally:
        for path in (src, lib):
            if os.path.exists(path):
                os.remove(path)


def compiled(fn: ca.Function) -> ca.Function:
    """``fn`` as a compiled library (see the module docstring), or ``fn`` itself where it
    cannot be compiled or loaded.  A cached library that does not load (truncated, or from
    another machine sharing the folder) is compiled again, once."""
    if os.environ.get("LANECHANGE_COMPILE", "1") == "0":
        return fn
    try:
        compiler = shutil.which(os.environ.get("CC", "cc"))
        folder = cache_dir()
        if compiler is None or folder is None:
            return fn
        gen = ca.CodeGenerator(f"{fn.name()}.c")
        gen.add(fn)
        source = gen.dump()
        key = hashlib.sha256(
            "\n".join([source, *FLAGS, ca.__version__, compiler, platform.machine()]).encode()
        ).hexdigest()[:16]
        target = folder / f"{fn.name()}-{key}.so"
        for attempt in range(2):
            if not target.exists():
                log.info("compiling %s into %s", fn.name(), target)
                _build(source, target, compiler)
            try:
                return ca.external(fn.name(), str(target))
            except RuntimeError:
                if attempt:
                    raise
                target.unlink(missing_ok=True)  # it does not load: build it afresh
    except Exception as exc:  # whatever fails, the function itself still works
        log.warning("%s runs in CasADi's virtual machine: %s", fn.name(), exc)
    return fn
