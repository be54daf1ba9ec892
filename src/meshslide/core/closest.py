"""The closest point of a face to a point, in the face coordinates of ``Mesh.evaluate``.

Written here because the reprojection of a stroke's landing points and the stepped
trace need it inside their compiled loops, per point and per face; libigl's AABB
closest point answers for a whole mesh from Python, not for one face of a kernel.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel

__all__ = ["closest_on_triangle", "closest_on_face"]


@kernel(nrt=False)
def closest_on_triangle(ax, ay, az, bx, by, bz, cx, cy, cz, px, py, pz):
    """Closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5):
    ``(u, v, squared distance)`` with the point ``(1-u-v) a + u b + v c``."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    u = 0.0
    v = 0.0
    if d1 <= 0.0 and d2 <= 0.0:
        u, v = 0.0, 0.0
    else:
        bpx, bpy, bpz = px - bx, py - by, pz - bz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = px - cx, py - cy, pz - cz
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            u, v = 1.0, 0.0
        elif d6 >= 0.0 and d5 <= d6:
            u, v = 0.0, 1.0
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            u, v = d1 / (d1 - d3), 0.0
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            u, v = 0.0, d2 / (d2 - d6)
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            u, v = 1.0 - w, w
        else:
            den = va + vb + vc
            if den != 0.0:
                u, v = vb / den, vc / den
    qx = ax + u * abx + v * acx
    qy = ay + u * aby + v * acy
    qz = az + u * abz + v * acz
    return u, v, (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2


@kernel(nrt=False)
def closest_on_face(P, face_offsets, face_vertices, f, px, py, pz):
    """Closest point of reference face ``f`` to ``p``: ``(u, v, squared distance)`` in the
    face coordinates of :meth:`Mesh.evaluate` (bilinear quads, centroid-fan n-gons)."""
    s = face_offsets[f]
    n = face_offsets[f + 1] - s
    if n == 3:
        a, b, c = face_vertices[s], face_vertices[s + 1], face_vertices[s + 2]
        return closest_on_triangle(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                                    px, py, pz)
    if n == 4:
        c0, c1, c2, c3 = face_vertices[s], face_vertices[s + 1], face_vertices[s + 2], face_vertices[s + 3]
        # A start from the nearer of the two triangles, then Gauss-Newton on the bilinear patch.
        a1, b1, e1 = closest_on_triangle(P[c0, 0], P[c0, 1], P[c0, 2], P[c1, 0], P[c1, 1], P[c1, 2],
                                          P[c2, 0], P[c2, 1], P[c2, 2], px, py, pz)
        a2, b2, e2 = closest_on_triangle(P[c0, 0], P[c0, 1], P[c0, 2], P[c2, 0], P[c2, 1], P[c2, 2],
                                          P[c3, 0], P[c3, 1], P[c3, 2], px, py, pz)
        if e1 <= e2:
            u, v = a1 + b1, b1
        else:
            u, v = a2, a2 + b2
        for _ in range(8):
            bx = (1 - u) * (1 - v) * P[c0, 0] + u * (1 - v) * P[c1, 0] + u * v * P[c2, 0] + (1 - u) * v * P[c3, 0]
            by = (1 - u) * (1 - v) * P[c0, 1] + u * (1 - v) * P[c1, 1] + u * v * P[c2, 1] + (1 - u) * v * P[c3, 1]
            bz = (1 - u) * (1 - v) * P[c0, 2] + u * (1 - v) * P[c1, 2] + u * v * P[c2, 2] + (1 - u) * v * P[c3, 2]
            rx, ry, rz = px - bx, py - by, pz - bz
            # The partial derivatives of the patch.
            ux = (1 - v) * (P[c1, 0] - P[c0, 0]) + v * (P[c2, 0] - P[c3, 0])
            uy = (1 - v) * (P[c1, 1] - P[c0, 1]) + v * (P[c2, 1] - P[c3, 1])
            uz = (1 - v) * (P[c1, 2] - P[c0, 2]) + v * (P[c2, 2] - P[c3, 2])
            vx = (1 - u) * (P[c3, 0] - P[c0, 0]) + u * (P[c2, 0] - P[c1, 0])
            vy = (1 - u) * (P[c3, 1] - P[c0, 1]) + u * (P[c2, 1] - P[c1, 1])
            vz = (1 - u) * (P[c3, 2] - P[c0, 2]) + u * (P[c2, 2] - P[c1, 2])
            a11 = ux * ux + uy * uy + uz * uz
            a12 = ux * vx + uy * vy + uz * vz
            a22 = vx * vx + vy * vy + vz * vz
            g1 = ux * rx + uy * ry + uz * rz
            g2 = vx * rx + vy * ry + vz * rz
            det = a11 * a22 - a12 * a12
            if det <= 0.0:
                break
            du = (a22 * g1 - a12 * g2) / det
            dv = (a11 * g2 - a12 * g1) / det
            u = min(max(u + du, 0.0), 1.0)
            v = min(max(v + dv, 0.0), 1.0)
            if abs(du) + abs(dv) < 1e-15:
                break
        bx = (1 - u) * (1 - v) * P[c0, 0] + u * (1 - v) * P[c1, 0] + u * v * P[c2, 0] + (1 - u) * v * P[c3, 0]
        by = (1 - u) * (1 - v) * P[c0, 1] + u * (1 - v) * P[c1, 1] + u * v * P[c2, 1] + (1 - u) * v * P[c3, 1]
        bz = (1 - u) * (1 - v) * P[c0, 2] + u * (1 - v) * P[c1, 2] + u * v * P[c2, 2] + (1 - u) * v * P[c3, 2]
        return u, v, (px - bx) ** 2 + (py - by) ** 2 + (pz - bz) ** 2
    # n-gon: the centroid fan, corner i at u = i, the centroid at v = 1.
    mx = 0.0
    my = 0.0
    mz = 0.0
    for j in range(n):
        q = face_vertices[s + j]
        mx += P[q, 0]
        my += P[q, 1]
        mz += P[q, 2]
    mx /= n
    my /= n
    mz /= n
    best_u = 0.0
    best_v = 0.0
    best = np.inf
    for j in range(n):
        a = face_vertices[s + j]
        b = face_vertices[s + (j + 1) % n]
        al, be, e = closest_on_triangle(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], mx, my, mz,
                                         px, py, pz)
        if e < best:
            best = e
            best_v = be
            best_u = j + (al / (1.0 - be) if be < 1.0 else 0.0)
    return best_u, best_v, best
