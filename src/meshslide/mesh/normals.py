"""Face and vertex normals.

The vertex normal is the corner-angle-weighted mean of the unit normals of the
incident faces (Thürmer and Wüthrich 1998): it depends on the shape of the fan, not
on how the faces around the vertex are subdivided, and on a sphere it is second-order
accurate on regular meshes.  A face's normal is Newell's vector area, which for a quad
is half the cross product of its two diagonals (so a non-planar quad gets the normal
of its diagonals, as ``docs/contract.md`` states) and for a planar n-gon is its exact normal.

Both are numba kernels parallel over faces and over vertices (each vertex gathers
from its own fan, so no two threads write the same row): every brush stroke and every
animation frame recomputes them for the moved positions.
"""

from __future__ import annotations

import math
import threading
import weakref
from typing import NamedTuple

import numpy as np

from .._jit import kernel, prange
from .connectivity import PerRegion

__all__ = ["face_vector_areas", "vertex_normals", "unit_rows", "local_normals", "vertex_normal_at", "face_normal_at"]


@kernel(nrt=False)
def _newell(P, face_offsets, face_vertices, f):
    """Face ``f``'s vector area, ``(x, y, z)``."""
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
    return 0.5 * x, 0.5 * y, 0.5 * z


@kernel(nrt=False)
def _unit(x, y, z):
    L = math.sqrt(x * x + y * y + z * z)
    if L > 0.0:
        return x / L, y / L, z / L
    return 0.0, 0.0, 0.0


@kernel(nrt=False)
def face_normal_at(P, face_offsets, face_vertices, f):
    """Face ``f``'s unit normal, bit for bit the row of :func:`face_vector_areas` made unit."""
    x, y, z = _newell(P, face_offsets, face_vertices, f)
    return _unit(x, y, z)


@kernel(nrt=False)
def _fan_normal(P, topo, face_normals, v, inline):
    """Vertex ``v``'s unit normal from its fan; ``inline`` computes the face normals on the
    spot instead of reading ``face_normals`` (same arithmetic, so the same bits)."""
    x = 0.0
    y = 0.0
    z = 0.0
    for k in range(topo.vertex_offsets[v], topo.vertex_offsets[v + 1]):
        h = topo.vertex_corners[k]
        a = topo.face_vertices[topo.next_corner[h]]
        b = topo.face_vertices[topo.prev_corner[h]]
        e1x, e1y, e1z = P[a, 0] - P[v, 0], P[a, 1] - P[v, 1], P[a, 2] - P[v, 2]
        e2x, e2y, e2z = P[b, 0] - P[v, 0], P[b, 1] - P[v, 1], P[b, 2] - P[v, 2]
        cx = e1y * e2z - e1z * e2y
        cy = e1z * e2x - e1x * e2z
        cz = e1x * e2y - e1y * e2x
        w = math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), e1x * e2x + e1y * e2y + e1z * e2z)
        f = topo.corner_face[h]
        if inline:
            fx, fy, fz = face_normal_at(P, topo.face_offsets, topo.face_vertices, f)
        else:
            fx, fy, fz = face_normals[f, 0], face_normals[f, 1], face_normals[f, 2]
        x += w * fx
        y += w * fy
        z += w * fz
    return _unit(x, y, z)


@kernel(nrt=False)
def vertex_normal_at(P, topo, v):
    """Vertex ``v``'s unit normal computed from the positions alone, bit for bit the row of
    :func:`vertex_normals`."""
    return _fan_normal(P, topo, P, v, True)  # P stands in for the face normals it does not read


@kernel  # serial: memory-bound, 30 ms on the 221k sphere (41 on two threads); compiles 3x faster
def _face_vector_areas(P, face_offsets, face_vertices):
    F = face_offsets.size - 1
    out = np.zeros((F, 3))
    for f in prange(F):
        out[f, 0], out[f, 1], out[f, 2] = _newell(P, face_offsets, face_vertices, f)
    return out


@kernel  # serial: as _face_vector_areas
def _vertex_normals(P, topo, face_normals):
    vertex_offsets = topo.vertex_offsets
    V = vertex_offsets.size - 1
    out = np.zeros((V, 3))
    for v in prange(V):
        out[v, 0], out[v, 1], out[v, 2] = _fan_normal(P, topo, face_normals, v, False)
    return out


@kernel
def _around(topo, seeds, n_vertices):
    """The vertices of every face round the seed vertices (seeds included), and every face
    round those vertices (what their normals are made of)."""
    (face_offsets, face_vertices, corner_face, vertex_offsets, vertex_corners) = (
        topo.face_offsets, topo.face_vertices, topo.corner_face, topo.vertex_offsets, topo.vertex_corners)
    seen_v = np.zeros(n_vertices, np.bool_)
    seen_f = np.zeros(face_offsets.size - 1, np.bool_)
    verts = []
    for i in range(seeds.size):
        p = seeds[i]
        for k in range(vertex_offsets[p], vertex_offsets[p + 1]):
            f = corner_face[vertex_corners[k]]
            if seen_f[f]:
                continue
            seen_f[f] = True
            for c in range(face_offsets[f], face_offsets[f + 1]):
                q = face_vertices[c]
                if not seen_v[q]:
                    seen_v[q] = True
                    verts.append(q)
    seen_f[:] = False
    faces = []
    for q in verts:
        for k in range(vertex_offsets[q], vertex_offsets[q + 1]):
            f = corner_face[vertex_corners[k]]
            if not seen_f[f]:
                seen_f[f] = True
                faces.append(f)
    return np.array(verts, dtype=np.int64), np.array(faces, dtype=np.int64)


# The same seeds on the same topology read the same normals: kept for the next stroke
# or frame on the region (making them again zeroes two (V,) flag arrays).
_around_kept = PerRegion(lambda t, seeds: _around(t.arrays, seeds, t.n_vertices))


@kernel(parallel=True)
def _fill_normals(P, topo, verts, faces, N, FN):
    face_offsets, face_vertices = topo.face_offsets, topo.face_vertices
    for i in prange(faces.size):
        f = faces[i]
        FN[f, 0], FN[f, 1], FN[f, 2] = face_normal_at(P, face_offsets, face_vertices, f)
    for i in prange(verts.size):
        v = verts[i]
        N[v, 0], N[v, 1], N[v, 2] = _fan_normal(P, topo, FN, v, False)


# Buffers for local normals, kept per topology: a fresh zeroed (V, 3) array is cheap to
# ask for but not to write into (numpy backs large arrays with huge pages, and the first
# write to each is a page fault that zeroes it).  A buffer is handed back zeroed where it
# was filled when the space that held it goes.
_POOLS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_POOL_LOCK = threading.Lock()
POOL_MIN_VERTICES = 10_000  # below this a fresh array costs nothing worth keeping buffers for
POOL_SIZE = 4


@kernel
def _zero_rows(X, rows):
    # A loop: numpy's fancy assignment of rows is slower than writing them.
    for i in range(rows.size):
        X[rows[i], 0] = 0.0
        X[rows[i], 1] = 0.0
        X[rows[i], 2] = 0.0


@kernel
def rows_without_normal(N, ids):
    """The ids whose row of ``N`` is zero (no face gave them a normal)."""
    out = np.empty(ids.size, np.int64)
    n = 0
    for i in range(ids.size):
        v = ids[i]
        if N[v, 0] == 0.0 and N[v, 1] == 0.0 and N[v, 2] == 0.0:
            out[n] = v
            n += 1
    return out[:n].copy()


def _give_back(pool, N, FN, verts, faces):
    _zero_rows(N, verts)
    _zero_rows(FN, faces)
    with _POOL_LOCK:
        if len(pool) < POOL_SIZE:
            pool.append((N, FN))


def local_normals(P, topology, seeds, *, owner=None):
    """Vertex and face normals round ``seeds`` only: (V, 3) and (F, 3) arrays, zero elsewhere.

    Filled are the normals of every vertex of the seeds' faces and of the faces round
    those vertices; the values are bit for bit those of :func:`vertex_normals` and the
    unit rows of :func:`face_vector_areas`.  The kernels that walk beyond (normal curves,
    the locate walk) compute a zero row on the spot (:func:`vertex_normal_at`), so a
    slide's cost follows its region, not the mesh.

    With ``owner`` (the object that keeps the arrays, a deformation space) on a large
    mesh, the arrays come from buffers kept for the topology and go back when the owner
    is collected.
    """
    t = topology
    seeds = np.ascontiguousarray(seeds, dtype=np.int64)
    verts, faces = _around_kept(t, seeds)
    pooled = owner is not None and t.n_vertices >= POOL_MIN_VERTICES
    if pooled:
        with _POOL_LOCK:
            pool = _POOLS.setdefault(t, [])
            N, FN = pool.pop() if pool else (np.zeros((t.n_vertices, 3)), np.zeros((t.n_faces, 3)))
    else:
        N = np.zeros((t.n_vertices, 3))
        FN = np.zeros((t.n_faces, 3))
    if faces.size:
        _fill_normals(P, t.arrays, verts, faces, N, FN)
    if pooled:
        weakref.finalize(owner, _give_back, pool, N, FN, verts, faces)
        N, FN = N.view(), FN.view()
    N.setflags(write=False)
    FN.setflags(write=False)
    return N, FN


@kernel  # serial: as _face_vector_areas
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
    out = _vertex_normals(P, t.arrays, np.ascontiguousarray(face_normals))
    out.setflags(write=False)
    return out


# Slots of a thread's cache of vertex normals computed on the spot (vnormal_cached): a
# power of two; 512 take 16 KB a worker.
NORMALS_CACHE = 512


@kernel(nrt=False)
def vnormal(P, N, topo, v):
    """Vertex ``v``'s normal as a tuple: its row of ``N``, or, where the row is zero (a
    space fills the normals round its region only, :func:`meshslide.mesh.normals.local_normals`),
    computed on the spot from the positions, to the same bits."""
    x = N[v, 0]
    y = N[v, 1]
    z = N[v, 2]
    if x == 0.0 and y == 0.0 and z == 0.0:
        return vertex_normal_at(P, topo, v)
    return (x, y, z)


@kernel(nrt=False)
def vnormal_cached(P, N, topo, v, cache):
    """:func:`vnormal`, keeping the normals it computes in a small direct-mapped cache
    (a :class:`NormalsCache`: ``ids`` (C,), -1 where empty, C a power of two; ``normals``
    (C, 3)) that one thread owns; C = 0 keeps none.  Normal curves that stray beyond the filled normals
    (into an eye socket) pass the same few vertices again and again, and computing their
    normals each time would be much of their cost (docs/algorithm.md, measurements behind the kernels)."""
    C = cache.ids.size
    if C == 0 or not (N[v, 0] == 0.0 and N[v, 1] == 0.0 and N[v, 2] == 0.0):
        return vnormal(P, N, topo, v)
    slot = v & (C - 1)
    if cache.ids[slot] == v:
        return (cache.normals[slot, 0], cache.normals[slot, 1], cache.normals[slot, 2])
    n = vertex_normal_at(P, topo, v)
    cache.ids[slot] = v
    cache.normals[slot, 0] = n[0]
    cache.normals[slot, 1] = n[1]
    cache.normals[slot, 2] = n[2]
    return n


class NormalsCache(NamedTuple):
    """A thread's cache of vertex normals computed on the spot (:func:`vnormal_cached`)."""

    ids: np.ndarray  # (C,) int64: the vertex in each slot, -1 where empty
    normals: np.ndarray  # (C, 3) float64


@kernel
def normals_cache():
    """An empty cache for :func:`vnormal_cached`: ``(cache)``, one a
    worker of a walking kernel."""
    return NormalsCache(np.full(NORMALS_CACHE, -1, np.int64), np.empty((NORMALS_CACHE, 3)))


@kernel(nrt=False)
def fnormal(P, FN, face_offsets, face_vertices, f):
    """Face ``f``'s unit normal as a tuple: its row of ``FN``, or computed where that is zero."""
    x = FN[f, 0]
    y = FN[f, 1]
    z = FN[f, 2]
    if x == 0.0 and y == 0.0 and z == 0.0:
        return face_normal_at(P, face_offsets, face_vertices, f)
    return (x, y, z)
