"""How the mesh is laid out on the page so that a drag sends only what moved.

The faces are cut into spatially compact chunks (a median split of the face centroids
along the longest axis, at most ``chunk_faces`` faces each), and each chunk is drawn as
one viser mesh per checker colour plus one wireframe mesh of its polygon edges — the
true edges, not the triangles the renderer needs: each edge ``(a, b)`` is the
degenerate triangle ``(a, b, b)``, whose wireframe is just that edge, so the wireframe
costs one position per vertex (a third of what line segments would send, and drawn as
plain GL lines).

A drag sends only what moves.  At mouse-down (:meth:`MeshView.begin`) the triangles
and edges with an active corner leave their chunks (each touched chunk is sent its
smaller face list once) and become the *patch*: one small node per colour and one
wireframe, holding those triangles' vertices alone.  Every drag frame sends the
patch's vertices, so an update costs about twelve bytes per active vertex and its
ring whatever the chunk size (on a 27k-vertex head, a 1k-vertex brush sends ~40 kB a
frame, not the 150-300 kB of the chunks it touches).  The fold-free flow's region
travels with the handle: when a frame moves a vertex outside the patch, the patch moves
(:meth:`MeshView.move`) to the vertices that frame moves and those round the handle,
and the triangles it leaves, whose vertices the drag has left behind, go back to their
chunks, so the patch stays the size of the brush rather than of the drag's whole
track.  The release (:meth:`MeshView.end`) gives the triangles back to their chunks
and draws every chunk the press's patches took from at the committed positions, and
removes the patch.  The chunks' nodes are never replaced (a node
removed under the pointer would end the drag), only their vertices and faces change.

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
    items: np.ndarray  # (m,) int64: the global triangle (or, for the wireframe, edge) of each row of ``faces``


@dataclass(frozen=True)
class Patch:
    """What a press takes out of the chunks: the triangles and edges with an active corner.

    Attributes
    ----------
    kept : list of (part index, (m, 3) uint32)
        Each touched part's faces that stay in it.
    kept_wires : list of (wire index, (m, 3) uint32)
    colours : list of (colour, (n,) int64 vertices, (m, 3) uint32 faces)
        The patch's triangles, one piece per colour.
    wire : ((n,) int64 vertices, (m, 3) uint32 faces) or None
        The patch's edges as degenerate triangles.
    """

    kept: list
    kept_wires: list
    colours: list
    wire: tuple | None

    @property
    def n_positions(self) -> int:
        """How many positions a frame sends."""
        return sum(v.size for _, v, _ in self.colours) + (0 if self.wire is None else self.wire[0].size)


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


def _local(edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges (k, 2) as their vertices and degenerate triangles (a, b, b) local to them."""
    verts, local = np.unique(edges, return_inverse=True)
    local = local.reshape(-1, 2)
    return verts, np.stack([local[:, 0], local[:, 1], local[:, 1]], axis=1).astype(np.uint32)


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
                                   local.reshape(-1, 3).astype(np.uint32), sel))
        # Undirected polygon edges, each drawn once, with the chunk of the first face that has it.
        topo = mesh.topology
        a, b = fv, fv[topo.next_corner]
        key = np.minimum(a, b) * max(V, 1) + np.maximum(a, b)
        _, first = np.unique(key, return_index=True)
        edge_chunk = self.face_chunk[topo.corner_face[first]] if first.size else np.zeros(0, np.int64)
        edges = np.stack([a[first], b[first]], axis=1)
        self.wires: list[Part] = []
        for k in range(len(self.chunks)):
            ids = np.flatnonzero(edge_chunk == k)
            verts, local = _local(edges[ids])
            self.wires.append(Part(k, -1, verts, local, ids))
        self.triangles, self.triangle_colour, self.edges = tris, tri_class, edges
        self.n_vertices = V

    def patch(self, active: np.ndarray) -> Patch:
        """The triangles and edges with a corner in ``active``, out of their parts (see the module notes)."""
        mask = np.zeros(self.n_vertices, bool)
        mask[np.asarray(active, dtype=np.int64)] = True
        hot_tri = mask[self.triangles].any(axis=1)
        hot_edge = mask[self.edges].any(axis=1)
        kept = [(i, p.faces[~hot_tri[p.items]]) for i, p in enumerate(self.parts) if hot_tri[p.items].any()]
        kept_wires = [(k, w.faces[~hot_edge[w.items]]) for k, w in enumerate(self.wires)
                      if w.items.size and hot_edge[w.items].any()]
        colours = []
        ids = np.flatnonzero(hot_tri)
        for c in np.unique(self.triangle_colour[ids]):
            verts, local = np.unique(self.triangles[ids[self.triangle_colour[ids] == c]], return_inverse=True)
            colours.append((int(c), verts, local.reshape(-1, 3).astype(np.uint32)))
        e = np.flatnonzero(hot_edge)
        return Patch(kept, kept_wires, colours, _local(self.edges[e]) if e.size else None)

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
        self.scene = scene
        self.layout = layout
        self.lift = float(lift)
        self.wireframe = True
        #: The press's patch and its nodes, between :meth:`begin` and :meth:`end`.
        self.patch: Patch | None = None
        self.patch_vertices = np.zeros(layout.n_vertices, bool)  # the vertices the patch was built for
        self._patch_nodes: list = []
        self._taken_parts: set = set()  # the chunks this press's patches took triangles from
        self._taken_wires: set = set()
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
            self.wire_handles.append(scene.add_mesh_simple(
                f"/brush/wire/c{k}", self._lifted(w.vertices, positions, normals), w.faces, color=WIRE_COLOUR, wireframe=True,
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

    def _lifted(self, verts: np.ndarray, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """The wireframe's vertices ``verts``, lifted off the surface along their normals."""
        return (positions[verts] + self.lift * normals[verts]).astype(np.float32)

    def show(self, positions: np.ndarray, normals: np.ndarray) -> int:
        """Send the touched chunks' vertices; returns the number of bytes queued."""
        return self._send(self.parts_touched, self.wires_touched, positions, normals)

    def _send(self, parts, wires, positions: np.ndarray, normals: np.ndarray) -> int:
        """Send the vertices of the chunks ``parts`` and wire chunks ``wires``; the bytes queued."""
        sent = 0
        for i in parts:
            v = positions[self.layout.parts[i].vertices].astype(np.float32)
            self.mesh_handles[i].vertices = v
            sent += v.nbytes
        for k in wires:
            v = self._lifted(self.layout.wires[k].vertices, positions, normals)
            self.wire_handles[k].vertices = v
            sent += v.nbytes
        return sent

    def begin(self, active: np.ndarray, positions: np.ndarray, normals: np.ndarray) -> None:
        """Mouse-down: take the triangles and edges with an active corner out of their
        chunks into the patch, drawn at ``positions`` (call inside ``server.atomic()``)."""
        self.end(positions, normals)
        self._take(active, positions, normals)

    def move(self, active: np.ndarray, positions: np.ndarray, normals: np.ndarray) -> int:
        """During a drag: the patch moved to the triangles and edges with a corner in
        ``active``; those it leaves go back to their chunks, drawn at ``positions`` (the
        fold-free flow's region travels with the handle and leaves still vertices behind
        it).  Returns the number of bytes queued."""
        patch = self.patch
        if patch is None:
            return self._take(active, positions, normals)
        new = self.layout.patch(active)
        # A chunk both patches take from is sent its vertices, which the triangles it gets
        # back moved, and its new face list (by _take), not its whole face list between.
        again = {i for i, _ in new.kept}
        again_wires = {k for k, _ in new.kept_wires}
        sent = self._give_back(positions, normals, [i for i, _ in patch.kept if i not in again],
                               [k for k, _ in patch.kept_wires if k not in again_wires])
        sent += self._send(again, again_wires, positions, normals)
        return sent + self._take(active, positions, normals, new)

    def _take(self, active, positions, normals, patch=None) -> int:
        """The patch of ``active`` (``patch``, when already made) out of its chunks; the
        bytes queued."""
        lay = self.layout
        patch = lay.patch(active) if patch is None else patch
        sent = 0
        for i, faces in patch.kept:
            self.mesh_handles[i].faces = faces
            self._taken_parts.add(i)
            sent += faces.nbytes
        for k, faces in patch.kept_wires:
            self.wire_handles[k].faces = faces
            self._taken_wires.add(k)
            sent += faces.nbytes
        nodes = []
        for colour, verts, faces in patch.colours:
            v = positions[verts].astype(np.float32)
            nodes.append((verts, False, self.scene.add_mesh_simple(
                f"/brush/patch/c{colour}", v, faces,
                color=PALETTE[colour % len(PALETTE)], side="double", cast_shadow=False, receive_shadow=False)))
            sent += v.nbytes + faces.nbytes
        if patch.wire is not None:
            verts, faces = patch.wire
            v = self._lifted(verts, positions, normals)
            nodes.append((verts, True, self.scene.add_mesh_simple(
                "/brush/patch/wire", v, faces, color=WIRE_COLOUR, wireframe=True, cast_shadow=False,
                receive_shadow=False, visible=self.wireframe)))
            sent += v.nbytes + faces.nbytes
        self.patch, self._patch_nodes = patch, nodes
        self.patch_vertices = np.zeros(lay.n_vertices, bool)
        self.patch_vertices[np.asarray(active, dtype=np.int64)] = True
        return sent

    def covers(self, active: np.ndarray) -> bool:
        """Whether every vertex of ``active`` is one the patch lets move."""
        return self.patch is not None and bool(self.patch_vertices[active].all())

    def show_patch(self, positions: np.ndarray, normals: np.ndarray) -> int:
        """A drag frame: send the patch's vertices; returns the number of bytes queued."""
        sent = 0
        for verts, lifted, h in self._patch_nodes:
            v = self._lifted(verts, positions, normals) if lifted else positions[verts].astype(np.float32)
            h.vertices = v
            sent += v.nbytes
        return sent

    def end(self, positions: np.ndarray, normals: np.ndarray) -> None:
        """Release or cancel: the patch's triangles back in their chunks, every chunk the
        press's patches took from drawn at ``positions``, and the patch removed (call
        inside ``server.atomic()``)."""
        if self.patch is None:
            return
        self._give_back(positions, normals, sorted(self._taken_parts), sorted(self._taken_wires))
        self._taken_parts, self._taken_wires = set(), set()

    def _give_back(self, positions, normals, parts, wires) -> int:
        """The patch removed and the chunks ``parts`` (and wire chunks ``wires``) whole
        again, drawn at ``positions``; the bytes queued."""
        sent = 0
        for i in parts:
            p = self.layout.parts[i]
            h = self.mesh_handles[i]
            h.vertices = v = positions[p.vertices].astype(np.float32)
            h.faces = p.faces
            sent += v.nbytes + p.faces.nbytes
        for k in wires:
            w = self.layout.wires[k]
            h = self.wire_handles[k]
            h.vertices = v = self._lifted(w.vertices, positions, normals)
            h.faces = w.faces
            sent += v.nbytes + w.faces.nbytes
        for _, _, h in self._patch_nodes:
            h.remove()
        self.patch, self._patch_nodes = None, []
        return sent

    def show_wireframe(self, visible: bool) -> None:
        self.wireframe = bool(visible)
        for h in self.wire_handles:
            if h is not None:
                h.visible = self.wireframe
        for _, lifted, h in self._patch_nodes:
            if lifted:
                h.visible = self.wireframe
