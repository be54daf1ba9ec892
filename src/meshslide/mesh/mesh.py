"""The polygon mesh: positions, flat CSR faces, lazily derived geometry."""

from __future__ import annotations

from functools import cached_property
from typing import Any, Mapping

import numpy as np

from ..errors import MeshError, first_ids
from .connectivity import Topology, build_topology, union_find
from .._jit import threads_for
from .evaluate import evaluate_points
from .normals import face_vector_areas, unit_rows, vertex_normals

__all__ = ["Mesh"]


def _faces_to_csr(faces) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(faces, np.ndarray) and faces.dtype != object:
        if faces.ndim != 2:
            raise MeshError(f"faces as an array must be (F, k) ints; got shape {faces.shape}")
        if faces.size and not np.issubdtype(faces.dtype, np.integer):
            if not np.all(np.isfinite(faces)) or np.any(faces != np.round(faces)):
                raise MeshError(f"face indices must be whole numbers; got dtype {faces.dtype}")
        F, k = faces.shape
        return np.arange(F + 1, dtype=np.int64) * k, faces.astype(np.int64).ravel()
    if isinstance(faces, (str, bytes)) or not hasattr(faces, "__iter__"):
        raise MeshError(f"faces must be a list of index lists or an (F, k) int array; got {type(faces).__name__}")
    faces = list(faces)
    for k, f in enumerate(faces):
        if isinstance(f, (str, bytes)) or not hasattr(f, "__len__"):
            raise MeshError(f"face {k} must be a list of vertex indices; got {f!r:.60}")
    counts = np.fromiter((len(f) for f in faces), dtype=np.int64, count=len(faces))
    offsets = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    flat = [i for f in faces for i in f]
    try:
        arr = np.asarray(flat)
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is not None and (arr.size == 0 or (np.issubdtype(arr.dtype, np.integer) and arr.dtype != np.uint64)):
        return offsets, arr.astype(np.int64)

    def whole(v):
        if isinstance(v, (bool, np.bool_)):
            return False
        if isinstance(v, (int, np.integer)):
            return -(2**63) <= int(v) < 2**63
        try:
            return float(v).is_integer() and abs(float(v)) < 2.0**63
        except (TypeError, ValueError):
            return False

    bad = [i for i, v in enumerate(flat) if not whole(v)]
    if bad:
        k = int(np.searchsorted(offsets, bad[0], side="right") - 1)
        raise MeshError(f"face indices must be whole numbers within int64; face {k} has {flat[bad[0]]!r:.40}")
    return offsets, np.asarray(flat, dtype=np.float64).astype(np.int64)


def _check_vertices(vertices, finite: bool = True) -> np.ndarray:
    # An array nobody can write any more (read-only, owning its data: a SlideResult's
    # positions, a frame read from a file and handed over) is shared instead of copied:
    # on a large mesh the copy would cost more than a small stroke (docs/algorithm.md, measurements behind the kernels).
    if (isinstance(vertices, np.ndarray) and vertices.dtype == np.float64 and not vertices.flags.writeable
            and vertices.flags.owndata and vertices.flags.c_contiguous):
        V = vertices
    else:
        try:
            V = np.array(vertices, dtype=np.float64, copy=True, order="C")
        except (TypeError, ValueError) as exc:
            raise MeshError(f"vertices must be an (n, 3) array of numbers: {exc}") from exc
    if V.ndim != 2 or V.shape[1] != 3:
        raise MeshError(f"vertices must have shape (n, 3); got {V.shape}")
    if finite:
        check_finite(V)
    if V.flags.writeable:
        V.setflags(write=False)
    return V


def check_finite(V: np.ndarray) -> None:
    """Raise :class:`MeshError` naming the first vertices with a NaN or infinite coordinate."""
    # One sum finds any NaN or infinity (they survive a sum; a finite overflow is checked
    # again row by row): numpy's vectorised sum is bandwidth-bound, a tenth of the time of
    # the elementwise test it stands in front of (and half a compiled loop's).
    with np.errstate(over="ignore"):  # huge finite coordinates may overflow the sum; checked below
        total = V.sum()
    if not np.isfinite(total):
        bad = np.flatnonzero(~np.isfinite(V).all(axis=1))
        if bad.size:
            raise MeshError(f"vertex {int(bad[0])} has a NaN or infinite coordinate {V[bad[0]].tolist()}; bad vertices: {first_ids(bad)}")


class Mesh:
    """A polygon mesh: triangles, quads and n-gons, open or closed, in one or more pieces.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
        Positions; copied to float64 and made read-only (a read-only float64 array that
        owns its data is shared as it is).
    faces : list of index lists, or (F, k) int array
        Each face's vertices counter-clockwise seen from outside.
    corner_data, vertex_data, face_data : mapping of name to array, optional
        Attributes carried along (for example ``corner_data["uv"]`` of shape (C, 2)
        from an OBJ's ``vt``).  Their first axis must match the corners, vertices or
        faces; they are never interpreted by the slide, only carried.
    meta : mapping, optional
        Anything else a file format wants back on writing (group names, ...).

    Raises
    ------
    MeshError
        Wrong shapes, a NaN or infinite coordinate, an index out of range, a face with
        fewer than 3 vertices or a repeated vertex, a non-manifold edge or vertex, or
        faces that disagree on orientation.  The message names the first offending ids.

    Notes
    -----
    Faces are stored as flat CSR arrays, ``face_offsets`` (F + 1,) and ``face_vertices``
    (C,): the layout of OBJ, PLY, USD's ``faceVertexCounts/Indices`` and Blender's
    ``loop_start/loop_total``.  Connectivity is built once per topology and shared by
    :meth:`with_positions`, the hot path of the brush and of the deformer.
    """

    def __init__(
        self,
        vertices,
        faces,
        *,
        corner_data: Mapping[str, Any] | None = None,
        vertex_data: Mapping[str, Any] | None = None,
        face_data: Mapping[str, Any] | None = None,
        meta: Mapping[str, Any] | None = None,
        _topology: Topology | None = None,
    ):
        # New positions on a shared topology (with_positions: the brush's and the deformer's
        # every stroke and frame) are checked for NaNs when first read, which a slide's
        # ball does in its own pass over them (:meth:`positions_to_check`), so that no
        # stroke pays a pass over the whole mesh for it.
        self._vertices = _check_vertices(vertices, finite=_topology is None)
        self._unchecked = _topology is not None
        if _topology is None:
            offsets, flat = _faces_to_csr(faces)
            _topology = build_topology(self._vertices.shape[0], offsets, flat)
        elif _topology.n_vertices != self._vertices.shape[0]:
            raise MeshError(f"positions have {self._vertices.shape[0]} vertices; the topology has {_topology.n_vertices}")
        self.topology = _topology
        self.corner_data = self._check_data(corner_data, self.topology.n_corners, "corner")
        self.vertex_data = self._check_data(vertex_data, self.n_vertices, "vertex")
        self.face_data = self._check_data(face_data, self.n_faces, "face")
        self.meta = dict(meta or {})

    @classmethod
    def from_arrays(cls, vertices, face_counts, face_indices, **kw) -> "Mesh":
        """A mesh from face sizes and their concatenated indices (USD, PLY, Blender's layout)."""
        counts = np.asarray(face_counts, dtype=np.int64).ravel()
        idx = np.asarray(face_indices).ravel()
        if idx.size and not np.issubdtype(idx.dtype, np.integer):
            raise MeshError(f"face indices must be integers; got dtype {idx.dtype}")
        if np.any(counts < 0) or counts.sum() != idx.size:
            raise MeshError(f"face counts add up to {int(counts.sum())} corners but there are {idx.size} face indices")
        offsets = np.zeros(counts.size + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        V = _check_vertices(vertices)
        topo = build_topology(V.shape[0], offsets, idx.astype(np.int64))
        mesh = cls(V, None, _topology=topo, **kw)
        mesh.mark_checked()  # checked above
        return mesh

    @staticmethod
    def _check_data(data, n, what):
        out = {}
        for name, value in (data or {}).items():
            a = np.asarray(value)
            if a.ndim == 0 or a.shape[0] != n:
                raise MeshError(f"{what} attribute {name!r} must have {n} rows (one per {what}); got shape {a.shape}")
            # Shared when nobody can change it (read-only, owning its data: what this made
            # before), as positions are, so that a stroke's with_positions copies none.
            if a.flags.writeable or not a.flags.owndata:
                a = a.copy()
                a.setflags(write=False)
            out[name] = a
        return out

    @property
    def vertices(self) -> np.ndarray:
        """(V, 3) float64, read-only: the positions.

        Raises
        ------
        MeshError
            A NaN or infinite coordinate (positions handed to :meth:`with_positions` are
            checked here, when first read).
        """
        if self._unchecked:
            check_finite(self._vertices)
            self._unchecked = False
        return self._vertices

    def positions_to_check(self):
        """The positions, and whether they still want the NaN check, for a kernel that
        reads them all anyway and does it in the same pass (then :meth:`mark_checked`)."""
        return self._vertices, self._unchecked

    def mark_checked(self) -> None:
        """Say that the positions have had the NaN check (see :meth:`positions_to_check`)."""
        self._unchecked = False

    # ------------------------------------------------------------------ counts
    @property
    def n_vertices(self) -> int:
        return int(self._vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return self.topology.n_faces

    @property
    def n_corners(self) -> int:
        return self.topology.n_corners

    @property
    def face_offsets(self) -> np.ndarray:
        return self.topology.face_offsets

    @property
    def face_vertices(self) -> np.ndarray:
        return self.topology.face_vertices

    @property
    def face_sizes(self) -> np.ndarray:
        return self.topology.face_sizes

    def faces(self) -> list[list[int]]:
        """The faces as a list of vertex-index lists."""
        fo, fv = self.face_offsets, self.face_vertices.tolist()
        return [fv[fo[f] : fo[f + 1]] for f in range(self.n_faces)]

    # ------------------------------------------------------------------ geometry
    @cached_property
    def face_vector_areas(self) -> np.ndarray:
        """(F, 3) float64: Newell's vector area of each face (for a quad, half the cross product of its diagonals)."""
        return face_vector_areas(self.vertices, self.face_offsets, self.face_vertices)

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(F, 3) float64: unit face normals (zero for a degenerate face)."""
        return unit_rows(self.face_vector_areas)

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """(V, 3) float64: unit vertex normals, the corner-angle-weighted mean of the incident face normals.

        Unreferenced vertices, and vertices whose faces are all degenerate, get a zero normal.
        """
        return vertex_normals(self.vertices, self.topology, self.face_normals)

    @cached_property
    def mean_edge_length(self) -> float:
        P = self.vertices
        fv = self.face_vertices
        if fv.size == 0:
            return 0.0
        return float(np.linalg.norm(P[fv[self.topology.next_corner]] - P[fv], axis=1).mean())

    # ------------------------------------------------------------------ topology views
    def boundary_loops(self) -> list[np.ndarray]:
        """The boundary loops, each an (n,) array of vertex ids in order."""
        return self.topology.boundary_loops()

    @cached_property
    def vertex_components(self) -> np.ndarray:
        """(V,) int64: the connected component of each vertex."""
        return self.topology.components()

    @property
    def n_components(self) -> int:
        """Connected components made of faces (unreferenced vertices are not counted)."""
        used = np.zeros(self.n_vertices, bool)
        used[self.face_vertices] = True
        return int(np.unique(self.vertex_components[used]).size)

    def vertex_fan(self, v: int) -> np.ndarray:
        """The corners at vertex ``v`` in fan order (see :class:`Topology`)."""
        t = self.topology
        return t.vertex_corners[t.vertex_offsets[v] : t.vertex_offsets[v + 1]]

    def one_ring(self, v: int) -> np.ndarray:
        """The neighbours of vertex ``v`` joined to it by an edge, in fan order."""
        t = self.topology
        fan = self.vertex_fan(v)
        ring = t.face_vertices[t.next_corner[fan]]
        if fan.size and t.twin[fan[0]] < 0:
            ring = np.r_[ring, t.face_vertices[t.prev_corner[fan[-1]]]]
        return ring

    # ------------------------------------------------------------------ derived meshes
    def with_positions(self, vertices, *, corner_data=None, vertex_data=None) -> "Mesh":
        """The same faces and attributes at new positions; the connectivity is shared, not rebuilt.

        The positions are copied, unless they are a read-only float64 array that owns its
        data (as :attr:`SlideResult.positions` is): nobody can change those, so they are
        shared, and a brush stroke or an animation frame pays nothing for them.  They are
        checked for NaNs and infinities when first read (a slide's ball does it in its
        own pass over them), raising :class:`MeshError` as the constructor does.

        ``corner_data`` / ``vertex_data``, when given, replace those attributes by name
        (for example UVs carried along a slide, :meth:`SlideResult.carry`).
        """
        return Mesh(
            vertices,
            None,
            corner_data={**self.corner_data, **(corner_data or {})},
            vertex_data={**self.vertex_data, **(vertex_data or {})},
            face_data=self.face_data,
            meta=self.meta,
            _topology=self.topology,
        )

    def corner_islands(self, corner_values, tol: float = 0.0) -> np.ndarray:
        """(F,) int64: the islands of a per-corner attribute (UV islands): faces joined
        across every edge whose two ends carry the same values on both sides (within
        ``tol``)."""
        t = self.topology
        X = np.asarray(corner_values, dtype=np.float64).reshape(self.n_corners, -1)
        h = np.flatnonzero(t.twin >= 0)
        tw = t.twin[h]
        # Halfedge h runs a -> b in its face; its twin runs b -> a: compare the values at a and b.
        same = (np.abs(X[h] - X[t.next_corner[tw]]).max(axis=1) <= tol) & (
            np.abs(X[t.next_corner[h]] - X[tw]).max(axis=1) <= tol)
        return union_find(self.n_faces, t.corner_face[h[same]], t.corner_face[tw[same]])

    def evaluate(self, face, face_coords) -> np.ndarray:
        """Points on the mesh given by faces and face coordinates (the sliding map).

        Parameters
        ----------
        face : (n,) int
        face_coords : (n, 2) float
            Triangle ``(u, v)``: ``(1-u-v) c0 + u c1 + v c2``.  Quad, bilinear:
            ``(1-u)(1-v) c0 + u(1-v) c1 + uv c2 + (1-u)v c3``.  n-gon (n > 4), the
            centroid fan: ``u`` in ``[0, n]`` runs along the perimeter (corner ``i`` at
            ``u = i``) and ``v`` in ``[0, 1]`` runs toward the centroid ``m``:
            ``(1-v)((1-a) c_i + a c_{i+1}) + v m`` with ``i = floor(u)``, ``a = u - i``.

        Returns
        -------
        (n, 3) float64
        """
        face = np.asarray(face)
        coords = np.asarray(face_coords, dtype=np.float64)
        if face.ndim != 1 or coords.shape != (face.shape[0], 2):
            raise MeshError(f"evaluate takes (n,) faces and (n, 2) coordinates; got {face.shape} and {coords.shape}")
        if face.size and not np.issubdtype(face.dtype, np.integer):
            raise MeshError(f"faces must be integers; got dtype {face.dtype}")
        bad = np.flatnonzero((face < 0) | (face >= self.n_faces))
        if bad.size:
            raise MeshError(f"face id {int(face[bad[0]])} out of range [0, {self.n_faces}) at rows {first_ids(bad)}")
        bad = np.flatnonzero(~np.isfinite(coords).all(axis=1))
        if bad.size:
            raise MeshError(f"face coordinates must be finite; rows {first_ids(bad)} are not")
        # About 30 ns a point: the threads are woken only for many.
        with threads_for(face.size, 3e-8, 1):
            return evaluate_points(self.vertices, self.face_offsets, self.face_vertices, face.astype(np.int64),
                                   np.ascontiguousarray(coords))

    def __repr__(self) -> str:
        sizes = np.bincount(np.minimum(self.face_sizes, 5), minlength=6)
        return (
            f"Mesh({self.n_vertices} vertices, {self.n_faces} faces: {sizes[3]} triangles, "
            f"{sizes[4]} quads, {sizes[5]} n-gons)"
        )


