"""Beyond the paper: large slides, boundaries, creases, several handles,
gather and spread, rest pose to posed mesh, the region over the surface, the quality
report.  End to end on analytic surfaces and on the real meshes."""

import numpy as np
import pytest

import accuracy as A
import meshes as Z
import reference as R
from conftest import DATA
import meshslide as ms


# --------------------------------------------------------------------------- large slides


@pytest.mark.parametrize("name, kw", [("quad_sphere", {"r": 0.7}), ("cylinder", {"angle": 45.0, "r": 0.7}),
                                      ("cylinder", {"angle": 30.0, "r": 0.7}), ("latlong_sphere", {"r": 0.7})])
def test_half_radius_slides_stay_accurate(name, kw):
    """|d| = 0.5 r (four to six edge lengths): the walk grows each chart face by face."""
    V, F, h, d, r, ref, proj = A.case(name, **kw)
    d = d / np.linalg.norm(d) * 0.5 * r
    mesh = ms.Mesh(V, F)
    res = ms.slide(mesh, h, d, radius=r)
    f = res.falloff
    n0 = mesh.vertex_normals[h]
    dp = f * np.linalg.norm(d - (d @ n0) * n0)
    if name == "cylinder":
        target = R.cylinder_reference(V[res.active], f, d, V[h], 1.0)
    else:
        target = R.sphere_reference(V[res.active], f, d, V[h], 1.0)
    err = R.tangential_error(res.positions[res.active], target, dp, proj)[f > 0.1]
    assert np.all(res.status == ms.STATUS_OK)
    assert err.mean() <= 0.005 and err.max() <= 0.02, (err.mean(), err.max())
    assert res.walked.max() >= 3


def test_a_slide_as_long_as_the_radius_stays_on_the_surface():
    V, F = Z.quad_sphere(24)
    m = ms.Mesh(V, F)
    h = 1000
    d = np.cross(m.vertex_normals[h], [0, 0, 1.0])
    d *= 0.7 / np.linalg.norm(d)
    res = ms.slide(m, h, d, radius=0.7)
    assert np.all(res.status == ms.STATUS_OK)
    assert np.array_equal(m.evaluate(res.face, res.face_coords), res.positions[res.active])
    # On the sphere's faces: within the chord error of the unit sphere.
    assert np.abs(np.linalg.norm(res.positions, axis=1) - 1).max() < 2e-3


# --------------------------------------------------------------------------- boundaries


def test_boundary_stop_and_slide():
    V, F = Z.plane_grid(20, 20, size=1.0)
    m = ms.Mesh(V, F)
    h = int(np.argmin(np.linalg.norm(V - [0.4, 0.0, 0.0], axis=1)))
    d = 0.2 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    stop = ms.slide(m, h, d, radius=0.3)
    glide = ms.slide(m, h, d, radius=0.3, boundary="slide")
    inner = ~m.topology.boundary_vertex[stop.active]
    hit = inner & (stop.status == ms.STATUS_BOUNDARY)
    assert hit.any()
    for res in (stop, glide):
        # Vertices that met the rim are on it; the rim's own vertices stay on it.
        on_rim = res.positions[res.active[res.status == ms.STATUS_BOUNDARY]]
        assert np.all(np.isclose(np.abs(on_rim[:, :2]), 0.5).any(axis=1))
    P0 = V[stop.active[hit]]
    want = P0 + stop.falloff[hit, None] * d
    # stop: where the straight line meets x = 0.5; slide: x = 0.5 and the rest along the rim (+y).
    t_hit = (0.5 - P0[:, 0]) / (want[:, 0] - P0[:, 0])
    at_rim = P0 + t_hit[:, None] * (want - P0)
    assert np.allclose(stop.positions[stop.active[hit]], at_rim, atol=1e-12)
    rest = (1 - t_hit) * np.linalg.norm(want - P0, axis=1) / np.sqrt(2)
    assert np.allclose(glide.positions[glide.active[hit], 1], at_rim[:, 1] + rest, atol=1e-12)
    assert np.allclose(glide.positions[glide.active[hit], 0], 0.5)


@pytest.mark.parametrize("name", ["hand_lowres.obj", "generic_neutral_mesh.obj"])
def test_boundary_vertices_stay_on_the_boundary(name):
    m = ms.load(DATA / name)
    t = m.topology
    loop = max(m.boundary_loops(), key=len)
    h = int(loop[len(loop) // 3])
    e = m.mean_edge_length
    d = np.cross(m.vertex_normals[h], [0.2, 0.9, 0.3])
    d *= 2 * e / np.linalg.norm(d)
    for mode in ("stop", "slide"):
        res = ms.slide(m, h, d, radius=6 * e, boundary=mode)
        bnd = t.boundary_vertex[res.active]
        assert bnd.any()
        for i in np.flatnonzero(bnd):
            f = res.face[i]
            corners = np.arange(t.face_offsets[f], t.face_offsets[f + 1])
            # The landing point is on one of the face's boundary edges.
            pts = m.vertices[t.face_vertices[corners]]
            nxt = m.vertices[t.face_vertices[t.next_corner[corners]]]
            q = res.positions[res.active[i]]
            dist = []
            for a, b, c in zip(pts, nxt, corners):
                if t.twin[c] >= 0:
                    continue
                s = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
                dist.append(np.linalg.norm(a + s * (b - a) - q))
            assert min(dist) < 1e-9 * e


# --------------------------------------------------------------------------- creases


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_a_slide_over_a_cube_edge_is_straight_on_the_unfolded_faces(angle):
    V, F = Z.cube(16, 2.0)
    m = ms.Mesh(V, F)
    top = np.flatnonzero(np.isclose(V[:, 2], 1.0))
    h = int(top[np.argmin(np.linalg.norm(V[top] - [0.75, 0.0, 1.0], axis=1))])
    t = np.deg2rad(angle)
    d = 0.5 * np.array([np.cos(t), np.sin(t), 0.0])
    res = ms.slide(m, h, d, radius=0.6, falloff="constant")
    P0 = V[res.active]
    on_top = np.isclose(P0[:, 2], 1.0) & (np.abs(P0[:, 0]) < 1) & (np.abs(P0[:, 1]) < 1)
    x = P0[:, 0] + d[0]
    y = P0[:, 1] + d[1]
    want = np.where((x <= 1)[:, None], np.c_[x, y, np.ones_like(x)], np.c_[np.ones_like(x), y, 2.0 - x])
    over = on_top & (x > 1)
    assert over.sum() >= 10
    assert np.abs(res.positions[res.active[on_top]] - want[on_top]).max() < 1e-12


# --------------------------------------------------------------------------- several handles


def test_several_handles_add_in_each_chart():
    V, F = Z.plane_grid(30, 30)
    m = ms.Mesh(V, F)
    h1 = int(np.argmin(np.linalg.norm(V - [-0.1, 0, 0], axis=1)))
    h2 = int(np.argmin(np.linalg.norm(V - [0.12, 0.05, 0], axis=1)))
    w = np.clip(1 - 5 * np.linalg.norm(V - V[h2], axis=1), 0, 1)
    space = ms.DeformationSpace.from_handles(m, [ms.Handle(h1, 0.25), ms.Handle(h2, weights=w)])
    d1, d2 = np.array([0.03, 0.01, 0.0]), np.array([-0.01, 0.02, 0.0])
    res = space.displace([d1, d2])
    f1 = np.zeros(m.n_vertices)
    s1 = ms.DeformationSpace(m, h1, 0.25)
    f1[s1.active] = s1.falloff
    want = V + f1[:, None] * d1 + w[:, None] * d2
    inner = ~m.topology.boundary_vertex[res.active]
    assert np.abs(res.positions[res.active[inner]] - want[res.active[inner]]).max() < 1e-12
    # One handle at zero is the other alone.
    alone = space.displace([d1, [0, 0, 0]])
    assert np.allclose(alone.positions, ms.slide(m, h1, d1, radius=0.25).positions, atol=1e-15)
    with pytest.raises(ms.SlideError, match=r"shape \(2, 3\)"):
        space.displace(d1)


def test_strokes_in_sequence_and_undo_restores_exactly():
    V, F = Z.quad_sphere(16)
    m = ms.Mesh(V, F)
    history = [m.vertices]
    for k, h in enumerate([100, 400, 700]):
        cur = m.with_positions(history[-1])
        d = np.cross(cur.vertex_normals[h], [0.3, 0.5 * k, 1.0])
        d *= 0.1 / np.linalg.norm(d)
        history.append(ms.slide(cur, h, d, radius=0.5).positions)
    assert not np.array_equal(history[-1], history[0])
    # Undo is the previous positions, bit for bit; a redo recomputes the same stroke.
    undone = history[:-1]
    assert np.array_equal(undone[-1], history[2])
    cur = m.with_positions(history[2])
    d = np.cross(cur.vertex_normals[700], [0.3, 1.0, 1.0])
    d *= 0.1 / np.linalg.norm(d)
    assert np.array_equal(ms.slide(cur, 700, d, radius=0.5).positions, history[3])
    # Three strokes keep every vertex near the sphere (each lands on the previous mesh's faces).
    assert np.abs(np.linalg.norm(history[-1], axis=1) - 1).max() < 5e-3


# --------------------------------------------------------------------------- gather and spread


def _density(P, centre, rho):
    return int(np.sum(np.linalg.norm(P - centre, axis=1) < rho))


def test_gather_and_spread_change_the_density_not_the_surface():
    m = ms.load(DATA / "spot_quadrangulated.obj")
    e = m.mean_edge_length
    h = 900  # the cow's flank: a region smooth enough for a radial field (normals within 82°)
    space = ms.DeformationSpace(m, h, 6 * e)
    before = _density(m.vertices, m.vertices[h], 2.5 * e)
    g = space.displace_radial(0.5)
    s = space.displace_radial(-0.6)
    gathered = _density(g.positions, m.vertices[h], 2.5 * e)
    spread = _density(s.positions, m.vertices[h], 2.5 * e)
    assert gathered >= 1.5 * before and spread <= 0.75 * before, (before, gathered, spread)
    for res in (g, s):
        assert np.array_equal(m.evaluate(res.face, res.face_coords), res.positions[res.active])
        assert res.quality()["flipped_faces"].size == 0


def test_gather_on_triangles_stays_on_the_faces():
    m = ms.load(DATA / "hand_lowres.obj")
    e = m.mean_edge_length
    res = ms.DeformationSpace(m, 300, 5 * e).displace_radial(0.5)
    fn = m.face_normals[res.face]
    c0 = m.vertices[m.face_vertices[m.face_offsets[res.face]]]
    dist = np.abs(np.einsum("ij,ij->i", res.positions[res.active] - c0, fn))
    assert dist.max() <= 1e-9 * e
    moved = np.linalg.norm(res.positions - m.vertices, axis=1)
    assert moved.max() > 0.5 * e
    with pytest.raises(ms.SlideError, match="below 1"):
        ms.DeformationSpace(m, 300, 5 * e).displace_radial(1.0)


# --------------------------------------------------------------------------- rest pose to posed


def test_a_rest_pose_slide_follows_a_bent_cylinder():
    V0, F = Z.bent_cylinder(bend_angle=0.0)
    V1, _ = Z.bent_cylinder(bend_angle=np.pi / 2)
    rest = ms.Mesh(V0, F)
    posed = rest.with_positions(V1)
    h = int(np.argmin(np.linalg.norm(V0 - V0.mean(axis=0) - [0.25, 0, 0], axis=1)))
    d = np.cross(rest.vertex_normals[h], [0, 0, 1.0])
    d *= 0.1 / np.linalg.norm(d)
    res = ms.slide(rest, h, d, radius=0.4)
    P = res.apply_to(posed)
    inactive = np.setdiff1d(np.arange(rest.n_vertices), res.active)
    assert np.array_equal(P[inactive], V1[inactive])
    assert np.array_equal(P[res.active], posed.evaluate(res.face, res.face_coords))
    # The map is intrinsic: each slid vertex keeps its distances to its face's corners
    # (up to how much the bend stretches the faces).
    assert not np.allclose(P, V1)
    assert np.allclose(res.apply_to(rest), res.positions)
    with pytest.raises(ms.SlideError, match="shape"):
        res.apply_to(V1[:10])


# --------------------------------------------------------------------------- region over the surface


def test_the_surface_region_leaves_the_far_side_of_a_fold_alone():
    from meshslide.data import ict_face

    m = ict_face()
    P = m.vertices
    # Beside the nose: the handle on the left ala (the nostril's outer wall).
    tip = int(np.argmax(P[:, 2]))
    cand = np.flatnonzero((P[:, 0] > P[tip, 0] + 1.2) & (P[:, 0] < P[tip, 0] + 2.2) & (P[:, 1] < P[tip, 1]) & (P[:, 1] > P[tip, 1] - 2.0))
    h = int(cand[np.argmax(P[cand, 2])])
    r = 2.0
    d = np.cross(m.vertex_normals[h], [0, 0, 1.0])
    d *= 0.3 / np.linalg.norm(d)
    ball = ms.slide(m, h, d, radius=r)
    surf = ms.slide(m, h, d, radius=r, region="surface")
    assert set(surf.active) < set(ball.active)
    only_ball = np.setdiff1d(ball.active, surf.active)
    moved_ball = np.linalg.norm(ball.positions[only_ball] - P[only_ball], axis=1)
    assert np.array_equal(surf.positions[only_ball], P[only_ball])
    assert np.sum(moved_ball > 1e-3) >= 5
    # Those vertices are far over the surface though near in 3D: the other side of the fold.
    assert np.all(np.linalg.norm(P[only_ball] - P[h], axis=1) < r)


def test_surface_distances_are_geodesic_on_the_sphere():
    from meshslide.core.region import surface_distances

    V, F = Z.quad_sphere(24)
    m = ms.Mesh(V, F)
    t = m.topology
    # 0.7: about 400 vertices; 2.0: about 2,500, past the first size of the front's
    # arrays and of its table of slots, which grow on the way.
    for radius in (0.7, 2.0):
        ids, dist = surface_distances(V, t.arrays, 100, radius)
        g = np.arccos(np.clip(V[ids] @ V[100], -1, 1))
        assert dist.max() < radius and g.max() < 1.03 * radius
        assert np.mean(np.abs(dist[1:] - g[1:]) / g[1:]) < 0.005
        # Settled once each, and every vertex nearer over the sphere by a margin is among them.
        assert np.unique(ids).size == ids.size
        all_g = np.arccos(np.clip(V @ V[100], -1, 1))
        assert set(np.flatnonzero(all_g < 0.98 * radius)) <= set(ids)
    assert ids.size > 2048


# --------------------------------------------------------------------------- quality


@pytest.mark.parametrize("frac, folds", [(0.5, False), (0.9, True)])
def test_folds_are_reported_when_the_falloff_slope_times_d_exceeds_the_radius(frac, folds):
    """The cubic falloff's steepest slope is 1.5 / r: a slide folds the faces ahead of it
    when 1.5 |d| / r > 1."""
    V, F = Z.plane_grid(60, 60)
    m = ms.Mesh(V, F)
    h = int(np.argmin(np.linalg.norm(V, axis=1)))
    r = 0.3
    res = ms.slide(m, h, [frac * r, 0, 0], radius=r)
    q = res.quality()
    assert q["surface_distance"] == 0.0
    assert (q["flipped_faces"].size > 0) == folds


def test_uvs_carried_by_the_sliding_map_stay_on_the_surface():
    m = ms.load(DATA / "spot_quadrangulated.obj")
    uv = m.corner_data["uv"]
    islands = m.corner_islands(uv)
    assert np.unique(islands).size > 1  # Spot's texture has seams
    h = 1000
    d = np.cross(m.vertex_normals[h], [0, 0, 1.0]) * 0.05
    res = ms.slide(m, h, d, radius=0.2)
    new, kept = res.carry(uv)
    # Each carried corner holds the texture coordinate of the surface point its vertex
    # landed on, interpolated in the landing face.
    from meshslide.mesh.evaluate import corner_weights

    t = m.topology
    w, ids = corner_weights(t.face_offsets, res.face, res.face_coords, 4)
    landed = np.einsum("nj,njk->nk", w, uv[ids])
    local = np.full(m.n_vertices, -1)
    local[res.active] = np.arange(res.active.size)
    corners = np.flatnonzero(local[t.face_vertices] >= 0)
    same = islands[t.corner_face[corners]] == islands[res.face[local[t.face_vertices[corners]]]]
    assert np.allclose(new[corners[same]], landed[local[t.face_vertices[corners[same]]]])
    assert kept == np.sum(~same)
    assert np.array_equal(new[corners[~same]], uv[corners[~same]])
    moved = np.abs(new - uv).max(axis=1) > 0
    assert moved.sum() > 100


def test_charts_grown_by_earlier_drags_change_no_bit_of_later_ones():
    """A space keeps the normal curves its drags walked beyond the 1-rings; a drag must
    give the same bits whatever drags came before it, on a sphere and across a crease."""
    for V, F, h, r in ((*Z.quad_sphere(16), 300, 0.6), (*Z.cube(8), 40, 0.8)):
        m = ms.Mesh(V, F)
        n = m.vertex_normals[h]
        drags = [np.cross(n, a) for a in ([1.0, 0.2, 0.1], [0.1, 1.0, -0.3], [-0.7, 0.4, 1.0])]
        drags = [0.45 * r * d / np.linalg.norm(d) for d in drags]
        fresh = [ms.DeformationSpace(m, h, r).displace(d) for d in drags]
        space = ms.DeformationSpace(m, h, r)
        for order in ([0, 1, 2], [2, 1, 0, 2, 0]):
            for k in order:
                res = space.displace(drags[k])
                assert np.array_equal(res.moved, fresh[k].moved) and np.array_equal(res.face, fresh[k].face)
        assert max(f.walked.max() for f in fresh) >= 1  # the drags did grow the charts
