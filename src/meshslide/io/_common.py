"""Helpers shared by the format modules: reading bytes, converting numbers, building the mesh.

The text readers (OBJ, OFF, ASCII PLY) work on whole blocks of lines at once: the
compiled scanners of :mod:`._scan` find the tokens, and one numpy cast converts them.
Python loops only ever run over the few irregular lines, or on the error path to
find the line to name.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import FormatError, MeshError
from ..mesh import Mesh

__all__ = [
    "WS",
    "read_bytes",
    "decode",
    "to_numbers",
    "build_mesh",
    "header_lines",
    "as_path",
]

#: The bytes :meth:`bytes.split` treats as whitespace (space, \t, \n, \v, \f, \r).
WS = np.zeros(256, dtype=bool)
WS[[9, 10, 11, 12, 13, 32]] = True


def as_path(path) -> str:
    """``path`` (``str``, ``bytes`` or :class:`os.PathLike`) as a ``str``, or a :class:`FormatError`."""
    try:
        return os.fsdecode(os.fspath(path))
    except TypeError:
        raise FormatError(f"a file path must be a str or os.PathLike; got {type(path).__name__}") from None


def read_bytes(path: str) -> bytes:
    """The whole file, or a :class:`FormatError` saying why it cannot be read."""
    try:
        with open(path, "rb") as f:
            return f.read()
    except FileNotFoundError:
        raise FormatError(f"cannot read {path!r}: no such file") from None
    except IsADirectoryError:
        raise FormatError(f"cannot read {path!r}: it is a directory") from None
    except OSError as exc:
        raise FormatError(f"cannot read {path!r}: {exc.strerror or exc}") from exc


def decode(raw: bytes) -> str:
    """Text of a name or comment: UTF-8, or Latin-1 when it is not valid UTF-8."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def header_lines(header) -> list[str]:
    """``meta["header"]`` (a str of lines, or a list of lines) as a list of single lines."""
    if header is None:
        return []
    if isinstance(header, str):
        parts = [header]
    else:
        parts = [str(h) for h in header]
    out: list[str] = []
    for p in parts:
        out.extend(p.replace("\r\n", "\n").replace("\r", "\n").split("\n"))
    return out


def _converts(tokens: np.ndarray, dtype) -> bool:
    try:
        tokens.astype(dtype)
    except (ValueError, OverflowError):
        return False
    return True


def to_numbers(tokens: np.ndarray, dtype) -> tuple[np.ndarray | None, int]:
    """Convert a bytes array to numbers; on failure find the first bad token.

    Returns
    -------
    values : ndarray or None
        ``None`` when some token is not a number.
    bad : int
        The index of the first token that is not a number (-1 when all are).
    """
    try:
        return tokens.astype(dtype), -1
    except (ValueError, OverflowError):
        pass
    lo, hi = 0, tokens.size  # tokens[:lo] convert, tokens[:hi] do not
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _converts(tokens[:mid], dtype):
            lo = mid
        else:
            hi = mid
    return None, hi - 1


def build_mesh(name: str, vertices, counts, indices, **kw) -> Mesh:
    """``Mesh.from_arrays`` with the file's name put in front of any :class:`MeshError`."""
    try:
        return Mesh.from_arrays(vertices, counts, indices, **kw)
    except MeshError as exc:
        raise MeshError(f"{name}: {exc}") from exc
