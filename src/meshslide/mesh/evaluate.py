"""Points on faces from face coordinates: the one definition every part of meshslide uses.

Conventions (corners ``c0, c1, ...`` in the face's stored order):

* triangle ``(u, v)``: ``(1-u-v) c0 + u c1 + v c2``;
* quad, bilinear ``(u, v)`` in ``[0, 1]^2``: ``(1-u)(1-v) c0 + u(1-v) c1 + uv c2 + (1-u)v c3``;
* n-gon (n > 4), the centroid fan: the face is the fan of triangles ``(c_i, c_{i+1}, m)``
  around its corner mean ``m``.  ``u`` in ``[0, n]`` runs along the perimeter, corner
  ``i`` at ``u = i``; ``v`` in ``[0, 1]`` runs from the perimeter to the centroid:
  ``(1-v) ((1-a) c_i + a c_{i+1}) + v m`` with ``i = floor(u)`` (``n - 1`` at ``u = n``)
  and ``a = u - i``.  It is continuous across the fan, exact on planar n-gons, and a
  corner's coordinates ``(i, 0)`` give that corner bit for bit.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel, prange

__all__ = ["evaluate_points", "point_on_face", "corner_weights", "face_weights"]


@kernel(nrt=False)
def point_on_face(P, face_offsets, face_vertices, f, u, v):
    """The 3D point at face coordinates ``(u, v)`` of face ``f``; returns (x, y, z)."""
    s = face_offsets[f]
    n = face_offsets[f + 1] - s
    if n == 3:
        a = P[face_vertices[s]]
        b = P[face_vertices[s + 1]]
        c = P[face_vertices[s + 2]]
        w = 1.0 - u - v
        return (w * a[0] + u * b[0] + v * c[0], w * a[1] + u * b[1] + v * c[1], w * a[2] + u * b[2] + v * c[2])
    if n == 4:
        a = P[face_vertices[s]]
        b = P[face_vertices[s + 1]]
        c = P[face_vertices[s + 2]]
        d = P[face_vertices[s + 3]]
        wa = (1.0 - u) * (1.0 - v)
        wb = u * (1.0 - v)
        wc = u * v
        wd = (1.0 - u) * v
        return (
            wa * a[0] + wb * b[0] + wc * c[0] + wd * d[0],
            wa * a[1] + wb * b[1] + wc * c[1] + wd * d[1],
            wa * a[2] + wb * b[2] + wc * c[2] + wd * d[2],
        )
    i = int(np.floor(u))
    if i > n - 1:
        i = n - 1
    if i < 0:
        i = 0
    t = u - i
    a = P[face_vertices[s + i]]
    b = P[face_vertices[s + (i + 1) % n]]
    mx = 0.0
    my = 0.0
    mz = 0.0
    for k in range(n):
        q = P[face_vertices[s + k]]
        mx += q[0]
        my += q[1]
        mz += q[2]
    mx /= n
    my /= n
    mz /= n
    w = 1.0 - v
    return (
        w * ((1.0 - t) * a[0] + t * b[0]) + v * mx,
        w * ((1.0 - t) * a[1] + t * b[1]) + v * my,
        w * ((1.0 - t) * a[2] + t * b[2]) + v * mz,
    )


@kernel  # serial: 0.13 ms for 4.4k points on one or two threads; compiles 3x faster
def evaluate_points(P, face_offsets, face_vertices, face, coords):
    out = np.empty((face.size, 3))
    for k in prange(face.size):
        x, y, z = point_on_face(P, face_offsets, face_vertices, face[k], coords[k, 0], coords[k, 1])
        out[k, 0] = x
        out[k, 1] = y
        out[k, 2] = z
    return out


@kernel
def corner_weights(face_offsets, face, coords, max_corners):
    """The weight of each corner of ``face[k]`` at ``coords[k]`` under the conventions
    above: (n, max_corners) weights and the corner ids they belong to (-1 past a face's
    size).  ``Σ w_j X[corner_j]`` is the same interpolation :func:`point_on_face` does,
    for any per-corner (or, through ``face_vertices``, per-vertex) data ``X``."""
    n = face.size
    w = np.zeros((n, max_corners))
    ids = np.full((n, max_corners), -1, np.int64)
    for k in range(n):
        f = face[k]
        s = face_offsets[f]
        m = face_offsets[f + 1] - s
        u = coords[k, 0]
        v = coords[k, 1]
        for j in range(m):
            ids[k, j] = s + j
        face_weights(m, u, v, w[k])
    return w, ids


@kernel(nrt=False)
def face_weights(n, u, v, w):
    """The weight of each of an ``n``-gon's corners at face coordinates ``(u, v)`` into
    ``w``, under the conventions above: the one definition of the corner weights
    (:func:`point_on_face` sums the same products, fused, so that a corner gives itself
    bit for bit)."""
    if n == 3:
        w[0] = 1.0 - u - v
        w[1] = u
        w[2] = v
    elif n == 4:
        w[0] = (1.0 - u) * (1.0 - v)
        w[1] = u * (1.0 - v)
        w[2] = u * v
        w[3] = (1.0 - u) * v
    else:
        i = min(max(int(np.floor(u)), 0), n - 1)
        t = u - i
        for j in range(n):
            w[j] = v / n
        w[i] += (1.0 - v) * (1.0 - t)
        w[(i + 1) % n] += (1.0 - v) * t
