"""Slides in steps on the surface itself: each vertex's remaining displacement traced
from a point inside a face, the local parameterization re-built at every landing point.

The paper's slide (§3.3) places each vertex's displaced point in the vertex's own chart.
A slide in ``k`` steps (``steps=k``) takes the first ``1/k`` of each vertex's displacement
``d_p`` so, and every further part from where the last one landed: the tangent plane of
the landing point (the vertex normals interpolated there), a chart of the landing face
in it (its corners placed as §3.1 places a ring, chord lengthened to the arc, direction
corrected to third order), the faces beyond unfolded across the edges the step leaves
by, the landing point lifted off its flat face in the geodesic chart
(:mod:`meshslide.core.lift`, the chart then that of the smooth surface's point over the
start), and what is left of ``d_p`` carried from the last tangent plane to this one by
the minimal rotation between their normals.  A part whose path leaves a face by a corner
goes on from that corner with the rest of it.  Every step stays on the input surface, so as
``k`` grows the landing points converge — to the point at distance ``|d_p|`` along the
surface's straightest path in the direction of ``d_p``, which is what the one-step chart
approximates.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel, prange
from ..mesh.normals import face_normal_at, vnormal
from .charts import CHART_GEODESIC, CREASE_COS, SHARP_COS, place_point
from .closest import closest_on_face
from .status import STATUS_BOUNDARY, STATUS_CORNER, STATUS_OK, STATUS_STALLED, STATUS_STUCK
from .geometry import dot3, min_rotate, norm3, tangent_basis
from .lift import liftable, lift_coords, surface_point
from .locate import exit_edge, locate_in_face, near_face
from ..mesh.evaluate import face_weights
from .unfold import unfold_face

__all__ = ["trace_steps"]

# The times one part goes on past a face's corner at most (a path along a row of edges
# meets a corner every edge length); beyond, the trace stalls.
CORNER_PASSES = 8
# How near the segment's line a corner it leaves a face by lies, in the face's size: the
# rounding of a chart built from normal curves is far below, a face's shape far above.
CORNER_TOL = 1e-3


@kernel
def _point_and_normal(P, N, topo, f, u, v, w):
    """The point at ``(u, v)`` on face ``f`` and the unit normal there (vertex normals
    interpolated with the same weights)."""
    face_offsets, face_vertices = topo.face_offsets, topo.face_vertices
    s = face_offsets[f]
    n = face_offsets[f + 1] - s
    face_weights(n, u, v, w)
    X = np.zeros(3)
    nn = np.zeros(3)
    for j in range(n):
        q = face_vertices[s + j]
        nq = vnormal(P, N, topo, q)
        for k in range(3):
            X[k] += w[j] * P[q, k]
            nn[k] += w[j] * nq[k]
    L = norm3(nn)
    if L > 0.0:
        nn /= L
    # On a crease (a corner's normal more than 40 degrees off the face's) the interpolated
    # normal is no tangent plane of the face: the face's own plane is, and the step is then
    # the straight line on the unfolded faces, as the one-step slide makes it there.
    fx, fy, fz = face_normal_at(P, face_offsets, face_vertices, f)
    for j in range(n):
        nq = vnormal(P, N, topo, face_vertices[s + j])
        if nq[0] * fx + nq[1] * fy + nq[2] * fz < SHARP_COS:
            nn[0] = fx
            nn[1] = fy
            nn[2] = fz
            break
    return X, nn


@kernel(nrt=False)
def _step(P, N, topo, f, u0, v0, here, tx, ty, mode, max_faces, scratch):
    """Locate the chart point ``(tx, ty)`` of the point ``X`` (at ``(u0, v0)`` on face
    ``f``, normal ``n``, tangent basis ``b1, b2``: ``here = (X, n, b1, b2)``), with the
    ``scratch = (cx, cy, w, table)`` of a face's corners (``table`` the lift's): ``(face,
    u, v, status, faces crossed, the part of the step made)``.

    A segment that leaves a face by one of its corners (a path along the edges, through
    the vertices, as a slide along a grid line makes) crosses no edge of that face beyond
    its entry that rounding can tell: the step then stops on the face's rim where the
    segment leaves it, with ``STATUS_CORNER`` and the part of it made, for the trace to
    go on from there.

    Where the start face is lifted (:func:`~meshslide.core.lift.liftable`, the geodesic
    chart) the chart is that of the surface point over ``X`` and the landing point is
    lifted off its flat face as the one-step slide's is, unless the step crossed a crease
    (the faces beyond are then the unfolded flat faces, as on the one-step walk)."""
    X, n, a1, a2 = here
    cx, cy, w, table = scratch
    # 3-tuples, as the ring's charts hand them to place_point and the lift: one
    # specialization of each for both.
    nt = (n[0], n[1], n[2])
    b1 = (a1[0], a1[1], a1[2])
    b2 = (a2[0], a2[1], a2[2])
    lifted = mode == CHART_GEODESIC and liftable(P, N, topo, f, table)
    origin = (X[0], X[1], X[2])
    if lifted:
        origin, _ = surface_point(P, N, topo, f, u0, v0, w)
    s = topo.face_offsets[f]
    nc = topo.face_offsets[f + 1] - s
    for j in range(nc):
        cx[j], cy[j], _, _ = place_point(P, N, topo, origin, nt, topo.face_vertices[s + j], b1, b2, mode)
    if not lifted:
        # The corners' places are each corrected to the surface (arc lengths, third-order
        # directions), so the flat face they span need not put X exactly at the chart's
        # origin: move the chart so that it does.  Otherwise every step would land off by
        # that offset whatever its length, and many short steps would add it up.  (The
        # lifted chart puts the surface point over X at its origin by construction.)
        face_weights(nc, u0, v0, w)
        ox = 0.0
        oy = 0.0
        for j in range(nc):
            ox += w[j] * cx[j]
            oy += w[j] * cy[j]
        for j in range(nc):
            cx[j] -= ox
            cy[j] -= oy
    entry = -1
    t_entry = 0.0
    nf = face_normal_at(P, topo.face_offsets, topo.face_vertices, f)
    lift = ((origin, nt, (b1, b2)), table)
    for steps in range(max_faces + 1):
        s = topo.face_offsets[f]
        nc = topo.face_offsets[f + 1] - s
        u, v, inside = locate_in_face(nc, cx, cy, tx, ty, False)
        if inside:
            return _landed(P, N, topo, f, u, v, lifted, lift, (cx, cy), (tx, ty), mode, steps)
        best_e, best_t = exit_edge(nc, s, entry, t_entry, cx, cy, tx, ty)
        if best_e < 0 and entry < 0:
            return f, u0, v0, STATUS_STUCK, 0, 0.0  # the step leaves the start face at once: X is on its edge
        if best_e < 0 and not near_face(nc, cx, cy, tx, ty):
            made = _made(nc, cx, cy, t_entry, tx, ty)
            if made < 1.0:
                u, v, inside = locate_in_face(nc, cx, cy, made * tx, made * ty, True)
                return f, u, v, STATUS_CORNER, steps, made
        if best_e < 0 or best_t >= 1.0:
            u, v, inside = locate_in_face(nc, cx, cy, tx, ty, True)
            return _landed(P, N, topo, f, u, v, lifted, lift, (cx, cy), (tx, ty), mode, steps)
        tw = topo.twin[best_e]
        if tw < 0:
            u, v, inside = locate_in_face(nc, cx, cy, best_t * tx, best_t * ty, True)
            return f, u, v, STATUS_BOUNDARY, steps, best_t
        j = best_e - s
        j2 = (j + 1) % nc
        ax, ay, bx, by = cx[j2], cy[j2], cx[j], cy[j]  # the twin runs the other way
        g = topo.corner_face[tw]
        ng = face_normal_at(P, topo.face_offsets, topo.face_vertices, g)
        if nf[0] * ng[0] + nf[1] * ng[1] + nf[2] * ng[2] < CREASE_COS:
            lifted = False
        nf = ng
        unfold_face(P, topo.face_offsets, topo.face_vertices, g, tw, cx, cy, ax, ay, bx, by)
        f = g
        entry = tw
        t_entry = best_t
    u, v, inside = locate_in_face(topo.face_offsets[f + 1] - topo.face_offsets[f], cx, cy, tx, ty, True)
    return f, u, v, STATUS_STALLED, max_faces, 0.0


@kernel(nrt=False)
def _made(nc, cx, cy, t_entry, tx, ty):
    """How far, as a part of the chart segment from the origin to ``(tx, ty)``, the
    segment runs in a face (corners ``cx, cy``) it entered at ``t_entry`` and leaves by
    no edge: to the farthest corner within ``CORNER_TOL`` of the face's size of the
    segment's line (the corner it leaves by, or the far end of an edge it runs along),
    else to its entry; in [0, 1]."""
    size = 0.0
    for j in range(nc):
        k = (j + 1) % nc
        size = max(size, abs(cx[k] - cx[j]) + abs(cy[k] - cy[j]))
    L2 = tx * tx + ty * ty
    tol = CORNER_TOL * size * np.sqrt(L2)
    made = t_entry
    for j in range(nc):
        if abs(tx * cy[j] - ty * cx[j]) <= tol:
            made = max(made, (cx[j] * tx + cy[j] * ty) / L2)
    return min(max(made, 0.0), 1.0)


@kernel(nrt=False)
def _landed(P, N, topo, f, u, v, lifted, lift, corners, target, mode, steps):
    """A step's landing ``(face, u, v, STATUS_OK, steps, 1.0)``, lifted off the flat face where
    ``lifted`` (``lift = (here, scratch)`` of :func:`~meshslide.core.lift.lift_coords`)."""
    if lifted:
        # In the start face (no step crossed) the corners are the origin's chord charts.
        here, scratch = lift
        u, v, _ = lift_coords(P, N, topo, f, (u, v), here, corners, target, mode, scratch, steps == 0)
    return f, u, v, STATUS_OK, steps, 1.0


@kernel(parallel=True)
def trace_steps(P, N, topo, max_face_size, face, coords, normal, remaining, parts, mode, max_faces):
    """Trace ``parts`` equal parts of each point's ``remaining`` displacement on the surface.

    Point ``i`` starts at ``coords[i]`` on ``face[i]``; ``remaining[i]`` (3D) is what is
    left of its displacement, tangent to ``normal[i]`` (the plane it was measured in).
    Returns the landing ``face``, ``coords``, a status and the faces crossed per point.
    """
    (face_offsets, face_vertices, corner_face, vertex_offsets, vertex_corners) = (
        topo.face_offsets, topo.face_vertices, topo.corner_face, topo.vertex_offsets, topo.vertex_corners)
    A = face.size
    face_out = face.copy()
    coords_out = coords.copy()
    status = np.zeros(A, np.int8)
    crossed = np.zeros(A, np.int32)
    for i in prange(A):
        cx = np.empty(max_face_size)
        cy = np.empty(max_face_size)
        w = np.empty(max_face_size)
        table = np.empty((max_face_size, 6))
        f = face[i]
        u = coords[i, 0]
        v = coords[i, 1]
        r = remaining[i].copy()
        n_prev = normal[i].copy()
        # Part k of parts; left: what of it is still to trace (less than 1 after a corner).
        k = 0
        left = 1.0
        passes = 0
        while k < parts:
            X, n = _point_and_normal(P, N, topo, f, u, v, w)
            r = min_rotate(r, n_prev, n)
            r = r - dot3(r, n) * n
            step = (r * left) / (left + (parts - k - 1))
            if norm3(step) == 0.0:
                break
            s = face_offsets[f]
            b1, b2 = tangent_basis(n, P[face_vertices[s + 1]] - P[face_vertices[s]])
            tx = dot3(step, b1)
            ty = dot3(step, b2)
            f1, u1, v1, st, nf, made = _step(P, N, topo, f, u, v, (X, n, b1, b2), tx, ty, mode, max_faces,
                                             (cx, cy, w, table))
            if st == STATUS_STUCK:
                # X lies on an edge or a corner of its face and the step points away from
                # it: start again from each face round the face's corners that X lies on.
                scale2 = 1e-24 * (dot3(step, step) + 1e-300)
                s = face_offsets[f]
                for j in range(face_offsets[f + 1] - s):
                    q = face_vertices[s + j]
                    for kk in range(vertex_offsets[q], vertex_offsets[q + 1]):
                        g = corner_face[vertex_corners[kk]]
                        if g == f:
                            continue
                        ug, vg, e2 = closest_on_face(P, face_offsets, face_vertices, g, X[0], X[1], X[2])
                        if e2 > scale2 + 1e-24 * dot3(X, X):
                            continue
                        f1, u1, v1, st, nf, made = _step(P, N, topo, g, ug, vg, (X, n, b1, b2), tx, ty, mode,
                                                         max_faces, (cx, cy, w, table))
                        if st != STATUS_STUCK:
                            break
                    if st != STATUS_STUCK:
                        break
                if st == STATUS_STUCK:
                    f1, u1, v1, st = f, u, v, STATUS_STALLED
            f, u, v = f1, u1, v1
            crossed[i] += nf
            n_prev = n
            if st == STATUS_CORNER:
                # Stopped where the segment left a face by a corner: the rest of this
                # part from there (the next step starts on that corner, as above).
                if made <= 0.0 or passes == CORNER_PASSES:
                    status[i] = STATUS_STALLED
                    break
                r = r - made * step
                left *= 1.0 - made
                passes += 1
                continue
            r = r - step
            if st != STATUS_OK:
                status[i] = st
                break
            k += 1
            left = 1.0
            passes = 0
        face_out[i] = f
        coords_out[i, 0] = u
        coords_out[i, 1] = v
    return face_out, coords_out, status, crossed
