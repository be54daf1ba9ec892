"""Face and vertex normals.

The vertex normal is the corner-angle-weighted mean of the unit normals of the
incident faces (Thürmer and Wüthrich 1998): it depends on the shape of the fan, not
on how the faces around the vertex are subdivided, and on a sphere it is second-order
accurate on regular meshes.  A face's normal is Newell's vector area, which for a quad
is half the cross product of its two diagonals (so a non-planar quad gets the normal
of its diagonals, as ``SPEC.md`` asks) and for a planar n-gon is its exact normal.

Both are numba kernels parallel over faces and over vertices (each vertex gathers
from its own fan, so no two threads write the same row): every brush stroke and every
animation frame recomputes them for the moved positions, and in numpy the vertex
normals of a 221k-vertex mesh took about 0.3 s, in these kernels a few milliseconds.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel, prange

__all__ = ["face_vector_areas", "vertex_normals", "unit_rows"]


@kernel(parallel=True)
def _face_vector_areas(P, face_offsets, face_vertices):
    F = face_offsets.size - 1
    out = np.zeros((F, 3))
    for f in prange(F):
        s = face_offsets[f]
        n = face_offsets[f + 1] - s
        o = face_vertices[s]
        ox, oy, oz = P[o, 0], P[o, 1], P[o, 2]
        x = 0.0
        y = 0.0
        z = 0.0
        # Relative to the first corner, so far-from-origin meshes lose no digits.
        for j in range(n):
            a = face_vertices[s + j]
            b = face_vertices[s + (j + 1) % n]
            ax, ay, az = P[a, 0] - ox, P[a, 1] - oy, P[a, 2] - oz
            bx, by, bz = P[b, 0] - ox, P[b, 1] - oy, P[b, 2] - oz
            x += ay * bz - az * by
            y += az * bx - ax * bz
            z += ax * by - ay * bx
        out[f, 0] = 0.5 * x
        out[f, 1] = 0.5 * y
        out[f, 2] = 0.5 * z
    return out


@kernel(parallel=True)
def _vertex_normals(P, face_offsets, face_vertices, corner_face, next_corner, prev_corner, vertex_offsets,
                    vertex_corners, face_normals):
    V = vertex_offsets.size - 1
    out = np.zeros((V, 3))
    for v in prange(V):
        x = 0.0
        y = 0.0
        z = 0.0
        for k in range(vertex_offsets[v], vertex_offsets[v + 1]):
            h = vertex_corners[k]
            a = face_vertices[next_corner[h]]
            b = face_vertices[prev_corner[h]]
            e1x, e1y, e1z = P[a, 0] - P[v, 0], P[a, 1] - P[v, 1], P[a, 2] - P[v, 2]
            e2x, e2y, e2z = P[b, 0] - P[v, 0], P[b, 1] - P[v, 1], P[b, 2] - P[v, 2]
            cx = e1y * e2z - e1z * e2y
            cy = e1z * e2x - e1x * e2z
            cz = e1x * e2y - e1y * e2x
            w = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), e1x * e2x + e1y * e2y + e1z * e2z)
            f = corner_face[h]
            x += w * face_normals[f, 0]
            y += w * face_normals[f, 1]
            z += w * face_normals[f, 2]
        L = math.sqrt(x * x + y * y + z * z)
        if L > 0.0:
            out[v, 0] = x / L
            out[v, 1] = y / L
            out[v, 2] = z / L
    return out


@kernel(parallel=True)
def _unit_rows(A):
    out = np.zeros_like(A)
    for i in prange(A.shape[0]):
        L = math.sqrt(A[i, 0] * A[i, 0] + A[i, 1] * A[i, 1] + A[i, 2] * A[i, 2])
        if L > 0.0:
            out[i, 0] = A[i, 0] / L
            out[i, 1] = A[i, 1] / L
            out[i, 2] = A[i, 2] / L
    return out


def unit_rows(A):
    """(n, 3): each row normalised, zero rows left zero; read-only."""
    out = _unit_rows(np.ascontiguousarray(A, dtype=np.float64)) if len(A) else np.zeros((0, 3))
    out.setflags(write=False)
    return out


def face_vector_areas(P, face_offsets, face_vertices):
    """(F, 3): ½ Σ p_i × p_{i+1} over each face (Newell's method)."""
    if face_offsets.size <= 1:
        return np.zeros((0, 3))
    out = _face_vector_areas(P, face_offsets, face_vertices)
    out.setflags(write=False)
    return out


def vertex_normals(P, topology, face_normals):
    """(V, 3): unit angle-weighted vertex normals; zero where no face gives one."""
    t = topology
    out = _vertex_normals(P, t.face_offsets, t.face_vertices, t.corner_face, t.next_corner, t.prev_corner,
                          t.vertex_offsets, t.vertex_corners, np.ascontiguousarray(face_normals))
    out.setflags(write=False)
    return out
