"""Geometric primitives the kernels share: small vector algebra, the minimal rotation
between two normals, intrinsic coordinates in a projected face, and one walk along a
normal curve (§3.1 of the paper).

Everything here is a numba kernel on scalars and small arrays, so that the chart
builder (``charts``), the region-basis transport (``transport``) and the displacement
(``displace``) compile it into their own loops.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..mesh.normals import face_normal_at, vertex_normal_at

# Statuses of a walk along a normal curve.
WALK_OK = 0
WALK_BOUNDARY = 1  # the curve reached an open boundary before its target
WALK_LOST = 2  # the curve did not reach its target within its step or length budget
WALK_DEGENERATE = 3  # no plane: the target lies along the normal, or a zero normal
# Slots of a thread's cache of vertex normals computed on the spot (vnormal_cached): a
# power of two; 512 take 16 KB a worker.
NORMALS_CACHE = 512


@kernel(nrt=False)
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross3(a, b):
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


@kernel(nrt=False)
def norm3(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@kernel
def min_rotate(v, n1, n2):
    """Rotate ``v`` by the smallest rotation that takes unit ``n1`` to unit ``n2``.

    ``R v = v + 2 (n1·v) n2 - ((n1+n2)·v) / (1 + n1·n2) (n1+n2)``: Rodrigues' formula
    written without the axis, so it is exact for parallel normals and needs no trig.
    Opposite normals have no smallest rotation; ``v`` is then returned unchanged.
    """
    c = dot3(n1, n2)
    if c <= -1.0 + 1e-12:
        return v.copy()
    s = n1 + n2
    return v + 2.0 * dot3(n1, v) * n2 - (dot3(s, v) / (1.0 + c)) * s


@kernel(nrt=False)
def tangent_basis_t(n, e):
    """An orthonormal basis ``(b1, b2)`` of the plane normal to ``n``: ``b1`` along ``e``
    projected (Gram-Schmidt, as the paper's note to equation 3 suggests), ``b2 = n × b1``
    (3-tuples in and out)."""
    d = n[0] * e[0] + n[1] * e[1] + n[2] * e[2]
    b1 = (e[0] - d * n[0], e[1] - d * n[1], e[2] - d * n[2])
    L = norm3(b1)
    if L < 1e-300:
        # e along n: take the axis least aligned with n.
        k = 0
        if abs(n[1]) < abs(n[k]):
            k = 1
        if abs(n[2]) < abs(n[k]):
            k = 2
        a = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
        d = n[0] * a[0] + n[1] * a[1] + n[2] * a[2]
        b1 = (a[0] - d * n[0], a[1] - d * n[1], a[2] - d * n[2])
        L = norm3(b1)
    b1 = (b1[0] / L, b1[1] / L, b1[2] / L)
    return b1, tcross(n, b1)


@kernel
def tangent_basis(n, e):
    """:func:`tangent_basis_t` on and into arrays."""
    b1, b2 = tangent_basis_t((n[0], n[1], n[2]), (e[0], e[1], e[2]))
    return np.array(b1), np.array(b2)


@kernel(nrt=False)
def face_has_vertex(face_offsets, face_vertices, f, v):
    for k in range(face_offsets[f], face_offsets[f + 1]):
        if face_vertices[k] == v:
            return True
    return False


# Tuple forms of the vector algebra for the walks: numba keeps 3-tuples in registers,
# where every small numpy array is a heap allocation (measured: the normal-curve walk
# ran about 10x slower with arrays).


@kernel(nrt=False)
def row(A, i):
    return (A[i, 0], A[i, 1], A[i, 2])


@kernel(nrt=False)
def vnormal(P, N, topo, v):
    """Vertex ``v``'s normal as a tuple: its row of ``N``, or, where the row is zero (a
    space fills the normals round its region only, :func:`meshslide.mesh.normals.local_normals`),
    computed on the spot from the positions, to the same bits."""
    x = N[v, 0]
    y = N[v, 1]
    z = N[v, 2]
    if x == 0.0 and y == 0.0 and z == 0.0:
        return vertex_normal_at(P, topo, v)
    return (x, y, z)


@kernel(nrt=False)
def vnormal_cached(P, N, topo, v, cache):
    """:func:`vnormal`, keeping the normals it computes in a small direct-mapped cache
    (a :class:`NormalsCache`: ``ids`` (C,), -1 where empty, C a power of two; ``normals``
    (C, 3)) that one thread owns; C = 0 keeps none.  Normal curves that stray beyond the filled normals
    (into an eye socket) pass the same few vertices again and again, and computing their
    normals each time was half their cost on the ICT brow."""
    C = cache.ids.size
    if C == 0 or not (N[v, 0] == 0.0 and N[v, 1] == 0.0 and N[v, 2] == 0.0):
        return vnormal(P, N, topo, v)
    slot = v & (C - 1)
    if cache.ids[slot] == v:
        return (cache.normals[slot, 0], cache.normals[slot, 1], cache.normals[slot, 2])
    n = vertex_normal_at(P, topo, v)
    cache.ids[slot] = v
    cache.normals[slot, 0] = n[0]
    cache.normals[slot, 1] = n[1]
    cache.normals[slot, 2] = n[2]
    return n


class NormalsCache(NamedTuple):
    """A thread's cache of vertex normals computed on the spot (:func:`vnormal_cached`)."""

    ids: np.ndarray  # (C,) int64: the vertex in each slot, -1 where empty
    normals: np.ndarray  # (C, 3) float64


@kernel
def normals_cache():
    """An empty cache for :func:`vnormal_cached`: ``(cache)``, one a
    worker of a walking kernel."""
    return NormalsCache(np.full(NORMALS_CACHE, -1, np.int64), np.empty((NORMALS_CACHE, 3)))


@kernel(nrt=False)
def fnormal(P, FN, face_offsets, face_vertices, f):
    """Face ``f``'s unit normal as a tuple: its row of ``FN``, or computed where that is zero."""
    x = FN[f, 0]
    y = FN[f, 1]
    z = FN[f, 2]
    if x == 0.0 and y == 0.0 and z == 0.0:
        return face_normal_at(P, face_offsets, face_vertices, f)
    return (x, y, z)


@kernel(nrt=False)
def tsub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel(nrt=False)
def tadd(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel(nrt=False)
def tscale(k, a):
    return (k * a[0], k * a[1], k * a[2])


@kernel(nrt=False)
def tcross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel(nrt=False)
def tlerp(a, b, t):
    return ((1.0 - t) * a[0] + t * b[0], (1.0 - t) * a[1] + t * b[1], (1.0 - t) * a[2] + t * b[2])


@kernel(nrt=False)
def tunit(a):
    L = norm3(a)
    if L > 0.0:
        return (a[0] / L, a[1] / L, a[2] / L)
    return a


@kernel(nrt=False)
def tarc_factor(n1, n2, m, d):
    """Arc length over chord length of the circle arc with chord ``d`` whose end normals,
    seen in the plane with unit normal ``m``, are ``n1`` and ``n2``: ``(φ/2) / sin(φ/2)``.

    On a circle the arc turns by φ between the end normals, and the chord makes the
    angle φ/2 with the tangent at each end.  All three estimates of φ agree on a smooth
    surface; at a crease they do not (a flat face meets a vertex whose normal averages
    two faces), and the smallest is taken, so a chord on a flat face is never
    lengthened.
    """
    # Each estimate is taken as s = sin(φ/2) (the min over s is the min over φ, φ ≤ π),
    # so one asin does for the three: the angle between a and b as half the chord of
    # their unit vectors, the chord's angle to each from d.  Written with atan2, two asin
    # and a sin this was a third of a ring chart's cost.
    k1 = dot3(n1, m)
    k2 = dot3(n2, m)
    a = (n1[0] - k1 * m[0], n1[1] - k1 * m[1], n1[2] - k1 * m[2])
    b = (n2[0] - k2 * m[0], n2[1] - k2 * m[1], n2[2] - k2 * m[2])
    la = norm3(a)
    lb = norm3(b)
    if la == 0.0 or lb == 0.0:
        return 1.0
    s = 0.5 * math.sqrt((a[0] / la - b[0] / lb) ** 2 + (a[1] / la - b[1] / lb) ** 2 + (a[2] / la - b[2] / lb) ** 2)
    L = norm3(d)
    if L > 0.0:
        s = min(s, abs(dot3(d, a)) / (L * la), abs(dot3(d, b)) / (L * lb))
    if s >= 1.0:
        return 0.5 * math.pi
    if s < 0.02:
        # asin(s)/s by its series; the next term, 35 s^8 / 1152, is below 1e-15 here.
        s2 = s * s
        return 1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0 + s2 * (5.0 / 112.0)))
    return math.asin(s) / s


@kernel(nrt=False)
def _turn1(v, n1, n2, s, c):
    a = 2.0 * (n1[0] * v[0] + n1[1] * v[1] + n1[2] * v[2])
    b = (s[0] * v[0] + s[1] * v[1] + s[2] * v[2]) / (1.0 + c)
    return (v[0] + a * n2[0] - b * s[0], v[1] + a * n2[1] - b * s[1], v[2] + a * n2[2] - b * s[2])


@kernel(nrt=False)
def _turn(f0, f1, k, n1, n2):
    """The first ``k`` (0, 1 or 2) of the vectors ``f0``, ``f1`` turned by the minimal
    rotation taking ``n1`` to ``n2`` (tuples; see :func:`min_rotate`)."""
    c = dot3(n1, n2)
    if k == 0 or c <= -1.0 + 1e-12:
        return f0, f1
    s = (n1[0] + n2[0], n1[1] + n2[1], n1[2] + n2[2])
    f0 = _turn1(f0, n1, n2, s, c)
    if k > 1:
        f1 = _turn1(f1, n1, n2, s, c)
    return f0, f1


@kernel(nrt=False)
def min_rotate_t(v, n1, n2):
    """:func:`min_rotate` on a tuple, to the same bits: :func:`_turn` of the one vector."""
    return _turn(v, v, 1, n1, n2)[0]


@kernel(nrt=False)
def normal_curve(P, N, topo, s, t, arc, f0, f1, nf, max_steps, max_length, cache):
    """Walk the normal curve from vertex ``s`` to vertex ``t`` (§3.1, Figure 3).

    The curve is the mesh cut by the plane through ``P[s]`` spanned by the normal
    ``N[s]`` and the direction ``P[t] - P[s]``, walked face to face from ``s`` in the
    direction of ``t`` until a face holding ``t`` is reached.  Segment lengths are
    summed; with ``arc`` each segment's chord is lengthened to the circle arc that
    its end normals (vertex normals interpolated along the crossed edges) bound, which
    makes the sum exact on spheres and cylinders up to the normals' own error.

    The first ``nf`` (0, 1 or 2) of the vectors ``f0``, ``f1`` (3-tuples) are carried
    along: at every crossing they are turned by the minimal rotation between consecutive
    normals, ending in ``t``'s tangent plane.  On a sphere those normals all lie in the
    cutting plane, so this is parallel transport along the great circle; on a
    developable surface it is exact.

    A vertex exactly on the plane counts as lying on its positive side (symbolic
    perturbation), so a curve through a vertex crosses one of its edges at an end.
    Where the plane leaves ``s`` forward into several faces (a fan that folds over in
    the tangent plane) every branch is walked and the shortest that arrives is kept.

    ``cache``: the calling thread's :class:`NormalsCache` of the normals computed
    on the spot (:func:`vnormal_cached`; empty arrays for none).

    Returns
    -------
    (length, status, f0, f1)
        ``status`` is one of ``WALK_OK``, ``WALK_BOUNDARY``, ``WALK_LOST``,
        ``WALK_DEGENERATE``; the length is then the part walked.  The carried vectors
        are those of the curve that arrived (unchanged if none did).
    """
    X0 = row(P, s)
    n0 = vnormal_cached(P, N, topo, s, cache)
    d = tsub(row(P, t), X0)
    m = tcross(n0, d)
    Lm = norm3(m)
    if Lm <= 1e-14 * norm3(d) or norm3(n0) == 0.0:
        return 0.0, WALK_DEGENERATE, f0, f1
    m = tscale(1.0 / Lm, m)
    w = tsub(d, tscale(dot3(d, n0), n0))
    # The target in a face around s: the curve is the straight cut from s to t.
    for k in range(topo.vertex_offsets[s], topo.vertex_offsets[s + 1]):
        f = topo.corner_face[topo.vertex_corners[k]]
        if face_has_vertex(topo.face_offsets, topo.face_vertices, f, t):
            L = norm3(d)
            Nt = vnormal_cached(P, N, topo, t, cache)
            if arc:
                L *= tarc_factor(n0, Nt, m, d)
            g0, g1 = _turn(f0, f1, nf, n0, Nt)
            return L, WALK_OK, g0, g1
    # Otherwise the plane leaves s forward (toward t) into one face of its fan, or into
    # several where the fan folds over in the tangent plane: walk each such branch and
    # keep the shortest that arrives.
    best_len = np.inf
    b0 = f0
    b1 = f1
    fail_len = 0.0
    fail_status = WALK_LOST
    for k in range(topo.vertex_offsets[s], topo.vertex_offsets[s + 1]):
        h = topo.vertex_corners[k]
        e = topo.next_corner[h]
        while topo.next_corner[e] != h:
            a = topo.face_vertices[e]
            b = topo.face_vertices[topo.next_corner[e]]
            Pa = row(P, a)
            Pb = row(P, b)
            sa = dot3(m, tsub(Pa, X0))
            sb = dot3(m, tsub(Pb, X0))
            if (sa >= 0.0) != (sb >= 0.0):
                tau = sa / (sa - sb)
                Y = tlerp(Pa, Pb, tau)
                if dot3(tsub(Y, X0), w) > 0.0:
                    L, status, g0, g1 = _walk_branch(P, N, topo, s, t, arc, (f0, f1, nf),
                                                     (max_steps, min(max_length, best_len)), (X0, n0, m, w),
                                                     (e, Y, tau), cache)
                    if status == WALK_OK and L < best_len:
                        best_len = L
                        b0 = g0
                        b1 = g1
                    elif status != WALK_OK and best_len == np.inf and fail_status == WALK_LOST:
                        fail_len = L
                        fail_status = status
            e = topo.next_corner[e]
    if best_len < np.inf:
        return best_len, WALK_OK, b0, b1
    return fail_len, fail_status, f0, f1


@kernel(nrt=False)
def cross_face(P, topo, tw, m, X0, X, u, s, t):
    """One pass round the face entered by halfedge ``tw`` of a normal curve (the plane
    through ``X0`` with unit normal ``m``) at ``X``, travelling along ``u``.

    Returns ``(has_s, has_t, exit, tau, Y)``: whether the face holds ``s``, whether it
    holds ``t`` (neither can be an end of the entry edge, which the last face held), and
    the exit — another edge the plane crosses, the nearest one ahead — with its
    crossing ``Y = lerp(a, b, tau)`` (``exit`` -1 if the plane leaves by no other edge).
    Each corner's side of the plane is computed once and handed on to the next edge
    (one pass instead of two scans and a loop that took every corner twice: a third off
    the walk).
    """
    has_s = False
    has_t = False
    best = -1
    best_ahead = np.inf
    best_tau = 0.0
    bestY = X
    e = topo.next_corner[tw]
    a = topo.face_vertices[e]
    Pa = row(P, a)
    sa = dot3(m, tsub(Pa, X0))
    while e != tw:
        en = topo.next_corner[e]
        b = topo.face_vertices[en]
        Pb = row(P, b)
        sb = dot3(m, tsub(Pb, X0))
        if en != tw:
            if b == s:
                has_s = True
            elif b == t:
                has_t = True
        if (sa >= 0.0) != (sb >= 0.0):
            tau = sa / (sa - sb)
            Y = tlerp(Pa, Pb, tau)
            ahead = dot3(tsub(Y, X), u)
            if best < 0 or (ahead > 0.0 and (best_ahead <= 0.0 or ahead < best_ahead)):
                best = e
                best_ahead = ahead
                best_tau = tau
                bestY = Y
        e = en
        Pa = Pb
        sa = sb
    return has_s, has_t, best, best_tau, bestY


@kernel(nrt=False)
def _faces_reach(P, topo, t):
    """The farthest any point of t's faces lies from t (a corner, faces being polygons)."""
    Pt = row(P, t)
    r2 = 0.0
    for k in range(topo.vertex_offsets[t], topo.vertex_offsets[t + 1]):
        f = topo.corner_face[topo.vertex_corners[k]]
        for c in range(topo.face_offsets[f], topo.face_offsets[f + 1]):
            dq = tsub(row(P, topo.face_vertices[c]), Pt)
            r2 = max(r2, dot3(dq, dq))
    return math.sqrt(r2)


@kernel(nrt=False)
def _walk_branch(P, N, topo, s, t, arc, carried, limits, plane, first, cache):
    """The rest of :func:`normal_curve` from its first crossing ``X`` of edge ``exit_h``
    (``first = (exit_h, X, tau_x)``), in the plane ``plane = (X0, n0, m, w)`` of the
    curve, carrying ``carried = (f0, f1, nf)``, within ``limits = (max_steps, max_length)``."""
    f0, f1, nf = carried
    max_steps, max_length = limits
    X0, n0, m, w = plane
    exit_h, X, tau_x = first
    na = vnormal_cached(P, N, topo, topo.face_vertices[exit_h], cache)
    nb = vnormal_cached(P, N, topo, topo.face_vertices[topo.next_corner[exit_h]], cache)
    nX = tunit(tlerp(na, nb, tau_x))
    seg = norm3(tsub(X, X0))
    if arc:
        seg *= tarc_factor(n0, nX, m, tsub(X, X0))
    length = seg
    f0, f1 = _turn(f0, f1, nf, n0, nX)
    u = tsub(X, X0)  # the direction of travel, kept from the last segment of non-zero length
    if norm3(u) == 0.0:
        u = w
    Pt = row(P, t)
    t_reach = -1.0  # how far t's faces reach from t: worked out when first needed
    for step in range(max_steps):
        tw = topo.twin[exit_h]
        if tw < 0:
            return length, WALK_BOUNDARY, f0, f1
        has_s, has_t, best, best_tau, bestY = cross_face(P, topo, tw, m, X0, X, u, s, t)
        if has_s:
            # The cut closed on itself round s (a strongly curved or coarse patch): t lies
            # on another branch of it.
            return length, WALK_LOST, f0, f1
        if has_t:
            Nt = vnormal_cached(P, N, topo, t, cache)
            seg = norm3(tsub(row(P, t), X))
            if arc:
                seg *= tarc_factor(nX, Nt, m, tsub(row(P, t), X))
            length += seg
            f0, f1 = _turn(f0, f1, nf, nX, Nt)
            return length, WALK_OK, f0, f1
        if best < 0:
            return length, WALK_LOST, f0, f1
        na = vnormal_cached(P, N, topo, topo.face_vertices[best], cache)
        nb = vnormal_cached(P, N, topo, topo.face_vertices[topo.next_corner[best]], cache)
        n_new = tunit(tlerp(na, nb, best_tau))
        step_v = tsub(bestY, X)
        seg = norm3(step_v)
        if seg > 0.0:
            u = step_v
        if arc:
            seg *= tarc_factor(nX, n_new, m, step_v)
        length += seg
        f0, f1 = _turn(f0, f1, nf, nX, n_new)
        X = bestY
        nX = n_new
        exit_h = best
        # Past the budget, or too far from t to enter one of its faces within it (every
        # segment is at least its chord): a curve that strays (into an eye socket, round
        # a limb) stops here instead of at the budget.  Only walks that could not arrive
        # are cut, so which arrive, and their lengths, are unchanged.
        if length > max_length:
            return length, WALK_LOST, f0, f1
        dt = tsub(Pt, X)
        gap = max_length - length
        if dot3(dt, dt) > gap * gap:
            # Within the budget's rest of t itself the walk goes on whatever t's faces
            # reach, so their reach is worked out only beyond it (for the short curves of
            # the charts, never: it was a sixth of such a curve's cost).
            if t_reach < 0.0:
                t_reach = _faces_reach(P, topo, t)
            reach = gap + t_reach
            if dot3(dt, dt) > reach * reach:
                return length, WALK_LOST, f0, f1
    return length, WALK_LOST, f0, f1


@kernel(nrt=False)
def characteristic(P, p, q1, q2, d1, d2):
    """Fast-marching update of ``p`` from the triangle (q1, q2, p) with known distances.

    Unfolds the triangle with q1 at the origin and q2 on the x axis, places the virtual
    source S at distances d1, d2 on the far side of q1q2, and returns ``(|p - S|, λ)``
    where the characteristic S -> p crosses q1q2 at ``(1-λ) q1 + λ q2``; ``(inf, 0)`` when
    it misses the edge (then the edge updates apply).
    """
    # Rows as tuples: ``P[q2] - P[q1]`` made two small arrays a call, most of the time
    # of the surface region's front.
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



# --------------------------------------------------------------------------- locate


@kernel(nrt=False)
def cross2(ax, ay, bx, by):
    return ax * by - ay * bx


@kernel(nrt=False)
def barycentric(px, py, ax, ay, bx, by, cx, cy):
    """(u, v) with p = (1-u-v) a + u b + v c; (nan, nan) for a degenerate triangle."""
    d = cross2(bx - ax, by - ay, cx - ax, cy - ay)
    if d == 0.0:
        return np.nan, np.nan
    u = cross2(px - ax, py - ay, cx - ax, cy - ay) / d
    v = cross2(bx - ax, by - ay, px - ax, py - ay) / d
    return u, v


@kernel(nrt=False)
def _u_of_v(v, hx, hy, ex, ey, fx, fy, gx, gy):
    denx = ex + gx * v
    deny = ey + gy * v
    if abs(denx) >= abs(deny):
        return (hx - fx * v) / denx if denx != 0.0 else np.nan
    return (hy - fy * v) / deny if deny != 0.0 else np.nan


@kernel(nrt=False)
def _outside(u, v):
    """How far (u, v) lies outside the unit square (0 inside; nan stays nan)."""
    return max(max(-u, u - 1.0), max(max(-v, v - 1.0), 0.0))


@kernel(nrt=False)
def inverse_bilinear(px, py, ax, ay, bx, by, cx, cy, dx, dy):
    """(u, v) with p = (1-u)(1-v) a + u(1-v) b + uv c + (1-u)v d.

    The closed form (a quadratic in v) picks the root nearest the unit square, then
    two Newton steps on the full bilinear map polish it; where the closed form is
    ill-conditioned (nearly degenerate or nearly parallelogram quads) Newton from the
    centre takes over.  Returns (nan, nan) where no solution exists.
    """
    ex = bx - ax
    ey = by - ay
    fx = dx - ax
    fy = dy - ay
    gx = ax - bx + cx - dx
    gy = ay - by + cy - dy
    hx = px - ax
    hy = py - ay
    k2 = cross2(gx, gy, fx, fy)
    k1 = cross2(ex, ey, fx, fy) + cross2(hx, hy, gx, gy)
    k0 = cross2(hx, hy, ex, ey)
    scale = abs(cross2(ex, ey, fx, fy)) + abs(cross2(gx, gy, fx, fy)) + 1e-300
    u = np.nan
    v = np.nan
    if abs(k2) <= 1e-10 * scale:
        if k1 != 0.0:
            v = -k0 / k1
            u = _u_of_v(v, hx, hy, ex, ey, fx, fy, gx, gy)
    else:
        disc = k1 * k1 - 4.0 * k0 * k2
        if disc >= 0.0:
            sq = math.sqrt(disc)
            # Numerically stable pair of roots; keep the one whose (u, v) is nearest the
            # unit square (in a concave or bow-tie chart quad the other root can be the
            # one inside).
            q = -0.5 * (k1 + math.copysign(sq, k1))
            v1 = q / k2
            v2 = k0 / q if q != 0.0 else v1
            u1 = _u_of_v(v1, hx, hy, ex, ey, fx, fy, gx, gy)
            u2 = _u_of_v(v2, hx, hy, ex, ey, fx, fy, gx, gy)
            o1 = _outside(u1, v1)
            o2 = _outside(u2, v2)
            if o1 <= o2 or not (o2 == o2):
                u = u1
                v = v1
            else:
                u = u2
                v = v2
    if not (u == u and v == v) or abs(u) > 1e6 or abs(v) > 1e6:
        u = 0.5
        v = 0.5
    # Newton on F(u, v) = a + e u + f v + g uv - p.
    for _ in range(8):
        rx = ex * u + fx * v + gx * u * v - hx
        ry = ey * u + fy * v + gy * u * v - hy
        j11 = ex + gx * v
        j12 = fx + gx * u
        j21 = ey + gy * v
        j22 = fy + gy * u
        det = j11 * j22 - j12 * j21
        if det == 0.0:
            break
        du = (j22 * rx - j12 * ry) / det
        dv = (-j21 * rx + j11 * ry) / det
        u -= du
        v -= dv
        if abs(du) + abs(dv) < 1e-15:
            break
    rx = ex * u + fx * v + gx * u * v - hx
    ry = ey * u + fy * v + gy * u * v - hy
    tol = 1e-9 * (abs(ex) + abs(ey) + abs(fx) + abs(fy) + abs(gx) + abs(gy) + 1e-300)
    if abs(rx) + abs(ry) > tol:
        return np.nan, np.nan
    return u, v
