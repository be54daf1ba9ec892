"""Correspondence across local parameterizations (§3.2): the region basis carried to
every active vertex.

The region basis ``{a1, a2}`` is the handle's tangent basis.  Each active vertex needs
its representation ``{a1', a2'}`` in its own tangent plane, so that one displacement
``(s, t)`` means the same direction everywhere (equation 7).  Five ways, chosen by
``transport=``; what each converges to as the mesh is refined is in brackets:

``"geodesic"`` (the default)
    Parallel transport along a fan of geodesics from the handle, read off at every
    vertex as ``"fan"`` reads its curves (:mod:`meshslide.core.geodesic_fan`).  [The
    contract's parallel transport along the geodesic from the handle, at second order,
    on every smooth surface.]

``"paper"``
    §3.2 as written: breadth-first from the handle over the mesh edges, each vertex
    takes the mean of its already-processed neighbours' ``a1``, ``a2`` projected into
    its tangent plane (the garbled equation 4), then Gram-Schmidt.  The frame follows
    the staircase of the breadth-first rings and drifts: on a quad sphere about 0.85°
    mean / 3.7° max off parallel transport over a region of radius 0.7R.  [Nothing: the
    staircase stays as the mesh is refined.]
``"normal-curve"``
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
    [Transport along the normal sections from the handle: parallel transport along the
    geodesic only where the two curves coincide (planes, spheres, cylinders); on a torus
    or an ellipsoid its max stays 0.16-0.3 % of ``|d_p|``, whatever the mesh.]
``"fan"``
    The same curves, a fan of them: normal curves from the handle in directions at
    most an edge length apart at the region's rim, each walked once, and every vertex
    reads its frame off the two on either side of it at its distance from the handle.
    A region of radius ``R`` edge lengths walks about ``2πR²`` crossings instead of
    ``πR³·2/3``; the
    frames are within 0.001° of the normal-curve ones on the reference surfaces and
    0.05° mean on the koala.  Where the two curves either side of a vertex do not both
    pass close to it with its normal (round a fold, a fin, over an eyelid) the vertex
    walks its own curve, and is settled as above where that fails too.  [The same as
    ``"normal-curve"``.]
``"upwind"``
    A fast-marching front over the active vertices from the handle, each vertex given
    the frame of the update that set its marched distance (:func:`~meshslide.core.fast_marching.march`).
    Smooth by construction, but marched distances are first order, so it strays from
    parallel transport by up to a few tenths of a degree (``docs/algorithm.md``).
    [Parallel transport along the geodesics in the mean, at first order; not in the
    max, which wanders with the mesh (on the cube-sphere ellipsoid 0.09, 0.12, 0.08
    degrees at 24, 48, 96 quads a side).]
"""

from __future__ import annotations

import numpy as np

from .._jit import get_num_threads, kernel, prange, slice_bounds, worker_slices
from .geometry import cross3, dot3, norm3, row, tadd, tcross, tscale, tsub, turn
from .fan import fan_at, fan_options, frame_between, unit_in_plane, walked_fan
from .normal_curve import STATUS_OK, normal_curve
from .fast_marching import march
from ..mesh.normals import normals_cache, vnormal

FAN_MIN_ACTIVE = 64  # below this many active vertices the fan walks no fan: a curve a vertex costs no more


@kernel
def _orthonormal_frame(n, a1):
    """Project ``a1`` into the plane of ``n``, normalise, and complete with ``a2 = n × a1``."""
    a1 = a1 - dot3(a1, n) * n
    L = norm3(a1)
    if L == 0.0:
        return a1, a1
    a1 = a1 / L
    return a1, cross3(n, a1)


@kernel  # serial: 19.5 ms a 4.4k-vertex normal-curve stroke on one or two threads; compiles 5x faster
def normal_curve_frames(P, N, topo, handle, a1, active, max_steps, stretch, n_threads):
    """The first frame vector ``a1'`` (A, 3) carried along each active vertex's own normal
    curve from the handle (or, failing that, from the vertex to the handle), whether it
    arrived (A,) bool, and the curve's length (A,), on ``n_threads`` threads."""
    A = active.size
    out = np.zeros((A, 3))
    ok = np.zeros(A, np.bool_)
    lengths = np.zeros(A)
    t1 = (a1[0], a1[1], a1[2])
    Xh = row(P, handle)
    # One worker a thread (_jit.worker_slices), with its own cache of the normals its
    # curves compute beyond the filled ones (neighbouring vertices' curves stray alike).
    n_workers, n_slices = worker_slices(A, n_threads)
    for worker in prange(n_workers):
        cache = normals_cache()
        for sl in range(worker, n_slices, n_workers):
            lo, hi = slice_bounds(sl, A, n_slices)
            for i in range(lo, hi):
                p = active[i]
                if p == handle:
                    out[i, 0], out[i, 1], out[i, 2] = t1
                    ok[i] = True
                    continue
                # Frames are carried as tuples: an array per vertex cost an allocation and its
                # reference counting in every helper it passed through.
                chord = norm3(tsub(row(P, p), Xh))
                L, status, g, _ = normal_curve(P, N, topo, handle, p, False, t1,
                                               t1, 1, max_steps, stretch * chord, cache)
                n = row(N, p)
                if status != STATUS_OK:
                    # Second chance: the normal curve of p towards the handle.  Rotations are
                    # orthogonal, so carrying p's own basis (c1, c2) to the handle and reading
                    # a1 in the carried pair gives a1' = (a1·c1') c1 + (a1·c2') c2.
                    c1 = unit_in_plane(n, t1)
                    if norm3(c1) == 0.0:
                        continue
                    c2 = tcross(n, c1)
                    L, status, e1, e2 = normal_curve(P, N, topo, p, handle,
                                                     False, c1, c2, 2, max_steps, stretch * chord, cache)
                    if status != STATUS_OK:
                        continue
                    g = tadd(tscale(dot3(t1, e1), c1), tscale(dot3(t1, e2), c2))
                f1 = unit_in_plane(n, g)
                out[i, 0], out[i, 1], out[i, 2] = f1
                ok[i] = norm3(f1) > 0.0
                lengths[i] = L
    return out, ok, lengths


@kernel(parallel=True)
def _fan_frames(P, N, topo, handle, a1, active, plan, curves, checks):
    """Each active vertex's frame from the two curves of the fan on either side of it:
    each curve's frame at the vertex's distance from the handle turned into the vertex's
    tangent plane, the two weighted by the vertex's angle between them.  ``ok`` is False
    where a curve does not get that far within its budget (``stretch`` times the
    distance), or either curve's point there is further than ``tol`` from the vertex or
    its normal's cosine to the vertex's below ``min_cos`` (the curves either side of it
    went different ways, round a fold or a fin, or pass over another sheet of the
    surface: an eyelid over the eyeball, the other side of an ear), or the two frames'
    cosine is below ``min_frame_cos`` (the fan does not resolve the frame's turning).
    ``plan``: a :class:`FanPlan`; ``curves``: a :class:`FanCurves`; ``checks``: a :class:`FanChecks`."""
    sector, alpha, chord = plan.sector, plan.alpha, plan.chord
    start, count, samples = curves
    A = active.size
    K = count.size
    out = np.zeros((A, 3))
    ok = np.zeros(A, np.bool_)
    t1 = (a1[0], a1[1], a1[2])
    for i in prange(A):
        p = active[i]
        if p == handle:
            out[i, 0], out[i, 1], out[i, 2] = t1
            ok[i] = True
            continue
        c = chord[i]
        k0 = sector[i]
        k1 = (k0 + 1) % K
        a = alpha[i]
        n = vnormal(P, N, topo, p)
        found0, X0, G0, L0, cos0 = fan_at(samples, start[k0], count[k0], c, n)
        found1, X1, G1, L1, cos1 = fan_at(samples, start[k1], count[k1], c, n)
        if not (found0 and found1):
            continue
        f1, passed = frame_between(checks, c, n, row(P, p), (X0, G0, L0, cos0), (X1, G1, L1, cos1), a)
        if not passed:
            continue
        out[i, 0], out[i, 1], out[i, 2] = f1
        ok[i] = norm3(f1) > 0.0
    return out, ok


def fan_frames(mesh, N, handle, a1, active, stretch=None, spacing=None, tolerance=None, min_cos=None,
               min_frame_cos=None):
    """The first frame vectors ``a1'`` of the fan transport, (A, 3), and where they hold (A,) bool.

    Options left at None take :mod:`~meshslide.core.fan`'s (:func:`~meshslide.core.fan.fan_options`)."""
    options = fan_options(stretch, spacing, tolerance, min_cos, min_frame_cos)
    with walked_fan(mesh, N, handle, a1, active, options, False) as (plan, curves, checks):
        return _fan_frames(mesh.vertices, N, mesh.topology.arrays, handle, a1, active, plan, curves, checks)


@kernel(nrt=False)
def _position(sorted_ids, v):
    """Where ``v`` stands in ``sorted_ids`` (bisection), or -1."""
    lo = 0
    hi = sorted_ids.size
    while lo < hi:
        mid = (lo + hi) // 2
        if sorted_ids[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo if lo < sorted_ids.size and sorted_ids[lo] == v else -1


@kernel
def settle_from_neighbours(P, N, topo, handle, a1, active, frames, ok):
    """Give a frame to every active vertex whose normal curve failed (see module notes).

    ``active`` is sorted, and a neighbour's place in it found by bisection (an index of
    every vertex of the mesh would be an O(V) fill a stroke for the few vertices settled).
    Vertices are taken
    in order of distance from the handle; each averages the frames of its settled
    neighbours (active ones, by an edge) carried by the minimal rotation between the
    two normals.  Unreached ones get the handle's frame projected into their plane.
    """
    (face_vertices, next_corner, prev_corner, vertex_offsets, vertex_corners) = (
        topo.face_vertices, topo.next_corner, topo.prev_corner, topo.vertex_offsets, topo.vertex_corners)
    A = active.size
    Xh = row(P, handle)
    dist = np.empty(A)
    for i in range(A):
        dist[i] = norm3(tsub(row(P, active[i]), Xh))
    order = np.argsort(dist)
    t1 = (a1[0], a1[1], a1[2])
    nh = row(N, handle)
    for r in range(A):
        i = order[r]
        if ok[i]:
            continue
        p = active[i]
        n = row(N, p)
        # Tuples, not arrays: an array per neighbour was most of this on the ICT brow.
        acc = (0.0, 0.0, 0.0)
        for k in range(vertex_offsets[p], vertex_offsets[p + 1]):
            h = vertex_corners[k]
            for q in (face_vertices[next_corner[h]], face_vertices[prev_corner[h]]):
                j = _position(active, q)
                if j >= 0 and ok[j]:
                    g, _ = turn(row(frames, j), t1, 1, row(N, q), n)
                    acc = tadd(acc, g)
        if norm3(acc) == 0.0:
            acc = t1
        f1 = unit_in_plane(n, acc)
        if norm3(f1) == 0.0:
            f1 = unit_in_plane(n, tadd(t1, tcross(nh, t1)))
        frames[i, 0], frames[i, 1], frames[i, 2] = f1
        ok[i] = True


@kernel
def _paper_frames(P, N, topo, handle, a1, a2, active, local):
    """§3.2 as written: breadth-first propagation with averaged projections (equation 4)."""
    (face_vertices, next_corner, prev_corner, vertex_offsets, vertex_corners) = (
        topo.face_vertices, topo.next_corner, topo.prev_corner, topo.vertex_offsets, topo.vertex_corners)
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
def with_a2(N, active, a1):
    """The carried bases (A, 2, 3): each ``a1'`` and ``a2' = n × a1'`` (one pass, where
    ``np.cross`` and ``np.stack`` make temporaries)."""
    A = active.size
    out = np.empty((A, 2, 3))
    for i in range(A):
        n = row(N, active[i])
        f = row(a1, i)
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2] = f
        out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = tcross(n, f)
    return out


MAX_CURVE_STEPS = 4096  # the crossings a normal curve from the handle may take
UPWIND_SEED_EDGES = 3.0  # the upwind front starts from the normal curves within this many handle edge lengths


def _local_ids(n_vertices, active):
    """(V,) the active index of each vertex, -1 elsewhere."""
    local = np.full(n_vertices, -1, np.int64)
    local[active] = np.arange(active.size)
    return local


def complete_frames(mesh, N, handle, a1, active, frames, ok, stretch):
    """The region bases (A, 2, 3) and which vertices were settled (A,) bool, from the first
    frame vectors ``frames`` (A, 3) a transport found where ``ok``: every other vertex of
    the handle's component walks its own normal curve (:func:`normal_curve_frames`), and
    those that still have none are settled from their neighbours
    (:func:`settle_from_neighbours`).  ``frames`` and ``ok`` are written in place."""
    t = mesh.topology
    # A normal curve never leaves the handle's component: vertices on others (an eyeball
    # inside the ball round a brow) are not walked to, and are settled as their failed
    # curves would have left them.
    component = t.vertex_component
    reached = component[active] == component[handle]
    ok &= reached
    walk = ~ok & reached
    if walk.any():
        frames[walk], ok[walk], _ = normal_curve_frames(
            mesh.vertices, N, t.arrays, handle, a1, active[walk], MAX_CURVE_STEPS, stretch, get_num_threads())
    settled = ~ok
    if settled.any():
        settle_from_neighbours(mesh.vertices, N, t.arrays, handle, a1, active, frames, ok)
    return with_a2(N, active, frames), settled


def paper_transport(mesh, N, handle, a1, a2, active, stretch):
    """§3.2 as written (``"paper"``): breadth-first averaged projections."""
    local = _local_ids(mesh.n_vertices, active)
    f1, f2 = _paper_frames(mesh.vertices, N, mesh.topology.arrays, handle, a1, a2, active, local)
    return np.stack([f1, f2], axis=1), np.zeros(active.size, bool)


def normal_curve_transport(mesh, N, handle, a1, a2, active, stretch):
    """Each vertex's own normal curve from the handle (``"normal-curve"``)."""
    return complete_frames(mesh, N, handle, a1, active, np.zeros((active.size, 3)), np.zeros(active.size, bool),
                           stretch)


def fan_transport(mesh, N, handle, a1, a2, active, stretch):
    """A fan of normal curves from the handle, read off at every vertex (``"fan"``); below
    FAN_MIN_ACTIVE active vertices each walks its own curve."""
    if active.size < FAN_MIN_ACTIVE:
        return normal_curve_transport(mesh, N, handle, a1, a2, active, stretch)
    frames, ok = fan_frames(mesh, N, handle, a1, active, stretch)
    return complete_frames(mesh, N, handle, a1, active, frames, ok, stretch)


def upwind_transport(mesh, N, handle, a1, a2, active, stretch):
    """A fast-marching front from the handle carrying the frame (``"upwind"``)."""
    t = mesh.topology
    P = mesh.vertices
    local = _local_ids(mesh.n_vertices, active)
    # Seeds within UPWIND_SEED_EDGES of the handle's own edges (their mean length), so
    # that no pass over the whole mesh is made.
    fan = t.vertex_corners[t.vertex_offsets[handle]:t.vertex_offsets[handle + 1]]
    e = np.linalg.norm(P[t.face_vertices[t.next_corner[fan]]] - P[handle], axis=1).mean()
    near = np.flatnonzero(np.linalg.norm(P[active] - P[handle], axis=1) < UPWIND_SEED_EDGES * e)
    f0, ok0, L0 = normal_curve_frames(P, N, t.arrays, handle, a1, active[near], MAX_CURVE_STEPS, stretch,
                                      get_num_threads())
    # The front starts from the handle and from the vertices near it whose frames and
    # distances the normal curve gives exactly (a point source is where marching is worst).
    seeds = np.concatenate((np.full(1, handle, np.int64), active[near[ok0]]))
    seed_dist = np.concatenate((np.zeros(1), L0[ok0]))
    seed_frames = np.concatenate((np.asarray(a1, np.float64).reshape(1, 3), f0[ok0]))
    _, _, ok, frames, _ = march(P, N, t.arrays, active, local, np.inf, seeds, seed_dist, seed_frames)
    settled = ~ok
    if settled.any():
        # Not reached over the region: the normal curve if it gets there, else the handle's frame.
        rest = active[settled]
        f2, ok2, _ = normal_curve_frames(P, N, t.arrays, handle, a1, rest, MAX_CURVE_STEPS, stretch,
                                         get_num_threads())
        frames[settled] = f2
        ok[settled] = ok2
        if not ok.all():
            settle_from_neighbours(P, N, t.arrays, handle, a1, active, frames, ok)
    return with_a2(N, active, frames), settled
