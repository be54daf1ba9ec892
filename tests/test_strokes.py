"""Strokes one after another without drift, exact undo, and slides in steps."""

import numpy as np
import pytest
from numba import njit

import accuracy as A
import meshes as Z
import reference as R
import meshslide as ms
from meshslide.core.closest import closest_on_face as _closest_on_face
from meshslide.core.reproject import home_locations
from meshslide.errors import SlideError


@njit(cache=False)
def _brute_distance(P, face_offsets, face_vertices, X):
    out = np.empty(X.shape[0])
    for i in range(X.shape[0]):
        best = np.inf
        for f in range(face_offsets.size - 1):
            best = min(best, _closest_on_face(P, face_offsets, face_vertices, f, X[i, 0], X[i, 1], X[i, 2])[2])
        out[i] = np.sqrt(best)
    return out


def _distance_to_reference(m, P):
    """Each vertex's distance from the reference surface: the closest point over every face."""
    return _brute_distance(m.vertices, m.face_offsets, m.face_vertices, np.ascontiguousarray(P))


def _strokes(m, k):
    rng = np.random.default_rng(5)
    for j in range(k):
        h = [100, 130, 160][j % 3]
        yield h, rng.normal(size=3)


def test_strokes_never_leave_the_original_surface_and_chained_slides_do():
    V, F = Z.quad_sphere(16)
    m = ms.Mesh(V, F)
    e = m.mean_edge_length
    strokes = ms.Strokes(m)
    chained = m
    for h, direction in _strokes(m, 9):
        cur = strokes.mesh
        d = np.cross(cur.vertex_normals[h], direction)
        d *= 2.0 * e / np.linalg.norm(d)
        res = strokes.stroke(h, d, radius=6 * e)
        chained = chained.with_positions(ms.slide(chained, h, d, radius=6 * e).positions)
        assert np.all(res.status == ms.STATUS_OK)
        assert res.mesh is m and np.array_equal(res.positions, strokes.positions)
    # Every vertex is where its sliding map to the original mesh says, bit for bit ...
    assert np.array_equal(m.evaluate(strokes.face, strokes.face_coords), strokes.positions)
    assert np.abs(strokes.positions - m.vertices).max() > 2 * e
    # ... on the original surface, while slides chained on each other's results sink off it.
    on = _distance_to_reference(m, strokes.positions)
    off = _distance_to_reference(m, chained.vertices)
    assert on.max() <= 1e-12 * e
    assert off.max() > 1e-4 * e, off.max()


def test_undo_and_redo_restore_exactly():
    V, F = Z.quad_sphere(12)
    m = ms.Mesh(V, F)
    strokes = ms.Strokes(m)
    states = [(strokes.positions, strokes.face, strokes.face_coords)]
    for h, direction in _strokes(m, 3):
        d = np.cross(strokes.mesh.vertex_normals[h], direction)
        strokes.stroke(h, 0.1 * d / np.linalg.norm(d), radius=0.5)
        states.append((strokes.positions, strokes.face, strokes.face_coords))
    for k in (2, 1, 0):
        assert strokes.undo()
        assert all(np.array_equal(a, b) for a, b in zip((strokes.positions, strokes.face, strokes.face_coords), states[k]))
    assert not strokes.undo()
    assert strokes.redo() and np.array_equal(strokes.positions, states[1][0])
    strokes.stroke(100, [0.0, 0.0, 0.0], radius=0.5)  # a new stroke drops what could be redone
    assert not strokes.redo()
    assert np.array_equal(strokes.positions, states[1][0])  # a zero stroke moves nothing


def test_a_vertex_home_is_its_own_corner():
    for V, F in (Z.quad_sphere(6), Z.icosphere(2), Z.ngon_plane(n_rings=4)):
        m = ms.Mesh(V, F)
        face, coords = home_locations(m)
        assert np.array_equal(m.evaluate(face, coords), m.vertices)


def test_one_step_is_the_paper_slide_on_the_reference():
    V, F, h, d, r, ref, proj = A.case("quad_sphere", r=0.5)
    m = ms.Mesh(V, F)
    a = ms.slide(m, h, d, radius=r)
    b = ms.Strokes(m).stroke(h, d, radius=r)
    assert np.array_equal(a.active, b.active)
    assert np.abs(a.positions - b.positions).max() <= 1e-12


@pytest.mark.parametrize("name, kw, frac", [("quad_sphere", {"r": 0.7}, 0.5), ("quad_sphere", {"r": 0.7}, 1.0),
                                            ("cylinder", {"angle": 45.0, "r": 0.7}, 0.5),
                                            ("latlong_sphere", {"r": 0.7}, 0.5)])
def test_steps_converge_and_stay_accurate(name, kw, frac):
    """|d| = frac r in 1, 2, 4, 8, 16 parts: every count stays within the accuracy targets
    and on the surface, and the change from k to 2k parts shrinks as k grows."""
    V, F, h, d, r, ref, proj = A.case(name, **kw)
    d = d / np.linalg.norm(d) * frac * r
    m = ms.Mesh(V, F)
    results = {k: ms.slide(m, h, d, radius=r, steps=k) for k in (1, 2, 4, 8, 16)}
    change = [np.abs(results[2 * k].positions - results[k].positions).max() for k in (1, 2, 4, 8)]
    n0 = m.vertex_normals[h]
    exact = R.cylinder_reference if name == "cylinder" else R.sphere_reference
    for k, res in results.items():
        assert np.all(res.status == ms.STATUS_OK)
        assert np.abs(m.evaluate(res.face, res.face_coords) - res.positions[res.active]).max() <= 1e-12
        f = res.falloff
        dp = f * np.linalg.norm(d - (d @ n0) * n0)
        err = R.tangential_error(res.positions[res.active], exact(V[res.active], f, d, V[h], 1.0), dp, proj)[f > 0.1]
        assert err.mean() <= 0.005 and err.max() <= 0.02, (k, err.mean(), err.max())
    assert change[-1] < 0.5 * change[0], change
    if name == "quad_sphere":
        assert all(b < 0.75 * a for a, b in zip(change, change[1:])), change


def test_steps_keep_a_slide_over_a_cube_edge_straight():
    V, F = Z.cube(16, 2.0)
    m = ms.Mesh(V, F)
    top = np.flatnonzero(np.isclose(V[:, 2], 1.0))
    h = int(top[np.argmin(np.linalg.norm(V[top] - [0.75, 0.0, 1.0], axis=1))])
    d = 0.5 * np.array([np.cos(0.5), np.sin(0.5), 0.0])
    for k in (2, 5):
        res = ms.slide(m, h, d, radius=0.6, falloff="constant", steps=k)
        P0 = V[res.active]
        on_top = np.isclose(P0[:, 2], 1.0) & (np.abs(P0[:, 0]) < 1) & (np.abs(P0[:, 1]) < 1)
        x, y = P0[:, 0] + d[0], P0[:, 1] + d[1]
        want = np.where((x <= 1)[:, None], np.c_[x, y, np.ones_like(x)], np.c_[np.ones_like(x), y, 2.0 - x])
        assert (on_top & (x > 1)).sum() >= 10
        assert np.abs(res.positions[res.active[on_top]] - want[on_top]).max() < 1e-12


def test_auto_takes_one_part_for_short_slides_and_more_for_long_ones():
    from meshslide.core.strokes import auto_steps

    V, F, h, d, r, ref, proj = A.case("quad_sphere", r=0.7)
    m = ms.Mesh(V, F)
    space = ms.DeformationSpace(m, h, r)
    e = m.mean_edge_length
    u = d / np.linalg.norm(d)
    assert auto_steps(space, 2 * e * u) == 1
    assert auto_steps(space, 20 * e * u) >= 4
    short = ms.slide(m, h, 2 * e * u, radius=r)
    assert np.array_equal(short.positions, space.displace(2 * e * u).positions)  # "auto" is the paper's slide there
    long = ms.slide(m, h, 0.7 * u, radius=r)
    assert np.array_equal(long.positions, ms.slide(m, h, 0.7 * u, radius=r, steps=auto_steps(space, 0.7 * u)).positions)


@pytest.mark.parametrize("steps", [0, -1, 1.5, "many", True])
def test_bad_step_counts_are_refused(steps):
    V, F = Z.quad_sphere(6)
    m = ms.Mesh(V, F)
    with pytest.raises(SlideError, match="steps"):
        ms.slide(m, 0, [0.1, 0, 0], radius=0.5, steps=steps)


def test_strokes_carry_uvs_from_the_reference():
    V, F = Z.plane_grid(12, 12, size=1.0)
    m = ms.Mesh(V, F)
    uv = m.vertices[:, :2].copy()
    strokes = ms.Strokes(m)
    for _ in range(3):
        res = strokes.stroke(78, [0.05, 0.02, 0.0], radius=0.3)
    new_uv, _ = res.carry(uv)
    # On the flat grid the UVs are the positions: carried from the reference, they follow.
    assert np.abs(new_uv[res.active] - strokes.positions[res.active, :2]).max() <= 1e-12


@pytest.mark.parametrize("boundary", ["stop", "slide"])
def test_steps_keep_boundary_vertices_on_the_boundary(boundary):
    V, F = Z.plane_grid(20, 20, size=1.0)
    m = ms.Mesh(V, F)
    h = int(np.argmin(np.linalg.norm(V - [0.3, 0.35, 0.0], axis=1)))
    d = 0.45 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    one = ms.slide(m, h, d, radius=0.5, boundary=boundary, steps=1)
    many = ms.slide(m, h, d, radius=0.5, boundary=boundary, steps=4)
    rim = m.topology.boundary_vertex[many.active]
    assert rim.any()
    # The rim's vertices, and the ones that reach it, are the one-part slide's.
    edge = rim | (one.status != ms.STATUS_OK)
    assert np.abs(many.positions[many.active[edge]] - one.positions[one.active[edge]]).max() <= 1e-12
    P = many.positions[many.active[rim]]
    assert np.all(np.isclose(np.abs(P[:, :2]).max(axis=1), 0.5, atol=1e-12))
    # The others: inside the square, on the plane, moved by their part of d.
    assert np.abs(many.positions[:, 2]).max() <= 1e-15
    assert np.abs(many.positions[many.active[~edge]] - one.positions[one.active[~edge]]).max() <= 1e-9


# --------------------------------------------------------------------------- on the real meshes


def test_strokes_and_parts_on_the_real_meshes():
    """The quad Spot (bilinear quads) and the ICT face (open rims): strokes stay on the
    original surface exactly, and a long slide in parts converges there too."""
    from conftest import DATA

    for name, handle_near, radius_edges in (("spot_quadrangulated.obj", [0.2, 0.6, 0.3], 8),
                                             ("generic_neutral_mesh.obj", [0.0, 5.0, 10.0], 10)):
        m = ms.load(DATA / name)
        e = m.mean_edge_length
        h = int(np.argmin(np.linalg.norm(m.vertices - handle_near, axis=1)))
        strokes = ms.Strokes(m)
        rng = np.random.default_rng(2)
        for _ in range(4):
            n = strokes.mesh.vertex_normals[h]
            d = np.cross(n, rng.normal(size=3))
            strokes.stroke(h, 2.0 * e * d / np.linalg.norm(d), radius=radius_edges * e)
        assert np.array_equal(m.evaluate(strokes.face, strokes.face_coords), strokes.positions)
        assert np.abs(strokes.positions - m.vertices).max() > e
        n = m.vertex_normals[h]
        d = np.cross(n, [0.3, 1.0, 0.2])
        d *= 0.5 * radius_edges * e / np.linalg.norm(d)
        parts = {k: ms.slide(m, h, d, radius=radius_edges * e, steps=k) for k in (1, 2, 4, 8)}
        for res in parts.values():
            assert np.array_equal(m.evaluate(res.face, res.face_coords), res.positions[res.active])
            assert np.mean(res.status == ms.STATUS_STALLED) <= 0.02
        change = [np.abs(parts[2 * k].positions - parts[k].positions).max() for k in (1, 2, 4)]
        assert change[-1] < change[0], (name, change)
