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
from ._atomic import atomic_write
from ._common import as_path, build_mesh, decode, header_lines, read_bytes, to_numbers, tokenize_block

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
    raw_lines = data.split(b"\n")
    comments: list[tuple[int, str]] = []  # whole-line comments: (line number, text)
    # The content of each line without its comment, and its 1-based number, for the non-blank ones.
    content: list[bytes] = []
    numbers: list[int] = []
    has_hash = b"#" in data
    for i, line in enumerate(raw_lines, start=1):
        if has_hash:
            h = line.find(b"#")
            if h >= 0:
                if len(content) < 2 and not line[:h].strip():
                    comments.append((i, decode(line[h + 1 :].rstrip(b"\r"))))
                line = line[:h]
        if line.strip():
            content.append(line)
            numbers.append(i)
    if not content:
        raise FormatError(f"{name}: empty file; expected an OFF header and counts")

    pos = 0
    first = content[0].split()
    m = _KEYWORD.fullmatch(first[0])
    if m:
        if m.group(2) or m.group(3):
            raise FormatError(f"{name}, line {numbers[0]}: {first[0].decode('latin-1')!r} (nOFF/4OFF) is not supported; expected OFF")
        if len(first) > 1 and first[1].upper() == b"BINARY":
            raise FormatError(f"{name}, line {numbers[0]}: binary OFF is not supported")
        first = first[1:]
        if not first:
            pos = 1
            if len(content) < 2:
                raise FormatError(f"{name}: the file ends after {content[0].strip().decode('latin-1')!r}; expected the counts 'V F E'")
            first = content[1].split()
    counts_line = numbers[pos]
    header = [text for i, text in comments if i < counts_line]
    try:
        if len(first) < 2:
            raise ValueError
        nv, nf = int(first[0]), int(first[1])
        if nv < 0 or nf < 0:
            raise ValueError
    except ValueError:
        text = b" ".join(first).decode("latin-1")
        raise FormatError(f"{name}, line {counts_line}: expected the counts 'V F [E]' (whole numbers >= 0); got {text!r}") from None
    pos += 1
    avail = len(content) - pos
    if nv + nf > avail:
        missing = "vertex" if nv > avail else "face"
        raise FormatError(
            f"{name}: truncated OFF: line {counts_line} announces {nv} vertices and {nf} faces, but only {avail} "
            f"non-blank lines follow (the {missing} lines run out)"
        )
    v_rows = content[pos : pos + nv]
    f_rows = content[pos + nv : pos + nv + nf]
    v_num = numbers[pos : pos + nv]
    f_num = numbers[pos + nv : pos + nv + nf]

    # ---- vertices: the first three numbers of each line
    tokens, counts = tokenize_block(b"\n".join(v_rows), nv)
    short = np.flatnonzero(counts < 3)
    if short.size:
        i = short[0]
        raise FormatError(f"{name}, line {v_num[i]}: a vertex line needs x y z; got {int(counts[i])} values")
    first_tok = np.cumsum(counts) - counts
    picked = tokens[(first_tok[:, None] + np.arange(3)).ravel()]
    values, bad = to_numbers(picked, np.float64)
    if values is None:
        raise FormatError(f"{name}, line {v_num[bad // 3]}: cannot read {picked[bad].decode('latin-1')!r} as a number")
    vertices = values.reshape(nv, 3)

    # ---- faces: n, then n indices, then anything (a colour)
    tokens, counts = tokenize_block(b"\n".join(f_rows), nf)
    first_tok = np.cumsum(counts) - counts
    sizes, bad = to_numbers(tokens[first_tok], np.int64) if nf else (np.zeros(0, np.int64), -1)
    if sizes is None:
        raise FormatError(f"{name}, line {f_num[bad]}: expected the vertex count of a face; got {tokens[first_tok[bad]].decode('latin-1')!r}")
    wrong = np.flatnonzero((sizes < 3) | (sizes > counts - 1))
    if wrong.size:
        i = wrong[0]
        raise FormatError(
            f"{name}, line {f_num[i]}: a face line is 'n i0 ... i(n-1)' with n >= 3; "
            f"got n = {int(sizes[i])} and {int(counts[i]) - 1} numbers after it"
        )
    within = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    idx_tok = tokens[np.repeat(first_tok + 1, sizes) + within]
    indices, bad = to_numbers(idx_tok, np.int64)
    if indices is None:
        f = int(np.searchsorted(np.cumsum(sizes), bad, side="right"))
        raise FormatError(f"{name}, line {f_num[f]}: cannot read vertex index {idx_tok[bad].decode('latin-1')!r}")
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
