"""The polygon mesh: construction, validation, connectivity, normals, evaluation."""

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
from meshslide.errors import MeshError

pytestmark = pytest.mark.fast


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "make, words",
    [
        (Z.nonmanifold_edge, ["non-manifold edge (0, 1)", "3 faces"]),
        (Z.nonmanifold_vertex, ["non-manifold vertex 0"]),
        (Z.inconsistent_orientation, ["disagree on orientation"]),
        (Z.repeated_vertex_face, ["face 3 repeats vertex 4"]),
        (Z.out_of_range_face, ["out of range", "face 3 refers to vertex 9"]),
        (Z.nan_vertex, ["vertex 4 has a NaN"]),
    ],
)
def test_bad_meshes_are_refused_with_a_message_naming_the_place(make, words):
    V, F = make()
    with pytest.raises(MeshError) as info:
        ms.Mesh(V, F)
    for w in words:
        assert w in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    "V, F, words",
    [
        (np.zeros((4, 2)), [[0, 1, 2]], ["shape (n, 3)", "(4, 2)"]),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1]], ["3 or more vertices"]),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, -1]], ["out of range"]),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.array([[0.0, 1.5, 2.0]]), ["whole numbers"]),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1.5, 2]], ["whole numbers"]),
        ([[0, 0, 0], [1, 0, 0], [np.inf, 1, 0]], [[0, 1, 2]], ["vertex 2", "infinite"]),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], 7, ["list of index lists"]),
        ([["a", 0, 0]], [[0, 0, 0]], ["numbers"]),
    ],
)
def test_bad_arrays_are_refused(V, F, words):
    with pytest.raises(MeshError) as info:
        ms.Mesh(V, F)
    for w in words:
        assert w in str(info.value)


def test_from_arrays_checks_counts():
    with pytest.raises(MeshError, match="add up to 7 corners but there are 6"):
        ms.Mesh.from_arrays(np.zeros((4, 3)), [3, 4], [0, 1, 2, 0, 2, 3])


def test_attribute_rows_must_match():
    V, F = Z.plane_grid(2, 2)
    with pytest.raises(MeshError, match="corner attribute 'uv' must have 16 rows"):
        ms.Mesh(V, F, corner_data={"uv": np.zeros((5, 2))})


# --------------------------------------------------------------------------- legal odd meshes


def test_degenerate_face_is_legal_and_gets_finite_normals():
    V, F = Z.degenerate_face()
    m = ms.Mesh(V, F)
    assert np.all(np.isfinite(m.vertex_normals))
    assert np.allclose(np.linalg.norm(m.vertex_normals, axis=1), 1.0)
    assert np.all(m.face_normals[4] == 0)


def test_unreferenced_vertices_are_legal_and_never_move():
    V, F = Z.unreferenced_vertices()
    m = ms.Mesh(V, F)
    assert np.all(m.vertex_normals[25:] == 0)
    res = ms.slide(m, 12, [0.1, 0.05, 0], radius=100.0)
    assert not np.isin([25, 26, 27], res.active).any()
    assert np.array_equal(res.positions[25:], V[25:])
    with pytest.raises(ms.SlideError, match="unreferenced"):
        ms.slide(m, 26, [0.1, 0, 0], radius=1.0)


def test_components_and_boundary_loops():
    V, F = Z.two_components()
    assert ms.Mesh(V, F).n_components == 2
    V, F = Z.with_hole()
    m = ms.Mesh(V, F)
    loops = m.boundary_loops()
    assert len(loops) == 2
    assert sorted(len(l) for l in loops) == [8, 24]
    # Each loop runs along boundary halfedges, interior on the left: consecutive pairs are edges.
    t = m.topology
    bnd = {(int(t.face_vertices[h]), int(t.face_vertices[t.next_corner[h]])) for h in np.flatnonzero(t.twin < 0)}
    for loop in loops:
        for a, b in zip(loop, np.roll(loop, -1)):
            assert (int(a), int(b)) in bnd
    V, F = Z.quad_sphere(4)
    assert ms.Mesh(V, F).boundary_loops() == []


# --------------------------------------------------------------------------- connectivity


@pytest.mark.parametrize("make", [lambda: Z.quad_sphere(6), lambda: Z.latlong_sphere(8, 16), lambda: Z.ngon_plane(),
                                  lambda: Z.plane_grid(5, 4, kind="mixed"), lambda: Z.cylinder(12, 5, kind="tri")])
def test_twins_and_fans(make):
    V, F = make()
    m = ms.Mesh(V, F)
    t = m.topology
    fv, nxt, tw = t.face_vertices, t.next_corner, t.twin
    inner = tw >= 0
    # A twin runs the other way along the same edge, and twins pair up.
    assert np.array_equal(fv[tw[inner]], fv[nxt[inner]])
    assert np.array_equal(fv[nxt[tw[inner]]], fv[inner])
    assert np.array_equal(tw[tw[inner]], np.flatnonzero(inner))
    # Fans: every corner of a vertex once; consecutive corners share the edge to the previous vertex.
    for v in range(0, m.n_vertices, max(1, m.n_vertices // 50)):
        fan = m.vertex_fan(v)
        assert np.all(fv[fan] == v)
        assert sorted(fan.tolist()) == sorted(np.flatnonzero(fv == v).tolist())
        for a, b in zip(fan[:-1], fan[1:]):
            assert tw[t.prev_corner[a]] == b
        ring = m.one_ring(v)
        assert len(set(ring.tolist())) == len(ring)


def test_with_positions_shares_the_topology_and_arrays_are_read_only():
    V, F = Z.quad_sphere(4)
    m = ms.Mesh(V, F)
    m2 = m.with_positions(V * 2)
    assert m2.topology is m.topology
    assert np.allclose(m2.vertex_normals, m.vertex_normals)
    for a in (m.vertices, m.face_vertices, m.topology.twin, m.vertex_normals):
        with pytest.raises(ValueError):
            a[0] = 0
    with pytest.raises(MeshError, match="positions have 3 vertices"):
        m.with_positions(V[:3])


@pytest.mark.parametrize("how", ["ball", "surface", "weights", "read"])
def test_with_positions_checks_new_positions_for_nans_when_they_are_first_read(how):
    """New positions on a shared topology are checked where they are first read (a
    slide's ball in its own pass over them), with the same message as the constructor."""
    V, F = Z.quad_sphere(6)
    m = ms.Mesh(V, F)
    bad = V.copy()
    bad[17, 1] = np.nan
    m2 = m.with_positions(bad)
    with pytest.raises(MeshError, match="vertex 17 has a NaN"):
        if how == "read":
            m2.vertices
        elif how == "weights":
            ms.DeformationSpace(m2, 0, weights=np.r_[1.0, np.zeros(V.shape[0] - 1)])
        else:
            ms.DeformationSpace(m2, 0, radius=0.3, region=how)
    # An infinity far from the handle, outside its ball, is found too.
    far = V.copy()
    far[200] = [np.inf, 0.0, 0.0]
    with pytest.raises(MeshError, match="vertex 200 has a NaN or infinite"):
        ms.slide(m.with_positions(far), 0, [0.01, 0, 0], radius=0.3)
    # Huge finite coordinates overflow the ball's squares but are not refused.
    huge = V.copy()
    huge[200] = [1e200, 0.0, 0.0]
    r = ms.slide(m.with_positions(huge), 0, [0.01, 0, 0], radius=0.3)
    assert np.all(np.isfinite(r.moved))
    # Positions checked once are not checked again; a good mesh reads as ever.
    good = m.with_positions(V * 1.5)
    res = ms.slide(good, 0, [0.01, 0, 0], radius=0.3)
    assert not good._unchecked and np.array_equal(res.positions[res.active], res.moved)


def test_with_positions_shares_attributes_nobody_can_change_and_copies_the_rest():
    V, F = Z.quad_sphere(4)
    w = np.arange(V.shape[0], dtype=float)
    m = ms.Mesh(V, F, vertex_data={"w": w})
    w[0] = 99.0  # the caller's array, still writable: the mesh kept a copy
    assert m.vertex_data["w"][0] == 0.0
    m2 = m.with_positions(V * 2)
    assert m2.vertex_data["w"] is m.vertex_data["w"]  # read-only and its own: shared
    mine = np.ones(V.shape[0])
    m3 = m.with_positions(V, vertex_data={"w": mine})
    mine[:] = 5.0
    assert np.all(m3.vertex_data["w"] == 1.0) and not m3.vertex_data["w"].flags.writeable


def test_input_arrays_are_never_modified_or_aliased():
    V, F = Z.plane_grid(3, 3)
    V0, F0 = V.copy(), F.copy()
    m = ms.Mesh(V, F)
    ms.slide(m, 5, [0.1, 0.1, 0], radius=0.5)
    assert np.array_equal(V, V0) and np.array_equal(F, F0)
    V[0] = 99
    assert not np.array_equal(m.vertices[0], V[0])


def test_from_arrays_equals_faces_lists():
    V, F = Z.ngon_plane()
    m1 = ms.Mesh(V, F)
    counts = [len(f) for f in F]
    m2 = ms.Mesh.from_arrays(V, counts, np.concatenate(F))
    assert np.array_equal(m1.face_vertices, m2.face_vertices)
    assert m1.faces() == [list(map(int, f)) for f in F]
    assert "n-gons" in repr(m1)


def test_large_mesh_connectivity_is_linear_and_vectorised():
    # 250k vertices: exercises the vectorised path (a 1M-vertex timing is in the benchmarks).
    V, F = Z.plane_grid(499, 499)
    m = ms.Mesh(V, F)
    assert m.n_vertices == 500 * 500
    assert len(m.boundary_loops()) == 1 and len(m.boundary_loops()[0]) == 4 * 499


# --------------------------------------------------------------------------- normals


def test_normals_on_a_sphere_point_outward_and_are_accurate():
    for V, F in (Z.quad_sphere(16), Z.latlong_sphere(16, 32), Z.icosphere(3)):
        m = ms.Mesh(V, F)
        err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", m.vertex_normals, V), -1, 1)))
        assert err.max() < 0.5
        assert np.all(np.einsum("ij,ij->i", m.face_normals, m.face_vector_areas) > 0)


def test_nonplanar_quad_normal_is_the_cross_product_of_its_diagonals():
    V = np.array([[0, 0, 0], [1, 0, 0.3], [1, 1, 0], [0, 1, 0.3]], float)
    m = ms.Mesh(V, [[0, 1, 2, 3]])
    want = np.cross(V[2] - V[0], V[3] - V[1])
    assert np.allclose(m.face_normals[0], want / np.linalg.norm(want))
    assert np.allclose(m.face_vector_areas[0], 0.5 * want)


# --------------------------------------------------------------------------- evaluate


def test_evaluate_every_face_kind():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [3, 1, 0], [2.5, 2, 0], [1.5, 2, 0]], float)
    F = [[0, 1, 2], [0, 2, 3], [1, 4, 5, 6, 7, 2]]
    # a triangle, a triangle, and a hexagon
    V = np.vstack([V, [[0, -1, 0], [1, -1, 0]]])
    F = F + [[8, 9, 1, 0]]  # a quad
    m = ms.Mesh(V, F)
    # corners map to corners exactly
    assert np.array_equal(m.evaluate([0, 0, 0], [[0, 0], [1, 0], [0, 1]]), V[[0, 1, 2]])
    assert np.array_equal(m.evaluate([3, 3, 3, 3], [[0, 0], [1, 0], [1, 1], [0, 1]]), V[[8, 9, 1, 0]])
    assert np.array_equal(m.evaluate([2] * 6, [[i, 0] for i in range(6)]), V[[1, 4, 5, 6, 7, 2]])
    # triangle barycentric, quad bilinear
    assert np.allclose(m.evaluate([0], [[0.25, 0.5]]), 0.25 * V[0] + 0.25 * V[1] + 0.5 * V[2])
    assert np.allclose(m.evaluate([3], [[0.5, 0.5]]), V[[8, 9, 1, 0]].mean(axis=0))
    # n-gon: v = 1 is the centroid, u = n closes the perimeter, edges interpolate linearly
    hexv = V[[1, 4, 5, 6, 7, 2]]
    assert np.allclose(m.evaluate([2], [[3.7, 1.0]]), hexv.mean(axis=0))
    assert np.allclose(m.evaluate([2], [[6.0, 0.0]]), hexv[0])
    assert np.allclose(m.evaluate([2], [[2.25, 0.0]]), 0.75 * hexv[2] + 0.25 * hexv[3])
    assert np.allclose(m.evaluate([2], [[1.5, 0.5]]), 0.5 * (0.5 * hexv[1] + 0.5 * hexv[2]) + 0.5 * hexv.mean(axis=0))


def test_evaluate_rejects_bad_input():
    V, F = Z.plane_grid(2, 2)
    m = ms.Mesh(V, F)
    with pytest.raises(MeshError, match="face id 4 out of range"):
        m.evaluate([4], [[0, 0]])
    with pytest.raises(MeshError, match=r"\(n, 2\)"):
        m.evaluate([0], [[0, 0, 0]])
    with pytest.raises(MeshError, match="finite"):
        m.evaluate([0], [[np.nan, 0]])
    with pytest.raises(MeshError, match="integers"):
        m.evaluate([0.5], [[0, 0]])


def test_per_region_keeps_the_last_few_results_per_topology_read_only():
    from meshslide.mesh.connectivity import PerRegion

    V, F = Z.quad_sphere(4)
    t = ms.Mesh(V, F).topology
    made = []

    def make(topology, ids):
        made.append(ids.copy())
        return (ids * 2, np.array([topology.n_vertices]))

    kept = PerRegion(make, size=2, max_ids=5)
    a = np.array([1, 2, 3])
    first = kept(t, a)
    assert kept(t, a.copy()) is first and len(made) == 1  # equal ids: the kept result
    assert not first[0].flags.writeable
    kept(t, np.array([4])), kept(t, np.array([5]))  # two more: the first is dropped
    assert kept(t, a) is not first and len(made) == 4
    big = np.arange(6)  # more ids than kept
    assert kept(t, big) is not kept(t, big)
    other = ms.Mesh(V, F).topology  # another topology keeps its own
    assert kept(other, a) is not kept(t, a)
    # A byte budget: results past it push the oldest out; one larger than it is not kept.
    small = PerRegion(make, size=4, max_bytes=3 * (3 * 8 + 3 * 8 + 8))
    r1 = small(t, np.array([1, 2, 3]))
    r2 = small(t, np.array([4, 5, 6]))
    r3 = small(t, np.array([7, 8, 9]))
    assert small(t, np.array([1, 2, 3])) is r1  # three fit (r1 is now the newest)
    small(t, np.array([10, 11, 12]))  # a fourth: the oldest (r2) goes
    assert small(t, np.array([7, 8, 9])) is r3 and small(t, np.array([4, 5, 6])) is not r2
    huge = np.arange(20)  # 328 bytes with its key
    assert small(t, huge) is not small(t, huge)
