"""What produced a result: this package's version and git commit, SUMO's and torch's versions."""

from __future__ import annotations

import functools
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGE = "lanechange-nnmpc"


def _dist_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _git_commit() -> str | None:
    """The commit of the checkout this package runs from (``-dirty`` with local changes), or
    None when it is not a git checkout (an installed wheel) or git is missing."""
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "describe", "--always", "--dirty", "--abbrev=12"],
            capture_output=True, text=True, timeout=5, check=True,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


@functools.cache
def versions() -> dict[str, str | None]:
    """``package``, ``git_commit``, ``sumo``, ``torch`` (None where unknown); computed once per
    process."""
    return {
        "package": _dist_version(PACKAGE),
        "git_commit": _git_commit(),
        "sumo": _dist_version("eclipse-sumo"),
        "torch": _dist_version("torch"),
    }
