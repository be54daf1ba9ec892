"""The fold-free slide (meshslide.core.flow): the flow of the paper's construction, its
guard, painted weights as a field, and the folds report."""

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
from conftest import DATA
from meshslide.core.flow import flow, flow_steps
from meshslide.core.flow_step import home_state, turned_corners
from meshslide.core.falloff import FALLOFFS, falloff_slope
from meshslide.core.reproject import home_locations
from meshslide.errors import SlideError


def _plane(n=60, kind="quad"):
    V, F = Z.plane_grid(n, n, kind=kind)
    return ms.Mesh(V, F)


def _nearest(m, p):
    return int(np.argmin(np.linalg.norm(m.vertices - np.asarray(p, float), axis=1)))


def _corner_orientations(m, P):
    """Every corner triangle's orientation against the plane's normal, (C,)."""
    return turned_corners(m, P, *home_locations(m), np.arange(m.n_faces))[0]


@pytest.mark.parametrize("kind", ["quad", "tri"])
def test_the_flow_is_one_to_one_on_a_plane_at_five_radii(kind):
    """|d| = 5 r: the paper's map folds (1.5 |d| / r = 7.5 > 1); the fold-free slide turns no
    corner of any face over, and the handle travels the whole way.  On the quad grid its
    sub-steps alone, without the guard, do as much.  (On the triangle grid they do not:
    the vertices on the handle's line then slide exactly along edges, and by 3 r one of
    those traces closes a face; the guard keeps it open.)"""
    m = _plane(60, kind)
    h = _nearest(m, [-0.2, 0.0, 0.0])
    r = 0.08
    space = ms.DeformationSpace(m, h, r)
    d = np.array([5 * r, 0.0, 0.0])
    if kind == "quad":
        loose, _ = flow(m, home_state(m), space._handle_specs, d[None], space._options, first=space, guard=False)
        assert loose.quality()["flipped_faces"].size == 0
        assert _corner_orientations(m, loose.positions).min() > 0
        np.testing.assert_allclose(loose.positions[h], m.vertices[h] + d, atol=1e-9)
    assert ms.slide(m, h, d, radius=r).quality()["flipped_faces"].size > 0
    res = ms.slide(m, h, d, radius=r, fold_free=True)
    assert res.quality()["flipped_faces"].size == 0
    assert _corner_orientations(m, res.positions).min() > 0
    assert np.abs(res.positions[:, 2]).max() == 0.0  # on the plane
    assert np.linalg.norm(res.positions[h] - (m.vertices[h] + d)) < 0.02 * np.linalg.norm(d)


def test_on_a_plane_the_flow_is_the_ode_of_the_moving_falloff():
    """On a plane the flow is dx/ds = f(|x - H(s)| / r) d with H(s) = P0 + s d: its sub-steps
    converge to that ODE's solution (integrated here by fine Runge-Kutta steps)."""
    m = _plane(60)
    h = _nearest(m, [-0.1, 0.0, 0.0])
    r = 0.1
    d = np.array([1.5 * r, 0.5 * r, 0.0])
    res = ms.slide(m, h, d, radius=r, fold_free=True, steps=64)
    f = FALLOFFS["cubic"]
    H0 = m.vertices[h]
    X = m.vertices[res.active].copy()

    def vel(X, s):
        x = np.linalg.norm(X - (H0 + s * d), axis=1) / r
        return np.where(x < 1, f(np.minimum(x, 1)), 0.0)[:, None] * d

    n = 2000
    for j in range(n):
        s, ds = j / n, 1.0 / n
        k1 = vel(X, s)
        k2 = vel(X + 0.5 * ds * k1, s + 0.5 * ds)
        k3 = vel(X + 0.5 * ds * k2, s + 0.5 * ds)
        k4 = vel(X + ds * k3, s + ds)
        X += ds / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    err = np.linalg.norm(res.moved - X, axis=1)
    # The discrete flow takes the region (who moves) at the start of each step: first order in 1/k.
    assert err.max() < 0.03 * np.linalg.norm(d), err.max() / np.linalg.norm(d)
    assert err.mean() < 0.005 * np.linalg.norm(d)


def test_the_flow_agrees_with_the_paper_to_first_order():
    """As |d| -> 0 the fold-free and the paper's slide differ by O(|d|²): the difference over
    |d| halves with |d| (on a sphere, where both carry the basis and walk the surface)."""
    V, F = Z.quad_sphere(24)
    m = ms.Mesh(V, F)
    h = 500
    r = 0.6
    a = np.cross(m.vertex_normals[h], [0.3, 1.0, 0.2])
    a /= np.linalg.norm(a)
    rel = []
    for frac in (0.2, 0.1, 0.05, 0.025):
        d = frac * r * a
        p = ms.slide(m, h, d, radius=r)
        f = ms.slide(m, h, d, radius=r, fold_free=True, steps=4)
        both = np.intersect1d(p.active, f.active)
        diff = np.linalg.norm(p.positions[both] - f.positions[both], axis=1)
        rel.append(diff.mean() / np.linalg.norm(d))
    rel = np.array(rel)
    assert np.all(rel[1:] / rel[:-1] < 0.6), rel
    assert rel[-1] < 0.01, rel


def test_painted_weights_are_a_field_on_the_surface():
    """With painted weights the weight at a point is the map interpolated where the point
    is on the input surface: on a plane, weights w(x) = c + b x and d along x give
    dx/ds = (c + b x) |d|, x(1) = (x0 + c/b) e^(b|d|) - c/b; weights as labels stuck to the
    vertices would give x0 + w(x0) |d| (the paper's slide)."""
    m = _plane(80)
    P = m.vertices
    c, b = 0.4, 3.0
    inside = (np.abs(P[:, 0]) < 0.2) & (np.abs(P[:, 1]) < 0.2)
    w = np.where(inside, np.clip(c + b * P[:, 0], 0, 1), 0.0)
    h = _nearest(m, [0.0, 0.0, 0.0])
    L = 0.15
    d = np.array([L, 0.0, 0.0])
    res = ms.slide(m, h, d, weights=w, fold_free=True, steps=32)
    core = res.active[(P[res.active, 0] > -0.05) & (P[res.active, 0] < 0.01) & (np.abs(P[res.active, 1]) < 0.1)]
    x0 = P[core, 0]
    ode = (x0 + c / b) * np.exp(b * L) - c / b
    label = x0 + (c + b * x0) * L
    x1 = res.positions[core, 0]
    assert np.abs(x1 - ode).max() < 0.02 * L
    assert np.abs(label - ode).min() > 0.05 * L  # the two readings differ, and the flow is the field's
    assert np.all(np.abs(res.positions[core, 1] - P[core, 1]) < 1e-12)


def test_the_guard_holds_back_what_would_fold_and_says_so():
    """A constant falloff slides the ball rigidly: the faces at its front rim, one corner
    inside and moving, the others outside, are crushed whatever the steps.  Without the
    guard they turn over; with it none does, and the vertices held back are reported."""
    m = _plane(60)
    h = _nearest(m, [-0.15, 0.0, 0.0])
    r = 0.08
    d = np.array([0.5 * r, 0.0, 0.0])
    space = ms.DeformationSpace(m, h, r, "constant")
    loose, _ = flow(m, home_state(m), space._handle_specs, d[None], space._options, first=space, guard=False)
    assert loose.quality()["flipped_faces"].size > 0
    res = space.displace(d, fold_free=True)
    q = res.quality()
    assert q["flipped_faces"].size == 0
    assert _corner_orientations(m, res.positions).min() > 0
    assert q["held_back"].size > 0 and np.array_equal(q["held_back"], res.held)
    assert set(res.held) <= set(res.active)
    # The paper's slide reports no guard at all.
    p = ms.slide(m, h, d, radius=r)
    assert p.held is None and p.quality()["held_back"].size == 0


def test_fold_free_on_spot_keeps_every_vertex_on_its_face_and_the_handle_on_the_papers_path():
    m = ms.load(DATA / "spot_quadrangulated.obj")
    e = m.mean_edge_length
    h, r = 1000, 9 * e
    a = np.cross(m.vertex_normals[h], [0.3, 1.0, 0.2])
    a /= np.linalg.norm(a)
    for frac in (1.0, 1.5):
        d = frac * r * a
        paper = ms.slide(m, h, d, radius=r)
        assert paper.quality()["flipped_faces"].size > 0
        res = ms.slide(m, h, d, radius=r, fold_free=True)
        q = res.quality()
        assert q["flipped_faces"].size == 0
        assert q["surface_distance"] <= 1e-9 * e
        assert np.array_equal(m.evaluate(res.face, res.face_coords), res.positions[res.active])
        in16 = ms.slide(m, h, d, radius=r, steps=16)
        assert np.linalg.norm(res.positions[h] - in16.positions[h]) < 0.02 * np.linalg.norm(d)


def test_the_three_entry_points_agree():
    m = ms.load(DATA / "spot_quadrangulated.obj")
    e = m.mean_edge_length
    h, r = 1000, 8 * e
    d = 1.2 * r * np.cross(m.vertex_normals[h], [0.0, 0.0, 1.0]) / np.linalg.norm(np.cross(m.vertex_normals[h], [0, 0, 1.0]))
    a = ms.slide(m, h, d, radius=r, fold_free=True)
    b = ms.DeformationSpace(m, h, r).displace(d, fold_free=True)
    strokes = ms.Strokes(m)
    c = strokes.stroke(h, d, radius=r, fold_free=True)
    for x in (b, c):
        assert np.array_equal(a.active, x.active) and np.array_equal(a.positions, x.positions)
        assert np.array_equal(a.face, x.face) and np.array_equal(a.face_coords, x.face_coords)
    assert np.array_equal(strokes.positions, a.positions)
    assert strokes.undo() and np.array_equal(strokes.positions, m.vertices)
    # The input is never modified.
    assert np.array_equal(m.vertices, ms.load(DATA / "spot_quadrangulated.obj").vertices)


def test_a_second_fold_free_stroke_stays_on_the_reference():
    m = ms.load(DATA / "spot_quadrangulated.obj")
    e = m.mean_edge_length
    strokes = ms.Strokes(m)
    for h, axis in ((1000, [0, 0, 1.0]), (1010, [0, 1.0, 0])):
        n = strokes.mesh.vertex_normals[h]
        d = np.cross(n, axis)
        d *= 1.5 * 8 * e / np.linalg.norm(d)
        res = strokes.stroke(h, d, radius=8 * e, fold_free=True)
        assert res.mesh is m
        assert res.quality()["flipped_faces"].size == 0
    assert np.array_equal(m.evaluate(strokes.face, strokes.face_coords), strokes.positions)


def test_flow_steps_are_automatic_and_a_given_count_is_a_minimum():
    m = _plane(60)
    h = _nearest(m, [0.0, 0.0, 0.0])
    r = 0.1
    space = ms.DeformationSpace(m, h, r)
    # cubic: 1.5 / r; each step at most 0.5 / slope = r / 3.
    assert flow_steps(space, np.array([[0.03, 0, 0]]), space._handle_specs) == 1
    assert flow_steps(space, np.array([[0.1, 0, 0]]), space._handle_specs) == 3
    assert flow_steps(space, np.array([[0.1, 0, 0]]), space._handle_specs, minimum=7) == 7
    assert falloff_slope("cubic") == 1.5
    assert abs(falloff_slope(lambda x: 1 - x**2) - 2.0) < 1e-3
    assert abs(falloff_slope("gaussian") - falloff_slope(lambda x: FALLOFFS["gaussian"](x))) < 1e-3
    assert abs(falloff_slope("smooth") - falloff_slope(lambda x: FALLOFFS["smooth"](x))) < 1e-3


def test_bad_steps_are_refused():
    m = _plane(20)
    space = ms.DeformationSpace(m, 200, 0.2)
    with pytest.raises(SlideError, match="steps must be a whole number"):
        space.displace([0.1, 0, 0], fold_free=True, steps=0)
    with pytest.raises(SlideError, match="steps is for fold_free"):
        space.displace([0.1, 0, 0], steps=3)
    with pytest.raises(SlideError, match="weights must have one value per vertex"):
        ms.Strokes(m).stroke(200, [0.1, 0, 0], weights=np.ones(3), fold_free=True)


def test_a_brush_drag_fold_free_commits_onto_the_reference():
    """What the brush does: a space on the history's current mesh (mouse-down), fold-free
    drags from it (each from the mouse-down state), the last one committed."""
    m = ms.load(DATA / "spot_quadrangulated.obj")
    e = m.mean_edge_length
    strokes = ms.Strokes(m)
    strokes.stroke(1000, 0.5 * 8 * e * np.cross(m.vertex_normals[1000], [0, 0, 1.0]) / np.linalg.norm(
        np.cross(m.vertex_normals[1000], [0, 0, 1.0])), radius=8 * e)
    space = ms.DeformationSpace(strokes.mesh, 1010, 8 * e)
    n = strokes.mesh.vertex_normals[1010]
    a = np.cross(n, [0, 1.0, 0])
    a /= np.linalg.norm(a)
    for frac in (0.3, 0.9, 1.5):
        res = space.displace(frac * 8 * e * a, fold_free=True)
        assert res.mesh is space.mesh and res.held is not None
        assert res.quality()["flipped_faces"].size == 0
    before = strokes.positions
    done = strokes.commit(res)
    assert done.mesh is m and done.held is not None
    assert np.array_equal(m.evaluate(strokes.face, strokes.face_coords), strokes.positions)
    assert np.abs(strokes.positions - before).max() > e
    assert strokes.undo() and np.array_equal(strokes.positions, before)


def _koala():
    """The koala with the handle and tangent directions of ``benchmarks/folds.py``."""
    m = ms.load(DATA / "koala.obj")
    h = _nearest(m, [0.0, 0.5, 5.2])
    n = m.vertex_normals[h]
    a = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    return m, h, [a, np.cross(n, a)]


def test_on_the_koala_the_handle_lands_on_the_papers_path():
    """The koala's slivers and the skin the flow bunches in front of the handle: a guard
    that held those vertices back would turn the faces between them and the handle over
    next, until the handle itself was held.  The handle's steps are never held back while
    a shorter step mends the faces: it lands within 3 % of |d| of the paper's slide in 16
    parts, and no face turns over."""
    m, h, dirs = _koala()
    r = 7 * m.mean_edge_length
    for a in dirs:
        d = r * a
        res = ms.slide(m, h, d, radius=r, fold_free=True)
        assert res.quality()["flipped_faces"].size == 0
        in16 = ms.slide(m, h, d, radius=r, steps=16)
        assert np.linalg.norm(res.positions[h] - in16.positions[h]) < 0.03 * np.linalg.norm(d)


def test_a_guarded_gather_turns_no_face_over_where_the_papers_gather_does():
    """The gather's map keeps the rings' order on a plane, but on the ICT head, by the eye's
    rim, a gather of 0.6 turns 188 faces over (each vertex's direction to the handle is
    its own chart's); with ``fold_free=True`` none turns, every vertex lies on the
    surface, and the region still gathers toward the handle (less: the guard holds back
    the vertices whose step would turn a face)."""
    m = ms.load(DATA / "generic_neutral_mesh.obj")
    e = m.mean_edge_length
    h = _nearest(m, [2.965, 2.487, 9.850])
    space = ms.DeformationSpace(m, h, 8 * e)
    paper = space.displace_radial(0.6)
    assert paper.quality()["flipped_faces"].size > 0
    res = space.displace_radial(0.6, fold_free=True)
    q = res.quality()
    assert q["flipped_faces"].size == 0
    assert q["surface_distance"] <= 1e-9 * e
    assert np.array_equal(res.held, q["held_back"])
    before = np.linalg.norm(m.vertices[res.active] - m.vertices[h], axis=1)
    after = np.linalg.norm(res.positions[res.active] - m.vertices[h], axis=1)
    assert after.mean() < 0.95 * before.mean()
    assert np.array_equal(res.positions[h], m.vertices[h])
    spread = space.displace_radial(-0.8, fold_free=True)
    assert spread.quality()["flipped_faces"].size == 0
    assert np.linalg.norm(spread.positions[res.active] - m.vertices[h], axis=1).mean() > before.mean()
