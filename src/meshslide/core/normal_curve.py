"""The normal curve (§3.1, Figure 3): the mesh cut by the plane through a vertex spanned
by its normal and the direction to another vertex, walked face to face.

Its length is the chart distance of :mod:`~meshslide.core.charts`; the frames it
carries, turned at every crossed edge by the minimal rotation between consecutive
normals, are the ``"normal-curve"`` transport of :mod:`~meshslide.core.transport`.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from ..mesh.normals import vnormal_cached
from .geometry import dot3, norm3, row, tcross, tlerp, tscale, tsub, tunit, turn
from .status import STATUS_BOUNDARY, STATUS_DEGENERATE, STATUS_OK, STATUS_STALLED


@kernel(nrt=False)
def face_has_vertex(face_offsets, face_vertices, f, v):
    for k in range(face_offsets[f], face_offsets[f + 1]):
        if face_vertices[k] == v:
            return True
    return False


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
    # their unit vectors, the chord's angle to each from d: atan2, two asin and a sin
    # would be a large part of a ring chart's cost (docs/algorithm.md, measurements behind the kernels).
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
        ``status`` is one of ``STATUS_OK``, ``STATUS_BOUNDARY``, ``STATUS_STALLED``,
        ``STATUS_DEGENERATE``; the length is then the part walked.  The carried vectors
        are those of the curve that arrived (unchanged if none did).
    """
    X0 = row(P, s)
    n0 = vnormal_cached(P, N, topo, s, cache)
    d = tsub(row(P, t), X0)
    m = tcross(n0, d)
    Lm = norm3(m)
    if Lm <= 1e-14 * norm3(d) or norm3(n0) == 0.0:
        return 0.0, STATUS_DEGENERATE, f0, f1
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
            g0, g1 = turn(f0, f1, nf, n0, Nt)
            return L, STATUS_OK, g0, g1
    # Otherwise the plane leaves s forward (toward t) into one face of its fan, or into
    # several where the fan folds over in the tangent plane: walk each such branch and
    # keep the shortest that arrives.
    best_len = np.inf
    b0 = f0
    b1 = f1
    fail_len = 0.0
    fail_status = STATUS_STALLED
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
                    if status == STATUS_OK and L < best_len:
                        best_len = L
                        b0 = g0
                        b1 = g1
                    elif status != STATUS_OK and best_len == np.inf and fail_status == STATUS_STALLED:
                        fail_len = L
                        fail_status = status
            e = topo.next_corner[e]
    if best_len < np.inf:
        return best_len, STATUS_OK, b0, b1
    return fail_len, fail_status, f0, f1


@kernel(nrt=False)
def cross_face(P, topo, tw, m, X0, X, u, s, t):
    """One pass round the face entered by halfedge ``tw`` of a normal curve (the plane
    through ``X0`` with unit normal ``m``) at ``X``, travelling along ``u``.

    Returns ``(has_s, has_t, exit, tau, Y)``: whether the face holds ``s``, whether it
    holds ``t`` (neither can be an end of the entry edge, which the last face held), and
    the exit — another edge the plane crosses, the nearest one ahead — with its
    crossing ``Y = lerp(a, b, tau)`` (``exit`` -1 if the plane leaves by no other edge).
    Each corner's side of the plane is computed once and handed on to the next edge (one
    pass round the face, not two scans).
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
    nX = edge_normal(P, N, topo, exit_h, tau_x, cache)
    seg = norm3(tsub(X, X0))
    if arc:
        seg *= tarc_factor(n0, nX, m, tsub(X, X0))
    length = seg
    f0, f1 = turn(f0, f1, nf, n0, nX)
    u = tsub(X, X0)  # the direction of travel, kept from the last segment of non-zero length
    if norm3(u) == 0.0:
        u = w
    Pt = row(P, t)
    t_reach = -1.0  # how far t's faces reach from t: worked out when first needed
    for step in range(max_steps):
        tw = topo.twin[exit_h]
        if tw < 0:
            return length, STATUS_BOUNDARY, f0, f1
        has_s, has_t, best, best_tau, bestY = cross_face(P, topo, tw, m, X0, X, u, s, t)
        if has_s:
            # The cut closed on itself round s (a strongly curved or coarse patch): t lies
            # on another branch of it.
            return length, STATUS_STALLED, f0, f1
        if has_t:
            Nt = vnormal_cached(P, N, topo, t, cache)
            seg = norm3(tsub(row(P, t), X))
            if arc:
                seg *= tarc_factor(nX, Nt, m, tsub(row(P, t), X))
            length += seg
            f0, f1 = turn(f0, f1, nf, nX, Nt)
            return length, STATUS_OK, f0, f1
        if best < 0:
            return length, STATUS_STALLED, f0, f1
        n_new = edge_normal(P, N, topo, best, best_tau, cache)
        step_v = tsub(bestY, X)
        seg = norm3(step_v)
        if seg > 0.0:
            u = step_v
        if arc:
            seg *= tarc_factor(nX, n_new, m, step_v)
        length += seg
        f0, f1 = turn(f0, f1, nf, nX, n_new)
        X = bestY
        nX = n_new
        exit_h = best
        # Past the budget, or too far from t to enter one of its faces within it (every
        # segment is at least its chord): a curve that strays (into an eye socket, round
        # a limb) stops here instead of at the budget.  Only walks that could not arrive
        # are cut, so which arrive, and their lengths, are unchanged.
        if length > max_length:
            return length, STATUS_STALLED, f0, f1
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
                return length, STATUS_STALLED, f0, f1
    return length, STATUS_STALLED, f0, f1


@kernel(nrt=False)
def edge_normal(P, N, topo, h, tau, cache):
    """The unit normal where a curve crosses halfedge ``h`` at ``lerp(a, b, tau)``: the
    vertex normals of its ends interpolated there (3-tuple)."""
    na = vnormal_cached(P, N, topo, topo.face_vertices[h], cache)
    nb = vnormal_cached(P, N, topo, topo.face_vertices[topo.next_corner[h]], cache)
    return tunit(tlerp(na, nb, tau))
