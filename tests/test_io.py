"""File formats: round trips, real files against meshio and a naive reader, every error path."""

from __future__ import annotations

import os
import stat
import struct
import sys

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
from conftest import DATA
from meshslide import io as msio
from meshslide.errors import FormatError, MeshError
from meshslide.io import load, save
from meshslide.io.obj import parse_obj
from meshslide.io.off import parse_off
from meshslide.io.ply import parse_ply

REAL = ["spot_quadrangulated.obj", "spot_control_mesh.obj", "hand_lowres.obj", "generic_neutral_mesh.obj"]
TEXT_AND_PLY = [
    ("m.obj", {}),
    ("m.off", {}),
    ("m.ply", {}),
    ("m.ply", {"ascii": True}),
    ("m.ply", {"byte_order": "big"}),
]
USD = [("m.usda", {}), ("m.usdc", {}), ("m.usd", {}), ("m.usd", {"ascii": True})]


def ids(cases):
    return [name + ("-" + "-".join(f"{k}={v}" for k, v in kw.items()) if kw else "") for name, kw in cases]


@pytest.fixture(scope="module")
def spot():
    """4 triangles, 160 quads and 16 pentagons, with per-corner uvs."""
    return load(DATA / "spot_control_mesh.obj")


def awkward_positions(n, seed=0):
    """float64 positions no short decimal can hold: every bit must survive."""
    rng = np.random.default_rng(seed)
    P = rng.standard_normal((n, 3)) * 10.0 ** rng.uniform(-6, 6, (n, 3))
    P[0] = [-0.0, 5e-324, 1e300]
    P[1] = [0.1, 1 / 3, -2.0**-1074]
    return P


def same_faces(a: ms.Mesh, b: ms.Mesh):
    np.testing.assert_array_equal(a.face_offsets, b.face_offsets)
    np.testing.assert_array_equal(a.face_vertices, b.face_vertices)


def bits_equal(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def naive_obj(path):
    """A slow, obvious OBJ reader for the real files: v, vt, f v[/vt], usemtl, g."""
    V, T, faces, uvs, mats, mat_names = [], [], [], [], [], []
    mat = -1
    for line in path.read_text(encoding="utf-8").splitlines():
        w = line.split()
        if not w or w[0].startswith("#"):
            continue
        if w[0] == "v":
            V.append([float(x) for x in w[1:4]])
        elif w[0] == "vt":
            T.append([float(x) for x in w[1:3]])
        elif w[0] == "usemtl":
            if w[1] not in mat_names:
                mat_names.append(w[1])
            mat = mat_names.index(w[1])
        elif w[0] == "f":
            parts = [t.split("/") for t in w[1:]]
            faces.append([int(p[0]) - 1 for p in parts])
            if len(parts[0]) > 1 and parts[0][1]:
                uvs.extend(T[int(p[1]) - 1] for p in parts)
            mats.append(mat)
    return np.array(V), faces, (np.array(uvs) if uvs else None), (mats if mat_names else None), mat_names


# =========================================================================== round trips
@pytest.mark.parametrize("name, kw", TEXT_AND_PLY, ids=ids(TEXT_AND_PLY))
def test_round_trip_is_bit_exact_and_keeps_mixed_faces_in_order(tmp_path, spot, name, kw):
    mesh = spot.with_positions(awkward_positions(spot.n_vertices))
    save(tmp_path / name, mesh, **kw)
    back = load(tmp_path / name)
    assert bits_equal(back.vertices, mesh.vertices)
    same_faces(back, mesh)
    assert sorted(set(back.face_sizes.tolist())) == [3, 4, 5]
    assert os.listdir(tmp_path) == [name]  # no temporary left over


@pytest.mark.parametrize("name, kw", TEXT_AND_PLY, ids=ids(TEXT_AND_PLY))
def test_round_trip_of_ngons_up_to_large_faces(tmp_path, name, kw):
    V, F = Z.ngon_plane()
    n = 300  # one face over 255 corners: PLY needs a wider list count
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    big = np.c_[np.cos(t) + 10, np.sin(t), np.zeros(n)]
    mesh = ms.Mesh(np.r_[V, big], list(F) + [list(range(len(V), len(V) + n))])
    save(tmp_path / name, mesh, **kw)
    back = load(tmp_path / name)
    assert bits_equal(back.vertices, mesh.vertices)
    same_faces(back, mesh)


@pytest.mark.parametrize("name, kw", TEXT_AND_PLY + USD, ids=ids(TEXT_AND_PLY + USD))
def test_round_trip_of_an_empty_mesh_and_of_unreferenced_vertices(tmp_path, name, kw):
    if ".usd" in name:
        pytest.importorskip("pxr")
    for mesh in (ms.Mesh(np.zeros((0, 3)), []), ms.Mesh(np.eye(3).tolist() + [[5, 5, 5]], [[0, 1, 2]])):
        save(tmp_path / name, mesh, **kw)
        back = load(tmp_path / name)
        assert bits_equal(back.vertices, mesh.vertices)
        same_faces(back, mesh)


def test_obj_round_trip_keeps_uvs_groups_materials_and_header(tmp_path, spot):
    F = spot.n_faces
    group = np.repeat(np.arange(-1, 4), [3, 50, 40, 50, 37]).astype(np.int32)
    group[120:130] = 0  # a group used again later
    material = (np.arange(F) // 60).astype(np.int32)
    mesh = ms.Mesh(
        awkward_positions(spot.n_vertices, 3),
        spot.faces(),
        corner_data={"uv": spot.corner_data["uv"]},
        face_data={"group": group, "material": material},
        meta={"groups": ["head", "left ear", "body", "tail"], "materials": ["skin", "horn", "eye"], "mtllib": "spot.mtl",
              "header": " a licence\n  second line"},
    )  # fmt: skip
    save(tmp_path / "m.obj", mesh)
    text = (tmp_path / "m.obj").read_text()
    assert text.startswith("# a licence\n#  second line\nmtllib spot.mtl\n")
    assert text.count("\ng head\n") == 2 and "\ng left ear\n" in text and "\nusemtl horn\n" in text
    back = load(tmp_path / "m.obj")
    assert bits_equal(back.vertices, mesh.vertices)
    same_faces(back, mesh)
    assert bits_equal(back.corner_data["uv"], mesh.corner_data["uv"])
    np.testing.assert_array_equal(back.face_data["group"], group)
    np.testing.assert_array_equal(back.face_data["material"], material)
    assert back.face_data["group"].dtype == np.int32
    for key in ("groups", "materials", "mtllib", "header"):
        assert back.meta[key] == mesh.meta[key]


def test_obj_writes_one_vt_per_distinct_uv_and_keeps_signed_zeros(tmp_path):
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-0.0, 0.0], [1.0, 0.0], [0.1, 0.7]])
    mesh = ms.Mesh(np.eye(3).tolist() + [[1, 1, 1]], [[0, 1, 2], [0, 2, 3]], corner_data={"uv": uv})
    save(tmp_path / "m.obj", mesh)
    text = (tmp_path / "m.obj").read_text()
    assert text.count("\nvt ") == 5  # (1, 0) is shared, -0.0 is not 0.0
    assert bits_equal(load(tmp_path / "m.obj").corner_data["uv"], uv)


def test_vertex_uvs_from_ply_become_obj_vt(tmp_path, spot):
    uv = np.random.default_rng(1).random((spot.n_vertices, 2))
    mesh = ms.Mesh(spot.vertices, spot.faces(), vertex_data={"uv": uv})
    save(tmp_path / "m.ply", mesh)
    from_ply = load(tmp_path / "m.ply")
    assert bits_equal(from_ply.vertex_data["uv"], uv)
    save(tmp_path / "m.obj", from_ply)
    back = load(tmp_path / "m.obj")
    assert bits_equal(back.corner_data["uv"], uv[spot.face_vertices])


@pytest.mark.parametrize("kw", [{}, {"ascii": True}, {"byte_order": "big"}])
def test_ply_round_trip_keeps_corner_uvs_colours_and_scalar_attributes(tmp_path, spot, kw):
    rng = np.random.default_rng(2)
    mesh = ms.Mesh(
        spot.vertices,
        spot.faces(),
        corner_data={"uv": spot.corner_data["uv"]},
        vertex_data={"color": rng.integers(0, 256, (spot.n_vertices, 4)).astype(np.uint8),
                     "quality": rng.random(spot.n_vertices).astype(np.float32)},
        face_data={"group": rng.integers(-1, 5, spot.n_faces).astype(np.int32)},
        meta={"header": "made by a test"},
    )  # fmt: skip
    save(tmp_path / "m.ply", mesh, **kw)
    back = load(tmp_path / "m.ply")
    assert bits_equal(back.corner_data["uv"], mesh.corner_data["uv"])
    np.testing.assert_array_equal(back.vertex_data["color"], mesh.vertex_data["color"])
    assert back.vertex_data["color"].dtype == np.uint8
    np.testing.assert_array_equal(back.vertex_data["quality"], mesh.vertex_data["quality"])
    assert back.vertex_data["quality"].dtype == np.float32
    np.testing.assert_array_equal(back.face_data["group"], mesh.face_data["group"])
    assert back.meta["header"] == "made by a test"


def test_binary_ply_is_little_endian_by_default_and_big_on_request(tmp_path, spot):
    save(tmp_path / "a.ply", spot)
    save(tmp_path / "b.ply", spot, byte_order="big")
    save(tmp_path / "c.ply", spot, ascii=True)
    assert b"format binary_little_endian 1.0\n" in (tmp_path / "a.ply").read_bytes()[:40]
    assert b"format binary_big_endian 1.0\n" in (tmp_path / "b.ply").read_bytes()[:40]
    assert b"format ascii 1.0\n" in (tmp_path / "c.ply").read_bytes()[:40]


def test_the_ict_licence_header_survives_every_format(tmp_path):
    original = (DATA / "generic_neutral_mesh.obj").read_text()
    notice = original[: original.index("\n\n")]  # the 24 comment lines
    mesh = load(DATA / "generic_neutral_mesh.obj")
    assert "Permission is hereby granted" in mesh.meta["header"]
    save(tmp_path / "h.obj", mesh)
    assert (tmp_path / "h.obj").read_text().startswith(notice + "\n")
    for name in ["h.ply", "h.off"] + (["h.usda"] if _has_pxr() else []):
        save(tmp_path / name, mesh)
        assert load(tmp_path / name).meta["header"] == mesh.meta["header"], name


def test_save_over_the_file_it_was_loaded_from(tmp_path, spot):
    path = tmp_path / "m.obj"
    save(path, spot)
    mesh = load(path)
    save(path, mesh.with_positions(mesh.vertices * 2))
    assert bits_equal(load(path).vertices, spot.vertices * 2)
    assert os.listdir(tmp_path) == ["m.obj"]


def test_suffix_is_case_insensitive_and_format_overrides_it(tmp_path, spot):
    save(tmp_path / "M.OBJ", spot)
    assert load(tmp_path / "M.OBJ").n_faces == spot.n_faces
    save(tmp_path / "mesh.txt", spot, format="ply")
    assert (tmp_path / "mesh.txt").read_bytes().startswith(b"ply\n")
    assert load(str(tmp_path / "mesh.txt"), format="ply").n_faces == spot.n_faces


def test_loading_never_modifies_the_input(tmp_path):
    path = tmp_path / "spot.obj"
    path.write_bytes((DATA / "spot_control_mesh.obj").read_bytes())
    os.chmod(path, 0o444)
    before = (path.read_bytes(), os.stat(path).st_mtime_ns)
    load(path)
    assert (path.read_bytes(), os.stat(path).st_mtime_ns) == before


def test_saving_keeps_an_existing_files_permissions(tmp_path, spot):
    path = tmp_path / "m.obj"
    path.write_text("old")
    os.chmod(path, 0o640)
    save(path, spot)
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o640
    umask = os.umask(0o022)
    os.umask(umask)
    save(tmp_path / "new.ply", spot)
    assert stat.S_IMODE(os.stat(tmp_path / "new.ply").st_mode) == 0o666 & ~umask


# =========================================================================== OBJ reading
def test_obj_statement_forms():
    text = b"""# head comment
# second
mtllib a.mtl b.mtl
v 0 0 0 1
v 1 0 0 0.5 0.5 0.5
v 1 1 0
  v 0 1 0
v 2 0 0
vt 0 0
vt 1
vt 1 1 0
vn 0 0 1
o first
usemtl red
f 1/1/1 2/2/1 3/3/1
f -5/-3 -3/-2 -2/-1 # relative to the last v and vt before the face
o second
s off
f 2/2 5/1 \\
  3/3
l 1 2
"""
    mesh = parse_obj(text.replace(b"\n", b"\r\n"), name="t.obj")
    assert mesh.faces() == [[0, 1, 2], [0, 2, 3], [1, 4, 2]]
    np.testing.assert_array_equal(mesh.vertices[1], [1, 0, 0])  # w and colours are ignored
    uv = [[0, 0], [1, 0], [1, 1], [0, 0], [1, 0], [1, 1], [1, 0], [0, 0], [1, 1]]
    np.testing.assert_array_equal(mesh.corner_data["uv"], uv)
    assert mesh.meta["header"] == " head comment\n second"
    assert mesh.meta["mtllib"] == "a.mtl b.mtl"
    assert mesh.meta["groups"] == ["first", "second"] and mesh.meta["group_keyword"] == "o"
    np.testing.assert_array_equal(mesh.face_data["group"], [0, 0, 1])
    np.testing.assert_array_equal(mesh.face_data["material"], [0, 0, 0])
    assert mesh.meta["materials"] == ["red"]


def test_obj_writes_o_back_when_the_file_used_o(tmp_path):
    text = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\no Cube\nf 1 2 3\no Plane.001\nf 1 3 4\n"
    save(tmp_path / "o.obj", parse_obj(text))
    written = (tmp_path / "o.obj").read_bytes()
    assert b"\no Cube\nf 1 2 3\no Plane.001\nf 1 3 4\n" in written
    np.testing.assert_array_equal(load(tmp_path / "o.obj").face_data["group"], [0, 1])


def test_obj_with_classic_mac_line_ends_and_no_final_newline():
    mesh = parse_obj(b"v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3")
    assert mesh.faces() == [[0, 1, 2]]


def test_obj_faces_before_any_group_get_minus_one_and_a_bare_g_ends_a_group(tmp_path):
    text = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\ng a\nf 1 3 4\ng\nf 2 5 3\n"
    mesh = parse_obj(text)
    np.testing.assert_array_equal(mesh.face_data["group"], [-1, 0, -1])
    save(tmp_path / "g.obj", mesh)
    np.testing.assert_array_equal(load(tmp_path / "g.obj").face_data["group"], [-1, 0, -1])


@pytest.mark.parametrize("name", REAL)
def test_real_obj_matches_a_naive_reader(name):
    mesh = load(DATA / name)
    V, faces, uvs, mats, mat_names = naive_obj(DATA / name)
    assert bits_equal(mesh.vertices, V)
    assert mesh.faces() == faces
    if uvs is None:
        assert "uv" not in mesh.corner_data
    else:
        assert bits_equal(mesh.corner_data["uv"], uvs)
    if mats is None:
        assert "material" not in mesh.face_data
    else:
        np.testing.assert_array_equal(mesh.face_data["material"], mats)
        assert mesh.meta["materials"] == mat_names


# =========================================================================== against meshio


def meshio_faces(m) -> list[list[int]]:
    """meshio splits the faces into blocks by type, in file order: put them back together."""
    out = []
    for block in m.cells:
        out.extend(np.asarray(block.data).tolist())
    return out


@pytest.mark.parametrize("name", REAL)
def test_real_obj_matches_meshio(tmp_path, name):
    meshio = pytest.importorskip("meshio")
    path = DATA / name
    # meshio's OBJ reader refuses files with more vt than v lines: hand it the file
    # without its vt lines (its face parser takes the index before the first '/').
    plain = tmp_path / name
    plain.write_text("".join(line for line in path.read_text().splitlines(True) if not line.startswith("vt ")))
    ref = meshio.read(plain)
    mesh = load(path)
    assert bits_equal(mesh.vertices, ref.points)
    assert mesh.faces() == meshio_faces(ref)  # meshio keeps the file order


# meshio's OFF reader and writer handle triangles only: OFF is checked on the triangle mesh.
MESHIO_CASES = [(n, s, kw) for n in REAL for s, kw in [(".ply", {}), (".ply", {"ascii": True}), (".obj", {})]]
MESHIO_CASES += [("hand_lowres.obj", ".off", {})]


@pytest.mark.parametrize("name, suffix, kw", MESHIO_CASES)
def test_meshio_reads_what_we_write(tmp_path, name, suffix, kw):
    meshio = pytest.importorskip("meshio")
    mesh = load(DATA / name)
    plain = ms.Mesh(mesh.vertices, mesh.faces())  # meshio cannot read PLY per-corner uv lists
    path = tmp_path / ("m" + suffix)
    save(path, plain, **kw)
    ref = meshio.read(path)
    assert bits_equal(ref.points, mesh.vertices)
    assert meshio_faces(ref) == mesh.faces()


@pytest.mark.parametrize(
    "name, fmt, kw",
    [(n, f, kw) for n in ["spot_control_mesh.obj", "hand_lowres.obj"] for f, kw in [("ply", {"binary": True}), ("ply", {"binary": False}), ("obj", {})]]
    + [("hand_lowres.obj", "off", {})],
)
def test_we_read_what_meshio_writes(tmp_path, name, fmt, kw):
    meshio = pytest.importorskip("meshio")
    mesh = load(DATA / name)
    faces = mesh.faces()
    cells = []
    for face in faces:  # meshio wants blocks by type; keep the order with one block per run
        kind = {3: "triangle", 4: "quad"}.get(len(face), "polygon")
        if cells and cells[-1][0] == kind and len(cells[-1][1][0]) == len(face):
            cells[-1][1].append(face)
        else:
            cells.append((kind, [face]))
    path = tmp_path / f"m.{fmt}"
    meshio.write(path, meshio.Mesh(mesh.vertices, cells), file_format=fmt, **kw)
    back = load(path)
    np.testing.assert_allclose(back.vertices, mesh.vertices, rtol=1e-15, atol=0)
    assert back.faces() == faces


# =========================================================================== PLY reading
def _ply_header(fmt, vertex_props, extra=""):
    return (
        f"ply\nformat {fmt} 1.0\ncomment hello\nobj_info ignored\nelement vertex 4\n{vertex_props}"
        f"element edge 2\nproperty list uchar int vertex_pair\nproperty uchar crease\n"
        f"element face 2\nproperty uchar flags\nproperty list uint short vertex_index\nproperty float area\n"
        f"{extra}end_header\n"
    ).encode()


@pytest.mark.parametrize("endian", ["<", ">"])
def test_binary_ply_with_other_elements_lists_and_types(endian):
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    vprops = "property float x\nproperty double y\nproperty short z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty float s\nproperty float t\nproperty float nx\n"
    extra = "element material 1\nproperty list uchar float ambient\n"
    head = _ply_header(fmt, vprops, extra)
    body = b""
    xyz = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    for i, (x, y, z) in enumerate(xyz):
        body += struct.pack(endian + "fdhBBBfff", x, y, z, 10 * i, 20, 30, i / 4, 1 - i / 4, 0.0)
    body += struct.pack(endian + "BiiB", 2, 0, 1, 1) + struct.pack(endian + "BiiB", 2, 1, 2, 0)  # the edges
    body += struct.pack(endian + "BI3hf", 7, 3, 0, 1, 2, 0.5) + struct.pack(endian + "BI3hf", 8, 3, 0, 2, 3, 0.5)
    body += struct.pack(endian + "B3f", 3, 0.1, 0.2, 0.3)
    mesh = parse_ply(head + body)
    assert mesh.faces() == [[0, 1, 2], [0, 2, 3]]
    np.testing.assert_array_equal(mesh.vertices, xyz)
    np.testing.assert_array_equal(mesh.vertex_data["color"][:, 0], [0, 10, 20, 30])
    np.testing.assert_allclose(mesh.vertex_data["uv"][:, 0], [0, 0.25, 0.5, 0.75])
    assert "nx" not in mesh.vertex_data
    np.testing.assert_array_equal(mesh.face_data["flags"], [7, 8])
    np.testing.assert_array_equal(mesh.face_data["area"], [0.5, 0.5])
    assert mesh.meta["header"] == "hello"


@pytest.mark.parametrize("ctype, code", [("uchar", "B"), ("char", "b"), ("short", "h"), ("ushort", "H"), ("int", "i"), ("uint", "I"), ("int64", "q"), ("uint64", "Q")])
@pytest.mark.parametrize("endian", ["<", ">"])
def test_binary_ply_list_count_types_in_uniform_and_mixed_faces(ctype, code, endian):
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    head = (
        f"ply\nformat {fmt} 1.0\nelement vertex 5\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face 2\nproperty list {ctype} uint vertex_indices\nend_header\n"
    ).encode()
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 1, 0]], endian + "f8").tobytes()
    uniform = [[0, 1, 2], [0, 2, 3]]
    mixed = [[0, 1, 2], [0, 2, 3, 4]]
    for faces in (uniform, mixed):
        body = b"".join(struct.pack(endian + code + "I" * len(f), len(f), *f) for f in faces)
        assert parse_ply(head + V + body).faces() == faces
        with pytest.raises(FormatError, match="truncated"):
            parse_ply(head + V + body[:-1])


def test_ascii_ply_with_other_elements():
    vprops = "property float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\n"
    head = _ply_header("ascii", vprops)
    body = b"0 0 0 0 0\n1 0 0 1 0\n1 1 0 1 1\n0 1 0 0 1\n2 0 1 0\n2 1 2 1\n5 3 0 1 2 0.5\n6 3 0 2 3 0.5\n"
    mesh = parse_ply(head + body)
    assert mesh.faces() == [[0, 1, 2], [0, 2, 3]]
    np.testing.assert_array_equal(mesh.vertex_data["uv"], [[0, 0], [1, 0], [1, 1], [0, 1]])


def test_ply_without_faces_is_a_point_set():
    mesh = parse_ply(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n1 2 3\n4 5 6\n")
    assert mesh.n_vertices == 2 and mesh.n_faces == 0


# =========================================================================== OFF reading
def test_off_variants_and_comments():
    text = b"""# made by hand
COFF 4 2 0
# vertices
0 0 0 255 0 0 255
1 0 0 255 0 0 255

1 1 0 0 255 0 255   # a comment after a vertex
0 1 0 0 0 255 255
3 0 1 2 1 0 0
3 0 2 3
"""
    mesh = parse_off(text)
    assert mesh.faces() == [[0, 1, 2], [0, 2, 3]]
    np.testing.assert_array_equal(mesh.vertices[2], [1, 1, 0])
    assert mesh.meta["header"] == " made by hand"
    assert parse_off(b"NOFF\n3 1 3\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n").n_faces == 1
    assert parse_off(b"3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").n_faces == 1  # the keyword is optional


# =========================================================================== USD
def _has_pxr():
    try:
        import pxr  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.parametrize("name, kw", USD, ids=ids(USD))
def test_usd_round_trip_with_st(tmp_path, spot, name, kw):
    pytest.importorskip("pxr")
    P = awkward_positions(spot.n_vertices)
    P[:2] = [[-0.0, 1e-30, 1e30], [0.1, 1 / 3, -2.0**-140]]  # inside float32's range
    P32 = P.astype(np.float32).astype(np.float64)
    uv32 = spot.corner_data["uv"].astype(np.float32).astype(np.float64)
    mesh = ms.Mesh(P32, spot.faces(), corner_data={"uv": uv32})
    save(tmp_path / name, mesh, **kw)
    head = (tmp_path / name).read_bytes()[:8]
    assert head == (b"#usda 1." if name.endswith("a") or kw.get("ascii") else b"PXR-USDC")
    back = load(tmp_path / name)
    assert bits_equal(back.vertices, mesh.vertices)  # float32 values come back bit for bit
    same_faces(back, mesh)
    assert bits_equal(back.corner_data["uv"], uv32)
    assert back.meta["usd_prim_path"] == "/mesh"
    assert os.listdir(tmp_path) == [name]


def test_usd_rounds_float64_positions_to_float32_and_writes_the_schema(tmp_path, spot):
    pxr = pytest.importorskip("pxr")
    save(tmp_path / "m.usda", spot)
    back = load(tmp_path / "m.usda")
    assert bits_equal(back.vertices, spot.vertices.astype(np.float32).astype(np.float64))
    stage = pxr.Usd.Stage.Open(str(tmp_path / "m.usda"))
    prim = pxr.UsdGeom.Mesh(stage.GetPrimAtPath("/mesh"))
    assert prim.GetSubdivisionSchemeAttr().Get() == "none"
    assert prim.GetOrientationAttr().Get() == "rightHanded"
    extent = np.asarray(prim.GetExtentAttr().Get())
    np.testing.assert_allclose(extent, [spot.vertices.min(0), spot.vertices.max(0)], rtol=1e-6)
    assert stage.GetDefaultPrim().GetPath() == "/mesh"


def test_usd_vertex_st_and_a_nested_prim_path(tmp_path, spot):
    pytest.importorskip("pxr")
    uv = np.random.default_rng(4).random((spot.n_vertices, 2)).astype(np.float32).astype(np.float64)
    mesh = ms.Mesh(spot.vertices, spot.faces(), vertex_data={"uv": uv}, meta={"usd_prim_path": "/World/geo/spot", "up_axis": "Z"})
    save(tmp_path / "m.usdc", mesh)
    back = load(tmp_path / "m.usdc")
    assert bits_equal(back.vertex_data["uv"], uv)
    assert back.meta["usd_prim_path"] == "/World/geo/spot" and back.meta["up_axis"] == "Z"
    assert load(tmp_path / "m.usdc", prim_path="/World/geo/spot").n_faces == spot.n_faces


def _authored_stage(path, orientation="rightHanded", indexed=False, samples=False):
    from pxr import Sdf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/root")
    UsdGeom.Xform.Define(stage, "/root/empty")
    mesh = UsdGeom.Mesh.Define(stage, "/root/quad")
    other = UsdGeom.Mesh.Define(stage, "/root/tri")
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    if samples:
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), 1.0)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts * 2), 2.0)
    else:
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts))
    mesh.GetFaceVertexCountsAttr().Set([4])
    mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 3])
    mesh.GetOrientationAttr().Set(orientation)
    pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    st = np.array([[0, 0], [0.5, 0], [0.5, 0.5], [0, 0.5]], np.float32)
    if indexed:
        pv.Set(Vt.Vec2fArray.FromNumpy(st[::-1].copy()))
        pv.SetIndices(Vt.IntArray([3, 2, 1, 0]))
    else:
        pv.Set(Vt.Vec2fArray.FromNumpy(st))
    other.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts[:3]))
    other.GetFaceVertexCountsAttr().Set([3])
    other.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    stage.GetRootLayer().Save()
    return st.astype(np.float64)


def test_usd_left_handed_faces_are_rewound_counter_clockwise(tmp_path):
    pytest.importorskip("pxr")
    st = _authored_stage(tmp_path / "l.usda", orientation="leftHanded")
    mesh = load(tmp_path / "l.usda")
    assert mesh.faces() == [[0, 3, 2, 1]]
    np.testing.assert_array_equal(mesh.corner_data["uv"], st[[0, 3, 2, 1]])
    assert mesh.face_normals[0, 2] < 0  # left-handed (0,1,2,3) in the xy plane faces -z


def test_usd_first_mesh_prim_path_argument_indexed_st_and_time(tmp_path):
    pytest.importorskip("pxr")
    st = _authored_stage(tmp_path / "s.usda", indexed=True, samples=True)
    first = load(tmp_path / "s.usda")
    assert first.meta["usd_prim_path"] == "/root/quad"
    np.testing.assert_array_equal(first.corner_data["uv"], st)
    np.testing.assert_array_equal(first.vertices[2], [1, 1, 0])  # only samples: the earliest
    np.testing.assert_array_equal(load(tmp_path / "s.usda", time=2.0).vertices[2], [2, 2, 0])
    assert load(tmp_path / "s.usda", prim_path="/root/tri").faces() == [[0, 1, 2]]


def test_usd_sees_a_file_replaced_while_a_stage_holds_it(tmp_path, spot):
    pxr = pytest.importorskip("pxr")
    path = tmp_path / "m.usda"
    save(path, spot)
    held = pxr.Usd.Stage.Open(str(path))  # keeps the layer in USD's registry
    save(path, spot.with_positions(spot.vertices + 1))
    assert np.allclose(load(path).vertices, spot.vertices + 1, atol=1e-5)
    del held


# =========================================================================== errors
def test_unknown_suffix_lists_the_supported_ones(tmp_path, spot):
    for call in (lambda: load(tmp_path / "m.stl"), lambda: save(tmp_path / "m.stl", spot), lambda: load(tmp_path / "noext")):
        with pytest.raises(FormatError) as info:
            call()
        for s in (".obj", ".ply", ".off", ".usd", ".usda", ".usdc"):
            assert s in str(info.value)
    assert not os.listdir(tmp_path)
    with pytest.raises(FormatError, match="unknown format"):
        load(tmp_path / "m.obj", format="stl")


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".off", ".usda"])
def test_missing_file_and_directory(tmp_path, suffix):
    if suffix == ".usda":
        pytest.importorskip("pxr")
    with pytest.raises(FormatError, match="no such file") as info:
        load(tmp_path / ("missing" + suffix))
    assert "missing" + suffix in str(info.value)
    (tmp_path / ("dir" + suffix)).mkdir()
    with pytest.raises(FormatError, match="directory"):
        load(tmp_path / ("dir" + suffix))


def test_truncated_binary_ply_names_the_element_and_offset(spot):
    data = _ply_bytes(spot, ascii=False)
    body = data.index(b"end_header\n") + len(b"end_header\n")
    vertex_end = body + spot.n_vertices * 24
    for cut in [body + 5, vertex_end - 1, vertex_end, vertex_end + 3, len(data) - 1]:
        with pytest.raises(FormatError, match="truncated") as info:
            parse_ply(data[:cut], name="cut.ply")
        msg = str(info.value)
        assert "cut.ply" in msg and f"ends at byte {cut}" in msg
        assert ("'vertex'" in msg) == (cut < vertex_end)
        assert ("'face'" in msg) == (cut >= vertex_end)


def test_truncated_ascii_ply_and_off(spot):
    data = _ply_bytes(spot, ascii=True)
    with pytest.raises(FormatError, match="truncated.*'face'"):
        parse_ply(data[: len(data) - 30])
    with pytest.raises(FormatError, match="truncated"):
        parse_off(b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n")


def _ply_bytes(mesh, **kw):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        save(os.path.join(d, "m.ply"), mesh, **kw)
        with open(os.path.join(d, "m.ply"), "rb") as f:
            return f.read()


@pytest.mark.parametrize(
    "data, words",
    [
        (b"plyx\n", ["not a PLY file"]),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", ["end_header"]),
        (b"ply\nformat text 1.0\nend_header\n", ["header line 2", "format"]),
        (b"ply\nformat ascii 1.0\nproperty float x\nend_header\n", ["header line 3", "before any 'element'"]),
        (b"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", ["header line 3", "count >= 0"]),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n", ["header line 4", "float128"]),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty list float int x\nend_header\n", ["integer type"]),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float x\nend_header\n", ["already has"]),
        (b"ply\nformat ascii 1.0\nwhat is this\nend_header\n", ["unknown header keyword"]),
        (b"ply\nelement vertex 0\nend_header\n", ["no 'format' line"]),
        (b"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n", ["no 'vertex' element"]),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n", ["x, y, z", "missing y, z"]),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 zero\n",
         ["line 8", "'zero'"]),
        (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n",
         ["line 13", "whole number", "'1.5'"]),
        (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         b"element face 1\nproperty list uchar int faces\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
         ["'vertex_indices'", "faces"]),
    ],
)  # fmt: skip
def test_ply_malformed_header_and_body(data, words):
    with pytest.raises(FormatError) as info:
        parse_ply(data, name="bad.ply")
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize(
    "text, line, words",
    [
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", 4, ["'x'"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n\n# c\nf 1 2 3.5\n", 6, ["'3.5'"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n", 4, ["more than two '/'"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 2 3\n", 4, ["'/1'"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \\\n\n", 4, ["3 or more vertices"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", 4, ["index 0", "start at 1"]),
        (b"v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", 2, ["x y z", "got 2"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 one 0\nf 1 2 3\n", 3, ["'one'"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt\nf 1 2 3\n", 4, ["'vt'"]),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\0\n", 4, ["NUL"]),
    ],
)
def test_obj_malformed_lines_name_the_line(text, line, words):
    with pytest.raises(FormatError) as info:
        parse_obj(text, name="bad.obj")
    msg = str(info.value)
    assert f"bad.obj, line {line}:" in msg
    for w in words:
        assert w in msg


def test_obj_bad_face_token_in_a_real_file_names_its_line(tmp_path):
    lines = (DATA / "spot_control_mesh.obj").read_bytes().split(b"\n")
    k = next(i for i, line in enumerate(lines) if line.startswith(b"f ")) + 37
    lines[k] = lines[k].replace(b"/", b"|", 1)
    (tmp_path / "bad.obj").write_bytes(b"\n".join(lines))
    with pytest.raises(FormatError, match=f"bad.obj, line {k + 1}: cannot read face vertex"):
        load(tmp_path / "bad.obj")


def test_obj_mixed_vt_and_no_vt_faces_name_the_line():
    head = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\n"
    with pytest.raises(FormatError, match=r"line 7: the face lacks texture indices .* line 6 has them"):
        parse_obj(head + b"f 1/1 2/1 3/1\nf 1 3 4\n")
    with pytest.raises(FormatError, match=r"line 7: the face has texture indices .* line 6 lacks them"):
        parse_obj(head + b"f 1 2 3\nf 1/1 3/1 4/1\n")
    with pytest.raises(FormatError, match=r"line 6: the face has texture indices \(v/vt\) on 2 of its 3 corners"):
        parse_obj(head + b"f 1/1 2/1 3\nf 1 3 4\n")
    with pytest.raises(FormatError, match=r"line 6: .* on 1 of its 3 corners"):
        parse_obj(head + b"f 1//1 2/1/1 3//1\n")


def test_face_index_out_of_range_is_a_mesh_error(tmp_path):
    with pytest.raises(MeshError, match=r"bad.obj, line 4: vertex index 9 is out of range; the file has 3 'v' lines"):
        parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", name="bad.obj")
    with pytest.raises(MeshError, match=r"line 4: vertex index -4 is out of range"):
        parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n")
    with pytest.raises(MeshError, match=r"line 5: texture index 2 is out of range; the file has 1 'vt' lines"):
        parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/2\n")
    with pytest.raises(MeshError, match="bad.off: .*out of range"):
        parse_off(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", name="bad.off")
    with pytest.raises(MeshError, match="bad.ply: .*out of range"):
        parse_ply(
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            b"element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
            name="bad.ply",
        )


@pytest.mark.parametrize(
    "text, words",
    [
        (b"", ["empty file"]),
        (b"OFF\n", ["expected the counts"]),
        (b"OFF\n3 x 0\n", ["line 2", "'3 x 0'"]),
        (b"4OFF\n1 0 0\n0 0 0 0\n", ["not supported"]),
        (b"OFF BINARY\n", ["binary OFF"]),
        (b"OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n", ["line 4", "x y z"]),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", ["line 6", "n = 4"]),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\nthree 0 1 2\n", ["line 6", "'three'"]),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2.0\n", ["line 6", "'2.0'"]),
    ],
)
def test_off_malformed(text, words):
    with pytest.raises(FormatError) as info:
        parse_off(text, name="bad.off")
    for w in words:
        assert w in str(info.value)


def test_options_that_do_not_fit_the_format(tmp_path, spot):
    with pytest.raises(FormatError, match="USD files only"):
        load(DATA / "hand_lowres.obj", prim_path="/mesh")
    with pytest.raises(FormatError, match="text format"):
        save(tmp_path / "m.obj", spot, ascii=False)
    with pytest.raises(FormatError, match="byte_order"):
        save(tmp_path / "m.ply", spot, byte_order="middle")
    with pytest.raises(FormatError, match="binary PLY only"):
        save(tmp_path / "m.off", spot, byte_order="big")
    with pytest.raises(FormatError, match="needs a meshslide Mesh"):
        save(tmp_path / "m.obj", "not a mesh")
    with pytest.raises(FormatError, match="os.PathLike"):
        load(42)
    assert not os.listdir(tmp_path)


def test_a_registered_format_is_one_format_object_and_load_save_and_the_cli_use_it(tmp_path, spot, capsys):
    from meshslide.cli import main
    from meshslide.io.atomic import atomic_write
    from meshslide.io.registry import Format, format_for, register_format, suffixes, unregister_format

    def read_xyzf(path, *, time=None):  # a text format of its own: "v x y z" and "f i j k ..." lines, 0-based
        rows = [line.split() for line in open(path).read().splitlines()]
        V = np.array([[float(x) for x in r[1:]] for r in rows if r[0] == "v"], dtype=np.float64).reshape(-1, 3)
        faces = [[int(i) for i in r[1:]] for r in rows if r[0] == "f"]
        return ms.Mesh(V * (1.0 if time is None else time), faces)

    def write_xyzf(path, mesh):
        with atomic_write(path) as f:
            for p in mesh.vertices:
                f.write(("v %r %r %r\n" % tuple(p.tolist())).encode())
            for k in range(mesh.n_faces):
                ids = mesh.face_vertices[mesh.face_offsets[k]:mesh.face_offsets[k + 1]]
                f.write(("f " + " ".join(map(str, ids.tolist())) + "\n").encode())

    fmt = Format("xyzf", (".xyzf",), read_xyzf, write_xyzf, read_options=("time",))
    assert fmt.title == "XYZF"
    register_format(fmt)
    try:
        assert format_for("a/b.XYZF") is fmt and format_for("x", "xyzf") is fmt and ".xyzf" in suffixes()
        save(tmp_path / "m.xyzf", spot)
        back = load(tmp_path / "m.xyzf")
        assert np.array_equal(back.vertices, spot.vertices) and np.array_equal(back.face_vertices, spot.face_vertices)
        assert np.array_equal(load(tmp_path / "m.xyzf", time=2.0).vertices, 2.0 * spot.vertices)
        with pytest.raises(FormatError, match="prim_path applies to USD files only"):
            load(tmp_path / "m.xyzf", prim_path="/mesh")
        with pytest.raises(FormatError, match="XYZF is a text format"):
            save(tmp_path / "n.xyzf", spot, ascii=False)
        with pytest.raises(FormatError, match="already"):
            register_format(Format("other", (".xyzf",), read_xyzf, write_xyzf))
        # the command line reads the same registry: it slides into the new format
        code = main(["-q", "slide", str(tmp_path / "m.xyzf"), str(tmp_path / "s.xyzf"), "--handle", "0",
                     "-d", "0.01", "0", "0", "--radius", "0.2"])
        assert code == 0 and load(tmp_path / "s.xyzf").n_vertices == spot.n_vertices
    finally:
        assert unregister_format("xyzf") is fmt
    assert ".xyzf" not in suffixes()
    with pytest.raises(FormatError, match="unknown mesh format"):
        load(tmp_path / "m.xyzf")
    with pytest.raises(FormatError, match="built-in"):
        unregister_format("obj")


def test_save_into_a_missing_folder(tmp_path, spot):
    with pytest.raises(FormatError, match="cannot write"):
        save(tmp_path / "no" / "such" / "m.obj", spot)


# ----------------------------------------------------------------- atomic writes
def _explode(*args, **kwargs):
    raise RuntimeError("disk on fire")


@pytest.mark.parametrize("name", ["m.obj", "m.ply", "m.off", "m.usda", "m.usdc"])
def test_a_failed_rename_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, spot, name):
    if name.startswith("m.usd"):
        pytest.importorskip("pxr")
    path = tmp_path / name
    path.write_bytes(b"the old content")
    import meshslide.io.atomic as atomic

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(atomic.os, "replace", refuse)
    with pytest.raises(FormatError, match="cannot write.*Permission denied"):
        save(path, spot)
    assert path.read_bytes() == b"the old content"
    assert os.listdir(tmp_path) == [name]


def test_a_writer_failing_midway_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch, spot):
    import meshslide.io.obj as obj
    import meshslide.io.ply as ply

    real = obj.format_obj

    def half(mesh):
        chunks = real(mesh)
        yield next(chunks)
        yield next(chunks)
        raise RuntimeError("disk on fire")

    for name, module, attr, value in [("m.obj", obj, "format_obj", half), ("m.ply", ply, "_binary_faces", _explode)]:
        path = tmp_path / name
        path.write_bytes(b"the old content")
        with monkeypatch.context() as m:
            m.setattr(module, attr, value)
            with pytest.raises(RuntimeError, match="disk on fire"):
                save(path, spot)
        assert path.read_bytes() == b"the old content"
    assert sorted(os.listdir(tmp_path)) == ["m.obj", "m.ply"]
    with monkeypatch.context() as m:  # a failure on a new file leaves nothing at all
        m.setattr(ply, "_binary_faces", _explode)
        with pytest.raises(RuntimeError):
            save(tmp_path / "fresh.ply", spot)
    assert sorted(os.listdir(tmp_path)) == ["m.obj", "m.ply"]


def test_usd_failure_before_writing_leaves_nothing(tmp_path, spot):
    pytest.importorskip("pxr")
    bad = ms.Mesh(spot.vertices, spot.faces(), meta={"usd_prim_path": "not a path"})
    with pytest.raises(FormatError, match="usd_prim_path"):
        save(tmp_path / "m.usda", bad)
    with pytest.raises(FormatError, match="binary"):
        save(tmp_path / "m.usdc", spot, ascii=True)
    assert not os.listdir(tmp_path)


# ----------------------------------------------------------------- USD errors
def test_usd_without_usd_core_says_how_to_install_it(tmp_path, monkeypatch, spot):
    monkeypatch.setitem(sys.modules, "pxr", None)  # makes "import pxr" raise ImportError
    for call in (lambda: load(tmp_path / "m.usda"), lambda: save(tmp_path / "m.usdc", spot)):
        with pytest.raises(FormatError, match=r'pip install "meshslide\[usd\]"'):
            call()
    assert not os.listdir(tmp_path)


def test_usd_errors(tmp_path):
    pytest.importorskip("pxr")
    (tmp_path / "bad.usda").write_text("#usda 1.0\n( garbage")
    with pytest.raises(FormatError, match="bad.usda: cannot open as USD"):
        load(tmp_path / "bad.usda")
    _authored_stage(tmp_path / "s.usda")
    with pytest.raises(FormatError, match="no prim at '/nothing'"):
        load(tmp_path / "s.usda", prim_path="/nothing")
    with pytest.raises(FormatError, match="Xform, not a Mesh"):
        load(tmp_path / "s.usda", prim_path="/root/empty")
    with pytest.raises(FormatError, match="absolute prim path"):
        load(tmp_path / "s.usda", prim_path="root/quad")
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    UsdGeom.Xform.Define(stage, "/a")
    stage.GetRootLayer().Save()
    with pytest.raises(FormatError, match="no Mesh prim"):
        load(tmp_path / "empty.usda")


def test_io_module_exports_and_warmup():
    assert set(msio.SUFFIXES) == {".obj", ".ply", ".off", ".usd", ".usda", ".usdc"}
    assert callable(msio.load) and callable(msio.save)
    msio.warmup()
