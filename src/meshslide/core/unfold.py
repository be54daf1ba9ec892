"""Unfolding: a face laid flat in a chart across an edge whose ends are already there,
each corner keeping its 3D distances along and off the edge.  Beyond a crease the
straight line on the unfolded faces is the geodesic; the displacement's walk
(:mod:`.displace`) and the traced steps (:mod:`.trace`) both unfold so."""

from __future__ import annotations

import numpy as np

from .._jit import kernel


@kernel(nrt=False)
def unfold_corner(P, a, e3, L3, q, ax, ay, ex, ey, L2):
    """Chart coordinates of vertex ``q`` of a face laid flat across its edge from vertex
    ``a`` (3D edge vector ``e3``, length ``L3``; in the chart from ``(ax, ay)`` along
    ``(ex, ey)``, length ``L2``): ``q`` keeps its 3D distances along and off the edge,
    scaled to the chart's edge length, on the left of the edge as the face's interior is."""
    w = (P[q, 0] - P[a, 0], P[q, 1] - P[a, 1], P[q, 2] - P[a, 2])
    x = (w[0] * e3[0] + w[1] * e3[1] + w[2] * e3[2]) / L3
    r0 = w[0] - x * e3[0] / L3
    r1 = w[1] - x * e3[1] / L3
    r2 = w[2] - x * e3[2] / L3
    y = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    k = L2 / L3
    return ax + k * (x * ex - y * ey) / L2, ay + k * (x * ey + y * ex) / L2


@kernel(nrt=False)
def unfold_face(P, face_offsets, face_vertices, g, entry, cx, cy, ax, ay, bx, by):
    """Chart coordinates of the corners of face ``g`` entered by halfedge ``entry`` (its
    ends already at ``(ax, ay)`` -> ``(bx, by)``): the face laid flat across the edge."""
    s = face_offsets[g]
    n = face_offsets[g + 1] - s
    ja = entry - s
    jb = (ja + 1) % n
    cx[ja] = ax
    cy[ja] = ay
    cx[jb] = bx
    cy[jb] = by
    ex = bx - ax
    ey = by - ay
    L2 = np.sqrt(ex * ex + ey * ey)
    a = face_vertices[s + ja]
    b = face_vertices[s + jb]
    e3 = (P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2])
    L3 = np.sqrt(e3[0] * e3[0] + e3[1] * e3[1] + e3[2] * e3[2])
    for j in range(n):
        if j == ja or j == jb:
            continue
        if L2 == 0.0 or L3 == 0.0:
            cx[j] = ax
            cy[j] = ay
            continue
        cx[j], cy[j] = unfold_corner(P, a, e3, L3, face_vertices[s + j], ax, ay, ex, ey, L2)
