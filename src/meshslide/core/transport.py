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
    ``πR³·2/3`` (the 4.4k-vertex region of the 221k sphere: 2.2 ms against 11 ms); the
    frames are within 0.001° of the normal-curve ones on the reference surfaces and
    0.05° mean on the koala.  Where the two curves either side of a vertex do not both
    pass close to it with its normal (round a fold, a fin, over an eyelid) the vertex
    walks its own curve, and is settled as above where that fails too.  [The same as
    ``"normal-curve"``.]
``"upwind"``
    A fast-marching front over the active vertices from the handle, each vertex given
    the frame of the update that set its marched distance (see ``_upwind_frames``).
    Smooth by construction, but marched distances are first order, so it strays from
    parallel transport by up to a few tenths of a degree (``docs/algorithm.md``).
    [Parallel transport along the geodesics in the mean, at first order; not in the
    max, which wanders with the mesh (on the cube-sphere ellipsoid 0.09, 0.12, 0.08
    degrees at 24, 48, 96 quads a side).]
"""

from __future__ import annotations

import heapq
import math
import threading
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np

from .._jit import get_num_threads, kernel, prange, slice_bounds, worker_slices
from .geometry import (WALK_OK, _turn, characteristic, cross3, cross_face, dot3, min_rotate_t, norm3,
                       normals_cache, normal_curve, row, tadd, tcross, tlerp, tscale, tsub, tunit, vnormal,
                       vnormal_cached)

TRANSPORT_PAPER = 0
TRANSPORT_NORMAL_CURVE = 1
TRANSPORT_UPWIND = 2
TRANSPORT_FAN = 3
TRANSPORT_GEODESIC = 4  # the fan of geodesics: meshslide.core.geodesic_fan
DEFAULT_TRANSPORT = "geodesic"
TRANSPORTS = {"paper": TRANSPORT_PAPER, "normal-curve": TRANSPORT_NORMAL_CURVE, "upwind": TRANSPORT_UPWIND,
              "fan": TRANSPORT_FAN, "geodesic": TRANSPORT_GEODESIC}
# A normal curve from the handle gives up when it is this many times longer than the
# chord to its vertex (a curve that long has gone round a fold; the vertex is settled
# from its neighbours instead).  4 and 2 gave the same curves on every mesh of the
# tests; 2 halves what a curve that does not arrive costs.
TRANSPORT_STRETCH = 2.0
# The fan (transport="fan", see _fan_plan and _fan_frames).  Its curves are at most
# FAN_SPACING of the handle's edge lengths apart at the region's rim.  A vertex takes the
# fan's frame where the points of the two curves either side of it, at its distance from
# the handle, lie within FAN_TOLERANCE times that spacing of it, their normals within
# acos(FAN_NORMAL_COS) = 26 degrees of its own, and their frames, turned into its
# plane, within 5 degrees of each other (FAN_FRAME_COS: the fan resolves the turning of
# the frame there); elsewhere it walks its own curve.  On the test meshes (24 regions of
# 8 edge lengths, tests/data) 30 % of the vertices whose curves arrive walk them so, and
# for 99 % of the others the fan's frame is within 2.6 degrees of their own curve's
# (Spot's coarse control mesh: 14); without the frames' test 21 % walked and the quad
# Spot's 99th percentile was 3.7, with 1.5 edge lengths and 60 degrees 13 % and 19
# (curves that had passed round its ear).  On the benchmark's meshes few walk: none of
# the 221k sphere's 4.4k, 26 of the koala's 1000, 190 of Blub's 2000.  Below
# FAN_MIN_ACTIVE active vertices a curve a vertex costs no more.  A curve has room for
# FAN_ROOM crossings a handle's edge length of its reach (a quad mesh crossed along its
# diagonals makes 1.4; with 3, 27 of the koala's 1000 vertices lay beyond their curves'
# room).
FAN_SPACING = 1.0
FAN_TOLERANCE = 1.0
FAN_NORMAL_COS = 0.9
FAN_FRAME_COS = math.cos(math.radians(5.0))
FAN_MIN_ACTIVE = 64
FAN_ROOM = 4.0
FAN_OFFSET = 0.5 * (math.sqrt(5.0) - 1.0)  # see _fan_plan


class FanPlan(NamedTuple):
    """The fan of curves that serves a region, and where each active vertex sits in it
    (what :func:`_fan_plan` returns, see there)."""

    angles: np.ndarray  # (K,) float64
    sector: np.ndarray  # (A,) int64
    alpha: np.ndarray  # (A,) float64
    chord: np.ndarray  # (A,) float64
    reach: np.ndarray  # (K,) float64
    e: float


class FanCurves(NamedTuple):
    """The fan's walked curves: curve ``k`` kept ``count[k]`` rows of ``samples`` from ``start[k]``."""

    start: np.ndarray  # (K,) int64
    count: np.ndarray  # (K,) int64
    samples: np.ndarray  # (rows, FAN_COLUMNS) float64


class FanChecks(NamedTuple):
    """When a vertex may take the fan's frame (see :func:`_fan_frames`)."""

    stretch: float
    tol: float
    min_cos: float
    min_frame_cos: float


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
def _normal_curve_frames(P, N, topo, handle, a1, active, max_steps, stretch, n_threads):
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
                if status != WALK_OK:
                    # Second chance: the normal curve of p towards the handle.  Rotations are
                    # orthogonal, so carrying p's own basis (c1, c2) to the handle and reading
                    # a1 in the carried pair gives a1' = (a1·c1') c1 + (a1·c2') c2.
                    c1 = _unit_in_plane(n, t1)
                    if norm3(c1) == 0.0:
                        continue
                    c2 = tcross(n, c1)
                    L, status, e1, e2 = normal_curve(P, N, topo, p, handle,
                                                     False, c1, c2, 2, max_steps, stretch * chord, cache)
                    if status != WALK_OK:
                        continue
                    g = tadd(tscale(dot3(t1, e1), c1), tscale(dot3(t1, e2), c2))
                f1 = _unit_in_plane(n, g)
                out[i, 0], out[i, 1], out[i, 2] = f1
                ok[i] = norm3(f1) > 0.0
                lengths[i] = L
    return out, ok, lengths


@kernel(nrt=False)
def _handle_frame(P, N, topo, handle, a1):
    """The handle's point, normal and the orthonormal pair ``e1`` (``a1`` in its plane),
    ``e2 = n × e1`` from which the fan's directions are measured."""
    X0 = row(P, handle)
    n0 = vnormal(P, N, topo, handle)
    e1 = _unit_in_plane(n0, (a1[0], a1[1], a1[2]))
    return X0, n0, e1, tcross(n0, e1)


@kernel(parallel=True)
def _fan_plan(P, N, topo, handle, a1, active, spacing):
    """The fan of normal curves that serves the active vertices, and where each sits in it.

    The directions of the corners of the handle's faces cut the circle round the handle
    into gaps; each gap gets curves evenly spaced in it, the fewest, by powers of two,
    that put them no more than ``spacing`` of the handle's edge lengths apart at the
    farthest active vertex, the first FAN_OFFSET of a spacing in (so that no curve runs
    along a mirror line of a regular mesh, through its vertices, where rounding would
    pick the faces it crosses).  So the fan is the mesh's own, not that of the basis
    ``a1`` (which follows the vertex numbering): renumbering or rotating the mesh gives
    the same curves; and a region that grows or shrinks keeps them until its radius doubles or
    halves (what a vertex gets never depends on where the region's rim runs).

    Returns ``(angles, sector, alpha, chord, reach, e)``: the curves' directions as
    angles round the handle's normal from ``a1``; vertex ``i`` lies between curves
    ``sector[i]`` and ``sector[i] + 1`` (cyclically), the fraction ``alpha[i]`` of the
    way, at distance ``chord[i]`` from the handle; curve ``k`` must reach the distance
    ``reach[k]``; ``e`` is the mean length of the handle's edges.
    """
    (face_offsets, face_vertices, corner_face, next_corner, vertex_offsets, vertex_corners) = (
        topo.face_offsets, topo.face_vertices, topo.corner_face,
        topo.next_corner, topo.vertex_offsets, topo.vertex_corners)
    A = active.size
    two_pi = 2.0 * math.pi
    X0, _, e1, e2 = _handle_frame(P, N, topo, handle, a1)
    theta = np.empty(A)
    chord = np.empty(A)
    # The loops over the active vertices run in parallel (serial, this was 6 ms of the
    # 77k-vertex stroke, with the other thread waiting).
    for i in prange(A):
        d = tsub(row(P, active[i]), X0)
        theta[i] = math.atan2(dot3(d, e2), dot3(d, e1)) % two_pi
        chord[i] = norm3(d)
    r_max = 0.0
    for i in range(A):
        r_max = max(r_max, chord[i])
    # The handle's corners: their directions, and its edges' mean length.
    n_ring = 0
    for k in range(vertex_offsets[handle], vertex_offsets[handle + 1]):
        f = corner_face[vertex_corners[k]]
        n_ring += face_offsets[f + 1] - face_offsets[f] - 1
    ring = np.empty(n_ring)
    n_ring = 0
    e = 0.0
    for k in range(vertex_offsets[handle], vertex_offsets[handle + 1]):
        h = vertex_corners[k]
        e += norm3(tsub(row(P, face_vertices[next_corner[h]]), X0))
        c = next_corner[h]
        while c != h:
            d = tsub(row(P, face_vertices[c]), X0)
            ring[n_ring] = math.atan2(dot3(d, e2), dot3(d, e1)) % two_pi
            n_ring += 1
            c = next_corner[c]
    e /= max(vertex_offsets[handle + 1] - vertex_offsets[handle], 1)
    ring = np.sort(ring)
    keep = np.ones(ring.size, np.bool_)
    keep[1:] = ring[1:] != ring[:-1]  # a corner shared by two faces, seen from both
    anchors = ring[keep]
    G = anchors.size
    width = np.empty(G)
    for g in range(G):
        width[g] = (anchors[(g + 1) % G] - anchors[g]) % two_pi if G > 1 else two_pi
    parts = np.ones(G, np.int64)
    base = np.zeros(G + 1, np.int64)
    for g in range(G):
        x = width[g] * r_max / (spacing * e) if e > 0.0 else 1.0
        while parts[g] < x:
            parts[g] *= 2
        base[g + 1] = base[g] + parts[g]
    K = base[G]
    angles = np.empty(K)
    for g in range(G):
        for j in range(parts[g]):
            angles[base[g] + j] = (anchors[g] + (j + FAN_OFFSET) * width[g] / parts[g]) % two_pi
    sector = np.empty(A, np.int64)
    alpha = np.zeros(A)
    for i in prange(A):
        g = np.searchsorted(anchors, theta[i], side="right") - 1
        if g < 0:
            g = G - 1
        x = 0.0
        if width[g] > 0.0:
            x = ((theta[i] - anchors[g]) % two_pi) / width[g] * parts[g] - FAN_OFFSET
        k0 = (base[g] + int(math.floor(x))) % K
        k1 = (k0 + 1) % K
        span = (angles[k1] - angles[k0]) % two_pi if K > 1 else two_pi
        sector[i] = k0
        alpha[i] = min(((theta[i] - angles[k0]) % two_pi) / span, 1.0) if span > 0.0 else 0.0
    reach = np.zeros(K)
    for i in range(A):
        lo = sector[i]
        hi = (lo + 1) % K
        reach[lo] = max(reach[lo], chord[i])
        reach[hi] = max(reach[hi], chord[i])
    return angles, sector, alpha, chord, reach, e


# Columns of a crossing kept by the fan (one row of ``samples``): distance from the
# handle, the largest distance so far on its curve, length walked, point, frame, normal.
_S_CHORD, _S_REACHED, _S_LENGTH, _S_X, _S_F, _S_N = 0, 1, 2, 3, 6, 9
FAN_COLUMNS = 12


@kernel(nrt=False)
def _keep(samples, r, c, reached, length, X, f, n):
    samples[r, _S_CHORD] = c
    samples[r, _S_REACHED] = reached
    samples[r, _S_LENGTH] = length
    for j in range(3):
        samples[r, _S_X + j] = X[j]
        samples[r, _S_F + j] = f[j]
        samples[r, _S_N + j] = n[j]


@kernel(nrt=False)
def _sample(samples, r, col):
    return (samples[r, col], samples[r, col + 1], samples[r, col + 2])


@kernel(parallel=True)
def _fan_walk(P, N, topo, handle, a1, angles, reach, stretch, offsets, samples, n_threads):
    """The fan's normal curves from the handle, each walked once with the frame carried.

    Curve ``k`` is the normal curve in the half-plane of the handle's normal and the
    direction at the angle ``angles[k]`` from ``a1``, walked as
    :func:`~meshslide.core.geometry.normal_curve` walks one (the same crossings, the same
    turns of the frame) but towards no vertex: until it is ``reach[k]`` from the handle,
    ``stretch`` times that long, at a boundary, back at the handle, or out of room
    (``offsets[k + 1] - offsets[k]`` rows).  Its crossings, the handle first, go to ``count[k]`` rows of
    ``samples`` (columns ``_S_*``) from ``start[k]``; returns ``(start, count)``.

    The curves of a slice are kept one after another from the slice's first row
    (``offsets``, the cumulative rooms), so the rows written are contiguous, which a
    fresh buffer pays for in pages touched; where each curve starts depends on the
    slicing, what it keeps does not.
    """
    K = reach.size
    count = np.zeros(K, np.int64)
    start = np.zeros(K, np.int64)
    X0, n0, e1, e2 = _handle_frame(P, N, topo, handle, a1)
    # One worker a thread (_jit.worker_slices), with its own normals cache, taking slices
    # of consecutive curves.
    n_workers, n_slices = worker_slices(K, n_threads)
    for worker in prange(n_workers):
        cache = normals_cache()
        for sl in range(worker, n_slices, n_workers):
            k0, k1 = slice_bounds(sl, K, n_slices)
            r = offsets[k0]
            for k in range(k0, k1):
                w = tadd(tscale(math.cos(angles[k]), e1), tscale(math.sin(angles[k]), e2))
                start[k] = r
                count[k] = _fan_curve(P, N, topo, handle, (X0, n0, e1), w, reach[k], stretch,
                                      (r, r + offsets[k + 1] - offsets[k]), samples, cache)
                r += count[k]
    return start, count


@kernel(nrt=False)
def first_crossing(P, topo, handle, X0, m, w):
    """Where a fan's curve in the direction ``w`` leaves the handle: the edge opposite the
    handle that the half-plane of the handle's normal and ``w`` (the plane of normal
    ``m``) cuts, the most nearly straight ahead where the fan folds over in the tangent
    plane.  Returns ``(corner, tau, point)``: the crossed edge's corner (-1 for none), its
    parameter along the edge and the crossing point."""
    exit_h = -1
    tau = 0.0
    Y = X0
    best_cos = -np.inf
    for kk in range(topo.vertex_offsets[handle], topo.vertex_offsets[handle + 1]):
        h = topo.vertex_corners[kk]
        e = topo.next_corner[h]
        while topo.next_corner[e] != h:
            Pa = row(P, topo.face_vertices[e])
            Pb = row(P, topo.face_vertices[topo.next_corner[e]])
            sa = dot3(m, tsub(Pa, X0))
            sb = dot3(m, tsub(Pb, X0))
            if (sa >= 0.0) != (sb >= 0.0):
                t = sa / (sa - sb)
                Z = tlerp(Pa, Pb, t)
                dz = tsub(Z, X0)
                lz = norm3(dz)
                c = dot3(dz, w) / lz if lz > 0.0 else -np.inf
                if c > 0.0 and c > best_cos:
                    best_cos = c
                    exit_h = e
                    tau = t
                    Y = Z
            e = topo.next_corner[e]
    return exit_h, tau, Y


@kernel(nrt=False)
def _fan_curve(P, N, topo, handle, origin, w, reach, stretch, rows, samples, cache):
    """One curve of :func:`_fan_walk` from the handle's ``origin = (X0, n0, e1)`` (point,
    normal, first frame vector), in the direction ``w``, kept in rows ``rows = (r, r_end)``
    of ``samples``: how many rows it kept."""
    X0, n0, e1 = origin
    r, r_end = rows
    m = tunit(tcross(n0, w))
    _keep(samples, r, 0.0, 0.0, 0.0, X0, e1, n0)
    n = 1
    room = r_end - r
    # The first crossing (the most nearly straight ahead).
    exit_h, tau, Y = first_crossing(P, topo, handle, X0, m, w)
    if exit_h < 0 or reach == 0.0:
        return n
    f = e1
    nX = n0
    Xc = X0
    length = 0.0
    reached = 0.0
    u = w
    budget = stretch * reach
    while True:
        na = vnormal_cached(P, N, topo, topo.face_vertices[exit_h], cache)
        nb = vnormal_cached(P, N, topo, topo.face_vertices[topo.next_corner[exit_h]], cache)
        nY = tunit(tlerp(na, nb, tau))
        step_v = tsub(Y, Xc)
        seg = norm3(step_v)
        if seg > 0.0:
            u = step_v
        length += seg
        f, _ = _turn(f, f, 1, nX, nY)
        Xc = Y
        nX = nY
        c = norm3(tsub(Y, X0))
        reached = max(reached, c)
        _keep(samples, r + n, c, reached, length, Y, f, nY)
        n += 1
        if c >= reach or length > budget or n == room:
            return n
        tw = topo.twin[exit_h]
        if tw < 0:
            return n
        has_s, _, best, tau, Y = cross_face(P, topo, tw, m, X0, Xc, u, handle, -1)
        if has_s or best < 0:
            return n
        exit_h = best


@kernel(nrt=False)
def _fan_at(samples, start, n, c, nv):
    """The fan's curve kept in rows ``start`` to ``start + n`` of ``samples`` at distance
    ``c`` from the handle: ``(found, point, frame, length, cos)``, between its first two
    crossings that bracket ``c``, the frame turned into the tangent plane of normal
    ``nv``, ``cos`` the cosine between ``nv`` and the curve's normal there.

    The first crossing at least ``c`` away is the first whose largest distance so far is,
    found by bisection on that column (it never decreases).  The two crossings' frames are
    each turned into the plane of ``nv`` before they are weighted: weighted sums of
    vectors in one plane are rotations and scalings there, so the result turns with the
    handle's basis whatever basis the vertex numbering gives it.
    """
    lo = start + 1
    hi = start + n
    while lo < hi:
        mid = (lo + hi) // 2
        if samples[mid, _S_REACHED] >= c:
            hi = mid
        else:
            lo = mid + 1
    z = (0.0, 0.0, 0.0)
    if lo == start + n:
        return False, z, z, 0.0, -1.0
    c0 = samples[lo - 1, _S_CHORD]
    c1 = samples[lo, _S_CHORD]
    t = (c - c0) / (c1 - c0) if c1 > c0 else 1.0
    Xt = tlerp(_sample(samples, lo - 1, _S_X), _sample(samples, lo, _S_X), t)
    Fa = _sample(samples, lo - 1, _S_F)
    Fb = _sample(samples, lo, _S_F)
    Fa, _ = _turn(Fa, Fa, 1, _sample(samples, lo - 1, _S_N), nv)
    Fb, _ = _turn(Fb, Fb, 1, _sample(samples, lo, _S_N), nv)
    Lt = (1.0 - t) * samples[lo - 1, _S_LENGTH] + t * samples[lo, _S_LENGTH]
    Nt = tunit(tlerp(_sample(samples, lo - 1, _S_N), _sample(samples, lo, _S_N), t))
    return True, Xt, tlerp(Fa, Fb, t), Lt, dot3(Nt, nv)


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
    stretch, tol, min_cos, min_frame_cos = checks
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
        found0, X0, G0, L0, cos0 = _fan_at(samples, start[k0], count[k0], c, n)
        found1, X1, G1, L1, cos1 = _fan_at(samples, start[k1], count[k1], c, n)
        if not (found0 and found1) or max(L0, L1) > stretch * c or min(cos0, cos1) < min_cos:
            continue
        Xp = row(P, p)
        if max(norm3(tsub(X0, Xp)), norm3(tsub(X1, Xp))) > tol:
            continue
        if dot3(G0, G1) < min_frame_cos * norm3(G0) * norm3(G1):
            continue
        f1 = _unit_in_plane(n, tlerp(G0, G1, a))
        out[i, 0], out[i, 1], out[i, 2] = f1
        ok[i] = norm3(f1) > 0.0
    return out, ok


# Buffers for the fan's crossings, kept between strokes: a fresh one pays for every page
# it touches (~1 ms for the 4.4k-vertex region of the 221k sphere, and for the 77k one
# 27 ms of a 47 ms walk on one thread, 45 of 66 on two, the page faults taking turns).
# Only the pages written are resident; none over FAN_POOL_BYTES is kept.
_FAN_POOL: list = []
_FAN_POOL_LOCK = threading.Lock()
FAN_POOL_BYTES = 128 << 20
FAN_POOL_SIZE = 2


def fan_frames(mesh, N, handle, a1, active, stretch=None, spacing=None, tolerance=None, min_cos=None,
               min_frame_cos=None):
    """The first frame vectors ``a1'`` of the fan transport, (A, 3), and where they hold (A,) bool.

    Options left at None take the module's ``TRANSPORT_STRETCH``, ``FAN_SPACING``,
    ``FAN_TOLERANCE``, ``FAN_NORMAL_COS`` and ``FAN_FRAME_COS`` as they are at the call."""
    stretch = TRANSPORT_STRETCH if stretch is None else stretch
    spacing = FAN_SPACING if spacing is None else spacing
    tolerance = FAN_TOLERANCE if tolerance is None else tolerance
    min_cos = FAN_NORMAL_COS if min_cos is None else min_cos
    min_frame_cos = FAN_FRAME_COS if min_frame_cos is None else min_frame_cos
    t = mesh.topology
    P = mesh.vertices
    plan = FanPlan(*_fan_plan(P, N, t.arrays, handle, a1, active, spacing))
    reach, e = plan.reach, plan.e
    # A curve out of room stops there; the vertices beyond walk their own curves.
    room = np.ceil(FAN_ROOM * reach / e).astype(np.int64) + 8 if e > 0.0 else np.full(reach.size, 8, np.int64)
    offsets = np.zeros(reach.size + 1, np.int64)
    np.cumsum(room, out=offsets[1:])
    with fan_buffer(int(offsets[-1])) as samples:
        start, count = _fan_walk(P, N, t.arrays, handle, a1, plan.angles, reach, stretch, offsets, samples,
                                 get_num_threads())
        return _fan_frames(P, N, t.arrays, handle, a1, active, plan, FanCurves(start, count, samples),
                           FanChecks(stretch, tolerance * spacing * e, min_cos, min_frame_cos))


@contextmanager
def fan_buffer(rows):
    """A ``(rows, FAN_COLUMNS)`` array for a fan's crossings, from the pool and back to it."""
    with _FAN_POOL_LOCK:
        buf = _FAN_POOL.pop() if _FAN_POOL else np.empty(0)
    if buf.size < rows * FAN_COLUMNS:
        buf = np.empty(max(rows * FAN_COLUMNS, buf.size * 3 // 2))
    try:
        yield buf[:rows * FAN_COLUMNS].reshape(rows, FAN_COLUMNS)
    finally:
        if buf.nbytes <= FAN_POOL_BYTES:
            with _FAN_POOL_LOCK:
                if len(_FAN_POOL) < FAN_POOL_SIZE:
                    _FAN_POOL.append(buf)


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
def _settle_upwind(P, N, topo, handle, a1, active, frames, ok):
    """Give a frame to every active vertex whose normal curve failed (see module notes).

    ``active`` is sorted, and a neighbour's place in it found by bisection (an index of
    every vertex of the mesh was an O(V) fill a stroke: 0.2 ms on 221k vertices for the
    few vertices settled).  Vertices are taken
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
                    g, _ = _turn(row(frames, j), t1, 1, row(N, q), n)
                    acc = tadd(acc, g)
        if norm3(acc) == 0.0:
            acc = t1
        f1 = _unit_in_plane(n, acc)
        if norm3(f1) == 0.0:
            f1 = _unit_in_plane(n, tadd(t1, tcross(nh, t1)))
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
def _upwind_frames(P, N, topo, handle, a1, active, local, seed, seed_frames, seed_dist):
    """Fast marching over the active vertices from the handle, carrying the frame along the
    characteristics (the discrete geodesics from the handle).

    Each vertex is settled in order of its marched distance; its frame comes from the
    update that gave it that distance: across a triangle (two settled corners) it is the
    two frames met at the crossing point of the characteristic, weighted (1-λ, λ), then
    carried to the vertex; along an edge it is the neighbour's frame carried across.
    Carrying is the minimal rotation between the normals.  Vertices the front does not
    reach inside the region are left unsettled (``ok`` False).
    """
    (face_offsets, face_vertices, corner_face, vertex_offsets, vertex_corners) = (
        topo.face_offsets, topo.face_vertices, topo.corner_face, topo.vertex_offsets, topo.vertex_corners)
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
    # Rows are read as tuples and frames carried as tuples (min_rotate_t): the same
    # arithmetic on small arrays made about ten of them a neighbour updated, and took a
    # 1k-vertex stroke on the koala from 2.8 ms with the fan to 18.6 ms.
    while len(heap) > 0:
        dcur, i = heapq.heappop(heap)
        if done[i] or dcur > dist[i]:
            continue
        done[i] = True
        frames[i, 0], frames[i, 1], frames[i, 2] = tentative[i, 0], tentative[i, 1], tentative[i, 2]
        v = active[i]
        nv = row(N, v)
        fi = row(frames, i)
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
                npp = row(N, p)
                best = dist[ip]
                best_f = row(tentative, ip)
                improved = False
                # Along the edge (only for neighbours joined to v by an edge).
                if jj == 1 or jj == n - 1:
                    d = dist[i] + norm3(tsub(row(P, p), row(P, v)))
                    if d < best:
                        best = d
                        best_f = min_rotate_t(fi, nv, npp)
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
                        nu = row(N, u)
                        nc = tadd(tscale(1.0 - lam, nv), tscale(lam, nu))
                        L = norm3(nc)
                        if L == 0.0:
                            continue
                        nc = (nc[0] / L, nc[1] / L, nc[2] / L)
                        fc = tadd(tscale(1.0 - lam, min_rotate_t(fi, nv, nc)),
                                  tscale(lam, min_rotate_t(row(frames, iu), nu, nc)))
                        best = d
                        best_f = min_rotate_t(fc, nc, npp)
                        improved = True
                if improved:
                    g = _unit_in_plane(npp, best_f)
                    if norm3(g) == 0.0:
                        continue
                    dist[ip] = best
                    tentative[ip, 0], tentative[ip, 1], tentative[ip, 2] = g
                    heapq.heappush(heap, (best, ip))
    return frames, done, dist


@kernel
def _with_a2(N, active, a1):
    """The carried bases (A, 2, 3): each ``a1'`` and ``a2' = n × a1'`` (np.cross and
    np.stack were 60 us of a 512-vertex stroke)."""
    A = active.size
    out = np.empty((A, 2, 3))
    for i in range(A):
        n = row(N, active[i])
        f = row(a1, i)
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2] = f
        out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = tcross(n, f)
    return out


def carry_region_basis(mesh, N, handle, a1, a2, active, mode, *, max_steps=4096, stretch=None, seed_edges=3.0):
    """The region basis ``{a1', a2'}`` at every active vertex ``active`` (sorted, as every
    region is), as (A, 2, 3) float64, and which vertices were settled (A,) bool."""
    stretch = TRANSPORT_STRETCH if stretch is None else stretch
    t = mesh.topology
    V = mesh.n_vertices

    def local_ids():  # (V,) active index of each vertex, -1 elsewhere: made only where needed
        local = np.full(V, -1, np.int64)
        local[active] = np.arange(active.size)
        return local

    if mode == TRANSPORT_PAPER:
        local = local_ids()
        f1, f2 = _paper_frames(mesh.vertices, N, t.arrays, handle, a1, a2, active, local)
        return np.stack([f1, f2], axis=1), np.zeros(active.size, bool)
    if mode == TRANSPORT_UPWIND:
        local = local_ids()
        P = mesh.vertices
        # Seeds within ``seed_edges`` of the handle's own edges (their mean length): the
        # mesh's mean edge length, the scale before, was a pass over every edge on every
        # stroke (14 of a 1k-vertex koala stroke's 18 ms).
        fan = t.vertex_corners[t.vertex_offsets[handle]:t.vertex_offsets[handle + 1]]
        e = np.linalg.norm(P[t.face_vertices[t.next_corner[fan]]] - P[handle], axis=1).mean()
        near = np.flatnonzero(np.linalg.norm(P[active] - P[handle], axis=1) < seed_edges * e)
        f0, ok0, L0 = _normal_curve_frames(P, N, t.arrays,
                                           handle, a1, active[near], max_steps, stretch, get_num_threads())
        seed = near[ok0]
        frames, ok, _ = _upwind_frames(P, N, t.arrays, handle, a1, active, local, seed, f0[ok0], L0[ok0])
        settled = ~ok
        if settled.any():
            # Not reached over the region: the normal curve if it gets there, else the handle's frame.
            rest = active[settled]
            f2, ok2, _ = _normal_curve_frames(mesh.vertices, N, t.arrays,
                                           handle, a1, rest, max_steps, stretch, get_num_threads())
            frames[settled] = f2
            ok[settled] = ok2
            if not ok.all():
                _settle_upwind(mesh.vertices, N, t.arrays, handle, a1, active, frames, ok)
        return _with_a2(N, active, frames), settled
    # A normal curve never leaves the handle's component: vertices on others (an eyeball
    # inside the ball round a brow) are not walked to, and are settled as their failed
    # curves would have left them (on the ICT brow: 188 of 512, walking 1 ms a frame).
    component = t.vertex_component
    reached = component[active] == component[handle]
    if mode == TRANSPORT_GEODESIC:
        from .geodesic_fan import geodesic_frames  # it builds on the fan's parts here

        frames, ok = geodesic_frames(mesh, N, handle, a1, active, stretch)
        ok &= reached
        walk = ~ok & reached
    elif mode == TRANSPORT_FAN and active.size >= FAN_MIN_ACTIVE:
        frames, ok = fan_frames(mesh, N, handle, a1, active, stretch)
        ok &= reached
        walk = ~ok & reached
    else:
        frames, ok = np.zeros((active.size, 3)), np.zeros(active.size, bool)
        walk = reached
    if walk.any():
        frames[walk], ok[walk], _ = _normal_curve_frames(
            mesh.vertices, N, t.arrays, handle, a1, active[walk], max_steps, stretch, get_num_threads())
    settled = ~ok
    if settled.any():
        _settle_upwind(mesh.vertices, N, t.arrays, handle, a1, active, frames, ok)
    return _with_a2(N, active, frames), settled
