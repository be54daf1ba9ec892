"""How the mesh is laid out on the page so that a drag sends only what moved.

The faces are cut into spatially compact chunks (a median split of the face centroids
along the longest axis, at most ``chunk_faces`` faces each), and each chunk is drawn as
one viser mesh per checker colour plus one wireframe mesh of its polygon edges — the
true edges, not the triangles the renderer needs: each edge ``(a, b)`` is the
degenerate triangle ``(a, b, b)``, whose wireframe is just that edge, so the wireframe
costs one position per vertex (a third of what line segments would send, and drawn as
plain GL lines).  At mouse-down the chunks that
hold an active vertex are noted, and every drag resends only their vertices: the cost
of an update follows the brush, not the mesh.  The nodes are never replaced (a node
removed under the pointer would end the drag), only their vertices change.

The wireframe is lifted off the surface by a small fraction of an edge along the
normal of the face each vertex lies on, so it is not lost in the surface's depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pattern import PALETTE, WIRE_COLOUR
from .picking import fan_triangles

__all__ = ["Layout", "Part", "MeshView"]


@dataclass(frozen=True)
class Part:
    """One drawn piece: a chunk's faces of one colour (``faces`` local to ``vertices``)."""

    chunk: int
    colour: int
    vertices: np.ndarray  # (n,) int64 global vertex ids
    faces: np.ndarray  # (m, 3) uint32 into ``vertices`` (for the wireframe: (a, b, b) per edge)


def _chunks(centroids: np.ndarray, limit: int) -> list[np.ndarray]:
    """Median split of points along their longest axis until each piece has at most ``limit``."""
    out, stack = [], [np.arange(centroids.shape[0])]
    while stack:
        idx = stack.pop()
        if idx.size <= limit:
            if idx.size:
                out.append(np.sort(idx))
            continue
        c = centroids[idx]
        ax = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
        mid = idx.size // 2
        order = np.argpartition(c[:, ax], mid)
        stack += [idx[order[mid:]], idx[order[:mid]]]
    return out


class Layout:
    """The chunks, their coloured parts and their edges (pure numpy; see the module notes).

    Parameters
    ----------
    mesh : Mesh
    classes : (F,) int
        Each face's colour, an index into the palette.
    chunk_faces : int
        At most this many faces per chunk.
    """

    def __init__(self, mesh, classes: np.ndarray, *, chunk_faces: int = 8192):
        fo, fv = mesh.face_offsets, mesh.face_vertices
        P = mesh.vertices
        V, F = mesh.n_vertices, mesh.n_faces
        tris, tri_face = fan_triangles(fo, fv)
        sizes = np.diff(fo)
        cent = np.add.reduceat(P[fv], fo[:-1], axis=0) / np.maximum(sizes, 1)[:, None] if F else np.zeros((0, 3))
        self.chunks = _chunks(cent, int(chunk_faces))
        self.face_chunk = np.zeros(F, np.int64)
        for k, faces in enumerate(self.chunks):
            self.face_chunk[faces] = k
        classes = np.asarray(classes, dtype=np.int64)
        self.parts: list[Part] = []
        tri_chunk = self.face_chunk[tri_face]
        tri_class = classes[tri_face]
        order = np.lexsort((tri_class, tri_chunk))
        keys = tri_chunk[order] * (int(classes.max(initial=0)) + 1) + tri_class[order]
        starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]]) if keys.size else np.zeros(0, np.int64)
        for s, e in zip(starts, np.r_[starts[1:], keys.size].astype(np.int64)):
            sel = order[s:e]
            t = tris[sel]
            verts, local = np.unique(t, return_inverse=True)
            self.parts.append(Part(int(tri_chunk[sel[0]]), int(tri_class[sel[0]]), verts,
                                   local.reshape(-1, 3).astype(np.uint32)))
        # Undirected polygon edges, each drawn once, with the chunk of the first face that has it.
        topo = mesh.topology
        a, b = fv, fv[topo.next_corner]
        key = np.minimum(a, b) * max(V, 1) + np.maximum(a, b)
        _, first = np.unique(key, return_index=True)
        edge_chunk = self.face_chunk[topo.corner_face[first]] if first.size else np.zeros(0, np.int64)
        edges = np.stack([a[first], b[first]], axis=1)
        self.wires: list[Part] = []
        for k in range(len(self.chunks)):
            e = edges[edge_chunk == k]
            verts, local = np.unique(e, return_inverse=True)
            local = local.reshape(-1, 2)
            self.wires.append(Part(k, -1, verts, np.stack([local[:, 0], local[:, 1], local[:, 1]], axis=1)
                                   .astype(np.uint32)))
        self.n_vertices = V

    def touched(self, active: np.ndarray) -> tuple[list[int], list[int]]:
        """The parts and the wire chunks that hold a vertex of ``active``."""
        mask = np.zeros(self.n_vertices, bool)
        mask[np.asarray(active, dtype=np.int64)] = True
        parts = [i for i, p in enumerate(self.parts) if mask[p.vertices].any()]
        wires = [k for k, w in enumerate(self.wires) if w.vertices.size and mask[w.vertices].any()]
        return parts, wires


class MeshView:
    """The mesh's viser nodes: checker parts and wireframe, updated by chunk.

    Parameters
    ----------
    scene : viser.SceneApi
    layout : Layout
    positions : (V, 3) float
    normals : (V, 3) float
        For lifting the wireframe off the surface.
    lift : float
        How far, in the mesh's units.
    """

    def __init__(self, scene, layout: Layout, positions: np.ndarray, normals: np.ndarray, lift: float):
        self.layout = layout
        self.lift = float(lift)
        self.mesh_handles = []
        for i, p in enumerate(layout.parts):
            h = scene.add_mesh_simple(f"/brush/mesh/c{p.chunk}_{p.colour}", positions[p.vertices].astype(np.float32),
                                      p.faces, color=PALETTE[p.colour % len(PALETTE)], side="double",
                                      cast_shadow=False, receive_shadow=False)
            self.mesh_handles.append(h)
        self.wire_handles = []
        for k, w in enumerate(layout.wires):
            if w.vertices.size == 0:
                self.wire_handles.append(None)
                continue
            lifted = positions[w.vertices] + self.lift * normals[w.vertices]
            self.wire_handles.append(scene.add_mesh_simple(
                f"/brush/wire/c{k}", lifted.astype(np.float32), w.faces, color=WIRE_COLOUR, wireframe=True,
                cast_shadow=False, receive_shadow=False))
        self.parts_touched = list(range(len(layout.parts)))
        self.wires_touched = [k for k, h in enumerate(self.wire_handles) if h is not None]

    def focus(self, active: np.ndarray | None) -> None:
        """Send only the chunks that hold a vertex of ``active`` from now on (None: everything)."""
        if active is None:
            self.parts_touched = list(range(len(self.layout.parts)))
            self.wires_touched = [k for k, h in enumerate(self.wire_handles) if h is not None]
        else:
            self.parts_touched, self.wires_touched = self.layout.touched(active)

    def show(self, positions: np.ndarray, normals: np.ndarray) -> int:
        """Send the touched chunks' vertices; returns the number of bytes queued."""
        sent = 0
        for i in self.parts_touched:
            p = self.layout.parts[i]
            v = positions[p.vertices].astype(np.float32)
            self.mesh_handles[i].vertices = v
            sent += v.nbytes
        for k in self.wires_touched:
            w = self.layout.wires[k].vertices
            v = (positions[w] + self.lift * normals[w]).astype(np.float32)
            self.wire_handles[k].vertices = v
            sent += v.nbytes
        return sent

    def show_wireframe(self, visible: bool) -> None:
        for h in self.wire_handles:
            if h is not None:
                h.visible = bool(visible)
