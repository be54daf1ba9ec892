"""The support region SR (§3): the active vertices and their falloff values."""

from __future__ import annotations

import heapq

import numpy as np

from .._jit import kernel
from ..errors import SlideError
from ..mesh.mesh import check_finite
from .checks import check_handle, check_radius, check_weights
from .falloff import Falloff, evaluate_falloff
from .geometry import norm3
from .fast_marching import characteristic

__all__ = ["check_handle", "check_weights", "support_region", "surface_distances", "REGIONS"]

REGIONS = ("ball", "surface")


# The front's vertices get slots in an open-addressing table (ids as keys, linear
# probing), not a numba dict: the front asks it about six times for every neighbour it
# updates, and a probe is cheaper than a dict lookup.
_EMPTY = -1


@kernel(nrt=False)
def _probe(keys, q):
    """Where vertex ``q`` sits in the table ``keys`` (size a power of two), or the empty
    place where it would go."""
    mask = keys.size - 1
    h = (q * 0x9E3779B1) & mask  # Fibonacci hashing's multiplier; ids are spread, not random
    while keys[h] != _EMPTY and keys[h] != q:
        h = (h + 1) & mask
    return h


@kernel(nrt=False)
def _slot_of(keys, slots, q):
    """The slot of vertex ``q``, -1 if it has none."""
    h = _probe(keys, q)
    return slots[h] if keys[h] == q else -1


@kernel
def _rehash(keys, slots):
    """The table at twice the size, with the same entries."""
    k2 = np.full(2 * keys.size, _EMPTY, np.int64)
    s2 = np.empty(2 * keys.size, np.int64)
    for h in range(keys.size):
        if keys[h] != _EMPTY:
            g = _probe(k2, keys[h])
            k2[g] = keys[h]
            s2[g] = slots[h]
    return k2, s2


@kernel
def surface_distances(P, topo, handle, radius):
    """Distances over the surface from the handle to every vertex closer than ``radius``.

    A fast-marching front (triangle updates across each face's fan from the updated
    vertex, edge updates along the polygon edges) that stops at ``radius``: its cost
    follows the vertices it reaches, never the mesh.  Returns ``(ids, dist)`` in the
    order the front settled them.
    """
    # Vertices met so far get a slot; slots grow by doubling, the table before it is half full.
    (face_offsets, face_vertices, corner_face, vertex_offsets, vertex_corners) = (
        topo.face_offsets, topo.face_vertices, topo.corner_face, topo.vertex_offsets, topo.vertex_corners)
    cap = 1024
    ids = np.empty(cap, np.int64)
    dist = np.empty(cap)
    done = np.empty(cap, np.bool_)
    keys = np.full(2 * cap, _EMPTY, np.int64)
    slots = np.empty(2 * cap, np.int64)
    h0 = _probe(keys, handle)
    keys[h0] = handle
    slots[h0] = 0
    ids[0] = handle
    dist[0] = 0.0
    done[0] = False
    n = 1
    order = np.empty(cap, np.int64)
    n_done = 0
    heap = [(0.0, 0)]
    while len(heap) > 0:
        d0, i = heapq.heappop(heap)
        if done[i] or d0 > dist[i]:
            continue
        done[i] = True
        if n_done == order.size:
            order = np.concatenate((order, np.empty(order.size, np.int64)))
        order[n_done] = i
        n_done += 1
        v = ids[i]
        for k in range(vertex_offsets[v], vertex_offsets[v + 1]):
            h = vertex_corners[k]
            s = face_offsets[corner_face[h]]
            m = face_offsets[corner_face[h] + 1] - s
            for jj in range(1, m):
                c = s + (h - s + jj) % m
                q = face_vertices[c]
                iq = _slot_of(keys, slots, q)
                if iq >= 0:
                    if done[iq]:
                        continue
                    best = dist[iq]
                else:
                    best = np.inf
                if jj == 1 or jj == m - 1:
                    best = min(best, dist[i] + norm3((P[q, 0] - P[v, 0], P[q, 1] - P[v, 1], P[q, 2] - P[v, 2])))
                for step in (-1, 1):
                    u = face_vertices[s + (c - s + step) % m]
                    if u == v:
                        continue
                    iu = _slot_of(keys, slots, u)
                    if iu < 0 or not done[iu]:
                        continue
                    dd, lam = characteristic(P, q, v, u, dist[i], dist[iu])
                    best = min(best, dd)
                if best >= radius:
                    continue
                if iq < 0:
                    if n == ids.size:
                        ids = np.concatenate((ids, np.empty(ids.size, np.int64)))
                        dist = np.concatenate((dist, np.empty(dist.size)))
                        done = np.concatenate((done, np.empty(done.size, np.bool_)))
                    if 2 * (n + 1) > keys.size:
                        keys, slots = _rehash(keys, slots)
                    iq = n
                    g = _probe(keys, q)
                    keys[g] = q
                    slots[g] = iq
                    ids[iq] = q
                    dist[iq] = np.inf
                    done[iq] = False
                    n += 1
                if best < dist[iq]:
                    dist[iq] = best
                    heapq.heappush(heap, (best, iq))
    out_ids = np.empty(n_done, np.int64)
    out_d = np.empty(n_done)
    for k in range(n_done):
        out_ids[k] = ids[order[k]]
        out_d[k] = dist[order[k]]
    return out_ids, out_d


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
