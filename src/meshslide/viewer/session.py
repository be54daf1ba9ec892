"""The brush without a browser: pick, press, drag, release, undo, redo, save.

:class:`BrushSession` is the modeling tool of the paper's §4 as plain Python calls, so
that every rule of the brush is tested without a browser and the web page is only a
way of making these calls:

* the brush size is the region radius ``r``; a click ray picks the handle, the vertex
  nearest the brush centre (:mod:`~meshslide.viewer.picking`);
* :meth:`BrushSession.press` is the mouse-down: it builds the
  :class:`~meshslide.DeformationSpace` once, on the current (committed) surface;
* :meth:`BrushSession.drag` is the mouse drag: only ``displace`` (or the radial
  gather/spread), with ``d`` = current pointer - pointer at mouse-down;
* :meth:`BrushSession.release` commits the last drag; :meth:`undo` and :meth:`redo`
  restore the exact position arrays kept on their stacks.

The session is not thread-safe: the viewer gives it to one worker thread
(:mod:`~meshslide.viewer.worker`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import FALLOFFS, DeformationSpace, SlideResult
from ..core.checks import check_radius
from ..core.region import REGIONS
from ..errors import MeshslideError, SlideError
from ..mesh import Mesh
from .picking import Pick, fan_triangles, pick_handle

__all__ = ["BrushSession", "DragUpdate", "MODES", "mode_available", "ModeUnavailable", "_apply"]

#: The brush modes: slide along the drag, gather toward the handle, spread away from it.
MODES = ("slide", "gather", "spread")
#: The largest gather or spread amount a drag gives: a drag of one brush radius or
#: more gathers the vertices next to the handle 95 % of the way (1 would collapse them).
AMOUNT_CAP = 0.95


class ModeUnavailable(MeshslideError):
    """The engine in use has no implementation of this brush mode."""


def mode_available(mode: str) -> bool:
    """Whether the installed engine can do ``mode`` (gather and spread need ``DeformationSpace.displace_radial``)."""
    if mode == "slide":
        return True
    if mode in ("gather", "spread"):
        return callable(getattr(DeformationSpace, "displace_radial", None))
    return False


def drag_amount(d, normal, radius: float) -> float:
    """The gather/spread amount of a drag: its length in the tangent plane as a fraction
    of the brush radius, capped at :data:`AMOUNT_CAP`, so that any drag is a valid amount
    (below 1) and a drag of a radius is the strongest (as the Blender operator maps
    pixels to a capped fraction)."""
    d = np.asarray(d, dtype=np.float64).reshape(3)
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    length = float(np.linalg.norm(d - (d @ n) * n))
    if not np.isfinite(length):
        raise MeshslideError(f"a drag must be finite; got {d.tolist()}")
    return min(length / float(radius), AMOUNT_CAP)


def _apply(space: DeformationSpace, d, mode: str, radius: float | None = None) -> SlideResult:
    """One drag of the brush in ``mode``: the only engine call a drag makes.

    Parameters
    ----------
    space : DeformationSpace
        Built at mouse-down.
    d : (3,) array_like
        Pointer now minus pointer at mouse-down, in the mesh's coordinates.
    mode : {"slide", "gather", "spread"}
        ``slide``: ``space.displace(d)`` (§3.3).  ``gather`` / ``spread``: the vertices
        slide toward / away from the handle by :func:`drag_amount` of their distance to
        it, times their falloff (``space.displace_radial``).
    radius : float
        The brush radius the drag is measured against (gather and spread only).

    Raises
    ------
    ModeUnavailable
        ``gather`` or ``spread`` with an engine that has no ``displace_radial``.
    MeshslideError
        An unknown mode, a non-finite drag, or what the engine raises.
    """
    if mode == "slide":
        return space.displace(d)
    if mode not in MODES:
        raise MeshslideError(f"unknown brush mode {mode!r}; expected one of {list(MODES)}")
    radial = getattr(space, "displace_radial", None)
    if radial is None:
        raise ModeUnavailable(f"brush mode {mode!r} needs DeformationSpace.displace_radial, which this meshslide lacks")
    if radius is None:
        raise MeshslideError(f"brush mode {mode!r} measures the drag against the brush radius; give radius=")
    amount = drag_amount(d, space.mesh.vertex_normals[space.handle], radius)
    return radial(amount if mode == "gather" else -amount)


@dataclass(frozen=True)
class DragUpdate:
    """What one drag produced.

    Attributes
    ----------
    positions : (V, 3) float64
        Every vertex (the preview; committed by :meth:`BrushSession.release`).
    result : SlideResult
        The engine's result: active ids, sliding map, status.
    seconds : float
        Wall time of the engine call.
    """

    positions: np.ndarray
    result: SlideResult
    seconds: float


def default_radius(mesh: Mesh) -> float:
    """A first brush size: 8 mean edge lengths, at most a fifth of the bounding-box diagonal."""
    P = mesh.vertices
    diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))) if P.size else 1.0
    edge = mesh.mean_edge_length or diag / 100 or 1.0
    return float(min(8.0 * edge, 0.2 * diag)) or 1.0


class BrushSession:
    """The sliding brush on one mesh, as plain calls (see the module notes).

    Parameters
    ----------
    mesh : Mesh
        The mesh as loaded; its positions are the first state on the undo stack.
    radius : float, optional
        The brush size, the region radius in 3D; default :func:`default_radius`.
    falloff : str
        A name from ``meshslide.FALLOFFS``; default ``"cubic"`` (the paper's).
    mode : {"slide", "gather", "spread"}
    region : {"ball", "surface"}
        How the brush measures its radius: in 3D (the paper's ball, which takes in the
        other lip when they are closer than the radius) or over the surface.
    fold_free : bool
        Slide by the flow that turns no face over, and gather and spread with their steps
        guarded so that none turns over (default); or by the paper's map (False), which
        folds the mesh on drags longer than about ``r / 1.5`` (and a gather's thin faces).
    history : int
        How many commits undo can take back.

    Raises
    ------
    MeshslideError
        A bad radius, falloff or mode.
    """

    def __init__(self, mesh: Mesh, *, radius: float | None = None, falloff: str = "cubic", mode: str = "slide",
                 region: str = "ball", fold_free: bool = True, history: int = 200):
        if not isinstance(mesh, Mesh):
            raise MeshslideError(f"BrushSession needs a meshslide.Mesh; got {type(mesh).__name__}")
        from ..core.strokes import Strokes

        self.original = mesh
        # The committed state: every stroke is taken back onto the original surface, so a
        # long session never sinks off it, and undo/redo restore exactly.
        self.strokes = Strokes(mesh, history=int(history))
        self.mesh = mesh
        self.triangles, self.triangle_face = fan_triangles(mesh.face_offsets, mesh.face_vertices)
        self._referenced = np.flatnonzero(np.diff(mesh.topology.vertex_offsets) > 0)
        self.radius = default_radius(mesh) if radius is None else self._check_radius(radius)
        self.falloff = self._check_falloff(falloff)
        self.mode = self._check_mode(mode)
        self.region = self._check_region(region)
        self.fold_free = bool(fold_free)
        self.history = int(history)
        self.space: DeformationSpace | None = None
        self._flow: dict | None = None
        #: The brush radius the current press was built with (gather and spread measure drags against it).
        self.space_radius = self.radius
        self.pick: Pick | None = None
        self.last: DragUpdate | None = None
        self.space_seconds = 0.0

    # ------------------------------------------------------------------ settings
    @staticmethod
    def _check_radius(radius) -> float:
        """The region's check (:func:`~meshslide.core.checks.check_radius`), its message
        worded for the brush."""
        try:
            return check_radius(radius)
        except SlideError as e:
            raise MeshslideError(f"brush {e}") from None

    @staticmethod
    def _check_falloff(falloff) -> str:
        if falloff not in FALLOFFS:
            raise MeshslideError(f"unknown falloff {falloff!r}; expected one of {sorted(FALLOFFS)}")
        return falloff

    @staticmethod
    def _check_mode(mode) -> str:
        if mode not in MODES:
            raise MeshslideError(f"unknown brush mode {mode!r}; expected one of {list(MODES)}")
        return mode

    @staticmethod
    def _check_region(region) -> str:
        if region not in REGIONS:
            raise MeshslideError(f"unknown region {region!r}; expected one of {list(REGIONS)}")
        return region

    def set_region(self, region) -> None:
        """Measure the brush in 3D (``"ball"``) or over the surface; takes effect at the next press."""
        self.region = self._check_region(region)

    def set_fold_free(self, fold_free: bool) -> None:
        """The flow (True) or the paper's map (False); takes effect at the next press."""
        self.fold_free = bool(fold_free)

    def set_radius(self, radius) -> None:
        """A new brush size; takes effect at the next press."""
        self.radius = self._check_radius(radius)

    def set_falloff(self, falloff) -> None:
        """A new falloff; takes effect at the next press."""
        self.falloff = self._check_falloff(falloff)

    def set_mode(self, mode) -> None:
        """Slide, gather or spread; takes effect at the next drag."""
        self.mode = self._check_mode(mode)

    # ------------------------------------------------------------------ state
    @property
    def positions(self) -> np.ndarray:
        """(V, 3): what is on screen: the drag's preview while pressed, else the committed positions."""
        if self.space is not None and self.last is not None:
            return self.last.positions
        return self.mesh.vertices

    @property
    def pressed(self) -> bool:
        return self.space is not None

    @property
    def can_undo(self) -> bool:
        return self.strokes.can_undo

    @property
    def can_redo(self) -> bool:
        return self.strokes.can_redo

    # ------------------------------------------------------------------ the brush
    def cast(self, origin, direction) -> Pick | None:
        """Where a ray meets the committed surface, and the handle there (no side effects)."""
        return pick_handle(self.mesh, self.mesh.vertices, self.triangles, self.triangle_face, origin, direction)

    def nearest(self, point) -> Pick | None:
        """The vertex (one with faces) nearest a point, as a pick."""
        p = np.asarray(point, dtype=np.float64).reshape(3)
        used = self._referenced
        if used.size == 0:
            return None
        P = self.mesh.vertices
        v = int(used[np.argmin(np.linalg.norm(P[used] - p, axis=1))])
        return Pick(v, p.copy(), -1, 0.0)

    def press(self, origin, direction, near=None) -> Pick | None:
        """Mouse-down: pick the handle under the ray and build the deformation space once.

        ``near``, a point, is the fallback when the ray misses (the point the browser's
        own renderer hit).  Returns the pick, or None (and nothing changes) when there is
        nothing to pick.
        """
        pick = self.cast(origin, direction)
        if pick is None and near is not None:
            pick = self.nearest(near)
        if pick is None:
            return None
        self.press_vertex(pick.vertex, pick)
        return pick

    def press_vertex(self, handle: int, pick: Pick | None = None) -> DeformationSpace:
        """Mouse-down on a known handle vertex."""
        self.cancel()
        t0 = time.perf_counter()
        space = DeformationSpace(self.mesh, int(handle), self.radius, self.falloff, region=self.region)
        self.space_radius = self.radius
        self._flow = None
        if self.fold_free and self.mode == "slide":
            s = self.strokes
            #: The flow's progress this press: where the last frame left the vertices
            #: ((P, face, face_coords) on the original), the drag it reached, each
            #: vertex's largest falloff so far, and the vertices any frame moved.
            self._flow = {"state": (s.positions, s.face, s.face_coords), "d": np.zeros(3),
                          "falloff": np.zeros(s.positions.shape[0]), "moved": np.zeros(s.positions.shape[0], bool),
                          "held": np.zeros(s.positions.shape[0], bool), "first": space}
        self.space_seconds = time.perf_counter() - t0
        if pick is None:
            P = self.mesh.vertices[int(handle)]
            pick = Pick(int(handle), P.copy(), -1, 0.0)
        self.space, self.pick = space, pick
        return space

    def drag(self, d) -> DragUpdate:
        """Mouse drag: the handle displacement ``d`` = pointer now - pointer at mouse-down.

        The paper's slide (and gather and spread): only the engine's cheap call runs
        (:func:`_apply`), from the committed positions.  Fold-free: the flow goes on from
        where the last frame left the vertices by the drag since then (:meth:`_flow_to`).
        A failed drag raises and leaves the previous preview in place.
        """
        if self.space is None:
            raise MeshslideError("drag before press: click on the mesh first")
        t0 = time.perf_counter()
        if self._flow is not None and self.mode == "slide":
            res = self._flow_to(np.asarray(d, dtype=np.float64).reshape(3))
        elif self.fold_free and self.mode in ("gather", "spread"):
            res = self._radial_to(np.asarray(d, dtype=np.float64).reshape(3))
        else:
            # Taken back onto the original surface at once, so that what the drag shows is
            # exactly what the release commits.
            res = self.strokes.take_back(_apply(self.space, d, self.mode, self.space_radius))
        self.last = DragUpdate(res.positions, res, time.perf_counter() - t0)
        return self.last

    def _flow_to(self, d: np.ndarray) -> SlideResult:
        """The fold-free drag to ``d``: the flow from the last frame's positions by the
        drag since then (``meshslide.core.flow``), so that a frame costs one short flow,
        not the whole travel again.  The slide follows the pointer's path, as a sculpting
        brush does; a drag that returns to its start need not restore the start (Esc
        does).  Returns the press's whole slide so far, relative to the original, with
        its base the committed positions (what :meth:`release` commits, exactly)."""
        from ..core.flow import flow
        from ..core.result import Handle

        if not np.all(np.isfinite(d)):
            raise MeshslideError(f"a drag must be finite; got {d.tolist()}")
        fl = self._flow
        step = d - fl["d"]
        reference, handle = self.strokes.reference, self.space.handle
        if np.any(step != 0.0):
            specs = [Handle(handle, self.space_radius, self.falloff, None)]
            first = fl.pop("first", None)
            part, state = flow(reference, fl["state"], specs, step[None, :], {"region": self.region}, None,
                               first=first, build=DeformationSpace.from_handles)
            fl["state"], fl["d"] = state, d.copy()
            np.maximum.at(fl["falloff"], part.active, part.falloff)
            fl["moved"][part.active] = True
            if part.held is not None:
                fl["held"][part.held] = True
        P, face, coords = fl["state"]
        act = np.flatnonzero(fl["moved"])
        base = self.strokes.positions
        n = act.size
        return SlideResult(P[act], act, face[act], coords[act], fl["falloff"][act], P[act] - base[act],
                           np.zeros(n, np.int8), np.zeros(n, np.int32), reference, base=base,
                           held=np.flatnonzero(fl["held"]))

    def _radial_to(self, d: np.ndarray) -> SlideResult:
        """The fold-free gather or spread of the drag ``d``: the amount :func:`drag_amount`
        gives, from the committed positions, its steps traced on the original surface and
        guarded so that no face turns over (``meshslide.core.guard.radial``)."""
        from ..core.guard import radial

        amount = drag_amount(d, self.space.mesh.vertex_normals[self.space.handle], self.space_radius)
        s = self.strokes
        return radial(s.reference, (s.positions, s.face, s.face_coords), self.space,
                      amount if self.mode == "gather" else -amount)[0]

    def release(self) -> bool:
        """Mouse-up: commit the last drag.  Returns whether anything moved."""
        space, last = self.space, self.last
        self.space, self.pick, self.last, self._flow = None, None, None, None
        if space is None or last is None or np.array_equal(last.positions, self.mesh.vertices):
            return False
        self.strokes.commit(last.result)
        self.mesh = self.strokes.mesh
        return True

    def cancel(self) -> None:
        """Drop the current press and its preview without committing."""
        self.space, self.pick, self.last, self._flow = None, None, None, None

    def undo(self) -> bool:
        """Restore the positions before the last commit, exactly.  Returns False when there is none."""
        self.cancel()
        if not self.strokes.undo():
            return False
        self.mesh = self.strokes.mesh
        return True

    def redo(self) -> bool:
        """Re-apply the last undone commit, exactly.  Returns False when there is none."""
        self.cancel()
        if not self.strokes.redo():
            return False
        self.mesh = self.strokes.mesh
        return True

    def save(self, path) -> Path:
        """Write the committed mesh (any format ``meshslide.save`` knows), atomically."""
        from ..io import save

        p = Path(path).expanduser()
        save(p, self.mesh)
        return p
