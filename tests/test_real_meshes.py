"""The slide on real meshes (tests/data): the quad Spot, the ICT face (the paper's use
case), the triangle hand with its open wrist, and Spot's mixed control mesh."""

import numpy as np
import pytest

from conftest import DATA
import meshslide as ms

MESHES = ["spot_quadrangulated.obj", "generic_neutral_mesh.obj", "hand_lowres.obj", "spot_control_mesh.obj"]


@pytest.fixture(scope="module", params=MESHES)
def mesh(request):
    return request.param, ms.load(DATA / request.param)


def _handles(mesh, k, seed=0):
    rng = np.random.default_rng(seed)
    ok = np.flatnonzero(np.diff(mesh.topology.vertex_offsets) > 0)
    if "face" in str(mesh.meta.get("materials", "")) or len(mesh.meta.get("materials", [])) > 1:
        ok = ok[ok < 9409]  # the ICT head: the face part (the ICT README's topology table)
    return rng.choice(ok, k, replace=False)


def test_slides_land_on_the_surface_and_the_map_reproduces_them(mesh):
    name, m = mesh
    e = m.mean_edge_length
    for h in _handles(m, 6):
        n = m.vertex_normals[h]
        d = np.cross(n, [0.3, 0.9, 0.1])
        d *= 1.5 * e / np.linalg.norm(d)
        res = ms.slide(m, int(h), d, radius=8 * e)
        inactive = np.setdiff1d(np.arange(m.n_vertices), res.active)
        assert np.array_equal(res.positions[inactive], m.vertices[inactive])
        assert np.array_equal(m.evaluate(res.face, res.face_coords), res.positions[res.active])
        # Landed, or stopped on an open boundary; stopping short is rare and only where the
        # surface folds within a vertex's chart (the coarse control mesh's tight bends).
        stalled = np.mean(res.status == ms.STATUS_STALLED)
        assert stalled <= (0.08 if "control" in name else 0.002), (h, np.bincount(res.status))
        if not m.topology.boundary_vertex.any():
            assert not np.any(res.status == ms.STATUS_BOUNDARY)
        # Triangles: on the face's plane.
        tri = m.face_sizes[res.face] == 3
        if tri.any():
            fn = m.face_normals[res.face[tri]]
            c0 = m.vertices[m.face_vertices[m.face_offsets[res.face[tri]]]]
            dist = np.abs(np.einsum("ij,ij->i", res.positions[res.active[tri]] - c0, fn))
            assert dist.max() <= 1e-9 * e
        # Every landed vertex went about as far as asked (the chart is near-isometric).
        ok = (res.status == ms.STATUS_OK) & (res.falloff > 0.3)
        moved = np.linalg.norm(res.positions[res.active[ok]] - m.vertices[res.active[ok]], axis=1)
        want = np.linalg.norm(res.displacement[ok], axis=1)
        # (The 3D move is a chord of the walk over the surface: a little shorter where the
        # surface bends within a few edges, as on the low-res fingers.  Where the region is
        # nearly flat the two agree to the chart's own error, second order, which may go
        # either way: on the quad Spot a quarter of the vertices move up to 1 % farther
        # than asked, in the paper's chart as in the default.)
        assert 0.85 <= np.median(moved / want) <= 1.0 + 1e-4


def test_zero_slide_is_identity_and_rotation_equivariant(mesh):
    name, m = mesh
    e = m.mean_edge_length
    h = int(_handles(m, 1, seed=4)[0])
    assert np.array_equal(ms.slide(m, h, [0, 0, 0], radius=6 * e).positions, m.vertices)
    q, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    d = np.cross(m.vertex_normals[h], [1.0, 0.2, 0.3]) * e
    a = ms.slide(m, h, d, radius=6 * e)
    b = ms.slide(m.with_positions(m.vertices @ q.T), h, d @ q.T, radius=6 * e)
    assert np.abs(b.positions - a.positions @ q.T).max() <= 1e-9 * e


@pytest.mark.parametrize("handle, radius", [(4234, 4.5), (2000, 3.0)])
def test_three_transports_agree_on_the_smooth_forehead(handle, radius):
    """Independent ways of carrying the region basis agree where the surface is smooth:
    the upwind front within a fraction of a degree of the normal curves, the paper's
    breadth-first rings within a few degrees (its drift)."""
    from meshslide.data import ict_face

    m = ict_face()
    sp = {tr: ms.DeformationSpace(m, handle, radius, transport=tr) for tr in ("normal-curve", "upwind", "paper")}
    keep = sp["paper"].falloff > 0.5

    def angle(tr):
        c = np.einsum("ij,ij->i", sp["normal-curve"].frames[:, 0], sp[tr].frames[:, 0])[keep]
        return np.degrees(np.arccos(np.clip(c, -1, 1)))

    assert angle("upwind").max() < 1.0
    assert angle("paper").max() < 5.0 and angle("paper").mean() < 1.0
    assert angle("paper").mean() > 3 * angle("upwind").mean()


def test_ict_face_brow_slide_matches_the_demo():
    m = ms.load(DATA / "generic_neutral_mesh.obj")
    from meshslide.data import ict_face

    face = ict_face()
    # The bundled face is the ICT head's first 9,409 vertices and 9,230 faces.
    assert np.array_equal(face.vertices, m.vertices[:9409])
    assert np.array_equal(face.face_vertices, m.face_vertices[: m.face_offsets[9230]])
    h = 4234
    d = [0.0, 0.8, 0.0]
    a = ms.slide(face, h, d, radius=4.5)
    b = ms.slide(m, h, d, radius=4.5)
    # The head adds vertices inside the ball (eyes, the back of the head, which joins the
    # face at its rim and changes the normals there); away from the rim the slides agree.
    near = b.active[(b.falloff > 0.5) & np.isin(b.active, a.active)]
    assert near.size > 100
    assert np.allclose(b.positions[near], a.positions[near], atol=1e-9)


def test_hand_wrist_boundary_stops_the_slide():
    m = ms.load(DATA / "hand_lowres.obj")
    (loop,) = m.boundary_loops()
    rim = m.vertices[loop]
    centre = rim.mean(axis=0)
    # A handle just inside the wrist, pushed out through it.
    inner = np.setdiff1d(np.arange(m.n_vertices), loop)
    h = int(inner[np.argmin(np.linalg.norm(m.vertices[inner] - centre, axis=1))])
    axis = np.linalg.svd(rim - centre)[2][2]
    away = np.sign((m.vertices.mean(axis=0) - centre) @ axis)
    d = -away * axis * 0.2
    res = ms.slide(m, h, d, radius=0.15)
    stopped = res.status == ms.STATUS_BOUNDARY
    assert stopped.any()
    # Stopped vertices lie on a boundary edge: a face coordinate is on the face's rim.
    t = m.topology
    for i in np.flatnonzero(stopped):
        f = res.face[i]
        corners = np.arange(t.face_offsets[f], t.face_offsets[f + 1])
        assert np.any(t.twin[corners] < 0)


def test_the_fan_agrees_with_a_curve_a_vertex_and_walks_where_it_does_not_hold(mesh, monkeypatch):
    """The fan's frames against each vertex's own normal curve: close where the fan holds
    (the 99th percentile of the angle under 5 degrees; on Spot's coarse control mesh,
    where curves of 8 edge lengths bend round its whole head and the fan holds for a few
    dozen vertices, the median under 1), and where it does
    not the vertex walks its own curve and gets that curve's frame bit for bit; with no
    tolerance at all every vertex walks, and the space is the normal-curve one."""
    from meshslide.core import fan as F
    from meshslide.core import transport as T

    name, m = mesh
    e = m.mean_edge_length
    walked_somewhere = False
    for h in _handles(m, 3, seed=0):
        h = int(h)
        fan = ms.DeformationSpace(m, h, 8 * e, transport="fan")
        own = ms.DeformationSpace(m, h, 8 * e, transport="normal-curve")
        _, held = T.fan_frames(m, fan.normals, h, fan.region_bases[0, 0], fan.active)
        arrived = ~own._settled[0]
        walked = ~held & arrived
        walked_somewhere |= bool(walked.any())
        assert np.array_equal(fan.frames[walked], own.frames[walked])
        both = held & arrived
        c = np.clip(np.einsum("ij,ij->i", fan.frames[both, 0], own.frames[both, 0]), -1.0, 1.0)
        angle = np.degrees(np.arccos(c))
        if "control" in name:  # a few dozen vertices, where single curves wind round the head
            assert np.median(angle) < 1.0, h
        else:
            assert np.percentile(angle, 99) < 5.0, h
    assert walked_somewhere
    monkeypatch.setattr(F, "FAN_TOLERANCE", -1.0)
    fan = ms.DeformationSpace(m, h, 8 * e, transport="fan")
    assert np.array_equal(fan.frame_sets, own.frame_sets)


def test_the_geodesic_fan_walks_where_it_does_not_hold(mesh):
    """The default transport on the real meshes: its frames are unit and tangent; where
    the fan of geodesics does not describe a vertex (no two curves bracket it at its
    distance, or they pass too far from it) the vertex walks its own normal curve and
    gets that curve's frame bit for bit; on every region the fan holds somewhere."""
    from meshslide.core import geodesic_fan as G

    name, m = mesh
    e = m.mean_edge_length
    for h in _handles(m, 3, seed=0):
        h = int(h)
        geo = ms.DeformationSpace(m, h, 8 * e)
        own = ms.DeformationSpace(m, h, 8 * e, transport="normal-curve")
        assert geo.transport == "geodesic" and np.array_equal(geo.active, own.active)
        _, held = G.geodesic_frames(m, geo.normals, h, geo.region_bases[0, 0], geo.active)
        assert held.sum() > 10, h
        walked = ~held & ~own._settled[0]
        assert np.array_equal(geo.frames[walked], own.frames[walked])
        f = geo.frames[:, 0]
        n = m.vertex_normals[geo.active]
        assert np.abs(np.linalg.norm(f, axis=1) - 1.0).max() < 1e-12
        assert np.abs(np.einsum("ij,ij->i", f, n)).max() < 1e-9


def test_vertices_on_another_component_are_settled_without_a_walk():
    """The ball round the ICT brow takes in an eyeball and the inside of the head, which
    are other components: no normal curve from the handle reaches them (walked, every one
    fails), so they are not walked to, and the curve transports settle them alike."""
    from meshslide.core import fan as F
    from meshslide.core import transport as T

    m = ms.load(DATA / "generic_neutral_mesh.obj")
    t = m.topology
    h = 4234
    own = ms.DeformationSpace(m, h, 2.55, transport="normal-curve")
    fan = ms.DeformationSpace(m, h, 2.55, transport="fan")
    geo = ms.DeformationSpace(m, h, 2.55)
    comp = t.vertex_component
    other = comp[own.active] != comp[h]
    assert other.sum() > 100
    _, arrived, _ = T.normal_curve_frames(m.vertices, own.normals, t.arrays, h, own.region_bases[0, 0], own.active[other],
                                          T.MAX_CURVE_STEPS, F.TRANSPORT_STRETCH, 1)
    assert not arrived.any()
    assert own._settled[0, other].all() and fan._settled[0, other].all() and geo._settled[0, other].all()
    assert np.array_equal(fan.frame_sets[0, other], own.frame_sets[0, other])
    assert np.array_equal(geo.frame_sets[0, other], own.frame_sets[0, other])
