"""Strokes one after another, and large slides in steps, without drift off the surface.

A slide lands every vertex on the surface it was computed on.  A second slide computed
on the first one's result lands on *that* mesh's faces, which are chords of the
original surface: on a curved patch they cut its corners by about ``h²κ/8`` (h the edge,
κ the curvature), and stroke after stroke the surface shrinks.  :class:`Strokes` keeps
the original mesh as the reference and every vertex's place on it (its face and face
coordinates, the sliding map); each stroke is computed on the current positions as
the paper's brush does, and its landing points are then taken back to the reference
surface — the closest point of the reference faces round the landing face's corners —
so that the vertices never leave the original surface, however many strokes, and
undo and redo restore the previous positions exactly.

A slide can also be made in parts (``steps=k``, :mod:`~meshslide.core.trace`): the first
``1/k`` of each vertex's displacement through the vertex's own chart as the paper does,
the rest traced on the surface from where that landed, the local parameterization
re-built at every landing point and the direction carried along.  As ``k`` grows the
result converges (the changes from ``k`` to ``2k`` halve); ``"auto"`` takes one part
while the longest vertex displacement is within four edge lengths, more beyond.
"""

from __future__ import annotations

import math
import threading
import weakref

import numpy as np

from .._jit import kernel, prange, threads_for
from ..errors import SlideError
from ..mesh import Mesh
from .displace import corner_coords
from .charts import CHARTS
from .falloff import Falloff
from .space import (MAX_STEPS, MAX_WALK_FACES, STATUS_OK, DeformationSpace, Handle, SlideResult,
                    check_displacements, check_steps)
from .closest import closest_on_face
from .trace import trace_steps

__all__ = ["Strokes", "slide", "reproject", "home_locations", "auto_steps", "displace_in_parts", "AUTO_STEP_EDGES"]

# Faces a landing point's search takes in: its seeds (the faces where the corners of
# the face it landed on lie on the reference) and this many rings of faces round them.
SEARCH_RINGS = 2
MAX_CANDIDATES = 512


@kernel(nrt=False)
def _add_unique(cand, m, f):
    """Append face ``f`` to the first ``m`` candidates unless it is there (or they are full)."""
    for j in range(m):
        if cand[j] == f:
            return m
    if m < cand.size:
        cand[m] = f
        m += 1
    return m


@kernel  # serial: a koala stroke's take-back costs the same on one thread; compiles 3x faster
def _reproject(P, face_offsets, face_vertices, corner_face, twin, X, seed_offsets, seeds, rings):
    n = X.shape[0]
    face = np.full(n, -1, np.int64)
    coords = np.zeros((n, 2))
    dist = np.full(n, np.inf)
    for i in prange(n):
        cand = np.empty(MAX_CANDIDATES, np.int64)
        m = 0
        for k in range(seed_offsets[i], seed_offsets[i + 1]):
            if seeds[k] >= 0:
                m = _add_unique(cand, m, seeds[k])
        lo = 0
        for _ in range(rings):
            hi = m
            for j in range(lo, hi):
                f = cand[j]
                for c in range(face_offsets[f], face_offsets[f + 1]):
                    if twin[c] >= 0:
                        m = _add_unique(cand, m, corner_face[twin[c]])
            lo = hi
        for j in range(m):
            f = cand[j]
            u, v, e = closest_on_face(P, face_offsets, face_vertices, f, X[i, 0], X[i, 1], X[i, 2])
            if e < dist[i]:
                dist[i] = e
                face[i] = f
                coords[i, 0] = u
                coords[i, 1] = v
        dist[i] = math.sqrt(dist[i])
    return face, coords, dist


def reproject(reference: Mesh, points, seed_offsets, seeds, rings: int = SEARCH_RINGS):
    """The closest point of the reference surface to each point, searched over the faces
    ``seeds[seed_offsets[i]:seed_offsets[i+1]]`` and ``rings`` rings of faces round them.

    Returns ``(face, face_coords, distance)``; the point on the reference is
    ``reference.evaluate(face, face_coords)``.  The search is local (a landing point is
    within a face or two of where its neighbours lie on the reference), so its cost
    follows the points, not the mesh.
    """
    t = reference.topology
    X = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    with threads_for(X.shape[0], 1e-6, 1):  # a local search a point, one loop
        return _reproject(reference.vertices, t.face_offsets, t.face_vertices, t.corner_face, t.twin, X,
                          np.ascontiguousarray(seed_offsets, dtype=np.int64),
                          np.ascontiguousarray(seeds, dtype=np.int64), int(rings))


@kernel
def _homes(face_offsets, vertex_offsets, vertex_corners, corner_face):
    V = vertex_offsets.size - 1
    face = np.full(V, -1, np.int64)
    coords = np.zeros((V, 2))
    for v in range(V):
        if vertex_offsets[v + 1] == vertex_offsets[v]:
            continue
        h = vertex_corners[vertex_offsets[v]]
        f = corner_face[h]
        face[v] = f
        coords[v, 0], coords[v, 1] = corner_coords(face_offsets[f + 1] - face_offsets[f], h - face_offsets[f])
    return face, coords


# Home places depend on the connectivity alone: kept per topology (on the ICT head they
# take 3.6 ms, a fifth of a fold-free slide of 300 vertices).
_HOMES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_HOMES_LOCK = threading.Lock()


def home_locations(mesh: Mesh):
    """Every vertex's place on its own mesh as a sliding map: a face of its fan and the
    face coordinates of its corner there ((V,) face, -1 for an unreferenced vertex, and
    (V, 2) coordinates, read-only); ``mesh.evaluate`` gives the vertices back bit for bit."""
    t = mesh.topology
    with _HOMES_LOCK:
        kept = _HOMES.get(t)
    if kept is None:
        kept = _homes(t.face_offsets, t.vertex_offsets, t.vertex_corners, t.corner_face)
        for a in kept:
            a.setflags(write=False)
        with _HOMES_LOCK:
            _HOMES[t] = kept
    return kept


# "auto": one part for every this many edge lengths of the longest vertex displacement.
# One part (the vertex's own chart) is measured accurate well beyond this (0.05 % mean
# at |d| = r on the sphere); the parts make long slides converge on any surface, at
# about a microsecond a vertex each.
AUTO_STEP_EDGES = 4.0


def auto_steps(space: DeformationSpace, d) -> int:
    """The automatic part count for the displacement ``d`` of ``space``'s handle: one while
    the longest vertex displacement is at most ``AUTO_STEP_EDGES`` of the region's edges
    (the chart of a vertex reaches that far with a few grown faces), more beyond."""
    longest = space.reach(d)
    space.check_reach(longest)
    edge = space.edge_length
    if edge <= 0.0:
        return 1
    return min(MAX_STEPS, max(1, int(np.ceil(longest / (AUTO_STEP_EDGES * edge) - 1e-9))))


class Strokes:
    """Slides one after another on one surface: the brush's stroke history.

    Parameters
    ----------
    mesh : Mesh
        The reference surface.  Every stroke keeps every vertex on it.
    **options
        ``chart``, ``transport``, ``region``, ``boundary`` for every stroke's
        :class:`DeformationSpace`.

    Attributes
    ----------
    reference : Mesh
    positions : (V, 3) float64, read-only
        The current positions; each active vertex of every stroke so far lies on the
        reference surface, at ``reference.evaluate(face[v], face_coords[v])``.
    face : (V,) int64
    face_coords : (V, 2) float64
        The sliding map of every vertex to the reference (the composition of all the
        strokes' maps).
    """

    def __init__(self, mesh: Mesh, *, history: int | None = None, **options):
        if not isinstance(mesh, Mesh):
            raise SlideError(f"mesh must be a meshslide.Mesh; got {type(mesh).__name__}")
        unknown = set(options) - {"chart", "transport", "region", "boundary"}
        if unknown:
            raise SlideError(f"unknown options {sorted(unknown)}; expected chart, transport, region, boundary")
        self.reference = mesh
        self.options = dict(options)
        self.history = history
        face, coords = home_locations(mesh)
        self._state = (mesh.vertices, _frozen(face), _frozen(coords))
        self._undo: list = []
        self._redo: list = []

    @property
    def positions(self) -> np.ndarray:
        return self._state[0]

    @property
    def face(self) -> np.ndarray:
        return self._state[1]

    @property
    def face_coords(self) -> np.ndarray:
        return self._state[2]

    @property
    def mesh(self) -> Mesh:
        """The reference mesh at the current positions."""
        return self.reference.with_positions(self.positions)

    def stroke(self, handle, displacement, radius=None, falloff="cubic", weights=None, *,
               steps="auto", fold_free: bool = False) -> SlideResult:
        """Slide the current positions round ``handle`` by ``displacement``, onto the reference.

        Parameters are those of :func:`meshslide.slide`, ``steps`` and ``fold_free``
        included.  The result's sliding map refers to the reference mesh; its
        ``positions`` are every vertex's new position.  With ``fold_free=True`` painted
        ``weights`` are a field on the reference: each step reads them where the
        vertices then lie.
        """
        k = check_steps(steps)
        d = check_displacements(displacement, 1)
        if fold_free:
            from .flow import flow, weights_field
            from .region import check_weights

            field = None
            if weights is not None:
                weights = check_weights(weights, self.reference.n_vertices)
                field = weights_field(self.reference, weights, self.face, self.face_coords)
            space = DeformationSpace(self.mesh, handle, radius, falloff, field, **self.options)
            specs = [Handle(space.handle, radius, falloff, weights)]
            res, state = flow(self.reference, self._state, specs, d, self.options, k, first=space)
        else:
            space = DeformationSpace(self.mesh, handle, radius, falloff, weights, **self.options)
            res, state = _stepped(self.reference, self._state, space, d[0], k)
        self._push(state)
        return res

    def _check_current(self, result: SlideResult) -> None:
        if result.mesh.topology is not self.reference.topology or not np.array_equal(result.mesh.vertices,
                                                                                     self.positions):
            raise SlideError("take_back and commit take a slide computed on this history's current mesh (Strokes.mesh)")

    def take_back(self, result: SlideResult) -> SlideResult:
        """A slide computed on :attr:`mesh` (a brush's drag, a gather) with its landing
        points taken back onto the reference: its sliding map then refers to the
        reference and its positions lie on it.  Changes nothing; :meth:`commit` does."""
        self._check_current(result)
        return take_back(self.reference, self._state, result)[0]

    def commit(self, result: SlideResult) -> SlideResult:
        """Make a slide the current state: one computed on :attr:`mesh`, or one that
        :meth:`take_back` returned (committed as it is, so the positions are exactly
        those it had).  Returns it relative to the reference."""
        if result.mesh is self.reference and result.base is self.positions:
            res = result
            state = state_after(self._state, res.active, res.moved, res.face, res.face_coords)
        else:
            self._check_current(result)
            res, state = take_back(self.reference, self._state, result)
        self._push(state)
        return res

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def _push(self, state) -> None:
        self._undo.append(self._state)
        if self.history is not None and len(self._undo) > self.history:
            del self._undo[0]
        self._redo.clear()
        self._state = state

    def undo(self) -> bool:
        """Go back one stroke (exactly); False when there is none."""
        if not self._undo:
            return False
        self._redo.append(self._state)
        self._state = self._undo.pop()
        return True

    def redo(self) -> bool:
        """Re-apply the stroke undone last (exactly); False when there is none."""
        if not self._redo:
            return False
        self._undo.append(self._state)
        self._state = self._redo.pop()
        return True


def _frozen(a):
    a.setflags(write=False)
    return a


def state_after(state, act, moved, face, coords):
    """The state ``(positions, face, face_coords)`` with the active vertices' rows replaced."""
    P, home_f, home_c = state
    newP, new_f, new_c = P.copy(), home_f.copy(), home_c.copy()
    newP[act] = moved
    new_f[act] = face
    new_c[act] = coords
    return _frozen(newP), _frozen(new_f), _frozen(new_c)


def _one_step(reference, state, space, d):
    """One slide on the current positions, its landing points taken back to the reference."""
    return take_back(reference, state, space.displace(d))


def take_back(reference, state, res, rings=SEARCH_RINGS):
    """A slide computed on the current positions, its landing points taken back to the
    reference (searched ``rings`` rings of faces round the seeds): the result relative to
    the reference, and the new state."""
    P, home_f, home_c = state
    tp = reference.topology
    act = res.active
    # Seeds: the reference faces of the landing face's corners, and the vertex's own.
    g = res.face
    sizes = tp.face_offsets[g + 1] - tp.face_offsets[g]
    seed_offsets = np.zeros(act.size + 1, np.int64)
    np.cumsum(sizes + 1, out=seed_offsets[1:])
    within = np.arange(seed_offsets[-1]) - np.repeat(seed_offsets[:-1], sizes + 1)
    owner = np.repeat(np.arange(act.size), sizes + 1)
    corner = tp.face_offsets[g][owner] + within
    last = within == sizes[owner]
    seed_vertex = np.where(last, act[owner], tp.face_vertices[np.minimum(corner, tp.n_corners - 1)])
    seeds = home_f[seed_vertex]
    face, coords, _ = reproject(reference, res.moved, seed_offsets, seeds, rings)
    # A vertex that did not move keeps its place exactly.
    still = np.all(res.moved == P[act], axis=1)
    face[still] = home_f[act[still]]
    coords[still] = home_c[act[still]]
    moved = reference.evaluate(face, coords)
    moved[still] = P[act[still]]
    out = SlideResult(moved, act, face, coords, res.falloff, res.displacement, res.status, res.walked, reference,
                      base=P, held=res.held)
    return out, state_after(state, act, moved, face, coords)


def displace_in_parts(space: DeformationSpace, displacement, steps="auto") -> SlideResult:
    """The slide of ``space`` by ``displacement`` in ``steps`` parts (a whole number, or
    ``"auto"``: :func:`auto_steps`); one part is ``space.displace``, the paper's slide.
    What :func:`meshslide.slide` and ``meshslide slide`` do."""
    k = check_steps(steps)
    d = check_displacements(displacement, 1)[0]
    if k == 1 or (k is None and auto_steps(space, d) == 1):
        return space.displace(d)
    mesh = space.mesh
    face, coords = home_locations(mesh)
    return _stepped(mesh, (mesh.vertices, face, coords), space, d, k)[0]


def _stepped(reference, state, space, d, steps):
    """A slide of ``space`` (built on the state's positions) by ``d`` in ``steps`` parts
    (None: automatic), taken back onto the reference: the result and the new state."""
    if steps is None:
        steps = auto_steps(space, d)
    else:
        space.check_reach(space.reach(d))
    if steps == 1:
        return _one_step(reference, state, space, d)
    # The first part through each vertex's own chart (the paper's slide of d / k), taken
    # back onto the reference; the other k - 1 parts traced on the reference from there.
    first, _ = _one_step(reference, state, space, d / steps)
    act = first.active
    remaining = first.displacement * (steps - 1)  # d_p is linear in d
    t = reference.topology
    N = reference.vertex_normals  # the reference's, once for all its strokes
    with threads_for(act.size * (steps - 1), 1e-6, 1):  # a traced step a vertex, one loop
        face, coords, status, crossed = trace_steps(
            reference.vertices, N, t.arrays, t.max_face_size, first.face, first.face_coords,
            np.ascontiguousarray(space.normals[act]), np.ascontiguousarray(remaining), steps - 1, CHARTS[space.chart],
            MAX_WALK_FACES)
    status = np.maximum(first.status, status)
    walked = first.walked + crossed
    # Boundary vertices move along their boundary, and a slide that meets a boundary does
    # what the caller chose (stop or slide along it): both are the one-part slide's,
    # which the parts traced from inside a face do not know.  Those vertices, and any
    # whose trace did not finish, take it.
    edge = t.boundary_vertex[act] | (status != STATUS_OK)
    if edge.any():
        whole, _ = _one_step(reference, state, space, d)
        face[edge] = whole.face[edge]
        coords[edge] = whole.face_coords[edge]
        status[edge] = whole.status[edge]
        walked[edge] = whole.walked[edge]
    moved = reference.evaluate(face, coords)
    res = SlideResult(moved, act, face, coords, first.falloff, first.displacement * steps, status, walked,
                      reference, base=state[0])
    return res, state_after(state, act, moved, face, coords)


def slide(mesh: Mesh, handle, displacement, radius=None, falloff: Falloff = "cubic", weights=None, *, steps="auto",
          fold_free: bool = False, **options) -> SlideResult:
    """Slide the vertices around ``handle`` over the surface by ``displacement``.

    ``DeformationSpace(mesh, handle, radius, falloff, weights, **options).displace(displacement)``
    (see :class:`~meshslide.core.space.DeformationSpace` for the parameters) when one part
    does; ``steps=k`` makes the slide in ``k`` parts, each from where the last one landed
    (:mod:`~meshslide.core.trace`), converging as ``k`` grows.  ``"auto"`` (the default)
    takes one part while the longest vertex displacement is within four edge lengths
    (:func:`auto_steps`), and one more for every four beyond.

    ``fold_free=True`` slides by the flow of the same construction instead
    (:mod:`~meshslide.core.flow`): no face turns over at any ``|d|``; ``steps=k`` is then the
    least number of its sub-steps.
    """
    space = DeformationSpace(mesh, handle, radius, falloff, weights, **options)
    if fold_free:
        k = check_steps(steps)
        return space.displace(displacement, fold_free=True, steps=k)
    return displace_in_parts(space, displacement, steps)
