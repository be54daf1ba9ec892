"""meshslide.core.lift as a module: the smooth surface over a face, estimated from the
vertex normals, and which faces are lifted."""

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
import reference as R
from meshslide.core.lift import liftable, surface_point

pytestmark = pytest.mark.fast


def _distances(n, kind):
    """Over every 5th face of an ``n``-round torus, at the face's middle: the largest
    distance to the smooth torus of the flat face's point and of the lifted one."""
    T = R.Torus(1.0, 0.4)
    m = ms.Mesh(*Z.torus(n, n // 2, kind=kind))
    P, N, topo = m.vertices, m.vertex_normals, m.topology.arrays
    uv = (1.0 / 3.0, 1.0 / 3.0) if kind == "tri" else (0.5, 0.5)
    faces = np.arange(0, m.n_faces, 5)
    w = np.empty(4)
    S = np.array([surface_point(P, N, topo, int(f), uv[0], uv[1], w)[0] for f in faces])
    X = m.evaluate(faces, np.tile(uv, (faces.size, 1)))
    return (np.linalg.norm(X - T.project(X), axis=1).max(), np.linalg.norm(S - T.project(S), axis=1).max())


@pytest.mark.parametrize("kind", ["tri", "quad"])
def test_the_lifted_point_lies_on_the_smooth_surface_to_third_order(kind):
    """The flat face lies ``κL²/8`` inside the surface; the sagittas of its edges put the
    lifted point within a hundredth of that, and the gap falls eightfold or more per
    halving of the edge where the flat face's falls fourfold."""
    flat48, lifted48 = _distances(48, kind)
    flat96, lifted96 = _distances(96, kind)
    assert lifted48 < 0.02 * flat48, (flat48, lifted48)
    assert 3.5 < flat48 / flat96 < 4.5
    assert lifted48 > 8.0 * lifted96, (lifted48, lifted96)


def test_faces_at_a_crease_and_n_gons_are_not_lifted():
    m = ms.Mesh(*Z.cube(4, 2.0))
    P, N, topo = m.vertices, m.vertex_normals, m.topology.arrays
    fv = [m.face_vertices[m.face_offsets[f]:m.face_offsets[f + 1]] for f in range(m.n_faces)]
    # A face with a corner on the cube's edges (|two coordinates| = 1) has a vertex normal
    # 45 or 55 degrees off its own.
    on_edge = [bool((np.sum(np.isclose(np.abs(P[c]), 1.0), axis=1) >= 2).any()) for c in fv]
    table = np.zeros((4, 6))
    got = []
    for f in range(m.n_faces):
        got.append(bool(liftable(P, N, topo, f, table)))
        if got[-1]:  # the corners' vertex normals, as the lift's corner table keeps them
            assert np.array_equal(table[:len(fv[f]), 2:5], N[fv[f]])
    assert got == [not e for e in on_edge] and any(got) and not all(got)
    g = ms.Mesh(*Z.ngon_plane())
    sizes = np.diff(g.face_offsets)
    assert (sizes > 4).any()
    gt = g.topology.arrays
    assert all(bool(liftable(g.vertices, g.vertex_normals, gt, f, table)) == (sizes[f] <= 4) for f in range(g.n_faces))
