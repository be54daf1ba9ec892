"""The fan of curves from the handle that the ``"fan"`` and ``"geodesic"`` transports read
their frames off (:mod:`.transport`, :mod:`.geodesic_fan`): its plan (the curves'
directions, and where each active vertex sits between them), its walk (each curve walked
once with the frame carried: normal sections, or geodesics of the vertex-normal field),
and the crossings it keeps, read back at a vertex's distance from the handle.
"""

from __future__ import annotations

import math
import threading
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np

from .._jit import get_num_threads, kernel, prange, slice_bounds, worker_slices
from ..mesh.normals import normals_cache, vnormal
from .geometry import dot3, norm3, row, tadd, tcross, tlerp, tscale, tsub, tunit, turn
from .normal_curve import cross_face, edge_normal


# A normal curve from the handle gives up when it is this many times longer than the
# chord to its vertex (a curve that long has gone round a fold; the vertex is settled
# from its neighbours instead).  4 and 2 gave the same curves on every mesh of the
# tests; 2 halves what a curve that does not arrive costs.
TRANSPORT_STRETCH = 2.0


# The fan (transport="fan", see plan_fan and _fan_frames).  Its curves are at most
# FAN_SPACING of the handle's edge lengths apart at the region's rim.  A vertex takes the
# fan's frame where the points of the two curves either side of it, at its distance from
# the handle, lie within FAN_TOLERANCE times that spacing of it, their normals within
# acos(FAN_NORMAL_COS) = 26 degrees of its own, and their frames, turned into its
# plane, within 5 degrees of each other (FAN_FRAME_COS: the fan resolves the turning of
# the frame there); elsewhere it walks its own curve.  A curve has room for FAN_ROOM
# crossings a handle's edge length of its reach (a quad mesh crossed along its
# diagonals makes 1.4).  How these were chosen: docs/algorithm.md, "Measurements behind
# the kernels".
FAN_SPACING = 1.0
FAN_TOLERANCE = 1.0
FAN_NORMAL_COS = 0.9
FAN_FRAME_COS = math.cos(math.radians(5.0))
FAN_ROOM = 4.0
FAN_OFFSET = 0.5 * (math.sqrt(5.0) - 1.0)  # see plan_fan


class FanPlan(NamedTuple):
    """The fan of curves that serves a region, and where each active vertex sits in it
    (what :func:`plan_fan` returns, see there)."""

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


@kernel(nrt=False)
def unit_in_plane(n, a):
    """``a`` projected into the plane of unit ``n`` and normalised (tuples; zero stays zero)."""
    d = dot3(a, n)
    a = (a[0] - d * n[0], a[1] - d * n[1], a[2] - d * n[2])
    L = norm3(a)
    if L == 0.0:
        return a
    return (a[0] / L, a[1] / L, a[2] / L)


@kernel(nrt=False)
def frame_between(checks, c, n, Xp, at0, at1, a):
    """A vertex's frame read off two curves of the fan at its distance ``c`` from the
    handle: ``at0``, ``at1`` are each curve's ``(point, frame, length, normal cosine)``
    there (:func:`fan_at`), ``a`` the vertex's place between them (0 on the first).
    Returns ``(frame, passed)``: the two frames weighted and turned into the plane of
    ``n``, and whether the fan describes the vertex (``checks``, a :class:`FanChecks`):
    neither curve longer than ``stretch`` times the distance, both points within ``tol``
    of the vertex ``Xp`` with normals within ``min_cos``, and the two frames within
    ``min_frame_cos`` of each other."""
    stretch, tol, min_cos, min_frame_cos = checks
    Y0, G0, L0, cos0 = at0
    Y1, G1, L1, cos1 = at1
    if max(L0, L1) > stretch * c or min(cos0, cos1) < min_cos:
        return G0, False
    if max(norm3(tsub(Y0, Xp)), norm3(tsub(Y1, Xp))) > tol:
        return G0, False
    if dot3(G0, G1) < min_frame_cos * norm3(G0) * norm3(G1):
        return G0, False
    return unit_in_plane(n, tlerp(G0, G1, a)), True


@kernel(nrt=False)
def handle_frame(P, N, topo, handle, a1):
    """The handle's point, normal and the orthonormal pair ``e1`` (``a1`` in its plane),
    ``e2 = n × e1`` from which the fan's directions are measured."""
    X0 = row(P, handle)
    n0 = vnormal(P, N, topo, handle)
    e1 = unit_in_plane(n0, (a1[0], a1[1], a1[2]))
    return X0, n0, e1, tcross(n0, e1)


@kernel(parallel=True)
def plan_fan(P, N, topo, handle, a1, active, spacing):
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
    X0, _, e1, e2 = handle_frame(P, N, topo, handle, a1)
    theta = np.empty(A)
    chord = np.empty(A)
    # The loops over the active vertices run in parallel (serial, the other thread would wait).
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
S_CHORD, S_REACHED, S_LENGTH, S_X, S_F, S_N = 0, 1, 2, 3, 6, 9


FAN_COLUMNS = 12


@kernel(nrt=False)
def keep_crossing(samples, r, c, reached, length, X, f, n):
    samples[r, S_CHORD] = c
    samples[r, S_REACHED] = reached
    samples[r, S_LENGTH] = length
    for j in range(3):
        samples[r, S_X + j] = X[j]
        samples[r, S_F + j] = f[j]
        samples[r, S_N + j] = n[j]


@kernel(nrt=False)
def crossing_vector(samples, r, col):
    return (samples[r, col], samples[r, col + 1], samples[r, col + 2])


@kernel(parallel=True)
def walk_fan(P, N, topo, handle, a1, angles, reach, stretch, offsets, samples, n_threads, geodesic):
    """The fan's curves from the handle, each walked once with the frame carried
    (:func:`fan_curve`): normal sections, or with ``geodesic`` geodesics of the
    vertex-normal field (see :mod:`.geodesic_fan`), in the same rows and columns.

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
    X0, n0, e1, e2 = handle_frame(P, N, topo, handle, a1)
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
                rows = (r, r + offsets[k + 1] - offsets[k])
                count[k] = fan_curve(P, N, topo, handle, (X0, n0, e1), w, reach[k], stretch, rows, samples, cache,
                                     geodesic)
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
def keep_next(samples, row_, X0, Y, f, nY, length, reached):
    """Keep a curve's crossing ``Y`` (frame ``f``, normal ``nY``, ``length`` walked) in row
    ``row_`` of ``samples``: ``(its distance from the handle, the largest so far)``."""
    c = norm3(tsub(Y, X0))
    reached = max(reached, c)
    keep_crossing(samples, row_, c, reached, length, Y, f, nY)
    return c, reached


@kernel(nrt=False)
def start_curve(P, topo, handle, origin, w, samples, r):
    """A fan's curve from the handle's ``origin = (X0, n0, e1)`` in the direction ``w``: its
    first row of ``samples`` (row ``r``, the handle itself) and its first crossing, the
    most nearly straight ahead (:func:`first_crossing`).  Returns ``(m, exit, tau, Y)``,
    ``m`` the unit normal of the curve's first plane."""
    X0, n0, e1 = origin
    m = tunit(tcross(n0, w))
    keep_crossing(samples, r, 0.0, 0.0, 0.0, X0, e1, n0)
    exit_h, tau, Y = first_crossing(P, topo, handle, X0, m, w)
    return m, exit_h, tau, Y


@kernel(nrt=False)
def fan_at(samples, start, n, c, nv):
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
        if samples[mid, S_REACHED] >= c:
            hi = mid
        else:
            lo = mid + 1
    z = (0.0, 0.0, 0.0)
    if lo == start + n:
        return False, z, z, 0.0, -1.0
    c0 = samples[lo - 1, S_CHORD]
    c1 = samples[lo, S_CHORD]
    t = (c - c0) / (c1 - c0) if c1 > c0 else 1.0
    Xt = tlerp(crossing_vector(samples, lo - 1, S_X), crossing_vector(samples, lo, S_X), t)
    Fa = crossing_vector(samples, lo - 1, S_F)
    Fb = crossing_vector(samples, lo, S_F)
    Fa, _ = turn(Fa, Fa, 1, crossing_vector(samples, lo - 1, S_N), nv)
    Fb, _ = turn(Fb, Fb, 1, crossing_vector(samples, lo, S_N), nv)
    Lt = (1.0 - t) * samples[lo - 1, S_LENGTH] + t * samples[lo, S_LENGTH]
    Nt = tunit(tlerp(crossing_vector(samples, lo - 1, S_N), crossing_vector(samples, lo, S_N), t))
    return True, Xt, tlerp(Fa, Fb, t), Lt, dot3(Nt, nv)


# Buffers for the fan's crossings, kept between strokes: a fresh one pays a page fault
# for every page it touches.  Only the pages written are resident; none over
# FAN_POOL_BYTES is kept.
_FAN_POOL: list = []
_FAN_POOL_LOCK = threading.Lock()
FAN_POOL_BYTES = 128 << 20
FAN_POOL_SIZE = 2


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


def fan_options(stretch=None, spacing=None, tolerance=None, min_cos=None, min_frame_cos=None):
    """A fan transport's options, those left at None taken from this module's
    ``TRANSPORT_STRETCH``, ``FAN_SPACING``, ``FAN_TOLERANCE``, ``FAN_NORMAL_COS`` and
    ``FAN_FRAME_COS`` as they are at the call: ``(stretch, spacing, tolerance, min_cos,
    min_frame_cos)``."""
    return (TRANSPORT_STRETCH if stretch is None else stretch, FAN_SPACING if spacing is None else spacing,
            FAN_TOLERANCE if tolerance is None else tolerance, FAN_NORMAL_COS if min_cos is None else min_cos,
            FAN_FRAME_COS if min_frame_cos is None else min_frame_cos)


@contextmanager
def walked_fan(mesh, N, handle, a1, active, options, geodesic, widen=0):
    """The fan that serves the active vertices, planned (:func:`plan_fan`) and walked
    (:func:`walk_fan`; ``geodesic``: its curves geodesics, else normal sections), with
    the checks a vertex's reading of it must pass: ``(plan, curves, checks)``, the curves'
    crossings in a pooled buffer (:func:`fan_buffer`) while the context lasts.

    ``options`` are :func:`fan_options`'s; ``widen`` > 0 lets each curve reach as far as
    those up to ``widen`` curves either side of it (a vertex read off a curve that is
    not its sector's)."""
    stretch, spacing, tolerance, min_cos, min_frame_cos = options
    t = mesh.topology
    P = mesh.vertices
    plan = FanPlan(*plan_fan(P, N, t.arrays, handle, a1, active, spacing))
    reach, e = plan.reach, plan.e
    K = reach.size
    if widen > 0 and K > 2:
        near = reach.copy()
        for s in range(1, min(widen, (K - 1) // 2) + 1):
            np.maximum(near, np.roll(reach, s), out=near)
            np.maximum(near, np.roll(reach, -s), out=near)
        reach = near
    # A curve out of room stops there; the vertices beyond walk their own curves.
    room = np.ceil(FAN_ROOM * reach / e).astype(np.int64) + 8 if e > 0.0 else np.full(K, 8, np.int64)
    offsets = np.zeros(K + 1, np.int64)
    np.cumsum(room, out=offsets[1:])
    with fan_buffer(int(offsets[-1])) as samples:
        start, count = walk_fan(P, N, t.arrays, handle, a1, plan.angles, reach, stretch, offsets, samples,
                                get_num_threads(), geodesic)
        yield plan, FanCurves(start, count, samples), FanChecks(stretch, tolerance * spacing * e, min_cos,
                                                                min_frame_cos)


@kernel(nrt=False)
def fan_curve(P, N, topo, handle, origin, w, reach, stretch, rows, samples, cache, geodesic):
    """One curve of :func:`walk_fan` from the handle's ``origin = (X0, n0, e1)`` (point,
    normal, first frame vector), in the direction ``w`` (unit, in the handle's tangent
    plane), kept in rows ``rows = (r, r_end)`` of ``samples``: how many rows it kept.

    A normal section cuts every face with the plane of ``n0`` and ``w`` through the
    handle, the frame turned at each crossing by the minimal rotation between the
    normals; with ``geodesic`` the direction of travel ``T`` is turned with the frame and
    the next face is cut by the plane through the crossing spanned by its normal and
    ``T`` (see :mod:`.geodesic_fan` for the walk)."""
    X0, n0, e1 = origin
    r, r_end = rows
    m, exit_h, tau, Y = start_curve(P, topo, handle, origin, w, samples, r)
    n = 1
    room = r_end - r
    if exit_h < 0 or reach == 0.0:
        return n
    f = e1
    T = w  # the geodesic's direction of travel
    u = w  # the normal section's last chord
    nX = n0
    Xc = X0
    length = 0.0
    reached = 0.0
    budget = stretch * reach
    while True:
        nY = edge_normal(P, N, topo, exit_h, tau, cache)
        step_v = tsub(Y, Xc)
        seg = norm3(step_v)
        if seg > 0.0:
            u = step_v
        length += seg
        # The frame, and the geodesic's direction of travel with it.
        f, T = turn(f, T, 2 if geodesic else 1, nX, nY)
        Xc = Y
        nX = nY
        c, reached = keep_next(samples, r + n, X0, Y, f, nY, length, reached)
        n += 1
        if c >= reach or length > budget or n == room:
            return n
        tw = topo.twin[exit_h]
        if tw < 0:
            return n
        if geodesic:
            # T stays in the tangent plane of nY to rounding; the cross product ignores
            # any part along nY.
            mc = tcross(nY, T)
            Lm = norm3(mc)
            if Lm == 0.0:
                return n
            has_s, _, best, tau, Y = cross_face(P, topo, tw, tscale(1.0 / Lm, mc), Xc, Xc, T, handle, -1)
        else:
            has_s, _, best, tau, Y = cross_face(P, topo, tw, m, X0, Xc, u, handle, -1)
        if has_s or best < 0:
            return n
        exit_h = best
