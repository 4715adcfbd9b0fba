"""Writing a file in a folder a user named without ever writing through a link.

A folder given to ``--out`` may hold a symbolic link where one of our files belongs (planted, or
left by another tool).  Writing through it would overwrite whatever it points at.
:func:`write_own` writes the new contents to a hidden temporary file beside the target, created
with ``O_EXCL | O_NOFOLLOW``, and renames it over the target: a link or a special file already
at the target is refused (``OSError``), and a reader never sees half a file.
"""

from __future__ import annotations

import errno
import io
import os
import stat
from pathlib import Path


def write_own(path: Path | str, data: bytes | str) -> None:
    """``data`` (text is UTF-8) as the regular file ``path``, replacing the regular file that
    was there.  ``OSError`` (``ELOOP``) if ``path`` is a symbolic link, (``EEXIST``) if it is
    anything else but a regular file; nothing is written then."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    if st is not None and stat.S_ISLNK(st.st_mode):
        raise OSError(errno.ELOOP, "a symbolic link is in the way", str(path))
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OSError(errno.EEXIST, "not a regular file", str(path))
    body = data.encode() if isinstance(data, str) else bytes(data)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(body)
        os.replace(tmp, path)  # replaces a file, or a link planted since the check: never through
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def save_figure_as(fig, path: Path | str, **savefig_kwargs) -> None:
    """A matplotlib figure written to ``path`` by :func:`write_own` (its format from the
    suffix)."""
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", **savefig_kwargs)
    write_own(path, buf.getvalue())
