"""The peers meshslide is measured against, each split the way meshslide is.

Every peer has the same three steps, so that the benchmark times the same things for all:

``prepare(P)``
    What the peer must redo when the positions change (a brush stroke, an animation
    frame): normals, acceleration structures, factorisations.
``mouse_down(handle, active, w, d)``
    What depends on the handle and the region but not on the drag.
``drag(d)``
    One displacement: the new positions of the active vertices, ``(A, 3)``.

The peers:

* :class:`Floor` — the numpy planar translation ``P[active] + w[:, None] * d``, the least
  any slide must cost (nothing is prepared);
* :class:`Snap` — each active vertex moved by ``d`` flattened into its tangent plane
  (times the falloff), then snapped to the closest point of the mesh with a libigl
  ``AABB`` tree built for the current positions (angle-weighted libigl vertex normals);
* :class:`Geodesic` — potpourri3d: ``MeshVectorHeatSolver.transport_tangent_vector``
  from the handle gives each active vertex its direction, then
  ``GeodesicTracer.trace_geodesic_from_vertex`` traces ``w · d'`` from it.  Both
  solvers precompute on construction (``prepare``); ``mouse_down`` runs the transport
  (one vector-heat solve per handle, :meth:`Geodesic.transport`).

The last two need the ``bench`` extra (``potpourri3d``, ``libigl``); :func:`available`
says which peers can run here.  Both work on the fan-triangulated mesh.
"""

from __future__ import annotations

import importlib.util
import time

import numpy as np

__all__ = ["Floor", "Snap", "Geodesic", "available", "PEERS"]


def available() -> dict[str, bool]:
    """Which peers can run: ``{"floor": True, "snap": <libigl>, "geodesic": <potpourri3d>}``."""
    return {"floor": True,
            "snap": importlib.util.find_spec("igl") is not None,
            "geodesic": importlib.util.find_spec("potpourri3d") is not None}


class Floor:
    """``P[active] + w[:, None] * d``: the planar translation, the floor of any slide."""

    name = "floor"

    def __init__(self, triangles):
        self.P = None

    def prepare(self, P):
        self.P = P

    def mouse_down(self, handle, active, w, d):
        self.active, self.w = active, w

    def drag(self, d):
        return self.P[self.active] + self.w[:, None] * d


class Snap:
    """Flatten ``d`` into each vertex's tangent plane, move, snap to the mesh (libigl AABB)."""

    name = "snap"

    def __init__(self, triangles):
        import igl

        self.igl = igl
        self.T = np.ascontiguousarray(triangles, dtype=np.int64)
        kind = igl.PerVertexNormalsWeightingType
        self._weighting = getattr(kind, "PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE", None)

    def prepare(self, P):
        igl = self.igl
        self.P = np.ascontiguousarray(P, dtype=np.float64)
        if self._weighting is not None:
            self.N = igl.per_vertex_normals(self.P, self.T, self._weighting)
        else:
            self.N = igl.per_vertex_normals(self.P, self.T)
        self.tree = igl.AABB()
        self.tree.init(self.P, self.T)

    def mouse_down(self, handle, active, w, d):
        self.active, self.w = active, w
        self.n = self.N[active]

    def drag(self, d):
        n = self.n
        flat = d[None, :] - (n @ d)[:, None] * n
        q = self.P[self.active] + self.w[:, None] * flat
        _, _, closest = self.tree.squared_distance(self.P, self.T, q)
        return closest


class Geodesic:
    """Vector-heat transport of the handle's direction, then one geodesic trace per vertex.

    ``drag`` traces every active vertex; :meth:`trace_sample` times a subsample of the
    traces so that a slow case can be extrapolated.
    """

    name = "geodesic"

    def __init__(self, triangles):
        import potpourri3d as pp3d

        self.pp3d = pp3d
        self.T = np.ascontiguousarray(triangles, dtype=np.int64)
        self.construct_seconds = {}
        self._carried_for = None

    def prepare(self, P):
        pp3d = self.pp3d
        self.P = np.ascontiguousarray(P, dtype=np.float64)
        t0 = time.perf_counter()
        self.solver = pp3d.MeshVectorHeatSolver(self.P, self.T)
        t1 = time.perf_counter()
        self.tracer = pp3d.GeodesicTracer(self.P, self.T)
        t2 = time.perf_counter()
        self.frames = self.solver.get_tangent_frames()
        self.construct_seconds = {"vector heat solver": t1 - t0, "geodesic tracer": t2 - t1}
        self._carried_for = None

    def transport(self, handle):
        """The handle's first frame axis carried to every vertex, (V, 2) in their frames.

        The transport is a rotation per vertex, linear in the handle's vector, so the
        quarter turn of this carries the second axis: one solve serves every drag.
        Kept per handle (it depends on the positions and the handle, not the region).
        """
        if self._carried_for != int(handle):
            ext = np.asarray(self.solver.transport_tangent_vector(int(handle), [1.0, 0.0]))
            self._carried = np.where(np.isfinite(ext), ext, 0.0)
            self._carried_for = int(handle)
        return self._carried

    def mouse_down(self, handle, active, w, d):
        bx, by, _ = self.frames
        self.handle, self.active, self.w = int(handle), active, w
        self.carried = self.transport(handle)[active]
        self.bx, self.by = bx[active], by[active]

    def _vectors(self, d):
        bx, by, _ = self.frames
        a, b = d @ bx[self.handle], d @ by[self.handle]
        e = self.carried
        u = a * e[:, 0] - b * e[:, 1]
        v = a * e[:, 1] + b * e[:, 0]
        return self.w[:, None] * (u[:, None] * self.bx + v[:, None] * self.by)

    def drag(self, d, rows=None):
        vec = self._vectors(d)
        rows = np.arange(self.active.size) if rows is None else rows
        out = np.empty((rows.size, 3))
        trace = self.tracer.trace_geodesic_from_vertex
        for k, i in enumerate(rows):
            out[k] = np.asarray(trace(int(self.active[i]), vec[i]))[-1]
        return out

    def trace_sample(self, d, n: int, seed: int = 0):
        """Seconds per trace over ``n`` random active vertices (all of them if fewer)."""
        rng = np.random.default_rng(seed)
        A = self.active.size
        rows = np.arange(A) if A <= n else np.sort(rng.choice(A, n, replace=False))
        t0 = time.perf_counter()
        self.drag(d, rows)
        return (time.perf_counter() - t0) / max(rows.size, 1), rows.size


PEERS = {"floor": Floor, "snap": Snap, "geodesic": Geodesic}
