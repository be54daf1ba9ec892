"""The sliding deformer (§4): a rig evaluated on a base animation, one frame at a time.

At a frame ``t`` each slider's displacement is ``d(t) = end(t) - start(t)``, its two
locators read at ``t`` in the mesh's space.  Then, by the rig's ``mode``:

``"per-frame"`` (the paper's deformer)
    a :class:`~meshslide.DeformationSpace` is built on the frame's own surface, the
    base animation's points at ``t``, with every slider as one handle, and displaced
    by all the ``d(t)`` at once (their fields add in each vertex's chart).
``"rest"``
    one space is built on the rest pose, once; at each frame each ``d(t)`` is taken in
    the handle's tangent basis *on that frame* (``s = d·a1(t)``, ``t = d·a2(t)``, the
    same construction as the space's region basis), the rest space is displaced by
    ``s a1 + t a2`` in the rest pose's basis, and the sliding map (face and face
    coordinates) is evaluated on the frame's surface (:meth:`SlideResult.apply_to`).
    Under a rigid base motion the two modes agree; in general rest mode keeps the
    skin's sliding independent of how the base deformation stretches it, at the cost
    of the slid points following the base surface only through the map.

Frames are independent: :meth:`Deformer.frame` reads everything it needs at ``t``
and nothing from other frames, so frames can be computed in any order, on any
process.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter

import numpy as np

from ..core.checks import check_handle, check_weights, handle_basis
from ..core.space import DeformationSpace, Handle, SlideResult
from ..errors import FormatError, MeshslideError, SlideError
from ..io.weights import read_weights
from ..mesh.normals import vertex_normal_at
from .rig import Rig, RigError
from .stage import Animation

__all__ = ["Deformer", "FrameResult", "read_weights_file", "handle_bases", "rest_slide"]


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One evaluated frame.

    Attributes
    ----------
    time : float
    positions : (V, 3) float64
        Every vertex: the slid points, the others the base animation's at ``time``.
    base : (V, 3) float32
        The base animation's points at ``time``, as stored.
    displacements : (H, 3) float64
        Each slider's ``d(t)`` in the mesh's space.
    slide : SlideResult
        The engine's result (on the frame's surface in per-frame mode, on the rest pose
        in rest mode).
    read_seconds : float
        The time it took to read the frame's points and locators from the stage.
    """

    time: float
    positions: np.ndarray
    base: np.ndarray
    displacements: np.ndarray
    slide: SlideResult
    read_seconds: float = 0.0

    @property
    def active(self) -> np.ndarray:
        """(A,) int64: the vertex ids whose points the slide sets (the slide's active set)."""
        return self.slide.active

    def points32(self) -> np.ndarray:
        """(V, 3) float32: what a bake writes for this frame (inactive vertices bit-identical to the base)."""
        out = self.base.copy()
        out[self.active] = self.positions[self.active].astype(np.float32)
        return out


def read_weights_file(path, n_vertices: int, field: str = "weights.file") -> np.ndarray:
    """(V,) float64 weights from a ``.npy`` array or a text file of one number per vertex
    (:func:`meshslide.io.weights.read_weights`), its errors naming the rig's ``field``."""
    try:
        return read_weights(path, n_vertices)
    except FormatError as exc:
        raise RigError(field, str(exc)) from None


def _handle_basis(P, mesh, v) -> np.ndarray:
    """(2, 3): the handle's region basis on the points ``P``, as :class:`DeformationSpace`
    builds it, with the handle's normal computed from its own faces in O(valence) (bit for
    bit the row :mod:`meshslide.mesh.normals` computes for the whole mesh)."""
    t = mesh.topology
    P = np.ascontiguousarray(P, dtype=np.float64)
    normal = np.array(vertex_normal_at(P, t.arrays, int(v)))
    return np.array(handle_basis(P, normal, t, int(v)))


def handle_bases(mesh, handles) -> np.ndarray:
    """(H, 2, 3): each handle vertex's tangent basis on ``mesh`` (a :class:`Mesh`), as a
    :class:`DeformationSpace` builds its region basis."""
    P = mesh.vertices
    return np.array([_handle_basis(P, mesh, int(v)) for v in handles]).reshape(-1, 2, 3)


def rest_slide(space: DeformationSpace, rest_bases, posed, D, *, fold_free: bool = False):
    """Rest mode's slide of one frame (the module's docstring): each ``D[k]`` taken in its
    handle's tangent basis on ``posed``, re-expressed in the rest pose's basis
    ``rest_bases[k]`` (:func:`handle_bases` of the space's mesh), the rest space displaced
    by that and its sliding map evaluated on ``posed``.

    Parameters
    ----------
    space : DeformationSpace
        Built on the rest pose.
    rest_bases : (H, 2, 3) float64
    posed : Mesh
        The frame's surface (the space's topology).
    D : (H, 3) float64
        Each handle's displacement on the frame, in the mesh's space.
    fold_free : bool
        Slide by the flow (no face turns over) instead of the paper's map.

    Returns
    -------
    (SlideResult, (V, 3) float64)
        The rest space's slide and every vertex's position on the frame.
    """
    D = np.asarray(D, dtype=np.float64).reshape(-1, 3)
    D_rest = np.zeros_like(D)
    for k, v in enumerate(space.handles):
        B = _handle_basis(posed.vertices, posed, v)  # the handle's basis on this frame
        D_rest[k] = (B @ D[k]) @ rest_bases[k]
    res = space.displace(D_rest, fold_free=fold_free)
    return res, res.apply_to(posed)


class Deformer:
    """A rig bound to a base animation.

    Parameters
    ----------
    rig : Rig
    animation : Animation or str
        The stage, or its path (by default the rig's ``stage``).

    Raises
    ------
    RigError
        A field that does not fit the stage: a handle out of range, a missing primvar,
        prim or weights file, weights outside ``[0, 1]`` (each naming its field).
    """

    def __init__(self, rig: Rig, animation: Animation | str | None = None):
        if animation is None:
            if rig.stage is None:
                raise RigError("stage", "missing: the rig names no stage and none was given", rig.path)
            animation = rig.stage
        try:
            self.animation = animation if isinstance(animation, Animation) else Animation(animation, rig.mesh)
            self.rig = rig
            mesh = self.animation.mesh
            V = mesh.n_vertices
            handles = []
            for k, s in enumerate(rig.sliders):
                where = f"slider[{k}]"
                try:
                    check_handle(mesh, s.handle, name="")
                except SlideError as exc:
                    raise RigError(f"{where}.handle", str(exc)) from None
                w = None
                if s.weights_primvar is not None:
                    w = self.animation.primvar(s.weights_primvar, f"{where}.weights.primvar")
                elif s.weights_file is not None:
                    w = read_weights_file(s.weights_file, V, f"{where}.weights.file")
                if w is not None:
                    try:
                        w = check_weights(w, V)
                    except SlideError as exc:
                        raise RigError(f"{where}.weights", str(exc)) from None
                    if not np.any(w > 0):
                        raise RigError(f"{where}.weights", "every weight is 0: the slider would move nothing")
                for end in ("start", "end"):
                    loc = getattr(s, end)
                    if loc.prim is not None:
                        self.animation.locator(loc.prim, None, f"{where}.{end}")
                handles.append(Handle(s.handle, s.radius, s.falloff, w))
        except RigError as exc:
            if exc.path is None and rig.path is not None:
                raise RigError(exc.field, exc.message, rig.path) from None
            raise
        self.handles = tuple(handles)
        self._rest_space = None
        self._rest_basis = None

    # ------------------------------------------------------------------ inputs at a frame
    @property
    def mesh(self):
        """The topology (a :class:`Mesh` at the stage's default points)."""
        return self.animation.mesh

    def times(self) -> list[float]:
        """The frames a bake takes by default (see :meth:`Animation.times`)."""
        return self.animation.times()

    def displacements(self, time) -> np.ndarray:
        """(H, 3): each slider's ``end - start`` at ``time``, in the mesh's space."""
        out = np.zeros((len(self.rig.sliders), 3))
        for k, s in enumerate(self.rig.sliders):
            ends = []
            for loc in (s.start, s.end):
                ends.append(self.animation.locator(loc.prim, time) if loc.prim is not None else loc.at(float(time)))
            out[k] = ends[1] - ends[0]
        return out

    def _space(self, mesh) -> DeformationSpace:
        return DeformationSpace.from_handles(mesh, self.handles, **self.rig.space)

    def rest_space(self) -> DeformationSpace:
        """Rest mode's deformation space, on the rest pose (built on first use)."""
        if self._rest_space is None:
            rest = self.rig.rest
            a = self.animation
            if rest == "default":
                P = a.points(None)  # the default value, or the earliest sample
            else:
                P = a.points(float(rest))
            mesh = self.mesh.with_positions(P)
            self._rest_space = self._space(mesh)
            self._rest_basis = handle_bases(mesh, self._rest_space.handles)
        return self._rest_space

    # ------------------------------------------------------------------ one frame
    def frame(self, time) -> FrameResult:
        """Evaluate the deformer at ``time``: the base points there, the locators there, the slide.

        Raises
        ------
        MeshslideError
            From the engine (e.g. an active vertex with no normal on this frame), with
            the frame named.
        """
        time = float(time)
        t0 = perf_counter()
        base = self.animation.points32(time)
        D = self.displacements(time)
        t_read = perf_counter() - t0
        P = base.astype(np.float64)
        P.setflags(write=False)  # handed over: the mesh shares it instead of copying
        posed = self.mesh.with_positions(P)
        try:
            if self.rig.mode == "per-frame":
                res = self._space(posed).displace(D, fold_free=self.rig.fold_free)
                positions = res.positions
            else:
                res, positions = rest_slide(self.rest_space(), self._rest_basis, posed, D,
                                             fold_free=self.rig.fold_free)
        except RigError:
            raise
        except MeshslideError as exc:
            raise type(exc)(f"frame {time:g}: {exc}") from None
        return FrameResult(time, positions, base, D, res, t_read)
