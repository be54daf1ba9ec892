"""What a slide takes and gives: a handle's specification (:class:`Handle`) and the
outcome of a slide, its sliding map included (:class:`SlideResult`)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from ..errors import SlideError
from ..mesh import Mesh
from ..mesh.evaluate import corner_weights
from .falloff import Falloff
from .status import STATUS_BOUNDARY, STATUS_STALLED

__all__ = ["Handle", "SlideResult"]


class Handle(NamedTuple):
    """One handle of a multi-handle slide: its vertex, region and falloff (or weights)."""

    vertex: int
    radius: float | None = None
    falloff: Falloff = "cubic"
    weights: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class SlideResult:
    """The outcome of a slide.

    Attributes
    ----------
    positions : (V, 3) float64, read-only
        Every vertex; inactive ones bit-identical to the input.  Assembled on first use
        (a drag on a large mesh need not copy the whole mesh); ``moved`` holds the active
        rows alone.
    moved : (A, 3) float64
        The new positions of the active vertices, ``positions[active]``.
    active : (A,) int64
        The active vertex ids (sorted).
    face : (A,) int64
    face_coords : (A, 2) float64
        The sliding map: where on the input mesh each active vertex now lies
        (``mesh.evaluate(face, face_coords) == positions[active]``).
    falloff : (A,) float64
        The falloff (or weight) of each active vertex; with several handles, the sum of
        theirs.
    displacement : (A, 3) float64
        Each active vertex's own displacement ``d_p`` (equation 7) in 3D, tangent at the vertex.
    status : (A,) int8
        ``STATUS_OK`` (0): landed where its displacement reached; ``STATUS_BOUNDARY`` (1):
        stopped on, or slid along, an open boundary (a boundary vertex always moves along
        its boundary); ``STATUS_STALLED`` (2): stopped short after the face budget or
        where the surface folds within the vertex's chart.
    walked : (A,) int32
        Faces crossed beyond the vertex's 1-ring to reach the landing face.
    mesh : Mesh
        The input mesh (the surface the sliding map refers to).
    base : (V, 3) float64, optional
        Where the vertices stood before the slide, when that is not ``mesh.vertices``
        (a stroke of :class:`~meshslide.core.strokes.Strokes`: the surface is the
        reference, the vertices were where the earlier strokes left them).
    held : (k,) int64, optional
        A fold-free slide's vertices that its guard held back (a step of theirs would
        have turned a face over, :mod:`~meshslide.core.flow`); ``None`` for the paper's slide.
    """

    moved: np.ndarray
    active: np.ndarray
    face: np.ndarray
    face_coords: np.ndarray
    falloff: np.ndarray
    displacement: np.ndarray
    status: np.ndarray
    walked: np.ndarray
    mesh: Mesh
    base: np.ndarray | None = None
    held: np.ndarray | None = None

    @cached_property
    def positions(self) -> np.ndarray:
        P = (self.mesh.vertices if self.base is None else self.base).copy()
        P[self.active] = self.moved
        P.setflags(write=False)
        return P

    def quality(self) -> dict:
        """How well the slide kept the shape: a report.

        Returns
        -------
        dict
            ``surface_distance``: the largest distance of a moved vertex from the face of
            the input mesh it is mapped to (rounding only: every moved vertex is
            evaluated on an input face); ``flipped_faces``: (k,) ids of faces whose
            orientation turned over (a fold: the slid face's vector area points against
            the sum of the surface's normals where its corners now lie, the vertex
            normals interpolated there); ``stalled`` / ``on_boundary``: counts of
            those statuses; ``held_back``: (h,) ids of the vertices a fold-free slide's
            guard held back (empty for the paper's slide).
        """
        m = self.mesh
        on_face = m.evaluate(self.face, self.face_coords)
        dist = np.linalg.norm(on_face - self.moved, axis=1).max(initial=0.0)
        touched = np.zeros(m.n_vertices, bool)
        touched[self.active] = True
        t = m.topology
        faces = np.unique(t.corner_face[touched[t.face_vertices]])
        after = m.with_positions(self.positions).face_vector_areas[faces]
        # The surface's normal where each corner now lies: the vertex normals interpolated
        # at its landing point (continuous as a point crosses from face to face; a landing
        # face's own normal is ill-defined for a point on an edge, and on the koala's rough
        # triangles it differs from its neighbours' by tens of degrees), or its own.
        landing = m.vertex_normals.copy()
        w, ids = corner_weights(t.face_offsets, self.face, self.face_coords, int(t.max_face_size))
        landing[self.active] = np.einsum("nj,njk->nk", w, m.vertex_normals[t.face_vertices[np.maximum(ids, 0)]])
        corner_n = landing[t.face_vertices]
        sums = np.add.reduceat(corner_n, t.face_offsets[:-1], axis=0)[faces] if faces.size else np.zeros((0, 3))
        flipped = faces[np.einsum("ij,ij->i", after, sums) <= 0.0]
        return {
            "surface_distance": float(dist),
            "flipped_faces": flipped,
            "stalled": int(np.sum(self.status == STATUS_STALLED)),
            "on_boundary": int(np.sum(self.status == STATUS_BOUNDARY)),
            "held_back": np.zeros(0, np.int64) if self.held is None else self.held,
        }

    def carry(self, values, *, tol: float = 0.0):
        """Attribute data re-sampled where each active vertex landed (texture that stays on the surface).

        Parameters
        ----------
        values : (V, k) per-vertex or (C, k) per-corner array (for example UVs)
            Per-vertex data: an active vertex takes the value interpolated at its landing
            point.  Per-corner data (UVs with seams): each corner of an active vertex takes
            the landing face's interpolated value when that face lies in the corner's own
            island (:meth:`Mesh.corner_islands`); a corner whose vertex crossed a seam
            keeps its value, and the number of such corners is returned too.

        Returns
        -------
        new_values : array of the same shape
        kept : int
            Corners left unchanged because their vertex crossed into another island
            (0 for per-vertex data).
        """
        m = self.mesh
        t = m.topology
        X = np.asarray(values, dtype=np.float64)
        flat = X.reshape(X.shape[0], -1)
        w, ids = corner_weights(t.face_offsets, self.face, self.face_coords, int(t.face_sizes.max()))
        safe = np.where(ids >= 0, ids, 0)
        if X.shape[0] == m.n_vertices and X.shape[0] != m.n_corners:
            src = flat[t.face_vertices[safe]]
            new = flat.copy()
            new[self.active] = np.einsum("nj,njk->nk", w, src)
            return new.reshape(X.shape), 0
        if X.shape[0] != m.n_corners:
            raise SlideError(f"values must have one row per vertex ({m.n_vertices}) or per corner ({m.n_corners}); got {X.shape}")
        landed = np.einsum("nj,njk->nk", w, flat[safe])
        islands = m.corner_islands(flat, tol)
        local = np.full(m.n_vertices, -1)
        local[self.active] = np.arange(self.active.size)
        corners = np.flatnonzero(local[t.face_vertices] >= 0)
        i = local[t.face_vertices[corners]]
        ok = islands[t.corner_face[corners]] == islands[self.face[i]]
        new = flat.copy()
        new[corners[ok]] = landed[i[ok]]
        return new.reshape(X.shape), int(np.sum(~ok))

    def apply_to(self, posed) -> np.ndarray:
        """The sliding map evaluated on another pose of the same mesh: (V, 3) positions.

        ``posed`` is a :class:`Mesh` (or (V, 3) positions) with the input's topology; the
        active vertices go to their faces and face coordinates on it, the others keep
        the posed positions.  This is how a slide computed on a rest pose follows an
        animation.
        """
        P = posed.vertices if isinstance(posed, Mesh) else np.asarray(posed, dtype=np.float64)
        if P.shape != self.mesh.vertices.shape:
            raise SlideError(f"the posed mesh has positions of shape {P.shape}; the slide's mesh has {self.mesh.vertices.shape}")
        target = posed if isinstance(posed, Mesh) and posed.topology is self.mesh.topology else self.mesh.with_positions(P)
        out = target.vertices.copy()
        out[self.active] = target.evaluate(self.face, self.face_coords)
        return out
