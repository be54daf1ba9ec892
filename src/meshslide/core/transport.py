"""Correspondence across local parameterizations (§3.2): the region basis carried to
every active vertex.

The region basis ``{a1, a2}`` is the handle's tangent basis.  Each active vertex needs
its representation ``{a1', a2'}`` in its own tangent plane, so that one displacement
``(s, t)`` means the same direction everywhere (equation 7).  Two ways, chosen by
``transport=``:

``"paper"``
    §3.2 as written: breadth-first from the handle over the mesh edges, each vertex
    takes the mean of its already-processed neighbours' ``a1``, ``a2`` projected into
    its tangent plane (the garbled equation 4), then Gram-Schmidt.  The frame follows
    the staircase of the breadth-first rings and drifts: on a quad sphere about 0.85°
    mean / 3.7° max off parallel transport over a region of radius 0.7R.
``"normal-curve"`` (the default)
    The frame is carried from the handle along the normal curve to each vertex (the
    same curve §3.1 uses for lengths), turned at every crossed edge by the minimal
    rotation between consecutive normals.  On a sphere the normal curves from the
    handle are great circles and the normals stay in their plane, so this is parallel
    transport along the geodesic; on a developable surface it is exact.  Each vertex is
    independent (parallel), and the cost grows with the active vertices' distance
    from the handle, never with the mesh.  Where a curve cannot reach its vertex (an
    open boundary or a fold between them) the vertex is settled afterwards, in order
    of distance from the handle, from the frames of its already-settled neighbours
    carried by the minimal rotation between the two vertex normals; a vertex that no
    path reaches (another component) takes the handle's frame projected into its plane.
``"upwind"``
    A fast-marching front over the active vertices from the handle, each vertex given
    the frame of the update that set its marched distance (see ``_upwind_frames``).
    Smooth by construction, but marched distances are first order, so it strays from
    parallel transport by up to a few tenths of a degree (``docs/algorithm.md``).
"""

from __future__ import annotations

import heapq

import numpy as np

from .._jit import get_num_threads, kernel, prange
from .geometry import (NORMALS_CACHE, WALK_OK, characteristic, cross3, dot3, min_rotate, norm3, normal_curve, row,
                       tadd, tcross, tscale, tsub)

TRANSPORT_PAPER = 0
TRANSPORT_NORMAL_CURVE = 1
TRANSPORT_UPWIND = 2
TRANSPORTS = {"paper": TRANSPORT_PAPER, "normal-curve": TRANSPORT_NORMAL_CURVE, "upwind": TRANSPORT_UPWIND}
# A normal curve from the handle gives up when it is this many times longer than the
# chord to its vertex (a curve that long has gone round a fold; the vertex is settled
# from its neighbours instead).  4 and 2 gave the same curves on every mesh of the
# tests; 2 halves what a curve that does not arrive costs.
TRANSPORT_STRETCH = 2.0


@kernel
def _orthonormal_frame(n, a1):
    """Project ``a1`` into the plane of ``n``, normalise, and complete with ``a2 = n × a1``."""
    a1 = a1 - dot3(a1, n) * n
    L = norm3(a1)
    if L == 0.0:
        return a1, a1
    a1 = a1 / L
    return a1, cross3(n, a1)


@kernel(nrt=False)
def _unit_in_plane(n, a):
    """``a`` projected into the plane of unit ``n`` and normalised (tuples; zero stays zero)."""
    d = dot3(a, n)
    a = (a[0] - d * n[0], a[1] - d * n[1], a[2] - d * n[2])
    L = norm3(a)
    if L == 0.0:
        return a
    return (a[0] / L, a[1] / L, a[2] / L)


@kernel(parallel=True)
def _normal_curve_frames(P, N, face_offsets, face_vertices, corner_face, next_corner, prev_corner, twin,
                         vertex_offsets, vertex_corners, handle, a1, active, max_steps, stretch, n_threads):
    A = active.size
    out = np.zeros((A, 3))
    ok = np.zeros(A, np.bool_)
    lengths = np.zeros(A)
    t1 = (a1[0], a1[1], a1[2])
    Xh = row(P, handle)
    # Chunks of consecutive vertices, each with its own cache of the normals its curves
    # compute beyond the filled ones (neighbouring vertices' curves stray alike).
    n_chunks = max(1, min(A, 8 * n_threads))
    for chunk in prange(n_chunks):
        cache_ids = np.full(NORMALS_CACHE, -1, np.int64)
        cache_normals = np.empty((NORMALS_CACHE, 3))
        for i in range(chunk * A // n_chunks, (chunk + 1) * A // n_chunks):
            p = active[i]
            if p == handle:
                out[i, 0], out[i, 1], out[i, 2] = t1
                ok[i] = True
                continue
            # Frames are carried as tuples: an array per vertex cost an allocation and its
            # reference counting in every helper it passed through.
            chord = norm3(tsub(row(P, p), Xh))
            L, status, g, _ = normal_curve(P, N, face_offsets, face_vertices, corner_face, next_corner,
                                           prev_corner, twin, vertex_offsets, vertex_corners, handle, p, False, t1,
                                           t1, 1, max_steps, stretch * chord, cache_ids, cache_normals)
            n = row(N, p)
            if status != WALK_OK:
                # Second chance: the normal curve of p towards the handle.  Rotations are
                # orthogonal, so carrying p's own basis (c1, c2) to the handle and reading
                # a1 in the carried pair gives a1' = (a1·c1') c1 + (a1·c2') c2.
                c1 = _unit_in_plane(n, t1)
                if norm3(c1) == 0.0:
                    continue
                c2 = tcross(n, c1)
                L, status, e1, e2 = normal_curve(P, N, face_offsets, face_vertices, corner_face, next_corner,
                                                 prev_corner, twin, vertex_offsets, vertex_corners, p, handle,
                                                 False, c1, c2, 2, max_steps, stretch * chord, cache_ids,
                                                 cache_normals)
                if status != WALK_OK:
                    continue
                g = tadd(tscale(dot3(t1, e1), c1), tscale(dot3(t1, e2), c2))
            f1 = _unit_in_plane(n, g)
            out[i, 0], out[i, 1], out[i, 2] = f1
            ok[i] = norm3(f1) > 0.0
            lengths[i] = L
    return out, ok, lengths


@kernel
def _settle_upwind(P, N, face_vertices, next_corner, prev_corner, vertex_offsets, vertex_corners,
                   handle, a1, active, local, frames, ok):
    """Give a frame to every active vertex whose normal curve failed (see module notes).

    ``local[v]`` is the index of vertex ``v`` in ``active`` or -1.  Vertices are taken
    in order of distance from the handle; each averages the frames of its settled
    neighbours (active ones, by an edge) carried by the minimal rotation between the
    two normals.  Unreached ones get the handle's frame projected into their plane.
    """
    A = active.size
    dist = np.empty(A)
    for i in range(A):
        dist[i] = norm3(P[active[i]] - P[handle])
    order = np.argsort(dist)
    for r in range(A):
        i = order[r]
        if ok[i]:
            continue
        p = active[i]
        acc = np.zeros(3)
        for k in range(vertex_offsets[p], vertex_offsets[p + 1]):
            h = vertex_corners[k]
            for q in (face_vertices[next_corner[h]], face_vertices[prev_corner[h]]):
                j = local[q]
                if j >= 0 and ok[j]:
                    acc += min_rotate(frames[j], N[q], N[p])
        if norm3(acc) == 0.0:
            acc = a1.copy()
        f1, _ = _orthonormal_frame(N[p], acc)
        if norm3(f1) == 0.0:
            f1, _ = _orthonormal_frame(N[p], a1 + cross3(N[handle], a1))
        frames[i] = f1
        ok[i] = True


@kernel
def _paper_frames(P, N, face_vertices, next_corner, prev_corner, vertex_offsets, vertex_corners,
                  handle, a1, a2, active, local):
    """§3.2 as written: breadth-first propagation with averaged projections (equation 4)."""
    A = active.size
    V = N.shape[0]
    level = np.full(V, -1, np.int64)
    f1 = np.zeros((V, 3))
    f2 = np.zeros((V, 3))
    queue = np.empty(V, np.int64)
    level[handle] = 0
    f1[handle] = a1
    f2[handle] = a2
    queue[0] = handle
    head = 0
    tail = 1
    remaining = A - (1 if local[handle] >= 0 else 0)
    # Ring by ring over the whole component until every active vertex is reached; each
    # vertex sees the neighbours of the previous ring (those already processed).
    while head < tail and remaining > 0:
        ring_end = tail
        lv = level[queue[head]] + 1
        # Discover the next ring.
        start_next = tail
        for qi in range(head, ring_end):
            v = queue[qi]
            for k in range(vertex_offsets[v], vertex_offsets[v + 1]):
                h = vertex_corners[k]
                for q in (face_vertices[next_corner[h]], face_vertices[prev_corner[h]]):
                    if level[q] < 0:
                        level[q] = lv
                        queue[tail] = q
                        tail += 1
        # Frames of the new ring from the previous ring.
        for qi in range(start_next, tail):
            p = queue[qi]
            n = N[p]
            s1 = np.zeros(3)
            s2 = np.zeros(3)
            m = 0
            for k in range(vertex_offsets[p], vertex_offsets[p + 1]):
                h = vertex_corners[k]
                for q in (face_vertices[next_corner[h]], face_vertices[prev_corner[h]]):
                    if level[q] == lv - 1:
                        s1 += f1[q]
                        s2 += f2[q]
                        m += 1
            s1 = s1 / max(m, 1)
            s2 = s2 / max(m, 1)
            s1 = s1 - dot3(s1, n) * n
            s2 = s2 - dot3(s2, n) * n
            L1 = norm3(s1)
            if L1 > 0.0:
                s1 = s1 / L1
            s2 = s2 - dot3(s2, s1) * s1
            L2 = norm3(s2)
            if L2 > 0.0:
                s2 = s2 / L2
            f1[p] = s1
            f2[p] = s2
            if local[p] >= 0:
                remaining -= 1
        head = ring_end
    out1 = np.zeros((A, 3))
    out2 = np.zeros((A, 3))
    for i in range(A):
        p = active[i]
        if level[p] < 0:
            g1, g2 = _orthonormal_frame(N[p], a1)
            out1[i] = g1
            out2[i] = g2
        else:
            out1[i] = f1[p]
            out2[i] = f2[p]
    return out1, out2


@kernel
def _upwind_frames(P, N, face_offsets, face_vertices, corner_face, next_corner, prev_corner,
                   vertex_offsets, vertex_corners, handle, a1, active, local, seed, seed_frames, seed_dist):
    """Fast marching over the active vertices from the handle, carrying the frame along the
    characteristics (the discrete geodesics from the handle).

    Each vertex is settled in order of its marched distance; its frame comes from the
    update that gave it that distance: across a triangle (two settled corners) it is the
    two frames met at the crossing point of the characteristic, weighted (1-λ, λ), then
    carried to the vertex; along an edge it is the neighbour's frame carried across.
    Carrying is the minimal rotation between the normals.  Vertices the front does not
    reach inside the region are left unsettled (``ok`` False).
    """
    A = active.size
    dist = np.full(A, np.inf)
    frames = np.zeros((A, 3))
    tentative = np.zeros((A, 3))
    done = np.zeros(A, np.bool_)
    ih = local[handle]
    heap = [(0.0, ih)]
    dist[ih] = 0.0
    tentative[ih] = a1
    # Seeds: vertices near the handle whose frames and distances the normal curve gives
    # exactly; the front starts from them (a point source is where marching is worst).
    for k in range(seed.size):
        dist[seed[k]] = seed_dist[k]
        tentative[seed[k]] = seed_frames[k]
        heapq.heappush(heap, (seed_dist[k], seed[k]))
    while len(heap) > 0:
        dcur, i = heapq.heappop(heap)
        if done[i] or dcur > dist[i]:
            continue
        done[i] = True
        frames[i] = tentative[i]
        v = active[i]
        # Update the unsettled neighbours of v: every corner round v gives the faces in
        # which v's neighbours sit.
        for k in range(vertex_offsets[v], vertex_offsets[v + 1]):
            h = vertex_corners[k]
            s = face_offsets[corner_face[h]]
            n = face_offsets[corner_face[h] + 1] - s
            for jj in range(1, n):
                c = s + (h - s + jj) % n
                p = face_vertices[c]
                ip = local[p]
                if ip < 0 or done[ip]:
                    continue
                best = dist[ip]
                best_f = tentative[ip]
                improved = False
                # Along the edge (only for neighbours joined to v by an edge).
                if jj == 1 or jj == n - 1:
                    d = dist[i] + norm3(P[p] - P[v])
                    if d < best:
                        best = d
                        best_f = min_rotate(frames[i], N[v], N[p])
                        improved = True
                # Across the fan triangles (p, v, u) of this face with u settled.
                for step in (-1, 1):
                    cu = s + (c - s + step) % n
                    u = face_vertices[cu]
                    iu = local[u]
                    if u == v or iu < 0 or not done[iu]:
                        continue
                    d, lam = characteristic(P, p, v, u, dist[i], dist[iu])
                    if d < best:
                        nc = (1.0 - lam) * N[v] + lam * N[u]
                        L = norm3(nc)
                        if L == 0.0:
                            continue
                        nc = nc / L
                        fc = (1.0 - lam) * min_rotate(frames[i], N[v], nc) + lam * min_rotate(frames[iu], N[u], nc)
                        best = d
                        best_f = min_rotate(fc, nc, N[p])
                        improved = True
                if improved:
                    g, _ = _orthonormal_frame(N[p], best_f)
                    if norm3(g) == 0.0:
                        continue
                    dist[ip] = best
                    tentative[ip] = g
                    heapq.heappush(heap, (best, ip))
    return frames, done, dist


def carry_region_basis(mesh, N, handle, a1, a2, active, mode, *, max_steps=4096, stretch=None, seed_edges=3.0):
    """The region basis ``{a1', a2'}`` at every active vertex, as (A, 2, 3) float64."""
    stretch = TRANSPORT_STRETCH if stretch is None else stretch
    t = mesh.topology
    V = mesh.n_vertices

    def local_ids():  # (V,) active index of each vertex, -1 elsewhere: made only where needed
        local = np.full(V, -1, np.int64)
        local[active] = np.arange(active.size)
        return local

    if mode == TRANSPORT_PAPER:
        local = local_ids()
        f1, f2 = _paper_frames(mesh.vertices, N, t.face_vertices, t.next_corner, t.prev_corner,
                               t.vertex_offsets, t.vertex_corners, handle, a1, a2, active, local)
        return np.stack([f1, f2], axis=1), np.zeros(active.size, bool)
    if mode == TRANSPORT_UPWIND:
        local = local_ids()
        P = mesh.vertices
        near = np.flatnonzero(np.linalg.norm(P[active] - P[handle], axis=1) < seed_edges * mesh.mean_edge_length)
        f0, ok0, L0 = _normal_curve_frames(P, N, t.face_offsets, t.face_vertices, t.corner_face,
                                           t.next_corner, t.prev_corner, t.twin, t.vertex_offsets, t.vertex_corners,
                                           handle, a1, active[near], max_steps, stretch, get_num_threads())
        seed = near[ok0]
        frames, ok, _ = _upwind_frames(P, N, t.face_offsets, t.face_vertices, t.corner_face,
                                       t.next_corner, t.prev_corner, t.vertex_offsets, t.vertex_corners,
                                       handle, a1, active, local, seed, f0[ok0], L0[ok0])
        settled = ~ok
        if settled.any():
            # Not reached over the region: the normal curve if it gets there, else the handle's frame.
            rest = active[settled]
            f2, ok2, _ = _normal_curve_frames(mesh.vertices, N, t.face_offsets, t.face_vertices, t.corner_face,
                                           t.next_corner, t.prev_corner, t.twin, t.vertex_offsets, t.vertex_corners,
                                           handle, a1, rest, max_steps, stretch, get_num_threads())
            frames[settled] = f2
            ok[settled] = ok2
            if not ok.all():
                _settle_upwind(mesh.vertices, N, t.face_vertices, t.next_corner, t.prev_corner,
                               t.vertex_offsets, t.vertex_corners, handle, a1, active, local, frames, ok)
        f2 = np.cross(N[active], frames)
        return np.stack([frames, f2], axis=1), settled
    frames, ok, _ = _normal_curve_frames(mesh.vertices, N, t.face_offsets, t.face_vertices, t.corner_face,
                                      t.next_corner, t.prev_corner, t.twin, t.vertex_offsets, t.vertex_corners,
                                      handle, a1, active, max_steps, stretch, get_num_threads())
    settled = ~ok
    if settled.any():
        _settle_upwind(mesh.vertices, N, t.face_vertices, t.next_corner, t.prev_corner,
                       t.vertex_offsets, t.vertex_corners, handle, a1, active, local_ids(), frames, ok)
    f2 = np.cross(N[active], frames)
    return np.stack([frames, f2], axis=1), settled
