"""Fan triangulation of polygon faces, for the parts that need triangles: ray casting
(the brush's picking) and rasterizing (the headless pictures).

The engine itself never triangulates: it works on the polygons (the paper's §3.1 charts
take each face whole).  Here a face ``c0, c1, ..., c_{n-1}`` becomes the triangles
``(c0, c_i, c_{i+1})`` for ``i = 1 .. n-2``, in face order.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fan_triangles", "fan_edge_flags"]


def _fan_layout(face_offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sizes, triangle_face, local): each face's corner count, each fan triangle's face
    and its ``i`` in ``(c0, c_i, c_{i+1})``."""
    sizes = np.diff(face_offsets)
    per_face = np.maximum(sizes - 2, 0)
    tri_face = np.repeat(np.arange(sizes.size, dtype=np.int64), per_face)
    first = np.zeros(sizes.size + 1, dtype=np.int64)
    np.cumsum(per_face, out=first[1:])
    local = np.arange(tri_face.size, dtype=np.int64) - first[tri_face] + 1
    return sizes, tri_face, local


def fan_triangles(face_offsets: np.ndarray, face_vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate every face as the fan from its first corner.

    Parameters
    ----------
    face_offsets : (F + 1,) int
    face_vertices : (C,) int

    Returns
    -------
    triangles : (T, 3) int64, C-contiguous
        ``(c0, c_i, c_{i+1})`` for ``i = 1 .. n-2`` of each face, in face order.
    triangle_face : (T,) int64
        The face each triangle came from.
    """
    fo = np.asarray(face_offsets, dtype=np.int64)
    fv = np.asarray(face_vertices, dtype=np.int64)
    _, tri_face, local = _fan_layout(fo)
    base = fo[tri_face]
    tris = np.stack([fv[base], fv[base + local], fv[base + local + 1]], axis=1)
    return np.ascontiguousarray(tris), tri_face


def fan_edge_flags(face_offsets: np.ndarray) -> np.ndarray:
    """(T,) int64: which edges of each fan triangle (in :func:`fan_triangles`' order) are
    edges of its polygon rather than fan diagonals.

    Bit k is set when the triangle's edge opposite its corner k is a polygon edge: the
    wireframe draws those only.
    """
    sizes, tri_face, local = _fan_layout(np.asarray(face_offsets, dtype=np.int64))
    flags = np.ones(tri_face.size, np.int64)  # edge (c_i, c_{i+1}), opposite c0, is always a polygon edge
    flags |= np.where(local + 1 == sizes[tri_face] - 1, 2, 0)  # edge (c_{i+1}, c0)
    flags |= np.where(local == 1, 4, 0)  # edge (c0, c_i)
    return flags
