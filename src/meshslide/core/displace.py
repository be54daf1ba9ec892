"""Vertex displacement (§3.3, equations 5-8): locate each displaced point in its chart
and map it back onto the surface.

Each active vertex ``P`` has a target ``d_p`` in its chart (equation 7).  The target is
first looked for in the chart's faces around ``P``; when it is not there, the segment
from ``P`` to the target is followed through the projected faces, crossing into the
face beyond each chart edge it leaves through, and adding that face to the chart (its
new corners get their chart coordinates from normal curves) until the face holding the
target is reached — the paper's on-demand growth, one face at a time.  The target's
intrinsic coordinates in that projected face (barycentric on a triangle, inverse
bilinear on a quad, the centroid fan on an n-gon, see :mod:`meshslide.mesh.evaluate`),
in the geodesic chart refined so that the smooth surface's point over them, not the flat
face's, has the target's chart coordinates (:mod:`meshslide.core.lift`), are then the
sliding map ``(face, face_coords)`` and give the 3D point on the face.

A segment that leaves the mesh through an open boundary edge stops on it, or slides
on along the boundary by what is left of it projected on the boundary edge
(``boundary="slide"``); a vertex on the boundary moves along it (``STATUS_BOUNDARY``
for both).  One that does not arrive within its face budget stops where it is
(``STATUS_STALLED``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel, prange, slice_bounds, worker_slices
from ..mesh.evaluate import point_on_face
from .charts import CHART_GEODESIC, CREASE_COS, chart_point, is_sharp
from .geometry import cross2, dot3, row
from ..mesh.normals import NormalsCache, fnormal, normals_cache, vnormal
from .lift import lift_coords
from .locate import exit_edge, locate_in_face, near_face
from .unfold import unfold_corner
from .status import STATUS_BOUNDARY, STATUS_OK, STATUS_STALLED

GROW_CAPACITY = 256  # chart vertices a single walk remembers beyond the 1-ring


class LocateRules(NamedTuple):
    """How :func:`locate_targets` walks: the chart's kind (``charts.CHARTS``), the face
    budget of a walk, and whether a walk that meets an open boundary slides along it."""

    mode: int
    max_faces: int
    boundary_slide: bool


class VertexChart(NamedTuple):
    """The chart a walk grows: active vertex ``i`` (mesh vertex ``p``), its store rows
    ``c0:c1``, its tangent basis ``b1, b2`` (3-tuples) and the chart's kind."""

    i: int
    p: int
    c0: int
    c1: int
    b1: tuple
    b2: tuple
    mode: int


class WalkScratch(NamedTuple):
    """A worker's scratch for the walks: a face's chart corners (``cx, cy``), which of them
    the walk computed (``fresh``) and whose normal curve failed (``failed``), the chart
    vertices a walk grew (``grow_v``, ``grow_uv``), the worker's normals cache and the
    lift's corner table (``lift``, :func:`~meshslide.core.lift.lift_coords`)."""

    cx: np.ndarray
    cy: np.ndarray
    fresh: np.ndarray
    failed: np.ndarray
    grow_v: np.ndarray
    grow_uv: np.ndarray
    cache: NormalsCache
    lift: np.ndarray


@kernel(nrt=False)
def corner_coords(n, j):
    """Face coordinates of corner ``j`` of an ``n``-gon."""
    if n == 3:
        if j == 0:
            return 0.0, 0.0
        if j == 1:
            return 1.0, 0.0
        return 0.0, 1.0
    if n == 4:
        if j == 0:
            return 0.0, 0.0
        if j == 1:
            return 1.0, 0.0
        if j == 2:
            return 1.0, 1.0
        return 0.0, 1.0
    return float(j), 0.0


@kernel(nrt=False)
def _in_ring_face(chart_uv, ring_slots, r, n, cx, cy, tx, ty):
    """Locate ``(tx, ty)`` in the ring face whose corners' chart slots start at ``r``."""
    for j in range(n):
        cx[j] = chart_uv[ring_slots[r + j], 0]
        cy[j] = chart_uv[ring_slots[r + j], 1]
    return locate_in_face(n, cx, cy, tx, ty, False)


@kernel(nrt=False)
def _fill_face(P, N, topo, store, grown, scratch, vc, f, entry, n_grow, unfold):
    """Chart coordinates of the corners of face ``f`` into ``scratch.cx, scratch.cy`` in the
    chart ``vc`` (a :class:`VertexChart`) of the store; returns the new ``n_grow``.

    A corner new to the chart gets its coordinates from its normal curve.  Where that
    curve fails, or lands on the wrong side of the edge ``entry`` the walk came in by
    (the tangent-plane projection folds where the surface turns by more than a right
    angle within the chart: a coarse mesh at a tight bend), or the walk has crossed a
    crease (``unfold``: beyond a sharp edge the straight line on the unfolded faces is
    the geodesic, and a normal curve from the vertex would bend there), the face is
    unfolded across that edge instead: the corner keeps its 3D distances to the edge's
    ends, scaled to the chart's edge length.
    """
    chart_vertex, chart_uv = store.chart_vertex, store.chart_uv
    keep_v, keep_xy, keep_ok, keep_n = grown.vertex, grown.uv, grown.ok, grown.count
    cx, cy, fresh, failed, cache = scratch.cx, scratch.cy, scratch.fresh, scratch.failed, scratch.cache
    grow_v, grow_uv = scratch.grow_v, scratch.grow_uv
    i, p, c0, c1, b1, b2, mode = vc
    s = topo.face_offsets[f]
    n = topo.face_offsets[f + 1] - s
    # Corners computed here: their grow-table slot (-2 when the table is full), -1 otherwise.
    fresh[:n] = -1
    failed[:n] = False
    for j in range(n):
        q = topo.face_vertices[s + j]
        found = False
        for k in range(c0, c1):
            if chart_vertex[k] == q:
                cx[j] = chart_uv[k, 0]
                cy[j] = chart_uv[k, 1]
                found = True
                break
        if not found:
            for k in range(n_grow):
                if grow_v[k] == q:
                    cx[j] = grow_uv[k, 0]
                    cy[j] = grow_uv[k, 1]
                    found = True
                    break
        if not found:
            # The chart grows on demand and keeps what it grew: a normal curve computed by
            # an earlier drag is read back, not walked again (row i is this vertex's alone,
            # so no two threads share one).  Only the curve's own result is kept, before
            # any unfolding, which depends on the walk; so a drag gives the same bits
            # whether or not an earlier one grew the chart.
            ok = True
            hit = False
            for k in range(keep_n[i]):
                if keep_v[i, k] == q:
                    x = keep_xy[i, k, 0]
                    y = keep_xy[i, k, 1]
                    ok = keep_ok[i, k]
                    hit = True
                    break
            if not hit:
                x, y, ok = chart_point(P, N, topo, p, q, b1, b2, mode, False, cache)
                kn = keep_n[i]
                if kn < keep_v.shape[1]:
                    keep_v[i, kn] = q
                    keep_xy[i, kn, 0] = x
                    keep_xy[i, kn, 1] = y
                    keep_ok[i, kn] = ok
                    keep_n[i] = kn + 1
            cx[j] = x
            cy[j] = y
            failed[j] = not ok
            fresh[j] = -2
            if n_grow < grow_v.size:
                grow_v[n_grow] = q
                grow_uv[n_grow, 0] = x
                grow_uv[n_grow, 1] = y
                fresh[j] = n_grow
                n_grow += 1
    if entry < 0:
        return n_grow
    ja = entry - s
    jb = (ja + 1) % n
    ax = cx[ja]
    ay = cy[ja]
    ex = cx[jb] - ax
    ey = cy[jb] - ay
    L2 = np.sqrt(ex * ex + ey * ey)
    a = topo.face_vertices[s + ja]
    b = topo.face_vertices[s + jb]
    e3 = (P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2])
    L3 = np.sqrt(e3[0] * e3[0] + e3[1] * e3[1] + e3[2] * e3[2])
    if L2 == 0.0 or L3 == 0.0:
        return n_grow
    for j in range(n):
        if fresh[j] == -1 or j == ja or j == jb:
            continue
        if not unfold and not failed[j] and cross2(ex, ey, cx[j] - ax, cy[j] - ay) > 0.0:
            continue
        cx[j], cy[j] = unfold_corner(P, a, e3, L3, topo.face_vertices[s + j], ax, ay, ex, ey, L2)
        if fresh[j] >= 0:
            grow_uv[fresh[j], 0] = cx[j]
            grow_uv[fresh[j], 1] = cy[j]
    return n_grow


@kernel(nrt=False)
def _along_boundary(P, N, topo, store, grown, scratch, vc, n_grow, start, rem, max_faces):
    """Slide along the open boundary from the chart point ``(xx, xy)`` on boundary halfedge
    ``e`` (``start = (e, xx, xy)``) by the signed length ``rem`` (positive: the halfedge's own direction, the loop's
    order; negative: against it), crossing from boundary edge to boundary edge.

    Returns ``(face, u, v, n_grow)``: where it ends, on a boundary edge.
    """
    e, xx, xy = start
    cx, cy = scratch.cx, scratch.cy
    steps = 0
    while True:
        f = topo.corner_face[e]
        s = topo.face_offsets[f]
        n = topo.face_offsets[f + 1] - s
        n_grow = _fill_face(P, N, topo, store, grown, scratch, vc, f, -1, n_grow, False)
        ja = e - s
        jb = (ja + 1) % n
        ax = cx[ja]
        ay = cy[ja]
        bx = cx[jb]
        by = cy[jb]
        ex = bx - ax
        ey = by - ay
        L = np.sqrt(ex * ex + ey * ey)
        if L == 0.0:
            break
        ex /= L
        ey /= L
        if rem >= 0.0:
            left = np.sqrt((bx - xx) ** 2 + (by - xy) ** 2)
            if rem <= left or steps >= max_faces:
                xx += min(rem, left) * ex
                xy += min(rem, left) * ey
                break
            rem -= left
            xx = bx
            xy = by
            b = topo.face_vertices[s + jb]
            e = topo.vertex_corners[topo.vertex_offsets[b]]  # the boundary halfedge leaving b
        else:
            left = np.sqrt((xx - ax) ** 2 + (xy - ay) ** 2)
            if -rem <= left or steps >= max_faces:
                xx -= min(-rem, left) * ex
                xy -= min(-rem, left) * ey
                break
            rem += left
            xx = ax
            xy = ay
            a = topo.face_vertices[s + ja]
            e = topo.prev_corner[topo.vertex_corners[topo.vertex_offsets[a + 1] - 1]]  # the boundary halfedge into a
        steps += 1
    f = topo.corner_face[e]
    n = topo.face_offsets[f + 1] - topo.face_offsets[f]
    u, v, inside = locate_in_face(n, cx, cy, xx, xy, True)
    return f, u, v, n_grow


@kernel
def vertex_displacements(d, region_bases, falloffs, frames2d, frames3d):
    """Equations 5-7 for every active vertex, summed over the handles: each handle's
    displacement ``d[h]`` read in its region basis, ``(s, t) = (d·a1, d·a2)``, then
    ``falloff × (s a1' + t a2')`` in the vertex's chart coordinates (``frames2d``,
    (H, A, 2, 2)) and in 3D (``frames3d``, (H, A, 2, 3)).  Returns (A, 2) and (A, 3).
    (One pass, where numpy would make a dozen temporaries.)"""
    H, A = falloffs.shape[0], falloffs.shape[1]
    targets = np.zeros((A, 2))
    dp = np.zeros((A, 3))
    for h in range(H):
        s = d[h, 0] * region_bases[h, 0, 0] + d[h, 1] * region_bases[h, 0, 1] + d[h, 2] * region_bases[h, 0, 2]
        t = d[h, 0] * region_bases[h, 1, 0] + d[h, 1] * region_bases[h, 1, 1] + d[h, 2] * region_bases[h, 1, 2]
        for i in range(A):
            w = falloffs[h, i]
            for j in range(2):
                targets[i, j] += w * (s * frames2d[h, i, 0, j] + t * frames2d[h, i, 1, j])
            for j in range(3):
                dp[i, j] += w * (s * frames3d[h, i, 0, j] + t * frames3d[h, i, 1, j])
    return targets, dp


@kernel(nrt=False)
def _along_own_boundary(P, N, topo, store, grown, scratch, vc, tx, ty, max_faces):
    """A vertex on an open boundary: along the boundary by the target's part along its
    tangent (the bisector of its two boundary edges in the chart).  Returns ``(face, u, v)``."""
    p = vc.p
    h0 = topo.vertex_corners[topo.vertex_offsets[p]]
    a = topo.face_vertices[topo.next_corner[h0]]
    h_in = topo.prev_corner[topo.vertex_corners[topo.vertex_offsets[p + 1] - 1]]
    c = topo.face_vertices[h_in]
    ax = 0.0
    ay = 0.0
    qx = 0.0
    qy = 0.0
    for k in range(vc.c0, vc.c1):
        if store.chart_vertex[k] == a:
            ax = store.chart_uv[k, 0]
            ay = store.chart_uv[k, 1]
        if store.chart_vertex[k] == c:
            qx = store.chart_uv[k, 0]
            qy = store.chart_uv[k, 1]
    la = np.sqrt(ax * ax + ay * ay)
    lc = np.sqrt(qx * qx + qy * qy)
    gx = (ax / la if la > 0.0 else 0.0) - (qx / lc if lc > 0.0 else 0.0)
    gy = (ay / la if la > 0.0 else 0.0) - (qy / lc if lc > 0.0 else 0.0)
    lg = np.sqrt(gx * gx + gy * gy)
    rem = (tx * gx + ty * gy) / lg if lg > 0.0 else 0.0
    e0 = h0 if rem >= 0.0 else h_in
    f, u, v, _ = _along_boundary(P, N, topo, store, grown, scratch, vc, 0, (e0, 0.0, 0.0), rem, max_faces)
    return f, u, v


@kernel(nrt=False)
def _in_ring(topo, store, i, p, tx, ty, cx, cy):
    """The face round vertex ``p`` (active ``i``) that holds the target ``(tx, ty)`` in its
    1-ring chart: ``(face or -1, u, v, start)``, ``start`` the face a walk starts from.

    The face whose corner sector holds the target's direction is tried first: the sector
    test is a few cross products, locating in a face (for a quad an inverse bilinear map)
    is not, and the target is nearly always in that face."""
    chart_uv, ring_slots = store.chart_uv, store.ring_slots
    found = -1
    fu = 0.0
    fv = 0.0
    start_f = -1
    start_k = -1
    r = store.ring_offsets[i]
    for k in range(topo.vertex_offsets[p], topo.vertex_offsets[p + 1]):
        h = topo.vertex_corners[k]
        f = topo.corner_face[h]
        s = topo.face_offsets[f]
        n = topo.face_offsets[f + 1] - s
        j = h - s
        sa = ring_slots[r + (j + 1) % n]
        sb = ring_slots[r + (j + n - 1) % n]
        ax, ay = chart_uv[sa, 0], chart_uv[sa, 1]
        bx, by = chart_uv[sb, 0], chart_uv[sb, 1]
        ca = cross2(ax, ay, tx, ty)
        cb = cross2(tx, ty, bx, by)
        if cross2(ax, ay, bx, by) >= 0.0:
            in_sector = ca >= 0.0 and cb >= 0.0
        else:
            in_sector = ca >= 0.0 or cb >= 0.0
        if in_sector:
            start_f = f
            start_k = k
            fu, fv, inside = _in_ring_face(chart_uv, ring_slots, r, n, cx, cy, tx, ty)
            found = f if inside else -1
            break
        r += n
    if found < 0:
        # Not in the sector's face (a chart that folds): any other ring face.
        r = store.ring_offsets[i]
        for k in range(topo.vertex_offsets[p], topo.vertex_offsets[p + 1]):
            f = topo.corner_face[topo.vertex_corners[k]]
            n = topo.face_offsets[f + 1] - topo.face_offsets[f]
            if k != start_k:
                fu, fv, inside = _in_ring_face(chart_uv, ring_slots, r, n, cx, cy, tx, ty)
                if inside:
                    found = f
                    break
            r += n
    if start_f < 0:
        start_f = topo.corner_face[topo.vertex_corners[topo.vertex_offsets[p]]]
    return found, fu, fv, start_f


@kernel(nrt=False)
def _walk(P, N, face_normals, topo, store, grown, scratch, vc, start_f, tx, ty, rules):
    """Walk the segment from the chart origin to the target ``(tx, ty)`` through projected
    faces from face ``start_f``, growing the chart: ``(face, u, v, status, faces crossed,
    whether it crossed a crease)``."""
    cx, cy = scratch.cx, scratch.cy
    max_faces, boundary_slide = rules.max_faces, rules.boundary_slide
    f = start_f
    entry = -1
    t_entry = 0.0
    creased = False
    n_grow = 0
    steps = 0
    nf = fnormal(P, face_normals, topo.face_offsets, topo.face_vertices, f)  # the face's normal, handed on
    while True:
        s = topo.face_offsets[f]
        n = topo.face_offsets[f + 1] - s
        n_grow = _fill_face(P, N, topo, store, grown, scratch, vc, f, entry, n_grow, creased)
        if entry >= 0:
            u, v, inside = locate_in_face(n, cx, cy, tx, ty, False)
            if inside:
                return f, u, v, STATUS_OK, steps, creased
        # The exit: the edge the line 0 -> T crosses first beyond the entry.
        best_e, best_t = exit_edge(n, s, entry, t_entry, cx, cy, tx, ty)
        if best_e < 0 or best_t >= 1.0 or steps >= max_faces:
            # Numerically the target is here (or no way on): put it on this face.
            u, v, inside = locate_in_face(n, cx, cy, tx, ty, True)
            # Inside, or the segment ends before its next exit (so the target is in
            # this face and only the face coordinates failed to say so exactly).
            near = inside or (best_e >= 0 and best_t >= 1.0 and near_face(n, cx, cy, tx, ty))
            return f, u, v, STATUS_OK if near else STATUS_STALLED, steps, creased
        tw = topo.twin[best_e]
        if tw < 0:
            xx = best_t * tx
            xy = best_t * ty
            if boundary_slide:
                # What is left of the segment, projected on the boundary edge.
                j = best_e - s
                j2 = (j + 1) % n
                ex = cx[j2] - cx[j]
                ey = cy[j2] - cy[j]
                le = np.sqrt(ex * ex + ey * ey)
                rem = ((tx - xx) * ex + (ty - xy) * ey) / le if le > 0.0 else 0.0
                f, u, v, n_grow = _along_boundary(P, N, topo, store, grown, scratch, vc, n_grow, (best_e, xx, xy),
                                                  rem, max_faces)
            else:
                u, v, inside = locate_in_face(n, cx, cy, xx, xy, True)
            return f, u, v, STATUS_BOUNDARY, steps, creased
        g = topo.corner_face[tw]
        ng = fnormal(P, face_normals, topo.face_offsets, topo.face_vertices, g)
        if dot3(nf, ng) < CREASE_COS:
            creased = True
        f = g
        nf = ng
        entry = tw
        t_entry = best_t
        steps += 1


@kernel(nrt=False)
def _locate_vertex(P, N, face_normals, topo, store, grown, scratch, i, p, tx, ty, rules):
    """Locate the target ``(tx, ty)`` of active vertex ``i`` (mesh vertex ``p``, not on an
    open boundary) in its 1-ring chart or by a walk, then lift it off the flat face
    (:func:`_lift`) unless ``p`` sits on a crease or the walk crossed one (the chart is
    the unfolded faces' there): ``(face, u, v, status, faces crossed)``."""
    cx, cy = scratch.cx, scratch.cy
    basis = store.basis
    b1 = (basis[i, 0, 0], basis[i, 0, 1], basis[i, 0, 2])
    b2 = (basis[i, 1, 0], basis[i, 1, 1], basis[i, 1, 2])
    vc = VertexChart(i, p, store.chart_offsets[i], store.chart_offsets[i + 1], b1, b2, rules.mode)
    f, u, v, start_f = _in_ring(topo, store, i, p, tx, ty, cx, cy)
    ring = f >= 0
    st = STATUS_OK
    steps = 0
    creased = False
    if not ring:
        f, u, v, st, steps, creased = _walk(P, N, face_normals, topo, store, grown, scratch, vc, start_f, tx, ty,
                                            rules)
    if st == STATUS_OK and not creased and rules.mode == CHART_GEODESIC and not is_sharp(N, face_normals, topo, p):
        f, u, v = _lift(P, N, topo, store, grown, scratch, vc, (f, u, v), (tx, ty), ring)
    return f, u, v, st, steps


@kernel(nrt=False)
def _lift(P, N, topo, store, grown, scratch, vc, at, target, ring):
    """The target's place ``at = (f, u, v)`` on the flat face (its corners in the chart in
    ``scratch``; ``ring``: a face round the chart's vertex, placed by chords) lifted off
    the face (:func:`~meshslide.core.lift.lift_coords`): ``(face, u, v)``.

    Where the lifted solution lies beyond an edge of ``f`` (a target near the edge,
    whose point on the surface lies over the next face) it is looked for in the face
    across that edge, its corners put in the chart as the walk puts them; it is taken
    there if it lies in that face, and clamped onto the edge of ``f`` otherwise.
    """
    f, u, v = at
    cx, cy = scratch.cx, scratch.cy
    here = (row(P, vc.p), vnormal(P, N, topo, vc.p), (vc.b1, vc.b2))
    lift = scratch.lift
    u1, v1, side = lift_coords(P, N, topo, f, (u, v), here, (cx, cy), target, vc.mode, lift, ring)
    if side < 0:
        return f, u1, v1
    tw = topo.twin[topo.face_offsets[f] + side]
    if tw < 0:
        return f, u1, v1
    g = topo.corner_face[tw]
    _fill_face(P, N, topo, store, grown, scratch, vc, g, tw, 0, False)
    ng = topo.face_offsets[g + 1] - topo.face_offsets[g]
    ug, vg, _ = locate_in_face(ng, cx, cy, target[0], target[1], True)
    ug, vg, side_g = lift_coords(P, N, topo, g, (ug, vg), here, (cx, cy), target, vc.mode, lift, False)
    if side_g == -1:
        return g, ug, vg
    return f, u1, v1


@kernel(parallel=True)
def locate_targets(P, N, face_normals, topo, max_face_size, active, store, targets, rules, grown, n_threads):
    """Locate every active vertex's target ``targets[i]`` (chart coordinates) on the mesh,
    on ``n_threads`` threads: in the charts of ``store`` (a :class:`~meshslide.core.charts.ChartStore`),
    growing them into ``grown`` (a :class:`~meshslide.core.charts.GrownCharts`), by the
    ``rules`` (a :class:`LocateRules`).

    Three cases: a vertex on an open boundary moves along the boundary by its target's
    component along the boundary's tangent, so the outline stays an outline
    (:func:`_along_own_boundary`); a target in the 1-ring chart is located there
    (:func:`_in_ring`); any other is walked to (:func:`_walk`).  A target beyond the
    boundary stops on it, or with ``boundary_slide`` goes on along it by what is left of
    the segment, projected on the boundary edge it met.

    Returns
    -------
    face : (A,) int64
    coords : (A, 2) float64
    status : (A,) int8
    walked : (A,) int32
        Faces crossed beyond the 1-ring (0 when the target lies in the 1-ring).
    moved : (A, 3) float64
        The points on the mesh (``face``, ``coords`` evaluated).
    """
    face_offsets, face_vertices, corner_face, twin = topo.face_offsets, topo.face_vertices, topo.corner_face, topo.twin
    vertex_offsets, vertex_corners = topo.vertex_offsets, topo.vertex_corners
    chart_offsets, basis = store.chart_offsets, store.basis
    mode, max_faces = rules.mode, rules.max_faces
    A = active.size
    face_out = np.empty(A, np.int64)
    coords_out = np.empty((A, 2))
    status = np.zeros(A, np.int8)
    walked = np.zeros(A, np.int32)
    moved = np.empty((A, 3))
    # One worker a thread with its scratch, taking interleaved slices (_jit.worker_slices).
    n_workers, n_slices = worker_slices(A, n_threads)
    for worker in prange(n_workers):
        cx = np.empty(max_face_size)
        cy = np.empty(max_face_size)
        fresh = np.empty(max_face_size, np.int64)
        failed = np.empty(max_face_size, np.bool_)
        grow_v = np.empty(GROW_CAPACITY, np.int64)
        grow_uv = np.empty((GROW_CAPACITY, 2))
        cache = normals_cache()  # normals computed on the spot, this worker's
        lift = np.empty((max_face_size, 6))
        scratch = WalkScratch(cx, cy, fresh, failed, grow_v, grow_uv, cache, lift)
        for sl in range(worker, n_slices, n_workers):
            lo, hi = slice_bounds(sl, A, n_slices)
            for i in range(lo, hi):
                p = active[i]
                tx = targets[i, 0]
                ty = targets[i, 1]
                h0 = vertex_corners[vertex_offsets[p]]
                # The chart's rows are c0 to c1, passed as bounds: a view of them, and of
                # the basis, costs an atomic reference count each in a parallel loop.
                c0 = chart_offsets[i]
                c1 = chart_offsets[i + 1]
                if tx == 0.0 and ty == 0.0:
                    f = corner_face[h0]
                    u, v = corner_coords(face_offsets[f + 1] - face_offsets[f], h0 - face_offsets[f])
                    face_out[i] = f
                    coords_out[i, 0] = u
                    coords_out[i, 1] = v
                    continue
                if twin[h0] < 0:
                    b1 = (basis[i, 0, 0], basis[i, 0, 1], basis[i, 0, 2])
                    b2 = (basis[i, 1, 0], basis[i, 1, 1], basis[i, 1, 2])
                    vc = VertexChart(i, p, c0, c1, b1, b2, mode)
                    f, u, v = _along_own_boundary(P, N, topo, store, grown, scratch, vc, tx, ty, max_faces)
                    face_out[i] = f
                    coords_out[i, 0] = u
                    coords_out[i, 1] = v
                    status[i] = STATUS_BOUNDARY
                    continue
                f, u, v, st, steps = _locate_vertex(P, N, face_normals, topo, store, grown, scratch, i, p, tx, ty,
                                                    rules)
                face_out[i] = f
                coords_out[i, 0] = u
                coords_out[i, 1] = v
                status[i] = st
                walked[i] = steps
            # The points on the mesh, here while the slice is at hand (a pass and a
            # kernel call fewer).
            for i in range(lo, hi):
                moved[i, 0], moved[i, 1], moved[i, 2] = point_on_face(P, face_offsets, face_vertices, face_out[i],
                                                                      coords_out[i, 0], coords_out[i, 1])
    return face_out, coords_out, status, walked, moved
