"""Face and vertex normals.

The vertex normal is the corner-angle-weighted mean of the unit normals of the
incident faces (Thürmer and Wüthrich 1998): it depends on the shape of the fan, not
on how the faces around the vertex are subdivided, and on a sphere it is second-order
accurate on regular meshes.  A face's normal is Newell's vector area, which for a quad
is half the cross product of its two diagonals (so a non-planar quad gets the normal
of its diagonals, as ``SPEC.md`` asks) and for a planar n-gon is its exact normal.
"""

from __future__ import annotations

import numpy as np

__all__ = ["face_vector_areas", "vertex_normals", "corner_angles"]


def face_vector_areas(P, face_offsets, face_vertices):
    """(F, 3): ½ Σ p_i × p_{i+1} over each face (Newell's method)."""
    fo = face_offsets
    if fo.size <= 1:
        return np.zeros((0, 3))
    fv = face_vertices
    nxt = np.arange(fv.size) + 1
    nxt[fo[1:] - 1] = fo[:-1]
    # Relative to each face's first corner, so far-from-origin meshes lose no digits.
    first = np.repeat(fv[fo[:-1]], np.diff(fo))
    a = P[fv] - P[first]
    b = P[fv[nxt]] - P[first]
    cr = np.cross(a, b)
    out = np.add.reduceat(cr, fo[:-1], axis=0) * 0.5
    out.setflags(write=False)
    return out


def corner_angles(P, topology):
    """(C,): the interior angle at each corner, between its two face edges, in 3D."""
    t = topology
    fv = t.face_vertices
    e1 = P[fv[t.next_corner]] - P[fv]
    e2 = P[fv[t.prev_corner]] - P[fv]
    cr = np.linalg.norm(np.cross(e1, e2), axis=1)
    dot = np.einsum("ij,ij->i", e1, e2)
    return np.arctan2(cr, dot)


def vertex_normals(P, topology, face_normals):
    """(V, 3): unit angle-weighted vertex normals; zero where no face gives one."""
    t = topology
    w = corner_angles(P, t)
    fn = face_normals[t.corner_face] * w[:, None]
    V = P.shape[0]
    n = np.stack([np.bincount(t.face_vertices, weights=fn[:, k], minlength=V) for k in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0)
    out.setflags(write=False)
    return out
