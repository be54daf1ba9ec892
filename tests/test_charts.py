"""meshslide.core.charts as a module: each active vertex's 1-ring chart (§3.1), read
through the :class:`~meshslide.DeformationSpace` that builds them."""

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
from meshslide.core.charts import CHARTS

pytestmark = pytest.mark.fast


def _charts(space):
    """(basis (A, 2, 3), chart_offsets (A + 1,), chart_vertex (K,), chart_uv (K, 2), chart_ok (K,)) of a space."""
    return (np.asarray(space.basis), np.asarray(space.chart_offsets), np.asarray(space.chart_vertex),
            np.asarray(space.chart_uv), np.asarray(space.chart_ok))


def _rows(space):
    """For every chart slot: its active vertex's index, the vertex it holds and its uv."""
    basis, offsets, vertex, uv, ok = _charts(space)
    owner = np.repeat(np.arange(offsets.size - 1), np.diff(offsets))
    return owner, vertex, uv, ok, basis


@pytest.mark.parametrize("chart", sorted(CHARTS))
@pytest.mark.parametrize("kind", ["quad", "tri", "mixed"])
def test_on_a_plane_a_chart_is_the_ring_itself_in_the_vertex_basis(chart, kind):
    m = ms.Mesh(*Z.plane_grid(20, 20, kind=kind))
    space = ms.DeformationSpace(m, 220, 0.3, chart=chart)  # the centre vertex
    owner, vertex, uv, ok, basis = _rows(space)
    p = space.active[owner]
    rel = m.vertices[vertex] - m.vertices[p]
    want = np.stack([(rel * basis[owner, 0]).sum(axis=1), (rel * basis[owner, 1]).sum(axis=1)], axis=1)
    assert ok.all() and np.abs(uv - want).max() < 1e-12
    # each chart holds its own vertex first, at the origin, then the distinct ring corners
    first = np.asarray(space.chart_offsets)[:-1]
    assert np.array_equal(vertex[first], space.active) and np.all(uv[first] == 0.0)
    t = m.topology
    for i in range(0, space.active.size, 7):
        p = int(space.active[i])
        faces = t.corner_face[t.vertex_corners[t.vertex_offsets[p] : t.vertex_offsets[p + 1]]]
        corners = set(np.concatenate([t.face_vertices[t.face_offsets[f] : t.face_offsets[f + 1]] for f in faces]).tolist())
        held = vertex[first[i] + 1 : np.asarray(space.chart_offsets)[i + 1]].tolist()
        assert len(held) == len(set(held)) and set(held) == corners - {p}


def test_the_chart_basis_is_the_first_fan_edge_projected():
    m = ms.Mesh(*Z.quad_sphere(12))
    space = ms.DeformationSpace(m, 30, 0.6)
    _, _, _, _, basis = _rows(space)
    N, P, t = m.vertex_normals, m.vertices, m.topology
    for i, p in enumerate(space.active.tolist()):
        e = P[t.face_vertices[t.next_corner[t.vertex_corners[t.vertex_offsets[p]]]]] - P[p]
        e -= (e @ N[p]) * N[p]
        assert np.abs(basis[i, 0] - e / np.linalg.norm(e)).max() < 1e-12
        assert np.abs(basis[i, 1] - np.cross(N[p], basis[i, 0])).max() < 1e-12


def test_on_a_sphere_the_geodesic_chart_measures_arcs_and_the_paper_chart_measures_less():
    R_ = 1.0
    m = ms.Mesh(*Z.quad_sphere(12, radius=R_))
    geo = ms.DeformationSpace(m, 30, 0.6, chart="geodesic")
    paper = ms.DeformationSpace(m, 30, 0.6, chart="paper")
    owner, vertex, uv, ok, _ = _rows(geo)
    ring = np.asarray(geo.chart_offsets)[owner] != np.arange(owner.size)
    P = m.vertices
    arc = R_ * np.arccos(np.clip((P[vertex] * P[geo.active[owner]]).sum(axis=1), -1.0, 1.0))[ring]
    chord = np.linalg.norm(P[vertex] - P[geo.active[owner]], axis=1)[ring]
    g = np.hypot(uv[:, 0], uv[:, 1])[ring]
    p = np.hypot(*np.asarray(paper.chart_uv).T)[ring]
    assert ok.all()
    # the geodesic chart's lengths are the arcs to a fraction of the chord's shortfall
    assert np.abs(g - arc).max() < 0.3 * np.abs(arc - chord).max()
    assert np.abs(g - arc).mean() < 0.3 * np.abs(arc - chord).mean()
    assert np.all(p <= g + 1e-12) and np.mean(p) < np.mean(g)


def test_rotating_the_mesh_leaves_the_charts_unchanged():
    V, F = Z.quad_sphere(10)
    q, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    a = ms.DeformationSpace(ms.Mesh(V, F), 25, 0.7)
    b = ms.DeformationSpace(ms.Mesh(V @ q.T, F), 25, 0.7)
    assert np.array_equal(a.chart_vertex, b.chart_vertex)
    assert np.abs(np.asarray(a.chart_uv) - np.asarray(b.chart_uv)).max() < 1e-9
