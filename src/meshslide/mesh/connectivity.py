"""Connectivity of a polygon mesh: halfedges, vertex fans, boundary loops, components.

The mesh is stored as flat CSR arrays (``face_offsets``, ``face_vertices``).  Corner
``h`` (an index into ``face_vertices``) doubles as the halfedge from
``face_vertices[h]`` to the next corner of its face, so only the twin of each
halfedge and each vertex's ordered fan of corners need computing.  Everything here
is O(corners): sorting keys in numpy, and short numba loops where a walk is needed.

Validation lives here too, because the checks *are* the connectivity: a repeated
vertex in a face, an edge with three faces, two faces that disagree on orientation
and a vertex whose faces form two fans are all found while building it.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..errors import MeshError, first_ids

__all__ = ["Topology", "build_topology", "PerRegion"]


class PerRegion:
    """The last few results of a function of the connectivity and a region (an array of
    vertex ids), kept per topology, the most recent last; read-only.

    What a stroke or a frame on the same region would otherwise make again although only
    the positions changed: which vertices each 1-ring chart holds, which normals a
    region reads.  Regions of more than ``max_ids`` ids are not kept, and older results
    go once a topology's kept results pass ``max_bytes``.
    """

    def __init__(self, make, size: int = 4, max_ids: int = 250_000, max_bytes: int = 64 << 20):
        self._make = make
        self._size = size
        self._max_ids = max_ids
        self._max_bytes = max_bytes
        self._kept: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
        self._lock = threading.Lock()

    def __call__(self, topology, ids: np.ndarray):
        key = ids.tobytes() if ids.size <= self._max_ids else None
        if key is not None:
            with self._lock:
                kept = self._kept.setdefault(topology, {})
                out = kept.pop(key, None)
                if out is not None:
                    kept[key] = out
                    return out
        out = self._make(topology, ids)
        for a in out:
            a.setflags(write=False)
        if key is not None and _nbytes((key, out)) <= self._max_bytes:
            with self._lock:
                kept = self._kept.setdefault(topology, {})
                kept[key] = out
                while len(kept) > self._size or sum(map(_nbytes, kept.items())) > self._max_bytes:
                    kept.pop(next(iter(kept)))
        return out


def _nbytes(item) -> int:
    key, arrays = item
    return len(key) + sum(a.nbytes for a in arrays)


class TopologyArrays(NamedTuple):
    """The connectivity arrays that kernels read, passed to a kernel as one argument.

    One typed bundle instead of eight positional arrays: a kernel reads ``topo.twin``,
    so two arrays of the same type cannot be swapped at a call.  The fields are those of
    :class:`Topology` (read-only int64 arrays), in the same order.
    """

    face_offsets: np.ndarray
    face_vertices: np.ndarray
    corner_face: np.ndarray
    next_corner: np.ndarray
    prev_corner: np.ndarray
    twin: np.ndarray
    vertex_offsets: np.ndarray
    vertex_corners: np.ndarray


@dataclass(frozen=True, eq=False)
class Topology:
    """The connectivity of a mesh, shared by every mesh with the same faces.

    Attributes
    ----------
    n_vertices : int
    face_offsets : (F + 1,) int64
        Face ``f`` has corners ``face_offsets[f]:face_offsets[f + 1]``.
    face_vertices : (C,) int64
        The vertex of each corner, faces counter-clockwise seen from outside.
    corner_face : (C,) int64
        The face of each corner.
    next_corner, prev_corner : (C,) int64
        The next and previous corner in the same face.
    twin : (C,) int64
        Halfedge ``h`` runs from ``face_vertices[h]`` to ``face_vertices[next_corner[h]]``;
        ``twin[h]`` is the halfedge running the other way in the adjacent face, or -1 on
        a boundary.
    vertex_offsets : (V + 1,) int64
    vertex_corners : (C,) int64
        The corners at vertex ``v`` are ``vertex_corners[vertex_offsets[v]:vertex_offsets[v+1]]``,
        in fan order: each is followed by the corner across the edge to the previous
        vertex of its face (``twin[prev_corner[h]]``).  A boundary vertex's fan starts
        at the corner whose outgoing halfedge is a boundary.
    boundary_vertex : (V,) bool
    """

    n_vertices: int
    face_offsets: np.ndarray
    face_vertices: np.ndarray
    corner_face: np.ndarray
    next_corner: np.ndarray
    prev_corner: np.ndarray
    twin: np.ndarray
    vertex_offsets: np.ndarray
    vertex_corners: np.ndarray
    boundary_vertex: np.ndarray

    @property
    def n_faces(self) -> int:
        return int(self.face_offsets.size - 1)

    @property
    def n_corners(self) -> int:
        return int(self.face_vertices.size)

    @property
    def face_sizes(self) -> np.ndarray:
        return np.diff(self.face_offsets)

    @cached_property
    def arrays(self) -> TopologyArrays:
        """The connectivity arrays as the one bundle kernels take."""
        return TopologyArrays(self.face_offsets, self.face_vertices, self.corner_face, self.next_corner,
                              self.prev_corner, self.twin, self.vertex_offsets, self.vertex_corners)

    @cached_property
    def max_face_size(self) -> int:
        """The most corners of any face (3 for an empty mesh)."""
        return int(self.face_sizes.max()) if self.n_faces else 3

    @cached_property
    def referenced(self) -> np.ndarray:
        """(V,) bool, read-only: the vertices that some face uses."""
        r = np.diff(self.vertex_offsets) > 0
        r.setflags(write=False)
        return r

    def boundary_loops(self) -> list[np.ndarray]:
        """The boundary loops, each an array of vertex ids in order (the mesh's interior on the left)."""
        starts, verts = _boundary_loops(self.face_vertices, self.next_corner, self.twin, self.vertex_offsets, self.vertex_corners)
        return [verts[starts[i] : starts[i + 1]] for i in range(starts.size - 1)]

    def components(self) -> np.ndarray:
        """(V,) int64: the connected component of each vertex (unreferenced vertices get their own)."""
        return self.vertex_component.copy()

    @cached_property
    def vertex_component(self) -> np.ndarray:
        """(V,) int64, read-only: :meth:`components`, computed once for the topology (a
        normal curve never reaches another component, so the transport does not walk there)."""
        c = _components(self.n_vertices, self.face_vertices, self.next_corner)
        c.setflags(write=False)
        return c


def _readonly(*arrays):
    for a in arrays:
        a.setflags(write=False)


def build_topology(n_vertices: int, face_offsets: np.ndarray, face_vertices: np.ndarray) -> Topology:
    """Build and validate the connectivity of a polygon mesh.

    Parameters
    ----------
    n_vertices : int
    face_offsets : (F + 1,) int64, starting at 0, increasing by at least 3
    face_vertices : (C,) int64 in ``[0, n_vertices)``

    Raises
    ------
    MeshError
        A face with fewer than 3 corners or a repeated vertex, an index out of range,
        an edge shared by more than two faces, adjacent faces with opposite
        orientations, or a vertex whose faces do not form one fan.
    """
    V = int(n_vertices)
    fo = np.ascontiguousarray(face_offsets, dtype=np.int64)
    fv = np.ascontiguousarray(face_vertices, dtype=np.int64)
    F = fo.size - 1
    C = fv.size
    if F < 0 or fo[0] != 0 or fo[-1] != C:
        raise MeshError(f"face offsets must start at 0 and end at the corner count {C}; got {fo[:1]} ... {fo[-1:]}")
    sizes = np.diff(fo)
    small = np.flatnonzero(sizes < 3)
    if small.size:
        raise MeshError(f"faces need 3 or more vertices; faces {first_ids(small)} have fewer (the first has {int(sizes[small[0]])})")
    bad = np.flatnonzero((fv < 0) | (fv >= V))
    if bad.size:
        f = np.searchsorted(fo, bad, side="right") - 1
        raise MeshError(
            f"face vertex index out of range [0, {V}): face {int(f[0])} refers to vertex {int(fv[bad[0]])}"
            f" ({bad.size} bad indices in faces {first_ids(np.unique(f))})"
        )
    corner_face = np.repeat(np.arange(F, dtype=np.int64), sizes)
    idx = np.arange(C, dtype=np.int64)
    next_corner = idx + 1
    next_corner[fo[1:] - 1] = fo[:-1]
    prev_corner = idx - 1
    prev_corner[fo[:-1]] = fo[1:] - 1

    # A face that repeats a vertex: sort (face, vertex) keys and look for equal neighbours.
    key = corner_face * V + fv
    order = np.argsort(key, kind="stable")
    sk = key[order]
    dup = np.flatnonzero(sk[1:] == sk[:-1])
    if dup.size:
        faces = np.unique(corner_face[order[dup]])
        raise MeshError(
            f"face {int(faces[0])} repeats vertex {int(fv[order[dup[0]]])}; faces that repeat a vertex: {first_ids(faces)}"
        )

    # Halfedges: directed keys src * V + dst.  An undirected edge with more than two
    # halfedges is non-manifold; two halfedges in the same direction mean the two faces
    # disagree on orientation.
    src = fv
    dst = fv[next_corner]
    lo = np.minimum(src, dst)
    hi = np.maximum(src, dst)
    ukey = lo * V + hi
    uorder = np.argsort(ukey, kind="stable")
    suk = ukey[uorder]
    run_start = np.flatnonzero(np.r_[True, suk[1:] != suk[:-1]])
    run_len = np.diff(np.r_[run_start, C])
    many = np.flatnonzero(run_len > 2)
    if many.size:
        h = uorder[run_start[many[0]] : run_start[many[0]] + run_len[many[0]]]
        raise MeshError(
            f"non-manifold edge ({int(lo[h[0]])}, {int(hi[h[0]])}) is shared by {h.size} faces "
            f"{first_ids(corner_face[h])}; {many.size} such edges in all"
        )
    dkey = src * V + dst
    dorder = np.argsort(dkey, kind="stable")
    sdk = dkey[dorder]
    same = np.flatnonzero(sdk[1:] == sdk[:-1])
    if same.size:
        h0, h1 = dorder[same[0]], dorder[same[0] + 1]
        raise MeshError(
            f"faces {int(corner_face[h0])} and {int(corner_face[h1])} disagree on orientation: both run edge "
            f"({int(src[h0])} -> {int(dst[h0])}) the same way ({same.size} such edges in all); "
            "faces must be counter-clockwise seen from outside"
        )
    rkey = dst * V + src
    pos = np.searchsorted(sdk, rkey)
    pos = np.minimum(pos, C - 1)
    found = sdk[pos] == rkey if C else np.zeros(0, bool)
    twin = np.where(found, dorder[pos], -1).astype(np.int64)

    # Vertex fans, in order; a vertex whose faces form more than one fan is non-manifold.
    vorder = np.argsort(fv, kind="stable").astype(np.int64)
    vertex_offsets = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(np.bincount(fv, minlength=V), out=vertex_offsets[1:])
    vertex_corners, bad_vertex = _vertex_fans(V, prev_corner, twin, vertex_offsets, vorder)
    if bad_vertex >= 0:
        n = vertex_offsets[bad_vertex + 1] - vertex_offsets[bad_vertex]
        raise MeshError(
            f"non-manifold vertex {bad_vertex}: its {n} faces {first_ids(corner_face[vorder[vertex_offsets[bad_vertex]:vertex_offsets[bad_vertex + 1]]])} "
            "do not form a single fan"
        )
    boundary_vertex = np.zeros(V, dtype=bool)
    boundary_vertex[fv[twin < 0]] = True
    arrays = (fo, fv, corner_face, next_corner, prev_corner, twin, vertex_offsets, vertex_corners, boundary_vertex)
    _readonly(*arrays)
    return Topology(V, *arrays)


@kernel
def _vertex_fans(V, prev_corner, twin, vertex_offsets, by_vertex):
    """Order each vertex's corners into its fan; return (fans, first bad vertex or -1)."""
    out = np.empty_like(by_vertex)
    for v in range(V):
        s = vertex_offsets[v]
        n = vertex_offsets[v + 1] - s
        if n == 0:
            continue
        start = by_vertex[s]
        n_starts = 0
        for k in range(s, s + n):
            if twin[by_vertex[k]] < 0:
                start = by_vertex[k]
                n_starts += 1
        if n_starts > 1:
            return out, v
        h = start
        count = 0
        while True:
            out[s + count] = h
            count += 1
            t = twin[prev_corner[h]]
            if t < 0 or t == start or count >= n:
                break
            h = t
        if count != n or (n_starts == 1 and twin[prev_corner[h]] >= 0):
            return out, v
        if n_starts == 0 and twin[prev_corner[h]] != start:
            return out, v
    return out, -1


@kernel
def _boundary_loops(face_vertices, next_corner, twin, vertex_offsets, vertex_corners):
    C = face_vertices.size
    V = vertex_offsets.size - 1
    # The boundary halfedge leaving each boundary vertex is the first corner of its fan.
    out_edge = np.full(V, -1, np.int64)
    for v in range(V):
        s = vertex_offsets[v]
        if vertex_offsets[v + 1] > s and twin[vertex_corners[s]] < 0:
            out_edge[v] = vertex_corners[s]
    seen = np.zeros(C, np.bool_)
    verts = np.empty(C, np.int64)
    starts = np.empty(C + 1, np.int64)
    n_loops = 0
    n = 0
    starts[0] = 0
    for h0 in range(C):
        if twin[h0] >= 0 or seen[h0]:
            continue
        h = h0
        while not seen[h]:
            seen[h] = True
            verts[n] = face_vertices[h]
            n += 1
            h = out_edge[face_vertices[next_corner[h]]]
        n_loops += 1
        starts[n_loops] = n
    return starts[: n_loops + 1].copy(), verts[:n].copy()


@kernel
def union_find(n, a, b):
    """(n,) int64: the root of each of ``n`` items after joining ``a[k]`` and ``b[k]`` for
    every ``k`` in order (path halving; a root is its set's least item)."""
    parent = np.arange(n)
    for k in range(a.size):
        x = a[k]
        y = b[k]
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        while parent[y] != y:
            parent[y] = parent[parent[y]]
            y = parent[y]
        if x != y:
            parent[max(x, y)] = min(x, y)
    for f in range(n):
        r = f
        while parent[r] != r:
            r = parent[r]
        parent[f] = r
    return parent


@kernel
def _components(V, face_vertices, next_corner):
    root = union_find(V, face_vertices, face_vertices[next_corner])
    label = np.full(V, -1, np.int64)
    n = 0
    for v in range(V):
        r = root[v]
        if label[r] < 0:
            label[r] = n
            n += 1
        label[v] = label[r]
    return label
