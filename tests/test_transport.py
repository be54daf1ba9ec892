"""meshslide.core.transport as a module: the region basis carried to every active vertex (§3.2)."""

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
import reference as R
from meshslide.core.checks import handle_basis
from meshslide.core.region import support_region
from meshslide.core.transports import TRANSPORTS, carry_region_basis

pytestmark = pytest.mark.fast


def _carry(mesh, h, radius, mode):
    """(active, a1, a2, frames, settled) of the transport ``mode`` from the handle ``h``
    (``settled``: where the basis came from the fallback settle, not the mode's own walk)."""
    active, _ = support_region(mesh, h, radius, "cubic", None)
    N = mesh.vertex_normals
    a1, a2 = (np.asarray(a) for a in handle_basis(mesh.vertices, N[h], mesh.topology, h))
    frames, settled = carry_region_basis(mesh, N, h, a1, a2, active, mode)
    return active, a1, a2, np.asarray(frames), np.asarray(settled)


def _sphere_error(n, mode):
    """The largest angle between the carried ``a1'`` and the great-circle transport of ``a1``."""
    m = ms.Mesh(*Z.quad_sphere(n))
    P, N = m.vertices, m.vertex_normals
    h = int(np.argmax(P[:, 2] + 0.3 * P[:, 0]))
    active, a1, _, frames, _ = _carry(m, h, 0.9, mode)
    want = R.sphere_transport(a1, P[h], P[active])
    want -= (want * N[active]).sum(axis=1)[:, None] * N[active]
    want /= np.linalg.norm(want, axis=1)[:, None]
    return float(np.arccos(np.clip((frames[:, 0] * want).sum(axis=1), -1.0, 1.0)).max())


@pytest.mark.parametrize("mode", sorted(TRANSPORTS))
def test_on_a_plane_every_transport_carries_the_basis_unchanged(mode):
    m = ms.Mesh(*Z.plane_grid(30, 30, kind="mixed"))
    active, a1, a2, frames, settled = _carry(m, 480, 0.35, mode)  # the centre vertex
    assert active.size > 100
    if mode == "normal-curve":  # every normal curve arrives on a plane: no vertex needs the fallback
        assert not settled.any()
    assert np.abs(frames[:, 0] - a1).max() < 1e-12 and np.abs(frames[:, 1] - a2).max() < 1e-12


@pytest.mark.parametrize("mode", sorted(TRANSPORTS))
def test_on_a_sphere_the_frames_are_orthonormal_tangent_and_the_handles_own_at_the_handle(mode):
    m = ms.Mesh(*Z.quad_sphere(16))
    P, N = m.vertices, m.vertex_normals
    h = int(np.argmax(P[:, 2] + 0.3 * P[:, 0]))
    active, a1, a2, frames, _ = _carry(m, h, 0.9, mode)
    at = np.searchsorted(active, h)
    assert np.array_equal(frames[at, 0], a1) and np.array_equal(frames[at, 1], a2)
    gram = np.einsum("aij,akj->aik", frames, frames)
    assert np.abs(gram - np.eye(2)).max() < 1e-9
    assert np.abs(np.einsum("aij,aj->ai", frames, N[active])).max() < 1e-9
    # a2' = n x a1': the frames keep the surface's orientation
    assert np.abs(np.cross(N[active], frames[:, 0]) - frames[:, 1]).max() < 1e-9


@pytest.mark.parametrize("mode", ["geodesic", "fan", "normal-curve"])
def test_on_a_sphere_the_basis_follows_parallel_transport_and_converges(mode):
    coarse, fine = _sphere_error(12, mode), _sphere_error(24, mode)
    assert fine < 0.05 and fine < 0.75 * coarse, (coarse, fine)


def test_rotating_the_mesh_rotates_the_frames():
    V, F = Z.quad_sphere(12)
    q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    h = 40
    _, _, _, frames, _ = _carry(ms.Mesh(V, F), h, 0.8, "geodesic")
    _, _, _, turned, _ = _carry(ms.Mesh(V @ q.T, F), h, 0.8, "geodesic")
    assert np.abs(turned - frames @ q.T).max() < 1e-9
