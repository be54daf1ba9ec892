"""Local parameterization (§3.1): one chart per active vertex, in its tangent plane.

A chart maps a mesh vertex ``Q`` near the active vertex ``P`` to ``u_PQ`` in ``P``'s
tangent plane Ψ_p (equations 1-3): a direction times the length of the normal curve
from ``P`` to ``Q`` (the mesh cut by the plane spanned by ``n_P`` and ``PQ``,
:func:`meshslide.core.geometry.normal_curve`).  Every chart starts with the 1-ring —
all corners of the faces around ``P`` — and grows on demand, one face at a time, while
a displaced point is being located (:mod:`meshslide.core.displace`).  Charts are
independent of each other, so they are built in parallel.

Two variants, chosen by ``chart=``:

``"paper"``
    As §3.1: the direction of ``u_PQ`` is ``PQ`` projected into Ψ_p, its length the
    sum of the normal curve's chords.
``"geodesic"`` (the default)
    The same normal curve, with two corrections that make the chart the exponential
    map to third order: each chord is lengthened to the arc its end normals bound
    (chord/arc = sin(φ/2)/(φ/2), about φ²/24 too short: 0.04 % at 64 faces around a
    circle), and the direction is corrected for the curvature the projection ignores,
    ``log_P(Q) ≈ Π(PQ) - (h/3) Π(n_Q - n_P)`` with ``h = PQ·n_P`` (from the geodesic's
    Taylor expansion ``γ = P + s v + ½ s² II(v,v) n - ⅙ s³ II(v,v) S v + …``).  On a
    cylinder the projected direction of a diagonal neighbour is off by
    ``sin 2ψ · α²/12`` (α the angle around the axis): 0.08 % for 64 faces around.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel, prange
from .geometry import dot3, norm3, row, tangent_basis_t, tcross, tscale, tsub
from ..mesh.normals import NormalsCache, vnormal
from .normal_curve import STATUS_OK, normal_curve, tarc_factor

CHART_PAPER = 0
CHART_GEODESIC = 1
CHARTS = {"paper": CHART_PAPER, "geodesic": CHART_GEODESIC}

# A normal curve gives up after this many faces, or this many times the chord.
MAX_CURVE_STEPS = 256
MAX_CURVE_STRETCH = 4.0
# A vertex is on a crease when one of its faces' normals is more than 40 degrees from its
# vertex normal (a cube edge: 45; a cube corner: 55); a walk crosses a crease where two
# adjacent faces' normals differ by more than 50 degrees.
SHARP_COS = 0.766044443118978  # cos 40 degrees
CREASE_COS = 0.6427876096865394  # cos 50 degrees


class ChartStore(NamedTuple):
    """The 1-ring charts of a space's active vertices, one bundle for the kernels that read
    them (:func:`ring_layout` made the first four, :func:`build_ring_charts` the rest);
    every array read-only, so that a kernel taking it compiles once."""

    chart_offsets: np.ndarray  # (A + 1,) int64: active vertex i's chart is rows chart_offsets[i]:[i + 1]
    chart_vertex: np.ndarray  # (K,) int64: the vertex of each row
    chart_uv: np.ndarray  # (K, 2) float64: where it sits in its chart
    ring_offsets: np.ndarray  # (A + 1,) int64
    ring_slots: np.ndarray  # (R,) int64: the chart row of every corner of every face round vertex i
    basis: np.ndarray  # (A, 2, 3) float64: each chart's tangent basis {b1, b2}


class GrownCharts(NamedTuple):
    """What the charts grew beyond the 1-ring (normal curves walked by a drag), kept for the
    next drag: row ``i`` holds ``count[i]`` vertices of active vertex ``i``'s chart."""

    vertex: np.ndarray  # (A, G) int64
    uv: np.ndarray  # (A, G, 2) float64
    ok: np.ndarray  # (A, G) bool: whether the vertex's normal curve arrived
    count: np.ndarray  # (A,) int64


def grown_charts(n_active: int, capacity: int) -> GrownCharts:
    """An empty :class:`GrownCharts` for ``n_active`` charts of up to ``capacity`` vertices
    each (only the first ``count[i]`` entries of row i are read, so the rest is left unwritten)."""
    return GrownCharts(np.empty((n_active, capacity), np.int64), np.empty((n_active, capacity, 2)),
                       np.empty((n_active, capacity), np.bool_), np.zeros(n_active, np.int64))


@kernel(nrt=False)
def is_sharp(N, face_normals, topo, p):
    """Whether vertex ``p`` sits on a crease (see ``SHARP_COS``)."""
    for k in range(topo.vertex_offsets[p], topo.vertex_offsets[p + 1]):
        n = face_normals[topo.corner_face[topo.vertex_corners[k]]]
        if n[0] * N[p, 0] + n[1] * N[p, 1] + n[2] * N[p, 2] < SHARP_COS:
            return True
    return False


@kernel(nrt=False)
def _polar_ring(P, topo, p, chart_vertex, chart_uv, chart_ok, s, s_end):
    """The 1-ring of a crease vertex unfolded by its corner angles, into its chart's slots
    ``s`` to ``s_end`` (the layout's, :func:`ring_layout`).

    Where the surface folds sharply the tangent plane is a poor picture of the ring (a
    cube edge vertex's faces are foreshortened by cos 45°), so the ring is laid out
    intrinsically instead: each face keeps its own angles and edge lengths, the faces
    follow each other round the fan, and an interior vertex's angles are scaled to sum
    to 2π (exact on a developable crease, whose angles already do; the discrete
    exponential map of Schmidt et al. at a cone point).  Angle 0 is the first fan edge,
    the direction the tangent basis ``b1`` takes.
    """
    k0 = topo.vertex_offsets[p]
    k1 = topo.vertex_offsets[p + 1]
    total = 0.0
    for k in range(k0, k1):
        h = topo.vertex_corners[k]
        f = topo.corner_face[h]
        st = topo.face_offsets[f]
        n = topo.face_offsets[f + 1] - st
        a = topo.face_vertices[st + (h - st + 1) % n]
        b = topo.face_vertices[st + (h - st + n - 1) % n]
        ea = tsub(row(P, a), row(P, p))
        eb = tsub(row(P, b), row(P, p))
        total += np.arctan2(norm3(tcross(ea, eb)), dot3(ea, eb))
    scale = 1.0
    if topo.twin[topo.vertex_corners[k0]] >= 0 and total > 0.0:
        scale = 2.0 * np.pi / total
    chart_uv[s, 0] = 0.0
    chart_uv[s, 1] = 0.0
    chart_ok[s] = True
    for j in range(s + 1, s_end):
        chart_ok[j] = False  # not placed yet: a corner shared by two faces takes its first place
    phi = 0.0
    for k in range(k0, k1):
        h = topo.vertex_corners[k]
        f = topo.corner_face[h]
        st = topo.face_offsets[f]
        n = topo.face_offsets[f + 1] - st
        a = topo.face_vertices[st + (h - st + 1) % n]
        ea = tsub(row(P, a), row(P, p))
        theta = 0.0
        for jj in range(1, n):
            q = topo.face_vertices[st + (h - st + jj) % n]
            eq = tsub(row(P, q), row(P, p))
            alpha = np.arctan2(norm3(tcross(ea, eq)), dot3(ea, eq))
            if jj == n - 1:
                theta = alpha
            j = s + 1
            while j < s_end and chart_vertex[j] != q:
                j += 1
            if j == s_end or chart_ok[j]:
                continue
            L = norm3(eq)
            ang = phi + alpha * scale
            chart_uv[j, 0] = L * np.cos(ang)
            chart_uv[j, 1] = L * np.sin(ang)
            chart_ok[j] = True
        phi += theta * scale


@kernel(nrt=False)
def chart_direction(n, Nq, d, mode):
    """The direction of ``u_PQ`` in the tangent plane of normal ``n`` for the chord ``d`` to
    a vertex of normal ``Nq``: ``d`` projected, and in the geodesic mode corrected to third
    order, ``Π(d) - (h/3) Π(Nq - n)`` with ``h = d·n`` (see the module's notes)."""
    h = dot3(d, n)
    dirv = tsub(d, tscale(h, n))
    if mode == CHART_GEODESIC:
        dn = tsub(Nq, n)
        dn = tsub(dn, tscale(dot3(dn, n), n))
        dirv = tsub(dirv, tscale(h / 3.0, dn))
    return dirv


@kernel(nrt=False)
def chart_point(P, N, topo, p, q, b1, b2, mode, in_ring, cache):
    """Chart coordinates ``(x, y, ok)`` of vertex ``q`` in the chart of vertex ``p``.

    ``ok`` is False where the normal curve did not reach ``q`` (an open boundary or a
    fold in between); the chord, arc-corrected in the geodesic mode, stands in for its
    length then (:func:`place_point`).  ``in_ring`` says that ``q`` is a corner of a face
    round ``p``: the normal curve is then the chord itself, and the walk that would find
    that out is skipped.  ``cache``: the calling thread's
    :class:`~meshslide.mesh.normals.NormalsCache` (see ``normal_curve``).
    """
    if q == p:
        return 0.0, 0.0, True
    n = vnormal(P, N, topo, p)
    if in_ring:
        x, y, placed, plane = place_point(P, N, topo, row(P, p), n, q, b1, b2, mode)
        return x, y, plane and placed
    d = tsub(row(P, q), row(P, p))
    L, status, _, _ = normal_curve(P, N, topo, p, q, mode == CHART_GEODESIC, d, d, 0, MAX_CURVE_STEPS,
                                   MAX_CURVE_STRETCH * norm3(d), cache)
    if status != STATUS_OK:
        x, y, _, _ = place_point(P, N, topo, row(P, p), n, q, b1, b2, mode)
        return x, y, False
    return chart_coords(chart_direction(n, vnormal(P, N, topo, q), d, mode), L, b1, b2)


@kernel(nrt=False)
def chart_coords(dirv, L, b1, b2):
    """``(x, y, placed)``: the chart point at length ``L`` in the tangent direction ``dirv``
    (basis ``b1, b2``); ``(0, 0, False)`` for a zero direction."""
    Ld = norm3(dirv)
    if Ld == 0.0:
        return 0.0, 0.0, False
    return L * dot3(dirv, b1) / Ld, L * dot3(dirv, b2) / Ld, True


@kernel(nrt=False)
def place_point(P, N, topo, X, n, q, b1, b2, mode):
    """Vertex ``q`` placed in the chart of the point ``X`` with unit normal ``n`` (3-tuples)
    as a 1-ring vertex is placed: the chord, lengthened to the arc its end normals bound
    in the geodesic mode, in the direction of :func:`chart_direction`.  Returns ``(x, y,
    placed, plane)``: ``placed`` False for a zero direction, ``plane`` False where the
    plane of ``n`` and the chord is degenerate (as :func:`normal_curve` fails there)."""
    x, y, placed, plane = chord_chart(X, n, row(P, q), vnormal(P, N, topo, q), (b1, b2), mode)
    return x, y, placed, plane


@kernel(nrt=False)
def chord_chart(X, n, Y, nY, basis, mode):
    """The point ``Y`` of unit normal ``nY`` placed in the chart of the point ``X`` of unit
    normal ``n`` (3-tuples; ``basis = (b1, b2)``) by its chord: lengthened to the arc the
    two normals bound in the geodesic mode, in the direction of :func:`chart_direction`.
    Neither point need be a vertex.  Returns ``(x, y, placed, plane)`` as
    :func:`place_point`."""
    d = (Y[0] - X[0], Y[1] - X[1], Y[2] - X[2])
    L = norm3(d)
    m = tcross(n, d)
    Lm = norm3(m)
    plane = not (Lm <= 1e-14 * L or norm3(n) == 0.0)
    if mode == CHART_GEODESIC and Lm > 0.0:
        L *= tarc_factor(n, nY, tscale(1.0 / Lm, m), d)
    x, y, placed = chart_coords(chart_direction(n, nY, d, mode), L, basis[0], basis[1])
    return x, y, placed, plane


@kernel  # serial: once a region, 0.53 ms for 4.4k vertices (0.41 on two threads); compiles 3x faster
def ring_layout(topo, active):
    """Which vertices the 1-ring chart of each active vertex holds, and where: what the
    charts' shape is, from the connectivity alone (so a space can keep it for the next
    stroke or frame on the same region, :func:`meshslide.core.space._ring_layout`).

    Returns
    -------
    chart_offsets : (A + 1,) int64
    chart_vertex : (K,) int64
        The chart of active vertex ``i`` holds the vertices ``chart_vertex[k]`` for ``k``
        in ``chart_offsets[i]:chart_offsets[i+1]``: the distinct corners of the faces
        around it, itself first, then in fan order and each face's corner order.
    ring_offsets : (A + 1,) int64
    ring_slots : (R,) int64
        For active vertex ``i``, the chart slot of every corner of every face round it, in
        fan order and each face's corner order.
    """
    (face_offsets, face_vertices, corner_face, vertex_offsets, vertex_corners) = (
        topo.face_offsets, topo.face_vertices, topo.corner_face, topo.vertex_offsets, topo.vertex_corners)
    A = active.size
    counts = np.empty(A, np.int64)
    for i in prange(A):
        p = active[i]
        c = 1
        for k in range(vertex_offsets[p], vertex_offsets[p + 1]):
            f = corner_face[vertex_corners[k]]
            c += face_offsets[f + 1] - face_offsets[f] - 1
        counts[i] = c
    offsets = np.zeros(A + 1, np.int64)
    ring_offsets = np.zeros(A + 1, np.int64)
    for i in range(A):
        offsets[i + 1] = offsets[i] + counts[i]
        ring_offsets[i + 1] = ring_offsets[i] + counts[i] - 1 + (vertex_offsets[active[i] + 1]
                                                                - vertex_offsets[active[i]])
    chart_vertex = np.empty(offsets[A], np.int64)  # each chart's first ``used`` slots are all that are read
    ring_slots = np.empty(ring_offsets[A], np.int64)
    n_used = np.zeros(A, np.int64)
    for i in prange(A):
        p = active[i]
        s = offsets[i]
        chart_vertex[s] = p
        used = 1
        r = ring_offsets[i]
        for k in range(vertex_offsets[p], vertex_offsets[p + 1]):
            f = corner_face[vertex_corners[k]]
            for c in range(face_offsets[f], face_offsets[f + 1]):
                q = face_vertices[c]
                j = s
                while j < s + used and chart_vertex[j] != q:
                    j += 1
                if j == s + used:
                    chart_vertex[j] = q
                    used += 1
                ring_slots[r] = j - s  # the place in the chart; made absolute below
                r += 1
        n_used[i] = used
    # Compact: vertices shared by several faces of the ring were counted more than once.
    new_offsets = np.zeros(A + 1, np.int64)
    for i in range(A):
        new_offsets[i + 1] = new_offsets[i] + n_used[i]
    cv = np.empty(new_offsets[A], np.int64)
    for i in prange(A):
        for j in range(n_used[i]):
            cv[new_offsets[i] + j] = chart_vertex[offsets[i] + j]
        for r in range(ring_offsets[i], ring_offsets[i + 1]):
            ring_slots[r] += new_offsets[i]
    return new_offsets, cv, ring_offsets, ring_slots


@kernel(parallel=True)
def build_ring_charts(P, N, face_normals, topo, active, mode, chart_offsets, chart_vertex):
    """The 1-ring charts of the active vertices, in the layout :func:`ring_layout` made.

    Returns
    -------
    basis : (A, 2, 3) float64
        Each active vertex's tangent basis ``{b1, b2}`` (equation 3): ``b1`` is its
        first fan edge projected into the tangent plane, ``b2 = n × b1``.
    chart_uv : (K, 2) float64
        Vertex ``chart_vertex[k]`` sits at ``chart_uv[k]`` in its chart.
    chart_ok : (K,) bool
        False where the normal curve failed and the chord stood in.
    """
    (face_vertices, next_corner, vertex_offsets, vertex_corners) = (
        topo.face_vertices, topo.next_corner, topo.vertex_offsets, topo.vertex_corners)
    A = active.size
    K = chart_vertex.size
    chart_uv = np.zeros((K, 2))
    chart_ok = np.ones(K, np.bool_)
    basis = np.zeros((A, 2, 3))
    no_cache = NormalsCache(np.empty(0, np.int64), np.empty((0, 3)))  # ring points walk no curve: no normals cache
    for i in prange(A):
        p = active[i]
        s = chart_offsets[i]
        h0 = vertex_corners[vertex_offsets[p]]
        # Tuples, not arrays: an array here was an allocation per vertex.
        b1, b2 = tangent_basis_t(row(N, p), tsub(row(P, face_vertices[next_corner[h0]]), row(P, p)))
        basis[i, 0, 0], basis[i, 0, 1], basis[i, 0, 2] = b1
        basis[i, 1, 0], basis[i, 1, 1], basis[i, 1, 2] = b2
        if is_sharp(N, face_normals, topo, p):
            _polar_ring(P, topo, p, chart_vertex, chart_uv, chart_ok, s, chart_offsets[i + 1])
            continue
        for j in range(s + 1, chart_offsets[i + 1]):
            x, y, ok = chart_point(P, N, topo, p, chart_vertex[j], b1, b2, mode, True, no_cache)
            chart_uv[j, 0] = x
            chart_uv[j, 1] = y
            chart_ok[j] = ok
    return basis, chart_uv, chart_ok


@kernel  # serial: a 4.4k-vertex gather, 2.8-3.0 ms on one or two threads; compiles 5x faster
def toward(P, N, topo, active, basis, target, mode):
    """For each active vertex, the unit direction to vertex ``target`` in its chart (A, 2),
    the chart distance to it (A,), and that direction in 3D (A, 3) — zero for the target
    itself.  What gather and spread slide along."""
    A = active.size
    u2 = np.zeros((A, 2))
    dist = np.zeros(A)
    u3 = np.zeros((A, 3))
    no_cache = NormalsCache(np.empty(0, np.int64), np.empty((0, 3)))
    for i in prange(A):
        p = active[i]
        if p == target:
            continue
        x, y, ok = chart_point(P, N, topo, p, target, basis[i, 0], basis[i, 1], mode, False, no_cache)
        L = np.sqrt(x * x + y * y)
        if L == 0.0:
            continue
        u2[i, 0] = x / L
        u2[i, 1] = y / L
        dist[i] = L
        for k in range(3):
            u3[i, k] = (x * basis[i, 0, k] + y * basis[i, 1, k]) / L
    return u2, dist, u3


@kernel
def in_chart(frame_sets, basis):
    """Vectors ``frame_sets`` (H, A, 2, 3) in the chart coordinates of the active vertex
    they belong to, (H, A, 2, 2): their dot products with its basis ``(A, 2, 3)`` (a loop:
    three-term sums are below what ``np.einsum`` costs to set up)."""
    H, A = frame_sets.shape[0], frame_sets.shape[1]
    out = np.empty((H, A, 2, 2))
    for h in range(H):
        for i in range(A):
            for k in range(2):
                for j in range(2):
                    out[h, i, k, j] = (frame_sets[h, i, k, 0] * basis[i, j, 0] + frame_sets[h, i, k, 1] * basis[i, j, 1]
                                       + frame_sets[h, i, k, 2] * basis[i, j, 2])
    return out
