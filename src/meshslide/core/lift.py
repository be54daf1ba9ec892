"""The landing point lifted off the flat face (§3.3 in the geodesic chart).

A target is located in a face of its chart by the face's own coordinates (barycentric
on a triangle, inverse bilinear on a quad), which take the face for flat: the point at
those coordinates has the target's chart coordinates on the flat face.  The smooth
surface the mesh samples bulges off the face by ``h ≈ κ L² / 8`` (``L`` the edge, ``κ``
the curvature), and the chart coordinates of the surface point above a face point are
not linear in its face coordinates: seen from a chart's origin at distance ``r`` the
bulge tilts by ``κ r`` and moves the point by about ``h κ r`` sideways, second order
in the edge.  On a quad mesh of a smooth surface these errors largely cancel between
the two halves of each face; on triangles they do not.

So in the geodesic chart the face coordinates ``b`` are refined until the *lifted*
point ``S(b) = X(b) + h(b) n(b)`` has the target's chart coordinates: ``X(b)`` the face
point, ``n(b)`` the vertex normals interpolated there, ``h(b)`` the height of the smooth
surface over the face, estimated from the vertex normals edge by edge (the circle arc's
sagitta: ``k_ij = (n_j - n_i)·(p_j - p_i)`` is ``L²/R`` on a circle of radius ``R``):

* triangle: ``h(b) = ½ Σ_{i<j} b_i b_j k_ij``;
* quad: ``h(u, v) = ½ [(1-v) u(1-u) k_01 + v u(1-u) k_32 + (1-u) v(1-v) k_03 + u v(1-v) k_12]``,
  the Coons blend of its edges' profiles.

Both vanish on the edges and are exact for a quadratic surface over a flat face.  The
chart coordinates of ``S(b)`` are the corners' interpolated chart coordinates plus the
nonlinear part of the chord chart (:func:`~meshslide.core.charts.chord_chart`):
``C(b) = Σ b_i c_i + chord(S(b)) - Σ b_i chord(V_i)``, which is the chord chart of
``S(b)`` itself in a ring face and keeps the corners' normal-curve places in a grown
one.  ``C(b) = t`` is solved from the flat face's coordinates by steps of the face's
linear map's inverse (its Jacobian at ``b``), the fixed point ``Σ b_{k+1} c_i = t -
g(b_k)`` (``g`` the nonlinear part) for a triangle: the derivative of ``g`` is of the
order of ``κ L · κ r``, so each step gains that factor (a few hundredths on the measured
meshes), and it stops when the coordinates change by less than ``LIFT_TOL``.  The
output stays on the flat face at the refined coordinates (every moved vertex lies on a
face of the input mesh).  The corners' normals and edge bends are read once a face
(:func:`_corner_table`), not once a step.

A solution outside the face (a target near an edge whose lifted point lies over the
next face) is looked for in the face across that edge by the displacement's locate
(:func:`meshslide.core.displace.locate_targets`) and taken there if it lies in it;
otherwise, and in the traced steps, the coordinates are clamped onto the face.  The step
is not dropped there: the clamped point keeps the part of the correction along the
edge, and what it misses, the part across the edge, is at most the correction itself.  Faces of more
than four corners, faces with a corner normal more than 40° off the face's normal (a
crease: the chart is the unfolded faces' there, and flat faces are the surface) and the
paper's chart are not lifted.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..mesh.evaluate import face_weights
from ..mesh.normals import face_normal_at, vnormal
from .charts import CHART_GEODESIC, SHARP_COS, chord_chart
from .geometry import row
from .locate import EPS

# Fixed-point steps of the lift at most, and the change in face coordinates below which it stops.
LIFT_STEPS = 16
LIFT_TOL = 1e-10
# A step this long in face coordinates is no small correction: the lift does not apply.
LIFT_GIVE_UP = 0.5


@kernel(nrt=False)
def liftable(P, N, topo, f, table):
    """Whether face ``f`` is lifted: a triangle or a quad with every corner's vertex
    normal within 40° of its face normal (``SHARP_COS``: no crease at any corner).  The
    corners' vertex normals it reads go into columns 2-4 of ``table`` (scratch of at
    least (face size, 5)), as far as it reads them."""
    s = topo.face_offsets[f]
    nc = topo.face_offsets[f + 1] - s
    if nc > 4:
        return False
    fx, fy, fz = face_normal_at(P, topo.face_offsets, topo.face_vertices, f)
    for j in range(nc):
        nq = vnormal(P, N, topo, topo.face_vertices[s + j])
        if nq[0] * fx + nq[1] * fy + nq[2] * fz < SHARP_COS:
            return False
        table[j, 2] = nq[0]
        table[j, 3] = nq[1]
        table[j, 4] = nq[2]
    return True


@kernel(nrt=False)
def _sagitta(P, N, topo, a, b):
    """``(n_b - n_a)·(p_b - p_a)``: an edge's bend, ``L²/R`` on a circle of radius ``R``."""
    na = vnormal(P, N, topo, a)
    nb = vnormal(P, N, topo, b)
    return ((nb[0] - na[0]) * (P[b, 0] - P[a, 0]) + (nb[1] - na[1]) * (P[b, 1] - P[a, 1])
            + (nb[2] - na[2]) * (P[b, 2] - P[a, 2]))


@kernel(nrt=False)
def surface_point(P, N, topo, f, u, v, w):
    """The point of the smooth surface over ``(u, v)`` on face ``f`` (a triangle or a
    quad) and its unit normal, 3-tuples: ``X + h n`` with ``X`` the face point, ``n`` the
    vertex normals interpolated (weights into ``w``) and ``h`` the height of the module's
    notes.  Polynomial in ``(u, v)``, so defined just outside the face too."""
    s = topo.face_offsets[f]
    nc = topo.face_offsets[f + 1] - s
    fv = topo.face_vertices
    face_weights(nc, u, v, w)
    x = 0.0
    y = 0.0
    z = 0.0
    nx = 0.0
    ny = 0.0
    nz = 0.0
    for j in range(nc):
        q = fv[s + j]
        nq = vnormal(P, N, topo, q)
        x += w[j] * P[q, 0]
        y += w[j] * P[q, 1]
        z += w[j] * P[q, 2]
        nx += w[j] * nq[0]
        ny += w[j] * nq[1]
        nz += w[j] * nq[2]
    L = np.sqrt(nx * nx + ny * ny + nz * nz)
    if L > 0.0:
        nx /= L
        ny /= L
        nz /= L
    if nc == 3:
        h = 0.5 * (w[0] * w[1] * _sagitta(P, N, topo, fv[s], fv[s + 1])
                   + w[0] * w[2] * _sagitta(P, N, topo, fv[s], fv[s + 2])
                   + w[1] * w[2] * _sagitta(P, N, topo, fv[s + 1], fv[s + 2]))
    else:
        bu = u * (1.0 - u)
        bv = v * (1.0 - v)
        h = 0.5 * ((1.0 - v) * bu * _sagitta(P, N, topo, fv[s], fv[s + 1])
                   + v * bu * _sagitta(P, N, topo, fv[s + 3], fv[s + 2])
                   + (1.0 - u) * bv * _sagitta(P, N, topo, fv[s], fv[s + 3])
                   + u * bv * _sagitta(P, N, topo, fv[s + 1], fv[s + 2]))
    return (x + h * nx, y + h * ny, z + h * nz), (nx, ny, nz)


@kernel(nrt=False)
def _linear_step(nc, cx, cy, u, v, rx, ry):
    """The step ``(du, dv)`` that takes the face's linear chart map at ``(u, v)`` (a
    triangle's or a quad's bilinear one, corners ``cx, cy``) by ``(rx, ry)``: its
    Jacobian's inverse applied; ``(nan, nan)`` where it is singular."""
    if nc == 3:
        ux = cx[1] - cx[0]
        uy = cy[1] - cy[0]
        vx = cx[2] - cx[0]
        vy = cy[2] - cy[0]
    else:
        ux = (1.0 - v) * (cx[1] - cx[0]) + v * (cx[2] - cx[3])
        uy = (1.0 - v) * (cy[1] - cy[0]) + v * (cy[2] - cy[3])
        vx = (1.0 - u) * (cx[3] - cx[0]) + u * (cx[2] - cx[1])
        vy = (1.0 - u) * (cy[3] - cy[0]) + u * (cy[2] - cy[1])
    det = ux * vy - uy * vx
    if det == 0.0:
        return np.nan, np.nan
    return (rx * vy - ry * vx) / det, (ux * ry - uy * rx) / det


@kernel(nrt=False)
def clamp_coords(nc, u, v):
    """Face coordinates forced into a triangle (``nc == 3``) or a quad, as
    :func:`~meshslide.core.locate.locate_in_face` clamps them."""
    u = min(max(u, 0.0), 1.0)
    v = min(max(v, 0.0), 1.0)
    if nc == 3 and u + v > 1.0:
        t = u + v
        u /= t
        v /= t
    return u, v


@kernel(nrt=False)
def exit_side(nc, u, v):
    """The side of a triangle (``nc == 3``) or a quad that face coordinates ``(u, v)``
    lie farthest beyond, as the corner its edge starts at; -1 inside (to ``EPS``)."""
    if nc == 3:
        worst = min(min(u, v), 1.0 - u - v)
        if worst >= -EPS:
            return -1
        if v == worst:
            return 0
        if 1.0 - u - v == worst:
            return 1
        return 2
    worst = min(min(u, v), min(1.0 - u, 1.0 - v))
    if worst >= -EPS:
        return -1
    if v == worst:
        return 0
    if 1.0 - u == worst:
        return 1
    if 1.0 - v == worst:
        return 2
    return 3


@kernel(nrt=False)
def _corner_table(P, N, topo, f, table):
    """Face ``f``'s corners into ``table`` ((n, 6): columns 2-4 each corner's vertex
    normal, 5 the bend of the edge from it to the next corner, :func:`_sagitta`); False
    where the face is not lifted (:func:`liftable`, which writes the normals)."""
    if not liftable(P, N, topo, f, table):
        return False
    s = topo.face_offsets[f]
    nc = topo.face_offsets[f + 1] - s
    for j in range(nc):
        a = topo.face_vertices[s + j]
        b = topo.face_vertices[s + (j + 1) % nc]
        jb = (j + 1) % nc
        table[j, 5] = ((table[jb, 2] - table[j, 2]) * (P[b, 0] - P[a, 0]) + (table[jb, 3] - table[j, 3])
                       * (P[b, 1] - P[a, 1]) + (table[jb, 4] - table[j, 4]) * (P[b, 2] - P[a, 2]))
    return True


@kernel(nrt=False)
def _lifted(P, topo, f, u, v, table):
    """:func:`surface_point` from the corner table of :func:`_corner_table`: ``(S, n,
    weights)``, the weights a 4-tuple (the fourth 0 on a triangle)."""
    s = topo.face_offsets[f]
    nc = topo.face_offsets[f + 1] - s
    if nc == 3:
        wt = (1.0 - u - v, u, v, 0.0)
        h = 0.5 * (wt[0] * wt[1] * table[0, 5] + wt[1] * wt[2] * table[1, 5] + wt[2] * wt[0] * table[2, 5])
    else:
        wt = ((1.0 - u) * (1.0 - v), u * (1.0 - v), u * v, (1.0 - u) * v)
        bu = u * (1.0 - u)
        bv = v * (1.0 - v)
        h = 0.5 * ((1.0 - v) * bu * table[0, 5] + u * bv * table[1, 5] + v * bu * table[2, 5]
                   + (1.0 - u) * bv * table[3, 5])
    x = 0.0
    y = 0.0
    z = 0.0
    nx = 0.0
    ny = 0.0
    nz = 0.0
    for j in range(nc):
        q = topo.face_vertices[s + j]
        x += wt[j] * P[q, 0]
        y += wt[j] * P[q, 1]
        z += wt[j] * P[q, 2]
        nx += wt[j] * table[j, 2]
        ny += wt[j] * table[j, 3]
        nz += wt[j] * table[j, 4]
    L = np.sqrt(nx * nx + ny * ny + nz * nz)
    if L > 0.0:
        nx /= L
        ny /= L
        nz /= L
    return (x + h * nx, y + h * ny, z + h * nz), (nx, ny, nz), wt


@kernel(nrt=False)
def lift_coords(P, N, topo, f, uv, here, corners, target, mode, table, ring):
    """Face coordinates ``(u, v, side)`` on face ``f`` whose lifted point has the chart
    coordinates ``target = (tx, ty)`` (see the module's notes).

    ``uv``: the flat face's coordinates of the target; ``here = (X, n, basis)``: the
    chart's origin, its unit normal and its tangent basis ``(b1, b2)``; ``corners = (cx,
    cy)``: the face's corners in the chart; ``table``: scratch of (face size, 6);
    ``ring``: the corners' chart coordinates are their chord charts from ``X`` (a face
    round the chart's vertex), so that the nonlinear part is the lifted point's chord
    chart less the interpolated corners.  ``side`` is -1 where the solution lies in the
    face, the :func:`exit_side` it lies beyond where it does not (the coordinates are
    then clamped onto the face), and -2 with ``uv`` unchanged in the paper's chart, on a
    face :func:`liftable` refuses, or where the solution is not a small step from ``uv``.
    """
    u, v = uv
    if mode != CHART_GEODESIC or not _corner_table(P, N, topo, f, table):
        return u, v, -2
    X, n, basis = here
    cx, cy = corners
    tx, ty = target
    s = topo.face_offsets[f]
    nc = topo.face_offsets[f + 1] - s
    # Columns 0-1: each corner's chart place less its chord chart, what the interpolation keeps.
    for j in range(nc):
        table[j, 0] = 0.0
        table[j, 1] = 0.0
        if not ring:
            q = topo.face_vertices[s + j]
            x, y, _, _ = chord_chart(X, n, row(P, q), (table[j, 2], table[j, 3], table[j, 4]), basis, mode)
            table[j, 0] = cx[j] - x
            table[j, 1] = cy[j] - y
    # C(b) - t with C(b) = chord(S(b)) + sum w_j k_j, each step the linear map's inverse
    # (its Jacobian at b): the fixed point of the module's notes, one linear solve a step.
    for _ in range(LIFT_STEPS):
        S, nS, wt = _lifted(P, topo, f, u, v, table)
        rx, ry, _, _ = chord_chart(X, n, S, nS, basis, mode)
        rx -= tx
        ry -= ty
        for j in range(nc):
            rx += wt[j] * table[j, 0]
            ry += wt[j] * table[j, 1]
        du, dv = _linear_step(nc, cx, cy, u, v, rx, ry)
        step = abs(du) + abs(dv)
        if not step < LIFT_GIVE_UP:
            return uv[0], uv[1], -2  # singular (nan), or far off this face: keep the flat face's
        u -= du
        v -= dv
        if step < LIFT_TOL:
            break
    side = exit_side(nc, u, v)
    u, v = clamp_coords(nc, u, v)
    return u, v, side
