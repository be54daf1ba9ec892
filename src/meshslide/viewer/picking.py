"""Picking: which point of the surface, and which handle vertex, a click ray meets.

viser reports a click as a ray in world coordinates (and a drag by the point its own
renderer hit); the brush casts that ray itself against the server's exact geometry,
so the handle never depends on what the browser drew.  The faces are fan-triangulated
once per topology (:func:`fan_triangles`) and the ray is tested against every triangle
at once (Möller–Trumbore, vectorised numpy), both
sides, nearest hit first.  The handle is then the vertex nearest the hit point — the
paper's "vertex that is closest to the brush's center" (§4) — among the hit face's
corners and their neighbours, so a vertex across a gap (a lip, an eyelid) is never
taken.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MeshslideError
from ..triangulate import fan_triangles

__all__ = ["Pick", "fan_triangles", "cast_ray", "pick_handle"]


def _check_ray(origin, direction) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(origin, dtype=np.float64).reshape(-1)
    d = np.asarray(direction, dtype=np.float64).reshape(-1)
    if o.shape != (3,) or d.shape != (3,):
        raise MeshslideError(f"a ray needs a 3-vector origin and direction; got shapes {o.shape} and {d.shape}")
    n = float(np.linalg.norm(d))
    if not (np.all(np.isfinite(o)) and np.isfinite(n)) or n == 0.0:
        raise MeshslideError(f"a ray needs a finite origin and a non-zero direction; got {o.tolist()}, {d.tolist()}")
    return o, d / n


def cast_ray(positions: np.ndarray, triangles: np.ndarray, origin, direction) -> tuple[int, float, float, float] | None:
    """The nearest triangle a ray meets (either side), by Möller–Trumbore.

    Parameters
    ----------
    positions : (V, 3) float
    triangles : (T, 3) int
    origin, direction : (3,) float
        The ray; ``direction`` need not be unit length.

    Returns
    -------
    (triangle, distance, u, v) or None
        The hit triangle, the distance along the unit ray, and the barycentric
        coordinates of the hit, ``P = (1-u-v) a + u b + v c``; None if the ray meets
        nothing in front of its origin.
    """
    o, d = _check_ray(origin, direction)
    P = np.asarray(positions, dtype=np.float64)
    a = P[triangles[:, 0]]
    e1 = P[triangles[:, 1]] - a
    e2 = P[triangles[:, 2]] - a
    pvec = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    scale = np.einsum("ij,ij->i", e1, e1) * np.einsum("ij,ij->i", e2, e2)
    ok = det * det > 1e-24 * scale  # not edge-on to the ray, and not degenerate
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
    tvec = o - a
    u = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    v = (qvec @ d) * inv
    t = np.einsum("ij,ij->i", e2, qvec) * inv
    eps = 1e-12
    hit = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1.0 + eps) & (t > 0.0)
    if not hit.any():
        return None
    idx = np.flatnonzero(hit)
    k = int(idx[np.argmin(t[idx])])
    return k, float(t[k]), float(u[k]), float(v[k])


@dataclass(frozen=True)
class Pick:
    """Where a ray met the surface.

    Attributes
    ----------
    vertex : int
        The handle: the vertex nearest ``point`` among the hit face's corners and
        their neighbours.
    point : (3,) float64
        The hit point (the brush centre).
    face : int
        The face hit.
    distance : float
        Along the ray from its origin.
    """

    vertex: int
    point: np.ndarray
    face: int
    distance: float


def nearest_vertex_near_face(mesh, positions: np.ndarray, face: int, point: np.ndarray) -> int:
    """The vertex nearest ``point`` among the corners of ``face`` and of the faces round them."""
    t = mesh.topology
    corners = t.face_vertices[t.face_offsets[face] : t.face_offsets[face + 1]]
    faces = [face]
    for c in corners:
        fan = t.vertex_corners[t.vertex_offsets[c] : t.vertex_offsets[c + 1]]
        faces.extend(t.corner_face[fan].tolist())
    cand = np.unique(np.concatenate([t.face_vertices[t.face_offsets[f] : t.face_offsets[f + 1]] for f in set(faces)]))
    d = np.linalg.norm(positions[cand] - point, axis=1)
    return int(cand[np.argmin(d)])


def pick_handle(mesh, positions: np.ndarray, triangles: np.ndarray, triangle_face: np.ndarray, origin,
                direction) -> Pick | None:
    """Cast a click ray on the mesh at ``positions`` and take the handle under it.

    Parameters
    ----------
    mesh : Mesh
        For the connectivity.
    positions : (V, 3) float64
        The current vertex positions (the committed slide).
    triangles, triangle_face :
        From :func:`fan_triangles` of ``mesh``.
    origin, direction : (3,) float
        The ray, in the mesh's coordinates.

    Returns
    -------
    Pick or None
        None when the ray misses the surface.
    """
    hit = cast_ray(positions, triangles, origin, direction)
    if hit is None:
        return None
    k, dist, u, v = hit
    a, b, c = positions[triangles[k]]
    point = (1.0 - u - v) * a + u * b + v * c
    face = int(triangle_face[k])
    return Pick(nearest_vertex_near_face(mesh, positions, face, point), point, face, dist)
