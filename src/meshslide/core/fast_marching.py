"""Fast marching on a polygon mesh: the front (:func:`march`) and the update of a vertex's
distance across a triangle whose other two corners are settled (the virtual-source
construction, :func:`characteristic`).  The surface region's distances
(:func:`meshslide.core.region.surface_distances`) and the upwind transport's frames
(:mod:`meshslide.core.transport`) are both this front: the first over every vertex it
meets, up to a radius; the second over the active vertices, carrying a frame along the
characteristics."""

from __future__ import annotations

import heapq
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from .fan import unit_in_plane
from .geometry import dot3, min_rotate_t, norm3, row, tadd, tscale, tsub

__all__ = ["march", "characteristic", "Front"]


@kernel(nrt=False)
def characteristic(P, p, q1, q2, d1, d2):
    """Fast-marching update of ``p`` from the triangle (q1, q2, p) with known distances.

    Unfolds the triangle with q1 at the origin and q2 on the x axis, places the virtual
    source S at distances d1, d2 on the far side of q1q2, and returns ``(|p - S|, λ)``
    where the characteristic S -> p crosses q1q2 at ``(1-λ) q1 + λ q2``; ``(inf, 0)`` when
    it misses the edge (then the edge updates apply).
    """
    # Rows as tuples: ``P[q2] - P[q1]`` would make two small arrays a call.
    e = tsub(row(P, q2), row(P, q1))
    L = norm3(e)
    w = tsub(row(P, p), row(P, q1))
    if L == 0.0:
        return np.inf, 0.0
    px = dot3(w, e) / L
    py2 = dot3(w, w) - px * px
    if py2 <= 0.0:
        return np.inf, 0.0
    py = np.sqrt(py2)
    sx = (d1 * d1 - d2 * d2 + L * L) / (2.0 * L)
    sy2 = d1 * d1 - sx * sx
    if sy2 < 0.0:
        return np.inf, 0.0
    sy = -np.sqrt(sy2)
    xc = sx + (px - sx) * (-sy) / (py - sy)
    lam = xc / L
    if lam < 0.0 or lam > 1.0:
        return np.inf, 0.0
    return np.sqrt((px - sx) ** 2 + (py - sy) ** 2), lam


# The front's vertices get slots.  Given ``local`` ((V,) each vertex's slot, -1 where the
# front may not go), the slots are those; given an empty ``local``, each vertex the front
# meets gets the next slot, found in an open-addressing table (ids as keys, linear
# probing), not a numba dict: the front asks it about six times for every neighbour it
# updates, and a probe is cheaper than a dict lookup.
EMPTY = -1


@kernel(nrt=False)
def _probe(keys, q):
    """Where vertex ``q`` sits in the table ``keys`` (size a power of two), or the empty
    place where it would go."""
    mask = keys.size - 1
    h = (q * 0x9E3779B1) & mask  # Fibonacci hashing's multiplier; ids are spread, not random
    while keys[h] != EMPTY and keys[h] != q:
        h = (h + 1) & mask
    return h


@kernel(nrt=False)
def _slot_of(local, keys, slots, q):
    """The slot of vertex ``q``, -1 if it has none."""
    if local.size > 0:
        return local[q]
    h = _probe(keys, q)
    return slots[h] if keys[h] == q else -1


@kernel
def _rehash(keys, slots):
    """The table at twice the size, with the same entries."""
    k2 = np.full(2 * keys.size, EMPTY, np.int64)
    s2 = np.empty(2 * keys.size, np.int64)
    for h in range(keys.size):
        if keys[h] != EMPTY:
            g = _probe(k2, keys[h])
            k2[g] = keys[h]
            s2[g] = slots[h]
    return k2, s2


class Front(NamedTuple):
    """A front's vertices by slot: their ids, marched distances, whether settled, settled
    frames and tentative ones ((n, 3) each, (0, 3) for a front that carries none), and the
    table of slots of a front that finds its vertices as it meets them."""

    ids: np.ndarray
    dist: np.ndarray
    done: np.ndarray
    frames: np.ndarray
    tentative: np.ndarray
    keys: np.ndarray
    slots: np.ndarray


@kernel
def _start(members, carry):
    """The front before its seeds: the slots of ``members``, or room for 1024 that grows
    (by doubling, the table before it is half full) when none are given."""
    cap = members.size if members.size > 0 else 1024
    ids = members.copy() if members.size > 0 else np.full(cap, EMPTY, np.int64)
    rows = cap if carry else 0
    table = 2 * cap if members.size == 0 else 0
    return Front(ids, np.full(cap, np.inf), np.zeros(cap, np.bool_), np.zeros((rows, 3)), np.zeros((rows, 3)),
                 np.full(table, EMPTY, np.int64), np.empty(table, np.int64))


@kernel
def _enter(front, q, n):
    """A slot for vertex ``q``, the ``n``-th of a front that finds its vertices as it meets
    them: ``(slot, front)``."""
    ids, dist, done, frames, tentative, keys, slots = front
    if n == ids.size:
        ids = np.concatenate((ids, np.empty_like(ids)))
        dist = np.concatenate((dist, np.empty_like(dist)))
        done = np.concatenate((done, np.empty_like(done)))
        if frames.shape[0] > 0:
            frames = np.concatenate((frames, np.zeros_like(frames)))
            tentative = np.concatenate((tentative, np.zeros_like(tentative)))
    if 2 * (n + 1) > keys.size:
        keys, slots = _rehash(keys, slots)
    g = _probe(keys, q)
    keys[g] = q
    slots[g] = n
    ids[n] = q
    dist[n] = np.inf
    done[n] = False
    return n, Front(ids, dist, done, frames, tentative, keys, slots)


@kernel(nrt=False)
def _across(N, frames, at, lam):
    """The frame a triangle update carries to ``q`` from the settled ``v`` and ``u`` (slots
    ``i``, ``iu``; ``at = (v, i, q, u, iu)``): their frames met where the characteristic
    crosses ``vu`` (at ``λ``), each turned by the minimal rotation to the normal there,
    weighted ``(1-λ, λ)`` and carried to ``q``.  Returns ``(frame, ok)``; not ok where the
    normals there cancel."""
    v, i, q, u, iu = at
    nv = row(N, v)
    nu = row(N, u)
    nc = tadd(tscale(1.0 - lam, nv), tscale(lam, nu))
    L = norm3(nc)
    if L == 0.0:
        return nc, False
    nc = (nc[0] / L, nc[1] / L, nc[2] / L)
    fc = tadd(tscale(1.0 - lam, min_rotate_t(row(frames, i), nv, nc)), tscale(lam, min_rotate_t(row(frames, iu), nu, nc)))
    return min_rotate_t(fc, nc, row(N, q)), True


@kernel
def march(P, N, topo, members, local, radius, seeds, seed_dist, seed_frames):
    """Fast marching from the vertices ``seeds`` at distances ``seed_dist``: each vertex is
    settled in order of its marched distance, its neighbours updated along the edges and
    across the fan triangles ``(q, v, u)`` of each face with ``u`` settled; the front
    stops at ``radius``.  ``members`` (A,) and ``local`` ((V,) each vertex's index in
    ``members``, -1 elsewhere) keep the front to those vertices, their slots; both empty,
    the front goes wherever the surface does, its cost following the vertices it
    reaches, never the mesh.  Given ``seed_frames`` ((S, 3), else (0, 3)) the front
    carries a frame along the characteristics (:func:`_across`; along an edge the
    neighbour's frame carried across), projected into each vertex's tangent plane
    (``N``); a vertex whose frame vanishes is not updated.  Returns ``(ids, dist, done,
    frames, order)`` by slot, ``order`` the slots in the order the front settled them.
    """
    carry = seed_frames.shape[0] > 0
    front = _start(members, carry)
    n = members.size
    heap = [(seed_dist[0], 0)]
    heap.pop()
    for k in range(seeds.size):
        i = _slot_of(local, front.keys, front.slots, seeds[k])
        if i < 0:
            i, front = _enter(front, seeds[k], n)
            n += 1
        front.dist[i] = seed_dist[k]
        if carry:
            front.tentative[i, 0], front.tentative[i, 1], front.tentative[i, 2] = row(seed_frames, k)
        heapq.heappush(heap, (seed_dist[k], i))
    # The front's arrays as local names: numba counts the references of a tuple's members
    # at every access.
    ids, dist, done, frames, tentative, keys, slots = front
    fv = topo.face_vertices
    order = np.empty(ids.size, np.int64)
    n_done = 0
    while len(heap) > 0:
        d0, i = heapq.heappop(heap)
        if done[i] or d0 > dist[i]:
            continue
        done[i] = True
        if carry:
            frames[i, 0], frames[i, 1], frames[i, 2] = row(tentative, i)
        if n_done == order.size:
            order = np.concatenate((order, np.empty(order.size, np.int64)))
        order[n_done] = i
        n_done += 1
        v = ids[i]
        for k in range(topo.vertex_offsets[v], topo.vertex_offsets[v + 1]):
            h = topo.vertex_corners[k]
            s = topo.face_offsets[topo.corner_face[h]]
            m = topo.face_offsets[topo.corner_face[h] + 1] - s
            for jj in range(1, m):
                c = s + (h - s + jj) % m
                q = fv[c]
                iq = _slot_of(local, keys, slots, q)
                if (iq < 0 and local.size > 0) or (iq >= 0 and done[iq]):
                    continue
                best = dist[iq] if iq >= 0 else np.inf
                best_f = row(tentative, iq) if carry and iq >= 0 else (0.0, 0.0, 0.0)
                improved = False
                if jj == 1 or jj == m - 1:
                    d = dist[i] + norm3(tsub(row(P, q), row(P, v)))
                    if d < best:
                        best = d
                        if carry:
                            best_f = min_rotate_t(row(frames, i), row(N, v), row(N, q))
                        improved = True
                for step in (-1, 1):
                    u = fv[s + (c - s + step) % m]
                    if u == v:
                        continue
                    iu = _slot_of(local, keys, slots, u)
                    if iu < 0 or not done[iu]:
                        continue
                    d, lam = characteristic(P, q, v, u, dist[i], dist[iu])
                    if d < best:
                        if carry:
                            g, fine = _across(N, frames, (v, i, q, u, iu), lam)
                            if not fine:
                                continue
                            best_f = g
                        best = d
                        improved = True
                if not improved or best >= radius:
                    continue
                if carry:
                    best_f = unit_in_plane(row(N, q), best_f)
                    if norm3(best_f) == 0.0:
                        continue
                if iq < 0:
                    iq, front = _enter(Front(ids, dist, done, frames, tentative, keys, slots), q, n)
                    ids, dist, done, frames, tentative, keys, slots = front
                    n += 1
                dist[iq] = best
                if carry:
                    tentative[iq, 0], tentative[iq, 1], tentative[iq, 2] = best_f
                heapq.heappush(heap, (best, iq))
    return ids[:n], dist[:n], done[:n], frames[:n], order[:n_done]
