"""meshslide.core.displace as a module: the displacement mapped onto the surface (§3.3),
through :meth:`~meshslide.DeformationSpace.displace`, the public way in."""

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
import reference as R

pytestmark = pytest.mark.fast


@pytest.mark.parametrize("kind", ["quad", "tri", "mixed"])
def test_on_a_plane_each_vertex_lands_at_its_falloff_share_of_the_displacement(kind):
    m = ms.Mesh(*Z.plane_grid(30, 30, kind=kind))
    space = ms.DeformationSpace(m, 480, 0.3, transport="paper")  # the centre vertex
    d = np.array([0.05, -0.02, 0.3])  # the normal part is dropped
    res = space.displace(d, fold_free=False)
    want = m.vertices[res.active] + res.falloff[:, None] * [0.05, -0.02, 0.0]
    assert np.abs(res.positions[res.active] - want).max() < 1e-12
    assert np.all(res.status == ms.STATUS_OK)
    assert np.abs(m.evaluate(res.face, res.face_coords) - res.positions[res.active]).max() < 1e-12


def test_zero_moves_nothing_and_inactive_vertices_keep_their_bits():
    m = ms.Mesh(*Z.quad_sphere(12))
    space = ms.DeformationSpace(m, 40, 0.5)
    still = space.displace([0.0, 0.0, 0.0], fold_free=False)
    assert np.abs(still.positions - m.vertices).max() < 1e-14
    res = space.displace(0.3 * m.mean_edge_length * np.cross(m.vertex_normals[40], [0, 0, 1]), fold_free=False)
    inactive = np.setdiff1d(np.arange(m.n_vertices), res.active)
    assert np.array_equal(res.positions[inactive], m.vertices[inactive])
    assert not np.array_equal(res.positions[res.active], m.vertices[res.active])


def test_on_a_cylinder_the_slide_converges_to_the_closed_form():
    errors = []
    for n_around, n_along in ((32, 20), (64, 40)):
        V, F = Z.cylinder(n_around, n_along, radius=1.0, height=2.0)
        m = ms.Mesh(V, F)
        h = int(np.argmin(np.linalg.norm(m.vertices - [1.0, 0.0, 0.0], axis=1)))
        P0 = m.vertices[h]
        d = np.array([0.0, 0.25, 0.15])
        res = ms.DeformationSpace(m, h, 0.8).displace(d, fold_free=False)
        want = R.cylinder_reference(m.vertices[res.active], res.falloff, d, P0, 1.0)
        dp = np.linalg.norm(res.falloff[:, None] * d[None, :], axis=1)
        keep = res.falloff > 0.1
        err = R.tangential_error(res.positions[res.active][keep], want[keep], dp[keep], Z.project_to_cylinder)
        errors.append(float(np.max(err)))
    assert errors[1] < 0.02 and errors[1] < 0.6 * errors[0], errors


def test_a_vertex_pushed_off_an_open_boundary_stops_on_it():
    m = ms.Mesh(*Z.plane_grid(20, 20))
    h = int(np.argmin(np.linalg.norm(m.vertices - [0.4, 0.0, 0.0], axis=1)))
    res = ms.DeformationSpace(m, h, 0.3).displace([0.5, 0.0, 0.0], fold_free=False)
    stopped = res.status == ms.STATUS_BOUNDARY
    assert stopped.any() and np.all(res.positions[res.active][:, 0] <= 0.5 + 1e-12)
    assert np.allclose(res.positions[res.active[stopped], 0], 0.5)


def test_the_demo_slide_of_the_ict_face_lands_on_faces_both_ways():
    from meshslide.data import ict_face

    m = ict_face()
    h = int(np.argmin(np.linalg.norm(m.vertices - m.vertices.mean(axis=0) - [0.0, 2.0, 8.0], axis=1)))
    space = ms.DeformationSpace(m, h, 6.0 * m.mean_edge_length)
    d = 2.0 * m.mean_edge_length * np.cross(m.vertex_normals[h], [1.0, 0.0, 0.0])
    for fold_free in (False, True):
        res = space.displace(d, fold_free=fold_free)
        assert res.active.size > 20 and np.mean(res.status == ms.STATUS_OK) > 0.9
        assert np.abs(m.evaluate(res.face, res.face_coords) - res.positions[res.active]).max() < 1e-9
        moved = np.linalg.norm(res.positions[res.active] - m.vertices[res.active], axis=1)
        assert moved.max() > 0.5 * np.linalg.norm(d)
