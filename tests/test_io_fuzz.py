"""Fuzzing the readers: a mutated real file gives a Mesh or a meshslide error, never a crash.

Each test starts from a real file (Spot's control mesh, 4 triangles, 160 quads and 16
pentagons with uvs) in one format, applies a few random mutations at the byte or the
line level, and parses the result.  Any outcome other than a :class:`Mesh`, a
:class:`FormatError` or a :class:`MeshError` (both ``ValueError`` subclasses) fails:
an ``IndexError``, ``struct.error``, ``OverflowError``, ``MemoryError``, a plain
``ValueError`` from numpy, ... would be a bug.  About 3,000 cases in all.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import meshslide as ms
from conftest import DATA
from meshslide.errors import FormatError, MeshError
from meshslide.io import load, save
from meshslide.io.obj import parse_obj
from meshslide.io.off import parse_off
from meshslide.io.ply import parse_ply

FUZZ = settings(
    deadline=None,
    database=None,  # nothing written into the work tree; a failure prints its example
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

OBJ = (DATA / "spot_control_mesh.obj").read_bytes()
SPOT = parse_obj(OBJ)


def _written(name, **kw) -> bytes:
    rng = np.random.default_rng(0)
    mesh = ms.Mesh(
        SPOT.vertices,
        SPOT.faces(),
        corner_data={"uv": SPOT.corner_data["uv"]},
        vertex_data={"color": rng.integers(0, 256, (SPOT.n_vertices, 3)).astype(np.uint8)},
        face_data={"group": (np.arange(SPOT.n_faces) // 50).astype(np.int32)},
        meta={"header": "fuzz seed"},
    )
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, name)
        save(path, mesh, **kw)
        with open(path, "rb") as f:
            return f.read()


PLY_LE = _written("m.ply")
PLY_BE = _written("m.ply", byte_order="big")
PLY_ASCII = _written("m.ply", ascii=True)
OFF = _written("m.off")

TOKENS = [
    b"", b"0", b"1", b"-1", b"-999", b"999999", b"3", b"255", b"4294967295", b"-2147483648",
    b"99999999999999999999999", b"1e400", b"-1e400", b"nan", b"inf", b"x", b"3.5", b"+2", b"1_0",
    b"1/", b"/1", b"1//", b"//", b"1/2/3/4", b"1/-1", b"-1/-1/-1", b"\\", b"#", b"f", b"v", b"vt",
    b"g", b"o", b"usemtl", b"mtllib", b"\xff\xfe", b"\t", b"\r", b"\x0b",
    b"ply", b"format", b"element", b"property", b"list", b"uchar", b"int", b"float", b"double",
    b"vertex", b"face", b"vertex_indices", b"texcoord", b"end_header", b"ascii", b"binary_big_endian",
    b"OFF", b"COFF",
]  # fmt: skip
LINES = [
    b"", b"f 1 2", b"f 1 2 3", b"f 1/1 2 3", b"f 1//1 2//2 3//3", b"f -1 -2 -3", b"f 0 1 2", b"vt", b"vt 0.5",
    b"v 1", b"v 1 2 3", b"g", b"g a b", b"o x", b"usemtl", b"usemtl m", b"mtllib", b"s 1", b"l 1 2", b"#",
    b"f 1 2 3 \\", b"\\", b"  v 0 0 0", b"f 1 1 1", b"f 188 187 186 185", b"element vertex 3",
    b"property float x", b"property list uchar int vertex_indices", b"element face 99999999999", b"end_header",
    b"comment x", b"format binary_little_endian 1.0", b"3 0 1 2", b"4 1 2 3", b"0 0 0",
]  # fmt: skip


@st.composite
def byte_mutations(draw, data: bytes, lo: int = 0):
    """1 to 4 byte-level edits (flip, delete, insert, overwrite, duplicate, truncate) at or after ``lo``."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        if len(out) <= lo:
            break
        at = draw(st.integers(lo, len(out) - 1))
        op = draw(st.sampled_from(["flip", "delete", "insert", "overwrite", "duplicate", "truncate"]))
        if op == "flip":
            out[at] ^= draw(st.integers(1, 255))
        elif op == "delete":
            del out[at : at + draw(st.integers(1, 16))]
        elif op == "insert":
            out[at:at] = draw(st.binary(min_size=1, max_size=8) | st.sampled_from(TOKENS))
        elif op == "overwrite":
            piece = draw(st.sampled_from([b"\n", b" ", b"-", b"/", b"#", b"\\", b"0", b"9", b"\xff", b"\x00", b".", b"e"]))
            out[at : at + len(piece)] = piece
        elif op == "duplicate":
            n = draw(st.integers(1, 64))
            out[at:at] = out[at : at + n]
        else:
            del out[at:]
    return bytes(out)


@st.composite
def line_mutations(draw, data: bytes, first: int = 0, last: int | None = None):
    """1 to 4 line-level edits (delete, duplicate, swap, replace a token, insert a line) on lines ``first:last``."""
    lines = data.split(b"\n")
    last = len(lines) if last is None else last
    for _ in range(draw(st.integers(1, 4))):
        hi = min(last, len(lines)) - 1
        if hi < first:
            break
        i = draw(st.integers(first, hi))
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "token", "token", "insert"]))
        if op == "delete":
            del lines[i]
            last -= 1
        elif op == "duplicate":
            lines.insert(i, lines[i])
            last += 1
        elif op == "swap":
            j = draw(st.integers(first, hi))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "token":
            words = lines[i].split(b" ")
            k = draw(st.integers(0, len(words) - 1))
            words[k] = draw(st.sampled_from(TOKENS))
            lines[i] = b" ".join(words)
        else:
            lines.insert(i, draw(st.sampled_from(LINES)))
            last += 1
    return b"\n".join(lines)


def outcome(parse, data: bytes):
    """Parse; a Mesh or a meshslide error is fine, anything else propagates and fails the test."""
    try:
        mesh = parse(data, name="fuzz")
    except (FormatError, MeshError) as exc:
        assert isinstance(exc, ValueError)
        assert str(exc)
        return exc
    assert isinstance(mesh, ms.Mesh)
    assert mesh.vertices.shape == (mesh.n_vertices, 3) and np.isfinite(mesh.vertices).all()
    assert mesh.face_offsets[-1] == mesh.face_vertices.size
    return mesh


def _header_lines(data: bytes) -> int:
    return data[: data.index(b"end_header\n")].count(b"\n") + 1


def test_the_seeds_parse():
    for parse, data in [(parse_obj, OBJ), (parse_ply, PLY_LE), (parse_ply, PLY_BE), (parse_ply, PLY_ASCII), (parse_off, OFF)]:
        mesh = parse(data)
        assert mesh.n_faces == SPOT.n_faces


@settings(FUZZ, max_examples=700)
@given(st.data())
def test_obj_line_mutations(data):
    outcome(parse_obj, data.draw(line_mutations(OBJ)))


@settings(FUZZ, max_examples=400)
@given(st.data())
def test_obj_byte_mutations(data):
    outcome(parse_obj, data.draw(byte_mutations(OBJ)))


@settings(FUZZ, max_examples=500)
@given(st.data(), st.sampled_from(["le", "be"]))
def test_binary_ply_byte_mutations(data, order):
    seed = PLY_LE if order == "le" else PLY_BE
    body = seed.index(b"end_header\n") + len(b"end_header\n")
    # most edits land in the binary payload, some in the header
    lo = data.draw(st.sampled_from([0, body, body]))
    outcome(parse_ply, data.draw(byte_mutations(seed, lo)))


@settings(FUZZ, max_examples=500)
@given(st.data(), st.sampled_from(["le", "be", "ascii"]))
def test_ply_header_mutations(data, kind):
    seed = {"le": PLY_LE, "be": PLY_BE, "ascii": PLY_ASCII}[kind]
    outcome(parse_ply, data.draw(line_mutations(seed, 1, _header_lines(seed))))


@settings(FUZZ, max_examples=300)
@given(st.data())
def test_ascii_ply_body_mutations(data):
    seed = PLY_ASCII
    mutate = line_mutations(seed, _header_lines(seed)) | byte_mutations(seed, seed.index(b"end_header\n") + 11)
    outcome(parse_ply, data.draw(mutate))


@settings(FUZZ, max_examples=400)
@given(st.data())
def test_off_mutations(data):
    outcome(parse_off, data.draw(line_mutations(OFF) | byte_mutations(OFF)))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@settings(FUZZ, max_examples=100)
@given(data=st.data(), suffix=st.sampled_from([".obj", ".ply", ".off"]))
def test_through_load_on_disk(folder, data, suffix):
    seed = {".obj": OBJ, ".ply": PLY_LE, ".off": OFF}[suffix]
    path = folder / ("m" + suffix)
    mutated = data.draw(byte_mutations(seed))
    path.write_bytes(mutated)
    outcome(lambda _data, name: load(path), mutated)
    assert path.read_bytes() == mutated  # the input is never modified
