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

import numpy as np

from .._jit import threads_for
from ..errors import SlideError
from ..mesh import Mesh
from .charts import CHARTS
from .falloff import Falloff
from .flow import flow, weights_field
from .limits import AUTO_STEP_EDGES, MAX_STEPS, MAX_WALK_FACES
from .checks import check_weights
from .reproject import frozen, home_locations, state_after, take_back
from .result import Handle, SlideResult
from .space import STATUS_OK, DeformationSpace, check_displacements, check_steps
from .trace import trace_steps

__all__ = ["Strokes", "slide", "auto_steps", "displace_in_parts"]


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
        self._state = (mesh.vertices, frozen(face), frozen(coords))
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


def _one_step(reference, state, space, d):
    """One slide on the current positions, its landing points taken back to the reference."""
    return take_back(reference, state, space.displace(d))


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
