"""Where a chart point lies in a face projected into a chart: the inverse of the face
coordinate maps of :mod:`meshslide.mesh.evaluate` (barycentric on a triangle, inverse
bilinear on a quad, the centroid fan on an n-gon), and the edge by which a segment from
the chart's origin leaves the face.  The displacement's walk (:mod:`.displace`) and the
traced steps (:mod:`.trace`) both locate with these."""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .geometry import cross2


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


EPS = 1e-10  # tolerance on face coordinates for "inside"


@kernel(nrt=False)
def locate_in_face(n, cx, cy, tx, ty, clamp):
    """Face coordinates ``(u, v, inside)`` of the chart point ``(tx, ty)`` in a projected face.

    With ``clamp`` the coordinates are forced into the face even when the point is outside
    (used where a walk stops on an edge or gives up).  Without, a point far outside the
    face's bounding box (:func:`_beyond_box`) is ``(0, 0, False)`` at once: the coordinates
    of a point outside are not read.
    """
    if not clamp and _beyond_box(n, cx, cy, tx, ty):
        return 0.0, 0.0, False
    if n == 3:
        u, v = barycentric(tx, ty, cx[0], cy[0], cx[1], cy[1], cx[2], cy[2])
        if not (u == u and v == v):
            return 0.0, 0.0, False
        inside = u >= -EPS and v >= -EPS and u + v <= 1.0 + EPS
        if inside or clamp:
            u = min(max(u, 0.0), 1.0)
            v = min(max(v, 0.0), 1.0)
            if u + v > 1.0:
                s = u + v
                u /= s
                v /= s
        return u, v, inside
    if n == 4:
        u, v = inverse_bilinear(tx, ty, cx[0], cy[0], cx[1], cy[1], cx[2], cy[2], cx[3], cy[3])
        if not (u == u and v == v):
            if clamp:
                # Degenerate chart quad: fall back to its two triangles (c0 c1 c2), (c0 c2 c3).
                a, b = barycentric(tx, ty, cx[0], cy[0], cx[1], cy[1], cx[2], cy[2])
                if a == a:
                    return min(max(a + b, 0.0), 1.0), min(max(b, 0.0), 1.0), False
                return 0.5, 0.5, False
            return 0.0, 0.0, False
        inside = u >= -EPS and u <= 1.0 + EPS and v >= -EPS and v <= 1.0 + EPS
        if inside or clamp:
            u = min(max(u, 0.0), 1.0)
            v = min(max(v, 0.0), 1.0)
        return u, v, inside
    mx = 0.0
    my = 0.0
    for k in range(n):
        mx += cx[k]
        my += cy[k]
    mx /= n
    my /= n
    best_i = 0
    best_a = 0.0
    best_b = 0.0
    best_out = np.inf
    for i in range(n):
        j = (i + 1) % n
        a, b = barycentric(tx, ty, cx[i], cy[i], cx[j], cy[j], mx, my)
        if not (a == a and b == b):
            continue
        c = 1.0 - a - b
        out = max(max(-a, -b), max(-c, 0.0))
        if out < best_out:
            best_out = out
            best_i = i
            best_a = a
            best_b = b
    inside = best_out <= EPS
    if inside or clamp:
        a = min(max(best_a, 0.0), 1.0)
        b = min(max(best_b, 0.0), 1.0)
        if a + b > 1.0:
            s = a + b
            a /= s
            b /= s
        # Point = (1-a-b) c_i + a c_{i+1} + b m  ->  u = i + a / (1-b), v = b.
        w = 1.0 - b
        t = a / w if w > 0.0 else 0.0
        return best_i + min(max(t, 0.0), 1.0), b, inside
    return 0.0, 0.0, False


@kernel(nrt=False)
def exit_edge(n, s, entry, t_entry, cx, cy, tx, ty):
    """The halfedge of the projected face (corners ``cx, cy``, first corner ``s``) by which
    the segment from the chart origin to ``(tx, ty)`` leaves it first beyond the entry
    halfedge ``entry`` (at segment parameter ``t_entry``; -1 at the start), and that
    parameter: ``(halfedge, t)``, ``(-1, inf)`` where it crosses none."""
    best_e = -1
    best_t = np.inf
    for j in range(n):
        e = s + j
        if e == entry:
            continue
        j2 = (j + 1) % n
        sa = cross2(tx, ty, cx[j], cy[j])
        sb = cross2(tx, ty, cx[j2], cy[j2])
        if (sa >= 0.0) == (sb >= 0.0):
            continue
        tau = sa / (sa - sb)
        X = cx[j] + tau * (cx[j2] - cx[j])
        Y = cy[j] + tau * (cy[j2] - cy[j])
        t = (X * tx + Y * ty) / (tx * tx + ty * ty)
        if t > t_entry - 1e-12 * (entry >= 0) and t < best_t and not (entry < 0 and t <= 0.0):
            best_e = e
            best_t = t
    return best_e, best_t


@kernel(nrt=False)
def _beyond_box(n, cx, cy, tx, ty):
    """Whether the chart point is so far outside the projected face's bounding box that
    the face's own map cannot find it inside: by more than 1e-6 of the box's size.
    Face coordinates within ``EPS`` of the face put a point within about ``10 EPS`` of the
    box's size of the box, and a solver's answer further off fails its residual check, so
    the answer is the same.  Most faces tried are the wrong ones (the ring's other faces,
    the faces a walk crosses), and the box is a few comparisons where a quad's inverse
    bilinear map is a square root and Newton steps (on triangles it saves nothing
    measurable).  A face with a NaN corner holds nothing, turned away or not."""
    x0 = cx[0]
    x1 = cx[0]
    y0 = cy[0]
    y1 = cy[0]
    for j in range(1, n):
        x0 = min(x0, cx[j])
        x1 = max(x1, cx[j])
        y0 = min(y0, cy[j])
        y1 = max(y1, cy[j])
    m = 1e-6 * ((x1 - x0) + (y1 - y0))
    return tx < x0 - m or tx > x1 + m or ty < y0 - m or ty > y1 + m


@kernel(nrt=False)
def near_face(n, cx, cy, tx, ty):
    """Whether the chart point lies within 1e-6 of the face's size of the projected face's
    polygon (even-odd rule, so concave chart faces count right)."""
    inside = False
    size = 0.0
    for j in range(n):
        k = (j + 1) % n
        size = max(size, abs(cx[k] - cx[j]) + abs(cy[k] - cy[j]))
        if (cy[j] > ty) != (cy[k] > ty):
            x = cx[j] + (ty - cy[j]) * (cx[k] - cx[j]) / (cy[k] - cy[j])
            if x > tx:
                inside = not inside
    if inside:
        return True
    # On the rim: distance to the nearest edge.
    tol = 1e-6 * size
    for j in range(n):
        k = (j + 1) % n
        ex = cx[k] - cx[j]
        ey = cy[k] - cy[j]
        L2 = ex * ex + ey * ey
        t = 0.0 if L2 == 0.0 else min(max(((tx - cx[j]) * ex + (ty - cy[j]) * ey) / L2, 0.0), 1.0)
        dx = cx[j] + t * ex - tx
        dy = cy[j] + t * ey - ty
        if dx * dx + dy * dy <= tol * tol:
            return True
    return False
