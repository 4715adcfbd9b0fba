"""What every command line of the project shares: bad input is one line on stderr, exit 2."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

EXIT_USAGE = 2


class OneLineParser(argparse.ArgumentParser):
    """argparse whose own usage errors are one line ``PROG: error: ...`` and exit status 2."""

    def error(self, message: str) -> None:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def report_usage_error(prog: str, exc: BaseException) -> int:
    """Print the first line of ``exc`` as ``PROG: error: ...`` to stderr; returns exit status 2."""
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    print(f"{prog}: error: {msg}", file=sys.stderr)
    return EXIT_USAGE


def check_writable(out: Path) -> None:
    """``ValueError`` naming the obstacle unless this user can create or fill the folder
    ``out`` (and write beside it, where outputs are staged): the nearest existing folder up
    from its parent must be a writable folder, and so must ``out`` if it exists."""
    out = Path(out).absolute()
    probe = out.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"--out {str(out)!r}: {str(probe)!r} is a file, not a folder")
    for folder in (probe, out) if out.is_dir() else (probe,):
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ValueError(f"--out {str(out)!r}: no permission to write in {str(folder)!r}")


def json_safe(obj):
    """``obj`` with numpy scalars as Python numbers and NaN / inf as None (strict JSON)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
