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
from ..mesh.evaluate import corner_weights
from .falloff import falloff_slope
from .flow_step import flow_step, home_of
from .guard import guarded_step
from .limits import AUTO_STEP_EDGES
from .result import Handle, SlideResult

__all__ = ["flow", "weights_field", "flow_steps", "STEP_SLOPE", "MAX_FLOW_STEPS", "CATCH_UP"]

# A sub-step moves the handle by at most STEP_SLOPE / slope: half of what would make the
# step's own map fold on a plane (slope · |step| < 1), so every step is well inside the
# one-to-one range and the landing points' chart walks stay short.
STEP_SLOPE = 0.5
# Beyond a travel of TRAVEL_SLOPE / slope (2 r for the cubic) the steps get shorter as the
# travel grows: the flow is a snowplow, the points ahead of the handle approach it (as
# r² / 3s on a plane), and steps of a constant length leave the faces ahead of it at
# zero area where shorter ones keep them open (docs/algorithm.md, measurements behind the kernels).
TRAVEL_SLOPE = 3.0
# A slide of up to 96 sub-steps: a constant falloff (a rigid slide of the ball) has no
# finite slope, and the guard, not the step count, keeps its rim from folding.
MAX_FLOW_STEPS = 96
# The steps a flow may add to catch its handles up, in multiples of its step count.
CATCH_UP = 3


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


def flow_steps(space, d: np.ndarray, handles: Sequence[Handle], minimum: int = 1) -> int:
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


def flow(reference: Mesh, state, handles: Sequence[Handle], d, options: dict, steps: int | None = None,
         first=None, guard: bool = True, build=None):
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
    build : callable, optional
        ``build(mesh, handles, **options)``, the space of each step
        (``DeformationSpace.from_handles``); ``type(first).from_handles`` by default.
        The flow is given it, so that the space can offer the flow as its fold-free mode.

    Returns
    -------
    result : SlideResult
        Relative to ``reference``: ``active`` every vertex any step moved, ``falloff`` the
        largest it had, ``displacement`` the sum of its steps, ``held`` the vertices the
        guard held back at some step.
    state : the new ``(P, face, face_coords)``.
    """
    if build is None:
        build = type(first).from_handles
    handles = list(handles)
    P0 = state[0]
    mesh = reference.with_positions(P0) if first is None else first.mesh
    space = first if first is not None else build(mesh, _step_handles(reference, state, handles), **options)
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
            space = build(reference.with_positions(state[0]), _step_handles(reference, state, handles), **options)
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


