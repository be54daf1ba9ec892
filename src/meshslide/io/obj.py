"""Wavefront OBJ: polygons, texture coordinates, groups and materials.

What is read
------------
- ``v x y z [w]``: positions; a ``w`` or vertex colours after ``x y z`` are ignored.
- ``vt u [v [w]]``: texture coordinates; faces that carry ``v/vt`` indices give
  ``corner_data["uv"]`` (C, 2) float64, one row per face corner.  Either every face
  carries them or none does.
- ``vn``: ignored (meshslide computes its own normals); ``v//vn`` and ``v/vt/vn`` faces
  are read.
- ``f``: polygons of any size, in file order, corners in file order.  Indices start at
  1; negative ones count back from the last ``v`` (``vt``) defined before the face.
- ``g`` / ``o``: ``face_data["group"]`` (F,) int32 into ``meta["groups"]`` (names in
  order of first use; -1 = before any group, or a bare ``g``).
- ``usemtl``: ``face_data["material"]`` (F,) int32 into ``meta["materials"]``;
  ``mtllib``: ``meta["mtllib"]`` (str).
- Comment lines at the head of the file (a licence notice, say): ``meta["header"]``,
  a str of lines without their leading ``#``.  Other comments are dropped.
- ``\\`` at the end of a line continues it on the next.  ``s``, ``l``, ``p`` and the
  free-form statements are ignored.

What is written
---------------
``meta["header"]`` as ``#`` lines, ``mtllib``, ``v`` with every float written by
``repr`` (the shortest string that reads back to the same float64, so a round trip is
bit-exact), ``vt`` (one per distinct uv, in order of first use), then the faces with
``g`` / ``usemtl`` lines wherever the group or material changes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import FormatError, MeshError
from ..mesh import Mesh
from ._common import WS, as_path, build_mesh, decode, header_lines, read_bytes
from ._scan import FACE_ERRORS, copy_lines, count_line_tokens, first_tokens, floats_at, parse_face_tokens
from .atomic import atomic_write
from .registry import Format

__all__ = ["read_obj", "parse_obj", "write_obj", "format_obj"]

_V, _VT, _VN, _F, _COMMENT, _BLANK, _OTHER = range(7)
_CONTINUATION = re.compile(rb"\\[ \t\r]*\n")
_WS_NOT_NL = WS.copy()
_WS_NOT_NL[10] = False
_CHUNK = 200_000  # rows formatted at a time by the writer


def read_obj(path) -> Mesh:
    """Read a Wavefront OBJ file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Mesh
        With ``corner_data["uv"]``, ``face_data["group"]``, ``face_data["material"]``
        and ``meta`` entries as the file provides (see the module docstring).

    Raises
    ------
    FormatError
        The file cannot be read, or a line is malformed: the message names the file,
        the line number and what was expected.
    MeshError
        A face index is out of range, or the faces do not make a valid mesh.
    """
    path = as_path(path)
    return parse_obj(read_bytes(path), name=path)


def _join_continuations(data: bytes) -> tuple[bytes, np.ndarray]:
    """Join ``\\``-continued lines; return the new text and each line's first physical line number."""
    out: list[bytes] = []
    numbers: list[int] = []
    pending: bytes | None = None
    first = 0
    for i, line in enumerate(data.split(b"\n")):
        stripped = line.rstrip(b" \t\r")
        if stripped.endswith(b"\\"):
            if pending is None:
                pending, first = b"", i
            pending += stripped[:-1] + b" "
            continue
        if pending is not None:
            out.append(pending + line)
            numbers.append(first + 1)
            pending = None
        else:
            out.append(line)
            numbers.append(i + 1)
    if pending is not None:
        out.append(pending)
        numbers.append(first + 1)
    return b"\n".join(out), np.asarray(numbers, dtype=np.int64)


def parse_obj(data: bytes, *, name: str = "<obj>") -> Mesh:
    """Parse the bytes of an OBJ file; ``name`` is used in error messages.  See :func:`read_obj`."""
    lines = _classify(data, name)
    meta: dict = {}
    head = _header(lines)
    if head:
        meta["header"] = "\n".join(head)
    buf = _without_trailing_comments(lines)
    v_lines, vblock = _block(buf, lines, _V, 1)
    vertices = _rows(vblock, v_lines, 3, 3, "a 'v' line needs x y z", name, lines.line_of)
    vt_lines, vtblock = _block(buf, lines, _VT, 2)
    uvs = _rows(vtblock, vt_lines, 1, 2, "a 'vt' line needs u [v]", name, lines.line_of)
    f_lines, fblock = _block(buf, lines, _F, 1)
    counts, offsets, v_raw, vt_raw = _faces(fblock, f_lines, name, lines.line_of)

    def corner_line(c) -> int:
        return lines.line_of(f_lines[np.searchsorted(offsets, c, side="right") - 1])

    v_idx = _resolve(v_raw, v_lines, f_lines, counts, vertices.shape[0], "vertex", name, corner_line)
    corner_data = {}
    if vt_raw is not None:
        vt_idx = _resolve(vt_raw, vt_lines, f_lines, counts, uvs.shape[0], "texture", name, corner_line)
        corner_data["uv"] = uvs[vt_idx]
    face_data = _statements(buf, lines, f_lines, meta)
    return build_mesh(name, vertices, counts, v_idx, corner_data=corner_data, face_data=face_data, meta=meta)


@dataclass
class _Lines:
    """The logical lines of an OBJ file: bounds, kinds and physical line numbers."""

    data: bytes
    arr: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    kind: np.ndarray
    lineno: np.ndarray | None  # the physical line of each logical one, where continuations joined lines

    def line_of(self, i) -> int:
        """The 1-based physical line number of logical line ``i``."""
        return int(self.lineno[i]) if self.lineno is not None else int(i) + 1


def _char(arr: np.ndarray, starts: np.ndarray, ends: np.ndarray, k: int) -> np.ndarray:
    """Byte ``k`` of every line, or a newline past its end."""
    at = starts + k
    inside = at < ends
    return np.where(inside, arr[np.minimum(at, max(arr.size - 1, 0))] if arr.size else 10, 10)


def _classify(data: bytes, name: str) -> _Lines:
    """Split ``data`` into lines and tell each line's statement by its first bytes."""
    nul = data.find(b"\0")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise FormatError(f"{name}, line {line}: NUL byte at byte offset {nul}; an OBJ file is text")
    if b"\n" not in data and b"\r" in data:  # classic Mac line ends
        data = data.replace(b"\r", b"\n")
    lineno = None
    if _CONTINUATION.search(data):
        data, lineno = _join_continuations(data)
    arr = np.frombuffer(data, dtype=np.uint8)
    starts, ends = _line_bounds(arr)
    c0, c1 = _char(arr, starts, ends, 0), _char(arr, starts, ends, 1)
    blank = (c0 == 10) | ((c0 == 13) & (c1 == 10))
    if np.any(_WS_NOT_NL[c0] & ~blank):  # indented lines: strip them (lines keep their numbers)
        data = b"\n".join(line.lstrip() for line in data.split(b"\n"))
        arr = np.frombuffer(data, dtype=np.uint8)
        starts, ends = _line_bounds(arr)
        c0, c1 = _char(arr, starts, ends, 0), _char(arr, starts, ends, 1)
        blank = c0 == 10
    c2 = _char(arr, starts, ends, 2)
    kind = np.full(starts.size, _OTHER, dtype=np.uint8)
    is_v = c0 == ord("v")
    kind[is_v & WS[c1]] = _V
    kind[is_v & (c1 == ord("t")) & WS[c2]] = _VT
    kind[is_v & (c1 == ord("n")) & WS[c2]] = _VN
    kind[(c0 == ord("f")) & WS[c1]] = _F
    kind[c0 == ord("#")] = _COMMENT
    kind[blank] = _BLANK
    return _Lines(data, arr, starts, ends, kind, lineno)


def _header(lines: _Lines) -> list[str]:
    """The comment lines before the first statement (``meta["header"]``), without their ``#``."""
    kind, starts, ends = lines.kind, lines.starts, lines.ends
    statements = np.flatnonzero((kind != _COMMENT) & (kind != _BLANK))
    head_end = int(statements[0]) if statements.size else starts.size
    return [decode(lines.data[starts[i] + 1 : ends[i]].rstrip(b"\r")) for i in range(head_end) if kind[i] == _COMMENT]


def _without_trailing_comments(lines: _Lines) -> np.ndarray:
    """The file's bytes with the comments after a statement ("f 1 2 3 # a triangle") blanked
    out (the input's own array when there are none)."""
    arr, buf = lines.arr, lines.arr
    hashes = np.flatnonzero(arr == ord("#"))
    if hashes.size:
        hash_line = np.searchsorted(lines.starts, hashes, side="right") - 1
        keep = lines.kind[hash_line] != _COMMENT
        if keep.any():
            buf = arr.copy()
            lines_with, first_hash = np.unique(hash_line[keep], return_index=True)
            for li, h in zip(lines_with.tolist(), hashes[keep][first_hash].tolist()):
                buf[h : lines.ends[li]] = 32
    return buf


def _block(buf: np.ndarray, lines: _Lines, k: int, keyword: int) -> tuple[np.ndarray, np.ndarray]:
    """The lines of kind ``k`` without their keyword, each ended by a newline, as one array."""
    ids = np.flatnonzero(lines.kind == k)
    s = lines.starts[ids] + keyword
    e = np.maximum(lines.ends[ids], s)
    offsets = np.zeros(ids.size + 1, dtype=np.int64)
    np.cumsum(e - s + 1, out=offsets[1:])
    out = np.empty(int(offsets[-1]), dtype=np.uint8)
    copy_lines(buf, s, e, offsets, out)
    return ids, out


def _faces(fblock: np.ndarray, f_lines: np.ndarray, name: str, line_of):
    """The face block read in one pass of a compiled scanner: (counts, offsets, v, vt or None),
    the indices still as the file wrote them (1-based or negative)."""
    counts = np.zeros(f_lines.size, dtype=np.int64)
    count_line_tokens(fblock, counts)
    small = np.flatnonzero(counts < 3)
    if small.size:
        i = small[0]
        raise FormatError(f"{name}, line {line_of(f_lines[i])}: a face needs 3 or more vertices; got {int(counts[i])}")
    offsets = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    n_corners = int(offsets[-1])
    v_raw = np.empty(n_corners, dtype=np.int64)
    vt_raw = np.empty(n_corners, dtype=np.int64)
    has_vt = np.empty(n_corners, dtype=np.bool_)
    error = np.zeros(3, dtype=np.int64)
    parse_face_tokens(fblock, v_raw, vt_raw, has_vt, error)
    if error[0]:
        at = int(error[1])
        end = at
        while end < fblock.size and not WS[fblock[end]]:
            end += 1
        tok = fblock[at:end].tobytes().decode("latin-1")
        line = line_of(f_lines[np.searchsorted(offsets, int(error[2]), side="right") - 1])
        raise FormatError(
            f"{name}, line {line}: cannot read face vertex {tok!r}: {FACE_ERRORS[int(error[0])]} "
            "(expected v, v/vt, v/vt/vn or v//vn with whole-number indices)"
        )
    if has_vt.any() and not has_vt.all():
        _mixed_vt(has_vt, offsets, f_lines, name, line_of)
    return counts, offsets, v_raw, (vt_raw if has_vt.any() else None)


def _statements(buf: np.ndarray, lines: _Lines, f_lines: np.ndarray, meta: dict) -> dict:
    """The few other statements: groups and materials as ``face_data`` (returned), their
    names and ``mtllib`` into ``meta``."""
    face_data = {}
    groups = {"g": [], "o": []}
    group_at: list[tuple[int, int]] = []
    mat_at: list[tuple[int, int]] = []
    group_names: dict[str, int] = {}
    mat_names: dict[str, int] = {}
    mtllib: list[str] = []
    for li in np.flatnonzero(lines.kind == _OTHER).tolist():
        text = buf[lines.starts[li] : lines.ends[li]].tobytes().strip()
        if not text:
            continue
        parts = text.split(None, 1)
        key = parts[0]
        arg = decode(parts[1].strip()) if len(parts) > 1 else ""
        if key in (b"g", b"o"):
            groups[key.decode()].append(li)
            gid = -1 if not arg else group_names.setdefault(arg, len(group_names))
            group_at.append((li, gid))
        elif key == b"usemtl":
            mid = -1 if not arg else mat_names.setdefault(arg, len(mat_names))
            mat_at.append((li, mid))
        elif key == b"mtllib":
            if arg:
                mtllib.append(arg)
        # s, l, p, vp, cstype, ... and unknown statements are ignored
    if group_at:
        face_data["group"] = _assign(group_at, f_lines)
        meta["groups"] = list(group_names)
        if groups["o"] and not groups["g"]:
            meta["group_keyword"] = "o"
    if mat_at:
        face_data["material"] = _assign(mat_at, f_lines)
        meta["materials"] = list(mat_names)
    if mtllib:
        meta["mtllib"] = " ".join(mtllib)
    return face_data


def _line_bounds(arr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nl = np.flatnonzero(arr == 10)
    starts = np.concatenate(([0], nl + 1))
    ends = np.concatenate((nl, [arr.size]))
    return starts, ends


def _rows(block, lines, need, take, what, name, line_of) -> np.ndarray:
    """The first ``take`` numbers of each line of ``block`` (missing ones after ``need`` are 0), float64 rows."""
    n = lines.size
    counts = np.zeros(n, dtype=np.int64)
    count_line_tokens(block, counts)
    short = np.flatnonzero(counts < need)
    if short.size:
        i = short[0]
        raise FormatError(f"{name}, line {line_of(lines[i])}: {what}; got {int(counts[i])} values")
    start = np.zeros(n * take, dtype=np.int64)
    length = np.zeros(n * take, dtype=np.int64)
    first_tokens(block, take, start, length)
    values, bad = floats_at(block, start, length)
    if values is None:
        text = block[start[bad] : start[bad] + length[bad]].tobytes().decode("latin-1")
        raise FormatError(f"{name}, line {line_of(lines[bad // take])}: cannot read {text!r} as a number")
    return values.reshape(n, take)


def _mixed_vt(has_vt, offsets, f_lines, name, line_of):
    per_face = np.add.reduceat(has_vt.astype(np.int64), offsets[:-1])
    sizes = np.diff(offsets)
    partial = np.flatnonzero((per_face > 0) & (per_face < sizes))
    full = per_face == sizes
    flip = np.flatnonzero(full != full[0])
    if partial.size and (not flip.size or partial[0] <= flip[0]):
        f = partial[0]
        raise FormatError(
            f"{name}, line {line_of(f_lines[f])}: the face has texture indices (v/vt) on {int(per_face[f])} "
            f"of its {int(sizes[f])} corners; every corner of every face needs one, or none does"
        )
    f = flip[0]
    has, lacks = ("has", "lacks") if full[f] else ("lacks", "has")
    raise FormatError(
        f"{name}, line {line_of(f_lines[f])}: the face {has} texture indices (v/vt) but the face on "
        f"line {line_of(f_lines[0])} {lacks} them; either every face carries vt indices or none does"
    )


def _resolve(raw, def_lines, f_lines, counts, n_defined, what, name, corner_line) -> np.ndarray:
    """1-based and negative (relative) OBJ indices to 0-based ones, checked against the file."""
    zero = np.flatnonzero(raw == 0)
    if zero.size:
        raise FormatError(
            f"{name}, line {corner_line(zero[0])}: {what} index 0; OBJ indices start at 1 "
            "(negative ones count back from the last one defined)"
        )
    idx = raw - 1
    neg = raw < 0
    if neg.any():
        before = np.repeat(np.searchsorted(def_lines, f_lines), counts)  # defined before each corner's line
        idx[neg] = before[neg] + raw[neg]
    bad = np.flatnonzero((idx < 0) | (idx >= n_defined))
    if bad.size:
        c = bad[0]
        kw = "v" if what == "vertex" else "vt"
        raise MeshError(
            f"{name}, line {corner_line(c)}: {what} index {int(raw[c])} is out of range; "
            f"the file has {n_defined} '{kw}' lines ({bad.size} bad indices in all)"
        )
    return idx


def _assign(statements: list[tuple[int, int]], f_lines: np.ndarray) -> np.ndarray:
    at = np.asarray([s[0] for s in statements], dtype=np.int64)
    ids = np.asarray([s[1] for s in statements] + [-1], dtype=np.int32)
    k = np.searchsorted(at, f_lines, side="right") - 1  # the last statement before each face
    return ids[k]  # k == -1 picks the trailing -1


# ====================================================================== writing
def write_obj(path, mesh: Mesh) -> None:
    """Write ``mesh`` as a Wavefront OBJ file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    mesh : Mesh
        ``corner_data["uv"]`` (C, 2) (or else ``vertex_data["uv"]`` (V, 2)) is written
        as ``vt``; ``face_data["group"]`` / ``["material"]`` with ``meta["groups"]`` /
        ``["materials"]`` as ``g`` / ``usemtl``; ``meta["mtllib"]`` and
        ``meta["header"]`` as they were read.

    Raises
    ------
    FormatError
        The file cannot be written; no file is left behind and an existing one is untouched.
    """
    path = as_path(path)
    with atomic_write(path) as f:
        for chunk in format_obj(mesh):
            f.write(chunk)


def _names(mesh: Mesh, data_key: str, meta_key: str) -> tuple[np.ndarray | None, list[str]]:
    ids = mesh.face_data.get(data_key)
    if ids is None:
        return None, []
    ids = np.asarray(ids).astype(np.int64).ravel()
    names = [str(n) for n in mesh.meta.get(meta_key, [])]
    top = int(ids.max(initial=-1))
    names += [f"{data_key}{i}" for i in range(len(names), top + 1)]
    return ids, names


def _statement(word: str, name: str) -> str:
    name = " ".join(name.split())  # no line breaks inside a statement
    return (f"{word} {name}" if name else word).replace("%", "%%") + "\n"


def format_obj(mesh: Mesh):
    """Yield the OBJ text of ``mesh`` as ``bytes`` chunks (see :func:`write_obj`)."""
    out = [f"#{line}\n" for line in header_lines(mesh.meta.get("header"))]
    if mesh.meta.get("mtllib"):
        out.append(f"mtllib {' '.join(str(mesh.meta['mtllib']).split())}\n")
    yield "".join(out).encode("utf-8")

    P = mesh.vertices
    for s in range(0, P.shape[0], _CHUNK):
        rows = P[s : s + _CHUNK]
        yield (("v %r %r %r\n" * rows.shape[0]) % tuple(rows.ravel().tolist())).encode()

    fv = mesh.face_vertices
    vt = None
    if "uv" in mesh.corner_data and np.ndim(mesh.corner_data["uv"]) == 2:
        uv = np.ascontiguousarray(mesh.corner_data["uv"][:, :2], dtype=np.float64)
        keys = uv.view(np.dtype((np.void, 16))).ravel()  # bitwise: -0.0 and 0.0 stay apart
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        vt, table = rank[inverse.ravel()], uv[first[order]]
    elif "uv" in mesh.vertex_data and np.ndim(mesh.vertex_data["uv"]) == 2:
        table = np.asarray(mesh.vertex_data["uv"][:, :2], dtype=np.float64)
        vt = fv
    if vt is not None:
        for s in range(0, table.shape[0], _CHUNK):
            rows = table[s : s + _CHUNK]
            yield (("vt %r %r\n" * rows.shape[0]) % tuple(rows.ravel().tolist())).encode()

    groups, group_names = _names(mesh, "group", "groups")
    mats, mat_names = _names(mesh, "material", "materials")
    group_word = "o" if mesh.meta.get("group_keyword") == "o" else "g"
    sizes = mesh.face_sizes
    fo = mesh.face_offsets
    templates: dict[int, str] = {}
    corner = "%d/%d" if vt is not None else "%d"
    prev_g = prev_m = -1
    for s in range(0, mesh.n_faces, _CHUNK):
        e = min(s + _CHUNK, mesh.n_faces)
        fmt = []
        for f, k in enumerate(sizes[s:e].tolist(), start=s):
            t = templates.get(k)
            if t is None:
                t = templates[k] = "f " + " ".join([corner] * k) + "\n"
            head = ""
            if groups is not None and groups[f] != prev_g:
                prev_g = int(groups[f])
                head += _statement(group_word, group_names[prev_g] if prev_g >= 0 else "")
            if mats is not None and mats[f] != prev_m:
                prev_m = int(mats[f])
                head += _statement("usemtl", mat_names[prev_m] if prev_m >= 0 else "")
            fmt.append(head + t if head else t)
        idx = fv[fo[s] : fo[e]] + 1
        if vt is not None:
            idx = np.stack([idx, vt[fo[s] : fo[e]] + 1], axis=1)
        yield ("".join(fmt) % tuple(idx.ravel().tolist())).encode("utf-8")


FORMAT = Format("obj", (".obj",), read_obj, write_obj, title="OBJ")
