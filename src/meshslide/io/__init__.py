"""Reading and writing meshes: OBJ, PLY, OFF and USD, chosen by the file's suffix.

>>> import meshslide as ms                     # doctest: +SKIP
>>> mesh = ms.load("head.obj")                 # doctest: +SKIP
>>> ms.save("head.ply", mesh)                  # doctest: +SKIP
>>> ms.save("head.usda", mesh)                 # doctest: +SKIP

Every writer is atomic: the file is written to a temporary file in the same folder
and moved over the target only once it is complete, so a failed save leaves no file
behind and an existing target untouched.  Readers never modify their input.  Each
format's module docstring says which attributes it reads into ``corner_data``,
``vertex_data``, ``face_data`` and ``meta``, and writes back.
"""

from __future__ import annotations

import numpy as np

from ..errors import FormatError
from ..mesh import Mesh
from ._common import as_path
from .obj import read_obj, write_obj
from .off import read_off, write_off
from .ply import read_ply, write_ply
from .registry import Format, format_for, formats, register_format
from .usd import read_usd, write_usd  # imports pxr only when called

__all__ = [
    "load",
    "save",
    "SUFFIXES",
    "Format",
    "format_for",
    "formats",
    "register_format",
    "read_obj",
    "write_obj",
    "read_ply",
    "write_ply",
    "read_off",
    "write_off",
    "read_usd",
    "write_usd",
    "warmup",
]

#: The built-in suffixes :func:`load` and :func:`save` understand, and the format each means
#: (:mod:`meshslide.io.registry` holds every format, a program's own too).
SUFFIXES = {suffix: f.name for f in formats() for suffix in f.suffixes}


def _takers(option: str, which: str) -> str:
    """The titles of the formats whose reader (``which="read"``) or writer takes ``option``."""
    return "/".join(f.title for f in formats() if option in getattr(f, f"{which}_options")) or "no format's"


def load(path, *, format: str | None = None, prim_path: str | None = None, time: float | None = None) -> Mesh:
    """Read a mesh file.

    Parameters
    ----------
    path : str or os.PathLike
        ``.obj``, ``.ply``, ``.off``, ``.usd``, ``.usda`` or ``.usdc`` (any case).
    format : {"obj", "ply", "off", "usd"}, optional
        Read as this format whatever the suffix.
    prim_path, time : optional
        USD only: the ``Mesh`` prim to read and the time code (see
        :func:`meshslide.io.usd.read_usd`).

    Returns
    -------
    Mesh

    Raises
    ------
    FormatError
        Unknown suffix, missing or unreadable file, malformed or truncated content (the
        message names the file and the line, or the element and byte offset), or USD
        without usd-core.
    MeshError
        The content does not make a valid mesh (an index out of range, a non-manifold
        edge, ...).
    """
    path = as_path(path)
    fmt = format_for(path, format)
    given = {"prim_path": prim_path, "time": time}
    bad = [k for k, v in given.items() if v is not None and k not in fmt.read_options]
    if bad:
        raise FormatError(f"{path}: {' and '.join(bad)} appl{'ies' if len(bad) == 1 else 'y'} to "
                          f"{_takers(bad[0], 'read')} files only")
    return fmt.read(path, **{k: v for k, v in given.items() if v is not None})


def save(path, mesh: Mesh, *, format: str | None = None, ascii: bool | None = None, byte_order: str = "little") -> None:
    """Write a mesh file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        ``.obj``, ``.ply``, ``.off``, ``.usd``, ``.usda`` or ``.usdc`` (any case).
    mesh : Mesh
    format : {"obj", "ply", "off", "usd"}, optional
        Write this format whatever the suffix.
    ascii : bool, optional
        PLY: text instead of binary (default binary).  USD: text in a ``.usd`` file
        (``.usda`` is always text, ``.usdc`` always binary).  OBJ and OFF are text.
    byte_order : {"little", "big"}, default "little"
        Binary PLY only.

    Raises
    ------
    FormatError
        Unknown suffix, a bad option, or the file cannot be written.  Nothing is left
        behind and an existing file is untouched.
    """
    path = as_path(path)
    if not isinstance(mesh, Mesh):
        raise FormatError(f"save needs a meshslide Mesh; got {type(mesh).__name__}")
    fmt = format_for(path, format)
    if ascii is False and not fmt.binary:
        raise FormatError(f"{path}: {fmt.title} is a text format; there is no binary {fmt.title}")
    if byte_order != "little" and "byte_order" not in fmt.write_options:
        raise FormatError(f"{path}: byte_order applies to binary {_takers('byte_order', 'write')} only")
    given = {"ascii": ascii, "byte_order": byte_order}
    fmt.write(path, mesh, **{k: v for k, v in given.items() if k in fmt.write_options})


def warmup() -> None:
    """Compile (or load from numba's cache) the readers' kernels by parsing tiny files.

    The first read of each text format in a fresh install compiles its scanners
    (a few seconds, once); later processes load them from the cache.  Call this at
    start-up to move that cost out of the first ``load``.
    """
    from .obj import parse_obj
    from .off import parse_off
    from .ply import parse_ply

    parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n")
    parse_off(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    head = b"ply\nformat %s 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n"
    head += b"element face 2\nproperty list uchar int vertex_indices\nend_header\n"
    xyz = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 1, 0]]
    parse_ply(head % b"ascii" + b"0 0 0\n1 0 0\n1 1 0\n0 1 0\n-1 1 0\n3 0 1 2\n4 0 2 3 4\n")
    # a triangle and a quad: records of different lengths take the compiled walk
    faces = bytes([3]) + np.array([0, 1, 2], "<i4").tobytes() + bytes([4]) + np.array([0, 2, 3, 4], "<i4").tobytes()
    parse_ply(head % b"binary_little_endian" + np.array(xyz, "<f4").tobytes() + faces)
