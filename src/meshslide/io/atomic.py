"""Atomic file writing: a file is written whole or not at all, and nothing is left behind.

Every writer in meshslide writes to a temporary file in the target's own folder (so
the final rename never crosses a file system), flushes it to disk, and then moves it
over the target with :func:`os.replace`, which is atomic on POSIX and Windows.  If
anything fails on the way (an exception, Ctrl+C, or SIGTERM, which the command line
turns into an exception), the temporary file is removed and an existing target is left
exactly as it was.

The temporary file is named for its target and for the process that writes it,
``.<target name>.<pid>.<token>.tmp<suffix>``: a process killed outright (SIGKILL, a
power cut) cannot remove its own, so the next write of the same target removes every
such file whose process is gone (a live writer's is left alone).

:func:`committed_together` makes several outputs of one command one commit: inside it,
each file is written whole to its temporary name, and all are renamed over their
targets only when the block ends without an error; otherwise none is.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
import secrets
from typing import BinaryIO, Iterator

from ..errors import FormatError

__all__ = ["atomic_path", "atomic_write", "committed_together", "remove_stale", "temp_pattern", "replaced"]

# The pending renames of the innermost committed_together() block, or None outside one.
_GROUP: contextvars.ContextVar[list | None] = contextvars.ContextVar("meshslide_atomic_group", default=None)


_REPLACED = [0]


def replaced() -> int:
    """How many targets this process has replaced so far (a command line tells by it
    whether an interrupted command had written anything)."""
    return _REPLACED[0]


def _replace(tmp: str, dest: str) -> None:
    os.replace(tmp, dest)
    _REPLACED[0] += 1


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


def temp_pattern(base: str) -> re.Pattern:
    """The names of the temporary files of the target named ``base`` (group 1: the writer's pid).

    Anything may follow ``.tmp``: the target's suffix, and the names libraries such as USD
    derive from the temporary file for their own safe writes.
    """
    return re.compile(rf"^\.{re.escape(base)}\.(\d+)\.[0-9a-f]+\.tmp")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # another user's process, or a pid we cannot ask about: leave its file
    return True


def remove_stale(folder: str, base: str) -> list[str]:
    """Remove the temporary files of ``folder/base`` whose writing process is gone; returns their names."""
    pattern = temp_pattern(base)
    gone = []
    try:
        names = os.listdir(folder or ".")
    except OSError:
        return gone
    for name in names:
        m = pattern.match(name)
        if m and not _alive(int(m.group(1))):
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(folder, name))
                gone.append(name)
    return gone


def _finish(tmp: str, dest: str) -> None:
    """Give the finished temporary file the target's permissions and flush it to disk."""
    try:
        mode = os.stat(dest).st_mode & 0o7777
    except OSError:
        mode = 0o666 & ~_umask()  # mkstemp-like files are private (0600); a new file gets the umask's
    os.chmod(tmp, mode)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())


@contextlib.contextmanager
def atomic_path(path) -> Iterator[str]:
    """Yield a temporary path beside ``path``; on a clean exit it replaces ``path``.

    The temporary name ends with the target's suffix, so libraries that pick a
    format from the file name (USD) write the right one.  Inside
    :func:`committed_together`, the rename waits for the end of that block.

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
    if not os.path.isdir(folder):
        raise FormatError(f"cannot write {os.fspath(path)!r}: the folder {folder!r} does not exist")
    remove_stale(folder, base)
    tmp = os.path.join(folder, f".{base}.{os.getpid()}.{secrets.token_hex(4)}.tmp{suffix}")
    group = _GROUP.get()
    # The file is made inside the block that removes it: an interrupt (Ctrl+C, SIGTERM)
    # can arrive between any two statements, the one after its creation too.
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
        yield tmp
        _finish(tmp, dest)
        if group is not None:
            group.append((tmp, dest))
        else:
            _replace(tmp, dest)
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


@contextlib.contextmanager
def committed_together() -> Iterator[None]:
    """Hold back the renames of every atomic write inside the block until it ends cleanly.

    On an error (or an interrupt) inside the block, every file written in it is removed
    and no target changes.  The renames themselves run one after another at the end:
    each is atomic, and all of them follow the last byte written.

    Examples
    --------
    >>> with committed_together():          # doctest: +SKIP
    ...     save("out.obj", mesh)
    ...     save("map.npz", ...)             # fails: out.obj is left as it was
    """
    outer = _GROUP.get()
    group: list = []
    token = _GROUP.set(group)
    renamed = 0
    renaming = False
    # One block from the first write to the last rename: an interrupt between any two
    # statements removes every temporary file not yet renamed.
    try:
        try:
            yield
        finally:
            _GROUP.reset(token)
        if outer is not None:  # nested: the outer block commits
            outer.extend(group)
            return
        renaming = True
        for tmp, dest in group:
            _replace(tmp, dest)
            renamed += 1
    except BaseException as exc:
        for tmp, _ in group[renamed:]:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        if renaming and isinstance(exc, OSError) and renamed < len(group):
            raise FormatError(f"cannot write {group[renamed][1]!r}: {exc.strerror or exc}") from exc
        raise
