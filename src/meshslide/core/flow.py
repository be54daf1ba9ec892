"""The fold-free slide: the paper's construction as a flow over the surface.

The paper's map sends each active vertex ``x`` to ``exp_x(f(|x - P0| / r) · T(d))`` in one
jump.  It is one-to-one only while ``|d| · max|f'| / r < 1`` (``|d| < r / 1.5`` for the
cubic falloff): beyond that the vertices near the handle overtake those ahead of them
and the faces between turn over.  The *flow* of the same construction moves the handle
along the paper's slide of the handle (the geodesic from ``P0`` with velocity ``d``) and,
at every moment ``s``, every point with the velocity ``f(dist(x, H(s)) / r) · T(H'(s))``:
the falloff round the handle's *current* place, the handle's velocity carried to ``x``
as the region basis is carried.  The flow of a smooth tangent field is one-to-one at
every time, so it does not fold at any ``|d|``; as ``|d| → 0`` it agrees with the paper's
slide to first order, and the handle lands where the paper's slide puts it.

Numerically (:func:`flow`): the flow is taken in sub-steps, each the paper's slide
(:class:`~meshslide.core.space.DeformationSpace`) of the handle's step on the current
positions, small enough to be one-to-one (``|step| · slope <= STEP_SLOPE``, the slope the
falloff's steepest over the radius, or the painted map's steepest over an edge; shorter
as the travel grows beyond ``TRAVEL_SLOPE / slope``), each vertex's step traced on the
input surface from where it lies (:mod:`~meshslide.core.trace`), so no step drifts off
it.  The handle's step is carried from one step to the next by the minimal rotation
between the handle's normals: the discrete parallel transport of its velocity, so its
path is the surface's straightest.  With painted weights, the weight at a vertex is the
painted map interpolated where the vertex lies on the input surface (the map is a field
on the surface, not a label on the vertex), so the field, and its flow, stay smooth.

A mesh cannot always follow the smooth flow (a sliver, the skin the flow bunches in
front of the handle, a carried frame that turns fast round a tight feature), so every
step is guarded (:mod:`~meshslide.core.guard`): no step turns a face over, where only a
handle's step would mend a face the whole step is taken shorter, and further steps (up
to ``CATCH_UP`` times the count) make up the rest, so the handle's path stays the paper's
slide of the handle; handles jammed for two steps end the flow.  The vertices the guard
touched are reported (``SlideResult.held``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..mesh import Mesh
from ..mesh.evaluate import corner_weights, face_weights
from .._jit import kernel, threads_for
from .charts import CHARTS
from .falloff import falloff_slope
from .space import MAX_WALK_FACES, STATUS_OK, DeformationSpace, Handle, SlideResult
from .strokes import AUTO_STEP_EDGES, state_after, take_back, home_locations
from .trace import trace_steps

__all__ = ["flow", "weights_field", "flow_steps", "turned_corners", "face_corners", "home_state", "STEP_SLOPE",
           "MAX_FLOW_STEPS", "CATCH_UP"]

# A sub-step moves the handle by at most STEP_SLOPE / slope: half of what would make the
# step's own map fold on a plane (slope · |step| < 1), so every step is well inside the
# one-to-one range and the landing points' chart walks stay short.
STEP_SLOPE = 0.5
# Beyond a travel of TRAVEL_SLOPE / slope (2 r for the cubic) the steps get shorter as the
# travel grows: the flow is a snowplow, the points ahead of the handle approach it (as
# r² / 3s on a plane), and steps of r / 3 that follow it to 3 r leave a face of a plane
# grid at zero area by 4 r (with steps shorter in proportion to the travel: 1.3 % of its
# area at 5 r, where 120 steps give 1.5 %).
TRAVEL_SLOPE = 3.0
# A slide of up to 96 sub-steps: a constant falloff (a rigid slide of the ball) has no
# finite slope, and the guard, not the step count, keeps its rim from folding.
MAX_FLOW_STEPS = 96
# A step's landing points are taken back to the input surface searched one ring of faces
# round where their landing face's corners lie: a step moves a vertex by a fraction of
# its region, and two rings (what a whole stroke needs) would be a third of a step's cost.
TAKE_BACK_RINGS = 1
# The steps a flow may add to catch its handles up, in multiples of its step count.
CATCH_UP = 3


@kernel
def _fan_faces(vertex_offsets, vertex_corners, corner_face, verts, n_faces):
    """The faces round ``verts``, sorted, each once."""
    mark = np.zeros(n_faces, np.bool_)
    m = 0
    for v in verts:
        for k in range(vertex_offsets[v], vertex_offsets[v + 1]):
            f = corner_face[vertex_corners[k]]
            if not mark[f]:
                mark[f] = True
                m += 1
    out = np.empty(m, np.int64)
    j = 0
    for f in range(n_faces):
        if mark[f]:
            out[j] = f
            j += 1
    return out


@kernel
def _orientations(P, N, face_offsets, face_vertices, next_corner, prev_corner, vface, vcoords, faces, max_face):
    """Each face's vector area (Newell) against the sum of the surface's normals where its
    corners lie (``N`` interpolated at ``(vface, vcoords)``), (F,), and each of its corner
    triangles against that sum, (C,) in the faces' corner order."""
    F = faces.size
    C = 0
    for j in range(F):
        C += face_offsets[faces[j] + 1] - face_offsets[faces[j]]
    corner = np.empty(C)
    area = np.empty(F)
    w = np.empty(max_face)
    o = 0
    for j in range(F):
        f = faces[j]
        s = face_offsets[f]
        n = face_offsets[f + 1] - s
        nx = ny = nz = 0.0
        ax = ay = az = 0.0
        for c in range(s, s + n):
            v = face_vertices[c]
            g = vface[v]
            gs = face_offsets[g]
            gn = face_offsets[g + 1] - gs
            face_weights(gn, vcoords[v, 0], vcoords[v, 1], w)
            for k in range(gn):
                u = face_vertices[gs + k]
                nx += w[k] * N[u, 0]
                ny += w[k] * N[u, 1]
                nz += w[k] * N[u, 2]
            b = face_vertices[next_corner[c]]
            ax += 0.5 * (P[v, 1] * P[b, 2] - P[v, 2] * P[b, 1])
            ay += 0.5 * (P[v, 2] * P[b, 0] - P[v, 0] * P[b, 2])
            az += 0.5 * (P[v, 0] * P[b, 1] - P[v, 1] * P[b, 0])
        area[j] = ax * nx + ay * ny + az * nz
        for c in range(s, s + n):
            v = face_vertices[c]
            b = face_vertices[next_corner[c]]
            a = face_vertices[prev_corner[c]]
            ex, ey, ez = P[b, 0] - P[v, 0], P[b, 1] - P[v, 1], P[b, 2] - P[v, 2]
            fx, fy, fz = P[a, 0] - P[v, 0], P[a, 1] - P[v, 1], P[a, 2] - P[v, 2]
            corner[o] = (ey * fz - ez * fy) * nx + (ez * fx - ex * fz) * ny + (ex * fy - ey * fx) * nz
            o += 1
    return corner, area


def weights_field(reference: Mesh, weights: np.ndarray, face: np.ndarray, coords: np.ndarray) -> np.ndarray:
    """The painted map (a per-vertex field on the reference) at each vertex's place on it."""
    t = reference.topology
    live = face >= 0
    out = np.asarray(weights, dtype=np.float64).copy()
    w, ids = corner_weights(t.face_offsets, face[live], coords[live], int(t.max_face_size))
    vals = np.where(ids >= 0, out[t.face_vertices[np.maximum(ids, 0)]], 0.0)
    out[live] = np.clip(np.einsum("nj,nj->n", w, vals), 0.0, 1.0)
    return out


def _slope(reference: Mesh, h: Handle) -> float:
    """The steepest change of a handle's field per unit length: the falloff's over its
    radius, or the painted map's over the edges of the region."""
    if h.weights is None:
        return falloff_slope(h.falloff) / float(h.radius)
    w = np.asarray(h.weights, dtype=np.float64)
    t = reference.topology
    a = t.face_vertices
    b = t.face_vertices[t.next_corner]
    dw = np.abs(w[a] - w[b])
    live = dw > 0
    if not live.any():
        return 0.0
    P = reference.vertices
    length = np.linalg.norm(P[a[live]] - P[b[live]], axis=1)
    return float(np.max(dw[live] / np.maximum(length, 1e-300)))


def flow_steps(space: DeformationSpace, d: np.ndarray, handles: Sequence[Handle], minimum: int = 1) -> int:
    """The number of sub-steps for the flow of ``space`` by ``d`` ((H, 3)): each one-to-one
    with room to spare (``|step| · slope <= STEP_SLOPE``, shorter in proportion to the travel
    beyond ``TRAVEL_SLOPE / slope``) and at most ``AUTO_STEP_EDGES`` of the region's edges
    long, and at least ``minimum``."""
    N = space.normals
    need = float(minimum)
    ring = np.hypot(space.chart_uv[:, 0], space.chart_uv[:, 1])
    edge = float(ring[ring > 0].mean()) if np.any(ring > 0) else 0.0
    for k, h in enumerate(handles):
        n = N[space.handles[k]]
        length = float(np.linalg.norm(d[k] - (d[k] @ n) * n))
        slope = _slope(space.mesh, h)
        if math.isfinite(slope) and slope > 0:
            need = max(need, length * slope / STEP_SLOPE * max(1.0, length * slope / TRAVEL_SLOPE))
        if edge > 0:
            need = max(need, length / (AUTO_STEP_EDGES * edge))
    return int(min(max(minimum, math.ceil(need - 1e-9)), max(MAX_FLOW_STEPS, minimum)))


def face_corners(reference: Mesh, faces: np.ndarray):
    """The corners of ``faces`` in order, (c,), and the index into ``faces`` of each."""
    t = reference.topology
    lo = t.face_offsets[faces]
    sizes = t.face_offsets[faces + 1] - lo
    owner = np.repeat(np.arange(faces.size), sizes)
    corners = np.repeat(lo, sizes) + (np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes))
    return corners, owner


def turned_corners(reference: Mesh, P: np.ndarray, face: np.ndarray, coords: np.ndarray, faces: np.ndarray):
    """The orientation of every corner triangle and of each of ``faces`` at positions ``P``.

    Returns ``(corner, face)``: (c,) the corners' ``(next - v) × (prev - v)`` against their
    face's normal, in the faces' corner order (:func:`face_corners`), and (F,) each face's
    vector area against that normal (``<= 0`` is a fold, as ``SlideResult.quality`` tests).
    The face's normal is the sum of the surface's normals where its corners lie: the
    reference's vertex normals interpolated at each vertex's ``(face, coords)``, continuous
    as a vertex crosses from face to face (a vertex at home has its own normal).  Each
    corner is taken against its face's normal, not its own: where the surface turns
    sharply within a face (Spot's horns: 77° between the corners' normals), a corner's
    own normal lies nearly in its corner triangle's plane, and a sound step of a vertex
    to the next face would read as a turn.
    """
    t = reference.topology
    return _orientations(P, reference.vertex_normals, t.face_offsets, t.face_vertices, t.next_corner, t.prev_corner,
                         face, coords, np.ascontiguousarray(faces, dtype=np.int64), int(t.max_face_size))


def touched_faces(reference: Mesh, vertices: np.ndarray) -> np.ndarray:
    t = reference.topology
    return _fan_faces(t.vertex_offsets, t.vertex_corners, t.corner_face, np.ascontiguousarray(vertices, np.int64),
                      t.face_offsets.size - 1)


def flow(reference: Mesh, state, handles: Sequence[Handle], d, options: dict, steps: int | None = None,
         first: DeformationSpace | None = None, guard: bool = True):
    """The fold-free slide of ``handles`` by ``d`` ((H, 3)) from ``state``, on ``reference``.

    Parameters
    ----------
    reference : Mesh
        The input surface: every position stays on it.
    state : (P, face, face_coords)
        Where the vertices are ((V, 3)) and their places on ``reference`` ((V,), (V, 2)).
    handles : sequence of Handle
        The handles with their radius, falloff or painted weights (a field on the reference).
    d : (H, 3) float64
        Each handle's displacement (its part in the handle's tangent plane counts).
    options : dict
        ``chart``, ``transport``, ``region``, ``boundary`` for each step's space.
    steps : int, optional
        The least number of sub-steps (the count is automatic, :func:`flow_steps`).
    first : DeformationSpace, optional
        The space of the first step, already built on ``P`` (a brush's mouse-down).
    guard : bool
        Hold back the vertices whose step would turn a face over (default).

    Returns
    -------
    result : SlideResult
        Relative to ``reference``: ``active`` every vertex any step moved, ``falloff`` the
        largest it had, ``displacement`` the sum of its steps, ``held`` the vertices the
        guard held back at some step.
    state : the new ``(P, face, face_coords)``.
    """
    from .guard import guarded_step  # the guard uses this module's kernels

    handles = list(handles)
    P0 = state[0]
    mesh = reference.with_positions(P0) if first is None else first.mesh
    space = first if first is not None else DeformationSpace.from_handles(mesh, _step_handles(reference, state, handles),
                                                                         **options)
    hv = np.asarray(space.handles, dtype=np.int64)
    n_prev = space.normals[hv].copy()
    step = np.asarray(d, dtype=np.float64) - np.einsum("hj,hj->h", d, n_prev)[:, None] * n_prev
    k = flow_steps(space, step, handles, 1 if steps is None else int(steps))
    step = step / k
    V = reference.n_vertices
    ever = np.zeros(V, bool)
    held = np.zeros(V, bool)
    fall = np.zeros(V)
    dsum = np.zeros((V, 3))
    status = np.zeros(V, np.int8)
    walked = np.zeros(V, np.int32)
    home = home_of(reference, state)
    full = np.linalg.norm(step, axis=1)
    left = full * k  # what each handle has still to travel
    j = stuck = 0
    while j < k or (guard and j < k + CATCH_UP * max(k, 1) and np.any(left > 1e-9 * full * k)):
        # A step taken shorter or held back leaves its handle short; the flow takes more
        # steps (up to CATCH_UP times as many again) until every handle has travelled the
        # whole way.
        if j:
            space = DeformationSpace.from_handles(reference.with_positions(state[0]),
                                                  _step_handles(reference, state, handles), **options)
            n_now = space.normals[hv]
            step = np.stack([_min_rotate(step[i], n_prev[i], n_now[i]) for i in range(hv.size)])
            n_prev = n_now.copy()
        j += 1
        length = np.linalg.norm(step, axis=1)
        want = np.minimum(full, np.maximum(left, 0.0))
        step = step * np.where(length > 0, want / np.maximum(length, 1e-300), 0.0)[:, None]
        act = space.active
        targets, dp = space._targets(step)
        t = np.ones(act.size)
        located = {}  # the boundary's places for this step's targets, for the guard's rounds too
        back, new_state = flow_step(reference, state, space, targets, dp, t, located=located)
        hl = np.searchsorted(act, hv)
        planned = np.linalg.norm(dp[hl], axis=1)
        if guard:
            back, new_state, dp, changed = guarded_step(reference, state, space, targets, dp, back, new_state, home,
                                                        located)
            held[act[changed]] = True
        taken = np.where(planned > 0, np.linalg.norm(dp[hl], axis=1) / np.maximum(planned, 1e-300), 1.0)
        left -= taken * want
        # Handles that did not move in two steps running are jammed (the skin in front of
        # them compressed as far as the mesh lets it): further steps would repeat this one.
        stuck = stuck + 1 if np.all(taken == 0.0) else 0
        if stuck >= 2:
            break
        ever[act] = True
        fall[act] = np.maximum(fall[act], space.falloff)
        dsum[act] += dp
        status[act] = np.maximum(status[act], back.status)
        walked[act] += back.walked
        state = new_state
    active = np.flatnonzero(ever)
    P, face, coords = state
    base = None if P0 is reference.vertices else P0
    out = SlideResult(P[active], active, face[active], coords[active], fall[active], dsum[active], status[active],
                      walked[active], reference, base=base, held=np.flatnonzero(held))
    return out, state


def flow_step(reference, state, space, targets, dp, t, prev=None, redo=None, located=None):
    """One sub-step of the vertices of ``space`` by ``t`` (A,) of their displacements, on
    the reference: each traced from where it lies (:mod:`~meshslide.core.trace`, about a
    microsecond a vertex), the boundary's vertices and any whose trace did not finish by
    the space's own slide taken back onto the reference (which moves them along their
    boundary, or stops or slides them as ``boundary=`` says).  Returns the step's result
    relative to the reference and the new state; a vertex with ``t == 0`` keeps its place
    exactly.  Given ``prev`` (a result of this step) and ``redo`` (local ids whose ``t``
    changed since), only those vertices are traced again: the guard's rounds change a few.
    ``located``: a dict that keeps, for these ``targets``, the places of the vertices the
    space's slide took back (:func:`edge_places`), so the guard's rounds do not slide the
    whole region again for a vertex whose part ``t`` it has already slid."""
    act = space.active
    P, home_f, home_c = state
    tp = reference.topology
    step = dp * t[:, None]
    idx = np.arange(act.size) if prev is None else np.asarray(redo, dtype=np.int64)
    ids = act[idx]
    with threads_for(idx.size, 1e-6, 1):
        f_i, c_i, s_i, w_i = trace_steps(
            reference.vertices, reference.vertex_normals, tp.arrays, tp.max_face_size,
            np.ascontiguousarray(home_f[ids]), np.ascontiguousarray(home_c[ids]),
            np.ascontiguousarray(space.normals[ids]), np.ascontiguousarray(step[idx]), 1, CHARTS[space.chart],
            MAX_WALK_FACES)
    edge = tp.boundary_vertex[ids] | (s_i != STATUS_OK)
    if edge.any():
        f_i[edge], c_i[edge], s_i[edge] = edge_places(reference, state, space, targets, t, step, idx[edge],
                                                      {} if located is None else located)
    still = t[idx] == 0.0
    f_i[still] = home_f[ids[still]]
    c_i[still] = home_c[ids[still]]
    m_i = reference.evaluate(f_i, c_i)
    m_i[still] = P[ids[still]]
    if prev is None:
        face, coords, status, crossed, moved = f_i, c_i, s_i, w_i, m_i
    else:
        face, coords = prev[0].face.copy(), prev[0].face_coords.copy()
        status, crossed, moved = prev[0].status.copy(), prev[0].walked.copy(), prev[0].moved.copy()
        face[idx], coords[idx], status[idx], crossed[idx], moved[idx] = f_i, c_i, s_i, w_i, m_i
    res = SlideResult(moved, act, face, coords, space.falloff, step, status, crossed, reference, base=P)
    return res, state_after(state, act, moved, face, coords)


def edge_places(reference, state, space, targets, t, step, e, located):
    """The places on the reference of the vertices ``e`` (local ids) by the space's own
    slide of ``t`` of their ``targets``, taken back onto the reference: (face, coords,
    status).  The slide is of the whole region (about 1 us a vertex); each vertex's place
    depends on its own target and part only, so ``located`` ({part: (known, face, coords,
    status)}, each (A,)) keeps the places of every part slid for these targets, and a
    vertex found there is not slid again."""
    act = space.active
    te = t[e]
    face = np.zeros(e.size, np.int64)
    coords = np.zeros((e.size, 2))
    status = np.zeros(e.size, np.int8)
    need = np.ones(e.size, bool)
    for part, (known, kf, kc, ks) in located.items():
        hit = need & (te == part) & known[e]
        face[hit], coords[hit], status[hit] = kf[e[hit]], kc[e[hit]], ks[e[hit]]
        need &= ~hit
    if need.any():
        whole = space._locate(np.ascontiguousarray(targets * t[:, None]), step)
        m = e[need]
        # Only those vertices are taken back (the search a vertex is most of a step's cost).
        sub = SlideResult(whole.moved[m], act[m], whole.face[m], whole.face_coords[m], whole.falloff[m],
                          whole.displacement[m], whole.status[m], whole.walked[m], whole.mesh)
        back, _ = take_back(reference, state, sub, TAKE_BACK_RINGS)
        face[need], coords[need], status[need] = back.face, back.face_coords, back.status
        for part in np.unique(te[need]):
            if part not in located:
                located[part] = (np.zeros(act.size, bool), np.zeros(act.size, np.int64), np.zeros((act.size, 2)),
                                 np.zeros(act.size, np.int8))
            known, kf, kc, ks = located[part]
            w = te[need] == part
            known[m[w]], kf[m[w]], kc[m[w]], ks[m[w]] = True, back.face[w], back.face_coords[w], back.status[w]
    return face, coords, status


def _step_handles(reference: Mesh, state, handles: Sequence[Handle]):
    """The handles of one step: painted weights read where the vertices now lie."""
    out = []
    for h in handles:
        if h.weights is None:
            out.append(h)
        else:
            out.append(Handle(h.vertex, h.radius, h.falloff, weights_field(reference, h.weights, state[1], state[2])))
    return out


def _min_rotate(a, n1, n2):
    """``a`` turned by the minimal rotation taking unit ``n1`` to ``n2``."""
    c = float(n1 @ n2)
    if c <= -1.0 + 1e-12:
        return a
    v = _cross(n1, n2)
    return a + _cross(v, a) + _cross(v, _cross(v, a)) / (1.0 + c)


def _cross(a, b):
    """``np.cross`` of two 3-vectors, the same products and differences, without its
    general-axis set-up (a tenth of a millisecond a call, three calls a handle a step)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def home_of(reference: Mesh, state):
    """Where each vertex's own corner is on the reference (the input's normals at rest): the
    state's places when its vertices are at home, as for a slide of the input."""
    return (state[1], state[2]) if state[0] is reference.vertices else home_locations(reference)


def home_state(mesh: Mesh):
    """The state of a mesh whose vertices are where they are: positions and home places."""
    face, coords = home_locations(mesh)
    return mesh.vertices, face, coords
