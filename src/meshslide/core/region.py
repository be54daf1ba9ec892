"""The support region SR (§3): the active vertices and their falloff values."""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..errors import SlideError
from ..mesh.mesh import check_finite
from .checks import check_handle, check_radius, check_weights
from .falloff import Falloff, evaluate_falloff
from .fast_marching import march

__all__ = ["check_handle", "check_weights", "support_region", "surface_distances", "REGIONS"]

REGIONS = ("ball", "surface")


@kernel
def surface_distances(P, topo, handle, radius):
    """Distances over the surface from the handle to every vertex closer than ``radius``.

    A fast-marching front (:func:`~meshslide.core.fast_marching.march`) that stops at
    ``radius``: its cost follows the vertices it reaches, never the mesh.  Returns
    ``(ids, dist)`` in the order the front settled them.
    """
    none = np.empty(0, np.int64)
    ids, dist, _, _, order = march(P, np.empty((0, 3)), topo, none, none, radius, np.full(1, handle, np.int64),
                                   np.zeros(1), np.empty((0, 3)))
    return ids[order], dist[order]


@kernel
def ball_region(P, referenced, handle, radius):
    """The referenced vertices closer than ``radius`` to the handle in 3D, in id order, and
    their distances, and the first vertex with a coordinate that is not finite (-1 if
    none; then only checked for overflow, see :func:`~meshslide.mesh.mesh.check_finite`).

    One serial pass over the flat positions, one branch for the vertices outside and
    finite: the region's cost is a read of the positions, not numpy's temporaries."""
    V = P.shape[0]
    flat = P.reshape(-1)
    x0 = P[handle, 0]
    y0 = P[handle, 1]
    z0 = P[handle, 2]
    r2 = radius * radius * 1.0000001  # squares first, with a margin; the root is compared for the few
    ids = np.empty(V, np.int64)
    dist = np.empty(V)
    n = 0
    bad = -1
    for v in range(V):
        dx = flat[3 * v] - x0
        dy = flat[3 * v + 1] - y0
        dz = flat[3 * v + 2] - z0
        q = dx * dx + dy * dy + dz * dz
        if q >= r2 and q < np.inf:  # outside and finite: all but a few, one branch
            continue
        if q < r2:
            if referenced[v]:
                d = np.sqrt(q)
                if d < radius:
                    ids[n] = v
                    dist[n] = d
                    n += 1
        elif bad < 0:  # a NaN or an infinity (or an overflow) on the way
            bad = v
    return ids[:n].copy(), dist[:n].copy(), bad


def support_region(mesh, handle: int, radius, falloff: Falloff, weights, region: str = "ball"):
    """Active vertex ids (A,) sorted, and their falloff values (A,).

    ``region="ball"`` (the paper's "region radius in 3D", the default): every vertex
    with ``|P - P0| < radius``, the falloff taken of ``|P - P0| / radius``.
    ``region="surface"``: every vertex whose distance from the handle *over the surface*
    is below ``radius`` (a fast-marching front from the handle, so the far side of a
    fold or a nostril is not taken in), the falloff taken of that distance.  Given
    ``weights`` (the paper's painted envelope) replace the falloff and the active set
    is every vertex whose weight is > 0.  Unreferenced vertices are never active.
    """
    V = mesh.n_vertices
    t = mesh.topology
    if region not in REGIONS:
        raise SlideError(f"unknown region {region!r}; expected one of {list(REGIONS)}")
    referenced = t.referenced
    if weights is not None:
        w = check_weights(weights, V)
        active = np.flatnonzero((w > 0) & referenced)
        return active.astype(np.int64), w[active]
    r = check_radius(radius)
    if region == "surface":
        P = mesh.vertices
        ids, dist = surface_distances(P, t.arrays, handle, r)
        order = np.argsort(ids)
        active = ids[order]
        return active, evaluate_falloff(falloff, dist[order] / r)
    # The ball reads every position, so it checks them for NaNs in the same pass, where
    # they still want it (new positions on a shared topology, Mesh.with_positions).
    P, unchecked = mesh.positions_to_check()
    active, dist, bad = ball_region(P, referenced, handle, r)
    if unchecked:
        if bad >= 0:
            check_finite(P)  # raises, naming the vertices (or finds an overflow only)
        mesh.mark_checked()
    return active, evaluate_falloff(falloff, dist / r)
