"""Object File Format (OFF), as written by Geomview, CGAL, libigl and most mesh tools.

What is read
------------
An optional ``OFF`` keyword (``COFF``, ``NOFF``, ``CNOFF``, ``STOFF``, ... are
tolerated: whatever follows ``x y z`` on a vertex line, normals, colours or texture
coordinates, is ignored), the counts ``V F [E]`` (on the keyword's line or the next),
``V`` vertex lines and ``F`` face lines ``n i0 ... i(n-1) [colour]``, 0-based.
``#`` starts a comment anywhere; comment lines before the counts give
``meta["header"]``.  Binary OFF and the ``nOFF`` / ``4OFF`` variants are refused with
a :class:`FormatError`.

What is written
---------------
``OFF``, ``meta["header"]`` as ``#`` lines, ``V F 0``, the vertices with every float
written by ``repr`` (bit-exact round trips), and the faces.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import FormatError
from ..mesh import Mesh
from ._common import as_path, build_mesh, decode, header_lines, read_bytes
from ._scan import count_line_tokens, floats_at, ints_at, spans
from .atomic import atomic_write
from .registry import Format

__all__ = ["read_off", "parse_off", "write_off"]

_KEYWORD = re.compile(rb"(ST)?C?N?(4)?(n)?OFF")
_CHUNK = 200_000


def read_off(path) -> Mesh:
    """Read an OFF file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Mesh

    Raises
    ------
    FormatError
        The file cannot be read, or a line is malformed or missing (the message names
        the line and what was expected).
    MeshError
        The faces do not make a valid mesh (an index out of range, ...).
    """
    path = as_path(path)
    return parse_off(read_bytes(path), name=path)


def parse_off(data: bytes, *, name: str = "<off>") -> Mesh:
    """Parse the bytes of an OFF file; ``name`` is used in error messages.  See :func:`read_off`."""
    nul = data.find(b"\0")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise FormatError(f"{name}, line {line}: NUL byte at byte offset {nul}; binary OFF is not supported")
    if b"\n" not in data and b"\r" in data:
        data = data.replace(b"\r", b"\n")
    arr = np.frombuffer(data, dtype=np.uint8)
    nl = np.flatnonzero(arr == 10)
    line_start = np.concatenate(([0], nl + 1))
    line_end = np.concatenate((nl, [arr.size]))
    buf = arr
    hashes = np.flatnonzero(arr == ord("#"))
    if hashes.size:  # comments run from '#' to the end of the line
        buf = arr.copy()
        hash_line = np.searchsorted(line_start, hashes, side="right") - 1
        lines_with, first = np.unique(hash_line, return_index=True)
        for li, h in zip(lines_with.tolist(), hashes[first].tolist()):
            buf[h : line_end[li]] = 32
    n_lines = line_start.size
    per_line = np.zeros(n_lines, dtype=np.int64)
    count_line_tokens(buf, per_line)
    start, length, line = spans(buf, n_lines)
    if start.size == 0:
        raise FormatError(f"{name}: empty file; expected an OFF header and counts")

    def text(t: int) -> str:
        return buf[start[t] : start[t] + length[t]].tobytes().decode("latin-1")

    t = 0
    m = _KEYWORD.fullmatch(buf[start[0] : start[0] + length[0]].tobytes())
    if m:
        if m.group(2) or m.group(3):
            raise FormatError(f"{name}, line {line[0] + 1}: {text(0)!r} (nOFF/4OFF) is not supported; expected OFF")
        if start.size > 1 and line[1] == line[0] and text(1).upper() == "BINARY":
            raise FormatError(f"{name}, line {line[0] + 1}: binary OFF is not supported")
        t = 1
        if start.size == 1:
            raise FormatError(f"{name}: the file ends after {text(0)!r}; expected the counts 'V F E'")
    counts_line = int(line[t])
    on_line = [u for u in range(t, min(t + 3, start.size)) if line[u] == counts_line]
    found = np.zeros(len(on_line), dtype=np.int64)
    bad = ints_at(buf, start[on_line], length[on_line], found) if on_line else -1
    if len(on_line) < 2 or (bad >= 0 and bad < 2) or found[0] < 0 or found[1] < 0:
        got = " ".join(text(u) for u in on_line)
        raise FormatError(f"{name}, line {counts_line + 1}: expected the counts 'V F [E]' (whole numbers >= 0); got {got!r}")
    nv, nf = int(found[0]), int(found[1])
    header = []
    for i, raw in enumerate(data.split(b"\n", counts_line + 1)[: counts_line + 1]):
        stripped = raw.strip()
        if stripped.startswith(b"#"):
            header.append(decode(raw.lstrip()[1:].rstrip(b"\r")))

    rows = np.flatnonzero(per_line > 0)
    rows = rows[rows > counts_line]
    if nv + nf > rows.size:
        missing = "vertex" if nv > rows.size else "face"
        raise FormatError(
            f"{name}: truncated OFF: line {counts_line + 1} announces {nv} vertices and {nf} faces, but only "
            f"{rows.size} non-blank lines follow (the {missing} lines run out)"
        )
    line_first = np.cumsum(per_line) - per_line  # the first token of each line
    v_rows, f_rows = rows[:nv], rows[nv : nv + nf]

    # ---- vertices: the first three numbers of each line
    short = np.flatnonzero(per_line[v_rows] < 3)
    if short.size:
        r = v_rows[short[0]]
        raise FormatError(f"{name}, line {r + 1}: a vertex line needs x y z; got {int(per_line[r])} values")
    tok = (line_first[v_rows][:, None] + np.arange(3)).ravel()
    values, bad = floats_at(buf, start[tok], length[tok])
    if values is None:
        raise FormatError(f"{name}, line {line[tok[bad]] + 1}: cannot read {text(tok[bad])!r} as a number")
    vertices = values.reshape(nv, 3)

    # ---- faces: n, then n indices, then anything (a colour)
    head = line_first[f_rows]
    sizes = np.zeros(nf, dtype=np.int64)
    bad = ints_at(buf, start[head], length[head], sizes)
    if bad >= 0:
        raise FormatError(f"{name}, line {f_rows[bad] + 1}: expected the vertex count of a face; got {text(head[bad])!r}")
    wrong = np.flatnonzero((sizes < 3) | (sizes > per_line[f_rows] - 1))
    if wrong.size:
        i = wrong[0]
        raise FormatError(
            f"{name}, line {f_rows[i] + 1}: a face line is 'n i0 ... i(n-1)' with n >= 3; "
            f"got n = {int(sizes[i])} and {int(per_line[f_rows[i]]) - 1} numbers after it"
        )
    within = np.arange(int(sizes.sum()), dtype=np.int64) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    tok = np.repeat(head + 1, sizes) + within
    indices = np.zeros(tok.size, dtype=np.int64)
    bad = ints_at(buf, start[tok], length[tok], indices)
    if bad >= 0:
        raise FormatError(f"{name}, line {line[tok[bad]] + 1}: cannot read vertex index {text(tok[bad])!r}")
    meta = {"header": "\n".join(header)} if header else {}
    return build_mesh(name, vertices, sizes, indices, meta=meta)


def write_off(path, mesh: Mesh) -> None:
    """Write ``mesh`` as an OFF file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    mesh : Mesh
        Positions, faces and ``meta["header"]``; other attributes have no place in OFF.

    Raises
    ------
    FormatError
        The file cannot be written (no file is left behind and an existing one is untouched).
    """
    path = as_path(path)
    with atomic_write(path) as f:
        head = ["OFF"] + [f"#{line}" for line in header_lines(mesh.meta.get("header"))]
        head.append(f"{mesh.n_vertices} {mesh.n_faces} 0\n")
        f.write("\n".join(head).encode("utf-8"))
        P = mesh.vertices
        for s in range(0, P.shape[0], _CHUNK):
            rows = P[s : s + _CHUNK]
            f.write((("%r %r %r\n" * rows.shape[0]) % tuple(rows.ravel().tolist())).encode())
        sizes, fo, fv = mesh.face_sizes, mesh.face_offsets, mesh.face_vertices
        templates: dict[int, str] = {}
        for s in range(0, mesh.n_faces, _CHUNK):
            e = min(s + _CHUNK, mesh.n_faces)
            fmt, values = [], []
            ks = sizes[s:e].tolist()
            for k in ks:
                t = templates.get(k)
                if t is None:
                    t = templates[k] = "%d" + " %d" * k + "\n"
                fmt.append(t)
            # interleave each face's size before its indices
            idx = fv[fo[s] : fo[e]]
            out = np.empty(idx.size + len(ks), dtype=np.int64)
            heads = (fo[s:e] - fo[s]) + np.arange(e - s)
            mask = np.ones(out.size, dtype=bool)
            mask[heads] = False
            out[heads] = ks
            out[mask] = idx
            values = out.tolist()
            f.write(("".join(fmt) % tuple(values)).encode())


FORMAT = Format("off", (".off",), read_off, write_off, title="OFF")
