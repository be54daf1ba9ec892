"""Slides in parts traced on the surface (meshslide.core.trace): every part goes its whole
length, also where its path runs along the edges, through the vertices."""

import numpy as np
import pytest

import meshes as Z
import meshslide as ms


@pytest.mark.parametrize("chart", ["geodesic", "paper"])
@pytest.mark.parametrize("axis", [0, 1])
def test_parts_along_the_edges_of_a_flat_grid_are_the_translation(chart, axis):
    """On a flat triangle grid the slide is the translation by each vertex's part of d
    for any number of parts.  A slide along a grid line takes the handle, and the
    vertices in line with it, along a row of edges through the vertices, where a part
    can leave a face by its corner: it must go on from there, not stop at the corner."""
    V, F = Z.plane_grid(20, 20, size=1.0, kind="tri")
    m = ms.Mesh(V, F)
    h = int(np.argmin(np.linalg.norm(V, axis=1)))
    d = np.zeros(3)
    d[axis] = 0.175
    one = ms.slide(m, h, d, radius=0.35, steps=1, chart=chart)
    for k in range(2, 65):
        res = ms.slide(m, h, d, radius=0.35, steps=k, chart=chart)
        assert np.all(res.status == ms.STATUS_OK), k
        assert np.array_equal(res.active, one.active)
        assert np.abs(res.positions[h] - (V[h] + d)).max() <= 1e-12, (k, res.positions[h] - V[h] - d)
        off = np.abs(res.positions[res.active] - one.positions[one.active]).max()
        assert off <= 1e-12, (k, off)


def test_parts_on_the_ict_head_land_the_handle_where_many_parts_do():
    """The ICT head's handle of benchmarks/folds.py, |d| = r / 2 straight up the face
    ("along"): its path runs along a column of edges, and every count of parts puts the
    handle within 0.01 % of |d| of where 64 parts do (16 parts stopped at a corner, 4.8 %
    short)."""
    from conftest import DATA

    m = ms.load(DATA / "generic_neutral_mesh.obj")
    h = int(np.argmin(np.linalg.norm(m.vertices - [0.0, 8.0, 13.0], axis=1)))
    n = m.vertex_normals[h]
    across = np.cross(n, [0.0, 1.0, 0.0])
    across /= np.linalg.norm(across)
    r = 7 * m.mean_edge_length
    d = 0.5 * r * np.cross(n, across)
    space = ms.DeformationSpace(m, h, r)
    from meshslide.core.strokes import displace_in_parts

    ref = displace_in_parts(space, d, 64).positions[h]
    for k in (3, 8, 16, 25, 34, 35, 50, 54):
        off = np.linalg.norm(displace_in_parts(space, d, k).positions[h] - ref) / np.linalg.norm(d)
        assert off <= 1e-4, (k, off)
