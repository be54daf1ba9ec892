"""Atomic file writing: a file is written whole or not at all.

Every writer in :mod:`meshslide.io` writes to a temporary file in the target's own
folder (so the final rename never crosses a file system), flushes it to disk, and
then moves it over the target with :func:`os.replace`, which is atomic on POSIX and
Windows.  If anything fails on the way, the temporary file is removed and an
existing target is left exactly as it was.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from typing import BinaryIO, Iterator

from ..errors import FormatError

__all__ = ["atomic_path", "atomic_write"]


def _umask() -> int:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # not thread-safe, hence only the fallback
    os.umask(mask)
    return mask


def _destination(path: str) -> str:
    # Saving through a symlink updates the file it points at, not the link.
    return os.path.realpath(path) if os.path.islink(path) else path


@contextlib.contextmanager
def atomic_path(path) -> Iterator[str]:
    """Yield a temporary path beside ``path``; on a clean exit it replaces ``path``.

    The temporary name ends with the target's suffix, so libraries that pick a
    format from the file name (USD) write the right one.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.

    Raises
    ------
    FormatError
        The folder does not exist or cannot be written.
    """
    dest = _destination(os.fspath(path))
    folder = os.path.dirname(os.path.abspath(dest))
    base = os.path.basename(dest)
    suffix = os.path.splitext(base)[1]
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".tmp{suffix}", dir=folder)
    except OSError as exc:
        raise FormatError(f"cannot write {os.fspath(path)!r}: {exc.strerror or exc}") from exc
    os.close(fd)
    try:
        yield tmp
        try:
            mode = os.stat(dest).st_mode & 0o7777
        except OSError:
            mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, dest)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise FormatError(f"cannot write {os.fspath(path)!r}: {exc.strerror or exc}") from exc
        raise


@contextlib.contextmanager
def atomic_write(path) -> Iterator[BinaryIO]:
    """Yield a binary file object; on a clean exit its content replaces ``path``.

    Examples
    --------
    >>> with atomic_write("out.obj") as f:   # doctest: +SKIP
    ...     f.write(b"v 0 0 0\\n")
    """
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            yield f
