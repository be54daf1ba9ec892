"""Stanford PLY, ASCII and binary (little and big endian).

What is read
------------
- ``vertex``: ``x y z`` of any numeric type (float64 positions); ``u v`` / ``s t`` /
  ``texture_u texture_v`` / ``texture_s texture_t`` give ``vertex_data["uv"]`` (V, 2)
  float64; ``red green blue [alpha]`` give ``vertex_data["color"]`` (V, 3 or 4) in
  their own type; ``nx ny nz`` are dropped (meshslide computes normals); any other
  scalar property ``p`` gives ``vertex_data[p]`` (V,).
- ``face``: the ``vertex_indices`` (or ``vertex_index``) list, with any count and index
  types; a ``texcoord`` list of ``2 n`` numbers per face (MeshLab's per-corner uvs)
  gives ``corner_data["uv"]`` (C, 2); other scalar properties ``p`` give
  ``face_data[p]`` (F,); other lists are dropped.
- every other element is skipped, lists and all; ``comment`` lines give
  ``meta["header"]`` (one line each).

What is written
---------------
Binary little endian by default (``ascii=True`` for text, ``byte_order="big"`` for
big endian): ``x y z`` as ``double`` (bit-exact), ``vertex_data["uv"]`` as ``double u v``,
``vertex_data["color"]`` in its type, other 1-D numeric ``vertex_data`` / ``face_data``
as scalar properties, ``vertex_indices`` as ``list uchar int`` (``uint`` counts for
faces over 255 corners), ``corner_data["uv"]`` as ``list uchar double texcoord``, and
``meta["header"]`` as comments.  ASCII floats are written by ``repr``, so they too
read back bit-exact.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from .._jit import kernel
from ..errors import FormatError
from ..mesh import Mesh
from ._common import WS, as_path, build_mesh, decode, header_lines, read_bytes
from ._scan import floats_at, spans, walk_tokens
from .atomic import atomic_write
from .registry import Format

__all__ = ["read_ply", "parse_ply", "write_ply"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
    "int64": "i8", "uint64": "u8",
}  # fmt: skip
_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int", "u4": "uint", "f4": "float", "f8": "double"}
_UV_NAMES = [("u", "v"), ("s", "t"), ("texture_u", "texture_v"), ("texture_s", "texture_t")]
_COLOR = ("red", "green", "blue", "alpha")
_END_HEADER = re.compile(rb"(?:^|\n)end_header[ \t]*\r?\n|(?:^|\n)end_header[ \t]*\r?$")


@dataclass
class _Prop:
    name: str
    dtype: np.dtype  # the value type (list items for a list)
    count_dtype: np.dtype | None = None  # set for a list property

    @property
    def is_list(self) -> bool:
        return self.count_dtype is not None


@dataclass
class _Element:
    name: str
    count: int
    line: int
    props: list[_Prop] = field(default_factory=list)


# ====================================================================== reading
def read_ply(path) -> Mesh:
    """Read a PLY file (ASCII, binary little or big endian).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Mesh
        With ``vertex_data`` / ``face_data`` / ``corner_data`` as the module docstring lists.

    Raises
    ------
    FormatError
        The file cannot be read, the header is malformed (the message names the header
        line), or the data is malformed or truncated (it names the element, the record
        and the byte offset, or the line for ASCII).
    MeshError
        The faces do not make a valid mesh (an index out of range, ...).
    """
    path = as_path(path)
    return parse_ply(read_bytes(path), name=path)


def _parse_header(data: bytes, name: str) -> tuple[str, list[_Element], list[str], int]:
    if not data.startswith(b"ply") or data[3:4] not in (b"\n", b"\r"):
        raise FormatError(f"{name}: not a PLY file; expected 'ply' on the first line, got {data[:20]!r}")
    m = _END_HEADER.search(data)
    if m is None:
        raise FormatError(f"{name}: the PLY header has no 'end_header' line (the file is truncated or not PLY)")
    body = m.end()
    lines = data[: m.start()].decode("latin-1").split("\n")
    fmt = None
    elements: list[_Element] = []
    comments: list[str] = []
    for i, raw in enumerate(lines[1:], start=2):
        line = raw.rstrip("\r")
        words = line.split()
        if not words:
            continue
        key = words[0]
        where = f"{name}, header line {i}"
        if key == "format":
            if len(words) != 3 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise FormatError(f"{where}: expected 'format ascii|binary_little_endian|binary_big_endian 1.0'; got {line!r}")
            fmt = words[1]
        elif key == "comment":
            comments.append(decode(raw.rstrip("\r").encode("latin-1"))[len("comment ") :])
        elif key == "obj_info":
            continue
        elif key == "element":
            if len(words) != 3 or not re.fullmatch(r"[0-9]+", words[2]):
                raise FormatError(f"{where}: expected 'element <name> <count>' with a count >= 0; got {line!r}")
            elements.append(_Element(words[1], int(words[2]), i))
        elif key == "property":
            if not elements:
                raise FormatError(f"{where}: a 'property' line before any 'element' line")
            el = elements[-1]
            if len(words) == 3 and words[1] in _TYPES:
                prop = _Prop(words[2], np.dtype(_TYPES[words[1]]))
            elif len(words) == 5 and words[1] == "list" and words[2] in _TYPES and words[3] in _TYPES:
                if _TYPES[words[2]][0] == "f":
                    raise FormatError(f"{where}: a list count must be an integer type; got {words[2]!r}")
                prop = _Prop(words[4], np.dtype(_TYPES[words[3]]), np.dtype(_TYPES[words[2]]))
            else:
                raise FormatError(
                    f"{where}: expected 'property <type> <name>' or 'property list <count type> <type> <name>' "
                    f"with types among {sorted(_TYPES)}; got {line!r}"
                )
            if any(p.name == prop.name for p in el.props):
                raise FormatError(f"{where}: element {el.name!r} already has a property {prop.name!r}")
            el.props.append(prop)
        else:
            raise FormatError(f"{where}: unknown header keyword {key!r} (expected format, comment, element, property)")
    if fmt is None:
        raise FormatError(f"{name}: the PLY header has no 'format' line")
    return fmt, elements, comments, body


def parse_ply(data: bytes, *, name: str = "<ply>") -> Mesh:
    """Parse the bytes of a PLY file; ``name`` is used in error messages.  See :func:`read_ply`."""
    fmt, elements, comments, body = _parse_header(data, name)
    if fmt == "ascii":
        reader = _AsciiBody(data, body, name)
    else:
        reader = _BinaryBody(data, body, name, "<" if fmt == "binary_little_endian" else ">")
    found: dict[str, dict] = {}
    for el in elements:
        values = reader.element(el, keep=el.name in ("vertex", "face") and el.name not in found)
        if values is not None:
            found[el.name] = values
    if "vertex" not in found:
        raise FormatError(f"{name}: no 'vertex' element in the PLY header")
    return _assemble(found, comments, name)


def _assemble(found: dict, comments: list[str], name: str) -> Mesh:
    vert = found["vertex"]
    missing = [c for c in "xyz" if c not in vert or isinstance(vert[c], tuple)]
    if missing:
        raise FormatError(f"{name}: the 'vertex' element needs scalar properties x, y, z; missing {', '.join(missing)}")
    vertices = np.stack([vert.pop(c).astype(np.float64) for c in "xyz"], axis=1)
    vertex_data: dict = {}
    for a, b in _UV_NAMES:
        if a in vert and b in vert and not isinstance(vert[a], tuple) and not isinstance(vert[b], tuple):
            vertex_data["uv"] = np.stack([vert.pop(a), vert.pop(b)], axis=1).astype(np.float64)
            break
    cols = [c for c in _COLOR[:3] if c in vert and not isinstance(vert[c], tuple)]
    if len(cols) == 3:
        if "alpha" in vert and not isinstance(vert["alpha"], tuple):
            cols.append("alpha")
        arrays = [vert.pop(c) for c in cols]
        vertex_data["color"] = np.stack(arrays, axis=1).astype(np.result_type(*arrays))
    for n in ("nx", "ny", "nz"):
        vert.pop(n, None)
    for n, v in vert.items():
        if not isinstance(v, tuple) and n not in vertex_data:
            vertex_data[n] = v

    counts = np.zeros(0, dtype=np.int64)
    indices = np.zeros(0, dtype=np.int64)
    corner_data: dict = {}
    face_data: dict = {}
    if "face" in found:
        face = found["face"]
        key = next((k for k in ("vertex_indices", "vertex_index") if isinstance(face.get(k), tuple)), None)
        if key is None:
            raise FormatError(
                f"{name}: the 'face' element needs a list property 'vertex_indices' (or 'vertex_index'); "
                f"it has {', '.join(face) or 'no properties'}"
            )
        counts, indices = face.pop(key)
        if indices.size and np.issubdtype(indices.dtype, np.floating):
            bad = np.flatnonzero(indices != np.round(indices))
            if bad.size:
                raise FormatError(f"{name}: face vertex index {indices[bad[0]]!r} is not a whole number")
        indices = indices.astype(np.int64)
        tc = face.pop("texcoord", None)
        if isinstance(tc, tuple):
            tcounts, tvalues = tc
            bad = np.flatnonzero(tcounts != 2 * counts)
            if bad.size:
                f = int(bad[0])
                raise FormatError(
                    f"{name}: face {f} has {int(counts[f])} vertices but {int(tcounts[f])} texcoord values "
                    f"(expected 2 per vertex)"
                )
            corner_data["uv"] = tvalues.astype(np.float64).reshape(-1, 2)
        for n, v in face.items():
            if not isinstance(v, tuple):
                face_data[n] = v
    meta = {"header": "\n".join(comments)} if comments else {}
    return build_mesh(
        name, vertices, counts, indices, corner_data=corner_data, vertex_data=vertex_data, face_data=face_data, meta=meta
    )


def _native(a: np.ndarray) -> np.ndarray:
    return a.astype(a.dtype.newbyteorder("="), copy=False)


class _BinaryBody:
    """Walks the binary records element by element."""

    def __init__(self, data: bytes, pos: int, name: str, endian: str):
        self.data, self.pos, self.name, self.endian = data, pos, name, endian

    def _truncated(self, el: _Element, record: int, need: int):
        raise FormatError(
            f"{self.name}: truncated PLY data: element {el.name!r} record {record} of {el.count} needs bytes up to "
            f"offset {need}, but the file ends at byte {len(self.data)}"
        )

    def _view(self, dtype: np.dtype, positions: np.ndarray) -> np.ndarray:
        """Values of ``dtype`` starting at arbitrary byte ``positions`` (unaligned reads)."""
        dt = dtype.newbyteorder(self.endian)
        if positions.size == 0:
            return np.zeros(0, dtype=dtype)
        n = len(self.data) - dt.itemsize + 1
        view = np.ndarray((n,), dtype=dt, buffer=self.data, offset=0, strides=(1,))
        return _native(view[positions])

    def element(self, el: _Element, keep: bool):
        data, pos, n = self.data, self.pos, el.count
        size = len(data)
        if not el.props:  # nothing to read, whatever the count
            return {} if keep else None
        if not any(p.is_list for p in el.props):
            dt = np.dtype([(p.name, p.dtype.newbyteorder(self.endian)) for p in el.props])
            end = pos + dt.itemsize * n
            if end > size:
                self._truncated(el, (size - pos) // max(dt.itemsize, 1), end)
            self.pos = end
            if not keep:
                return None
            rec = np.frombuffer(data, dtype=dt, count=n, offset=pos) if n else np.zeros(0, dt)
            return {p.name: _native(rec[p.name]) for p in el.props}

        # Record layout: each property is at a fixed offset from the record start,
        # plus the lengths of the lists before it.
        fixed = sum(p.count_dtype.itemsize if p.is_list else p.dtype.itemsize for p in el.props)
        if pos + fixed * n > size:
            self._truncated(el, (size - pos) // fixed, pos + fixed * n)
        starts, counts = self._walk_uniform(el, fixed)
        if starts is None:
            starts, counts = self._walk(el, fixed)
        if not keep:
            return None
        out = {}
        offset = starts.copy()  # where the current property begins, per record
        for j, p in enumerate(el.props):
            if p.is_list:
                c = counts[j]
                item_pos = np.repeat(offset + p.count_dtype.itemsize, c)
                first = np.cumsum(c) - c
                item_pos += (np.arange(item_pos.size) - np.repeat(first, c)) * p.dtype.itemsize
                out[p.name] = (c, self._view(p.dtype, item_pos))
                offset = offset + p.count_dtype.itemsize + c * p.dtype.itemsize
            else:
                out[p.name] = self._view(p.dtype, offset)
                offset = offset + p.dtype.itemsize
        return out

    def _walk_uniform(self, el: _Element, fixed: int):
        """Every record as long as the first one: one strided check, no Python loop."""
        n, pos, size = el.count, self.pos, len(self.data)
        if n == 0:
            self.pos = pos
            return np.zeros(0, np.int64), {j: np.zeros(0, np.int64) for j, p in enumerate(el.props) if p.is_list}
        first: dict[int, int] = {}
        at: dict[int, int] = {}
        p = pos
        for j, prop in enumerate(el.props):
            if prop.is_list:
                if p + prop.count_dtype.itemsize > size:
                    self._truncated(el, 0, p + prop.count_dtype.itemsize)
                c = int(self._view(prop.count_dtype, np.array([p], dtype=np.int64))[0])
                if c < 0:
                    return None, None
                first[j], at[j] = c, p - pos
                p += prop.count_dtype.itemsize + c * prop.dtype.itemsize
            else:
                p += prop.dtype.itemsize
        stride = p - pos
        if pos + stride * n > size:
            return None, None
        starts = pos + np.arange(n, dtype=np.int64) * stride
        counts = {}
        for j, c in first.items():
            got = self._view(el.props[j].count_dtype, starts + at[j])
            if not np.all(got == c):
                return None, None
            counts[j] = np.full(n, c, dtype=np.int64)
        self.pos = pos + stride * n
        return starts, counts

    def _walk(self, el: _Element, fixed: int):
        """Records of different lengths: a compiled walk finds where each starts."""
        n, pos = el.count, self.pos
        props = el.props
        is_list = np.array([p.is_list for p in props], dtype=np.bool_)
        size = np.array([p.count_dtype.itemsize if p.is_list else p.dtype.itemsize for p in props], dtype=np.int64)
        item = np.array([p.dtype.itemsize if p.is_list else 0 for p in props], dtype=np.int64)
        signed = np.array([p.is_list and p.count_dtype.kind == "i" for p in props], dtype=np.bool_)
        lists = [j for j, p in enumerate(props) if p.is_list]
        starts = np.empty(n, dtype=np.int64)
        counts = np.empty((len(lists), n), dtype=np.int64)
        buf = np.frombuffer(self.data, dtype=np.uint8)
        out = np.zeros(4, dtype=np.int64)
        _walk_records(buf, pos, fixed, is_list, size, item, signed, self.endian == ">", starts, counts, out)
        end, err, record, value = (int(x) for x in out)
        if err == 1:
            self._truncated(el, record, value)
        if err == 2:
            raise FormatError(f"{self.name}: element {el.name!r} record {record} has a negative list count {value}")
        self.pos = end
        return starts, {j: counts[i] for i, j in enumerate(lists)}


@kernel
def _read_count(b, p, size, big, signed):
    """The ``size``-byte integer at ``b[p]`` (little or big endian, signed or not)."""
    value = np.int64(0)
    for k in range(size):
        value = (value << 8) | np.int64(b[p + (k if big else size - 1 - k)])  # wraps for uint64: caught as < 0
    if signed and size < 8 and value >= (np.int64(1) << (8 * size - 1)):
        value -= np.int64(1) << (8 * size)
    return value


@kernel
def _walk_records(b, pos, fixed, is_list, size, item, signed, big, starts, counts, out):
    """Find the start of each of ``starts.size`` records and the length of each list.

    ``out`` gets (end position, error, record, detail): error 1 is a truncation
    (detail: the byte offset needed), 2 a negative count (detail: the count).
    """
    n_bytes = b.size
    p = pos
    for k in range(starts.size):
        if p + fixed > n_bytes:
            out[1], out[2], out[3] = 1, k, p + fixed
            return
        starts[k] = p
        li = 0
        for j in range(is_list.size):
            if is_list[j]:
                if p + size[j] > n_bytes:
                    out[1], out[2], out[3] = 1, k, p + size[j]
                    return
                c = _read_count(b, p, size[j], big, signed[j])
                if c < 0 and signed[j]:
                    out[1], out[2], out[3] = 2, k, c
                    return
                if c < 0 or c > n_bytes:  # an unsigned 64-bit count past int64, or plainly too long
                    out[1], out[2], out[3] = 1, k, n_bytes + 1
                    return
                counts[li, k] = c
                li += 1
                p += size[j] + c * item[j]
                if p > n_bytes:
                    out[1], out[2], out[3] = 1, k, p
                    return
            else:
                p += size[j]
    if p > n_bytes:
        out[1], out[2], out[3] = 1, starts.size - 1, p
        return
    out[0] = p


class _AsciiBody:
    """Walks the whitespace-separated values of an ASCII PLY body."""

    def __init__(self, data: bytes, pos: int, name: str):
        nul = data.find(b"\0", pos)
        if nul >= 0:
            line = data.count(b"\n", 0, nul) + 1
            raise FormatError(f"{name}, line {line}: NUL byte at byte offset {nul} in an ASCII PLY file")
        self.name = name
        self.b = np.frombuffer(data, dtype=np.uint8, offset=pos) if pos < len(data) else np.zeros(0, np.uint8)
        self.first_line = data.count(b"\n", 0, pos) + 1  # the line number of the body's first line
        self.start, self.length, self.line = spans(self.b)
        self.t = 0

    def _line(self, token: int) -> int:
        """The 1-based line number of token ``token`` (the last line when past the end)."""
        if token < self.line.size:
            return self.first_line + int(self.line[token])
        return self.first_line + int(np.count_nonzero(self.b == 10))

    def _text(self, token: int) -> str:
        s = int(self.start[token])
        return self.b[s : s + int(self.length[token])].tobytes().decode("latin-1")

    def _short(self, el: _Element, record: int):
        raise FormatError(
            f"{self.name}, line {self._line(self.start.size)}: truncated PLY data: element {el.name!r} "
            f"record {record} of {el.count} is missing values"
        )

    def _convert(self, tokens: np.ndarray, dtype: np.dtype, el: _Element) -> np.ndarray:
        """The values of the tokens with indices ``tokens`` as ``dtype``."""
        values, bad = floats_at(self.b, self.start[tokens], self.length[tokens])
        if values is None:
            t = int(tokens[bad])
            raise FormatError(f"{self.name}, line {self._line(t)}: element {el.name!r}: cannot read {self._text(t)!r} as a number")
        if dtype.kind in "iu":
            info = np.iinfo(dtype)
            wrong = np.flatnonzero((values != np.round(values)) | (values < info.min) | (values > info.max))
            if wrong.size:
                t = int(tokens[wrong[0]])
                raise FormatError(
                    f"{self.name}, line {self._line(t)}: element {el.name!r}: expected a whole number that fits "
                    f"the property's type {_NAMES.get(dtype.str[1:], dtype.name)}, got {self._text(t)!r}"
                )
        return values.astype(dtype)

    def element(self, el: _Element, keep: bool):
        n, t0, total = el.count, self.t, self.start.size
        k = len(el.props)
        if k == 0:  # nothing to read, whatever the count
            return {} if keep else None
        if t0 + n * k > total:
            self._short(el, (total - t0) // max(k, 1))
        if not any(p.is_list for p in el.props):
            self.t = t0 + n * k
            if not keep:
                return None
            first = t0 + np.arange(n, dtype=np.int64) * k
            return {p.name: self._convert(first + j, p.dtype, el) for j, p in enumerate(el.props)}
        is_list = np.array([p.is_list for p in el.props], dtype=np.bool_)
        starts = np.zeros((k, n), dtype=np.int64)
        counts = np.zeros((int(is_list.sum()), n), dtype=np.int64)
        out = np.zeros(4, dtype=np.int64)
        walk_tokens(self.b, self.start, self.length, t0, is_list, starts, counts, out)
        end, err, record, token = (int(x) for x in out)
        if err == 1:
            self._short(el, record)
        if err == 2:
            raise FormatError(
                f"{self.name}, line {self._line(token)}: element {el.name!r} record {record}: expected a list "
                f"count, got {self._text(token)!r}"
            )
        if err == 3:
            raise FormatError(
                f"{self.name}, line {self._line(token)}: element {el.name!r} record {record}: negative list count {self._text(token)}"
            )
        self.t = end
        if not keep:
            return None
        result = {}
        li = 0
        for j, p in enumerate(el.props):
            if p.is_list:
                c = counts[li]
                li += 1
                first = np.cumsum(c) - c
                idx = np.repeat(starts[j] + 1, c) + (np.arange(int(c.sum()), dtype=np.int64) - np.repeat(first, c))
                result[p.name] = (c, self._convert(idx, p.dtype, el))
            else:
                result[p.name] = self._convert(starts[j], p.dtype, el)
        return result


# ====================================================================== writing
def _ply_type(a: np.ndarray) -> tuple[str, np.dtype] | None:
    """The PLY type that holds ``a`` exactly, or None when there is none."""
    if a.dtype == bool:
        return "uchar", np.dtype("u1")
    key = a.dtype.str[1:]
    if key in _NAMES:
        return _NAMES[key], np.dtype(key)
    if a.dtype.kind in "iu":
        for cand in ("i4", "u4"):
            info = np.iinfo(cand)
            if a.size == 0 or (a.min() >= info.min and a.max() <= info.max):
                return _NAMES[cand], np.dtype(cand)
        return ("double", np.dtype("f8")) if np.all(np.abs(a) < 2**53) else None
    if a.dtype.kind == "f":
        return "double", np.dtype("f8")
    return None


def _props(data: dict, rows: int, skip=()) -> list[tuple[str, str, np.ndarray]]:
    """(name, type, values) for each 1-D numeric attribute with a valid PLY name."""
    out = []
    for name, value in data.items():
        a = np.asarray(value)
        if name in skip or a.ndim != 1 or a.shape[0] != rows or not name or any(WS[b] for b in name.encode("utf-8")):
            continue
        t = _ply_type(a)
        if t is not None:
            out.append((name, t[0], a.astype(t[1])))
    return out


def write_ply(path, mesh: Mesh, *, ascii: bool = False, byte_order: str = "little") -> None:
    """Write ``mesh`` as a PLY file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    mesh : Mesh
    ascii : bool, default False
        Write text instead of binary.
    byte_order : {"little", "big"}, default "little"
        The byte order of a binary file.

    Raises
    ------
    FormatError
        A bad option, or the file cannot be written (no file is left behind and an
        existing one is untouched).
    """
    path = as_path(path)
    if byte_order not in ("little", "big"):
        raise FormatError(f"byte_order must be 'little' or 'big'; got {byte_order!r}")
    endian = "<" if byte_order == "little" else ">"
    V, F = mesh.n_vertices, mesh.n_faces
    vcols: list[tuple[str, str, np.ndarray]] = [(c, "double", mesh.vertices[:, i]) for i, c in enumerate("xyz")]
    uv = mesh.vertex_data.get("uv")
    if uv is not None and np.ndim(uv) == 2 and np.shape(uv)[1] >= 2:
        vcols += [("u", "double", np.asarray(uv[:, 0], np.float64)), ("v", "double", np.asarray(uv[:, 1], np.float64))]
    color = mesh.vertex_data.get("color")
    if color is not None and np.ndim(color) == 2 and np.shape(color)[1] in (3, 4):
        t = _ply_type(np.asarray(color)) or ("double", np.dtype("f8"))
        vcols += [(_COLOR[i], t[0], np.asarray(color[:, i]).astype(t[1])) for i in range(np.shape(color)[1])]
    vcols += _props(mesh.vertex_data, V, skip={c[0] for c in vcols} | {"uv", "color"})

    sizes = mesh.face_sizes
    big = sizes.size and int(sizes.max()) > 255
    ctype = ("uint", np.dtype("u4")) if big else ("uchar", np.dtype("u1"))
    cuv = mesh.corner_data.get("uv")
    has_tc = cuv is not None and np.ndim(cuv) == 2 and np.shape(cuv)[1] >= 2
    tctype = ("uint", np.dtype("u4")) if (sizes.size and 2 * int(sizes.max()) > 255) else ("uchar", np.dtype("u1"))
    fcols = _props(mesh.face_data, F, skip={"vertex_indices", "vertex_index", "texcoord"})

    head = ["ply", f"format {'ascii' if ascii else 'binary_' + byte_order + '_endian'} 1.0"]
    head += [f"comment {line}" for line in header_lines(mesh.meta.get("header"))]
    head.append(f"element vertex {V}")
    head += [f"property {t} {n}" for n, t, _ in vcols]
    head.append(f"element face {F}")
    head.append(f"property list {ctype[0]} int vertex_indices")
    if has_tc:
        head.append(f"property list {tctype[0]} double texcoord")
    head += [f"property {t} {n}" for n, t, _ in fcols]
    head.append("end_header\n")
    fv = mesh.face_vertices.astype(np.int32)
    tc = np.asarray(cuv[:, :2], dtype=np.float64).ravel() if has_tc else None

    with atomic_write(path) as f:
        f.write("\n".join(head).encode("utf-8"))
        if ascii:
            for chunk in _ascii_vertices(vcols, V):
                f.write(chunk)
            for chunk in _ascii_faces(mesh, fv, tc, fcols):
                f.write(chunk)
        else:
            dt = np.dtype([(n, np.dtype(_TYPES[t]).newbyteorder(endian)) for n, t, _ in vcols])
            rec = np.empty(V, dtype=dt)
            for n, _, a in vcols:
                rec[n] = a
            f.write(rec.tobytes())
            f.write(_binary_faces(mesh, fv, tc, fcols, ctype[1], tctype[1], endian))


def _fmt(t: str) -> str:
    return "%r" if t in ("float", "double") else "%d"


def _ascii_vertices(vcols, V, chunk=200_000):
    line = " ".join(_fmt(t) for _, t, _ in vcols) + "\n"
    floats = [a.astype(np.float64) if t in ("float", "double") else a for _, t, a in vcols]
    for s in range(0, V, chunk):
        cols = [a[s : s + chunk].tolist() for a in floats]
        flat = [x for row in zip(*cols) for x in row]
        yield ((line * len(cols[0])) % tuple(flat)).encode()


def _ascii_faces(mesh: Mesh, fv, tc, fcols, chunk=200_000):
    sizes, fo = mesh.face_sizes, mesh.face_offsets
    tail = "".join(" " + _fmt(t) for _, t, _ in fcols)
    templates: dict[int, str] = {}
    for s in range(0, mesh.n_faces, chunk):
        e = min(s + chunk, mesh.n_faces)
        fmt, values = [], []
        idx = fv[fo[s] : fo[e]].tolist()
        uvs = tc[2 * fo[s] : 2 * fo[e]].tolist() if tc is not None else None
        extra = [a[s:e].tolist() for _, _, a in fcols]
        c = 0
        for i, k in enumerate(sizes[s:e].tolist()):
            t = templates.get(k)
            if t is None:
                t = "%d" + " %d" * k
                if tc is not None:
                    t += " %d" + " %r" * (2 * k)
                t = templates[k] = t + tail + "\n"
            fmt.append(t)
            values.append(k)
            values += idx[c : c + k]
            if uvs is not None:
                values.append(2 * k)
                values += uvs[2 * c : 2 * c + 2 * k]
            values += [col[i] for col in extra]
            c += k
        yield ("".join(fmt) % tuple(values)).encode()


def _binary_faces(mesh: Mesh, fv, tc, fcols, cdt, tcdt, endian) -> bytes:
    sizes = mesh.face_sizes.astype(np.int64)
    F = sizes.size
    rec = cdt.itemsize + 4 * sizes
    if tc is not None:
        rec += tcdt.itemsize + 16 * sizes
    rec += sum(np.dtype(_TYPES[t]).itemsize for _, t, _ in fcols)
    starts = np.zeros(F, dtype=np.int64)
    np.cumsum(rec[:-1], out=starts[1:])
    total = int(rec.sum())
    out = np.zeros(total, dtype=np.uint8)

    def put(dtype: np.dtype, positions: np.ndarray, values) -> None:
        if positions.size == 0:
            return
        dt = dtype.newbyteorder(endian)
        view = np.ndarray((total - dt.itemsize + 1,), dtype=dt, buffer=out, offset=0, strides=(1,))
        view[positions] = values

    first = np.repeat(np.cumsum(sizes) - sizes, sizes)
    within = np.arange(fv.size, dtype=np.int64) - first
    at = starts.copy()
    put(cdt, at, sizes)
    at = at + cdt.itemsize
    put(np.dtype("i4"), np.repeat(at, sizes) + 4 * within, fv)
    at = at + 4 * sizes
    if tc is not None:
        put(tcdt, at, 2 * sizes)
        at = at + tcdt.itemsize
        within2 = np.arange(tc.size, dtype=np.int64) - np.repeat(2 * (np.cumsum(sizes) - sizes), 2 * sizes)
        put(np.dtype("f8"), np.repeat(at, 2 * sizes) + 8 * within2, tc)
        at = at + 16 * sizes
    for _, t, a in fcols:
        dt = np.dtype(_TYPES[t])
        put(dt, at, a)
        at = at + dt.itemsize
    return out.tobytes()


def _save_ply(path, mesh: Mesh, *, ascii: bool | None = None, byte_order: str = "little") -> None:
    """:func:`write_ply` as :func:`meshslide.save` calls it (``ascii=None``: binary)."""
    write_ply(path, mesh, ascii=bool(ascii), byte_order=byte_order)


FORMAT = Format("ply", (".ply",), read_ply, _save_ply, write_options=("ascii", "byte_order"), binary=True, title="PLY")
