"""Opening the files a batch or a run writes into a folder without following links.

A folder the user points ``--out`` at may hold a symbolic link where one of our files belongs
(planted, or left by another tool).  Opening through it would truncate or append to whatever it
points at, so every such file is opened with ``O_NOFOLLOW`` and must be a regular file: a link
or a special file in its place is an ``OSError`` (``ELOOP`` / ``EEXIST``) that the caller turns
into one line.  Nothing is truncated on open; a new file is created only when none is there.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import IO

_MODES = {
    "lock": os.O_WRONLY | os.O_CREAT,  # create or reuse, never truncate
    "append": os.O_WRONLY | os.O_CREAT | os.O_APPEND,
    "new": os.O_WRONLY | os.O_CREAT | os.O_EXCL,  # a fresh file: fails if anything is there
}


def open_own(path: Path, mode: str, binary: bool = False) -> IO:
    """``path`` opened for writing without following a link: ``mode`` "lock" (created if absent,
    never truncated), "append" or "new" (must not exist).  ``OSError`` if a symbolic link or
    anything but a regular file is at ``path``."""
    fd = os.open(path, _MODES[mode] | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(errno.EEXIST, "not a regular file", str(path))
        return os.fdopen(fd, ("a" if mode == "append" else "w") + ("b" if binary else ""))
    except BaseException:
        os.close(fd)
        raise


def describe(exc: OSError, path: Path) -> str:
    """One line for an ``OSError`` from :func:`open_own`: a planted link gets its own words."""
    if exc.errno == errno.ELOOP or Path(path).is_symlink():
        return f"{str(path)!r} is a symbolic link; cosim writes only its own files (remove it)"
    return f"cannot write {str(path)!r} ({exc.strerror or type(exc).__name__})"
