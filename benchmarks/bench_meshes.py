"""The benchmark's workloads: generated meshes, the real ones, and region radii.

Everything here is plain numpy on ``(V, 3)`` positions and flat CSR faces, so the
peers get exactly the meshes meshslide gets.

* :func:`quad_sphere` — a cube with ``n × n`` quads per side projected onto the unit
  sphere (``6 n² + 2`` vertices: n = 24 → 3 458, 96 → 55 298, 192 → 221 186,
  408 → 998 786).
* :func:`catmull_clark` — one Catmull-Clark step of a polygon mesh (every face becomes
  quads), with the boundary rules for open meshes.
* :func:`radius_for_count` — the region radius that makes exactly ``k`` vertices active.
* :func:`fan_triangles` — the fan triangulation the peers need.
"""

from __future__ import annotations

import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
SHARED = pathlib.Path("/work/shared/meshes")

#: The real meshes: name -> (path, a point near which the handle is taken).
REAL_MESHES = {
    "koala": (SHARED / "koala.obj", (0.0, 0.5, 5.2)),
    "ICT head": (ROOT / "tests" / "data" / "generic_neutral_mesh.obj", (0.0, 8.0, 13.0)),
    "Blub, Catmull-Clark ×2": (SHARED / "blub_quadrangulated.obj", (0.72, 0.1, 0.0)),
}

__all__ = ["quad_sphere", "catmull_clark", "fan_triangles", "radius_for_count", "nearest_vertex",
           "stroke_frames", "REAL_MESHES", "real_mesh_path"]


def quad_sphere(n: int):
    """A quad sphere of radius 1: the cube ``[-1, 1]³`` with ``n × n`` quads per side, projected.

    The equal-angle map (``tan(π/4 · s)`` on each cube side before normalising) keeps the
    quads near-uniform.  Lattice points shared by cube sides are welded, so the mesh is
    closed; faces are counter-clockwise seen from outside.

    Returns
    -------
    V : (6 n² + 2, 3) float64
    F : (6 n², 4) int64
    """
    n = int(n)
    if n < 1:
        raise ValueError(f"quad_sphere needs n >= 1; got {n}")
    g = np.arange(n + 1)
    J, I = np.meshgrid(g, g, indexing="ij")  # I runs along axis b, J along axis c
    pts, quads = [], []
    base = 0
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3  # e_b × e_c = e_a
        for side in (0, n):
            ijk = np.empty((n + 1, n + 1, 3), np.int64)
            ijk[..., a] = side
            ijk[..., b] = I
            ijk[..., c] = J
            idx = base + (J * (n + 1) + I)
            q = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1).reshape(-1, 4)
            if side == 0:
                q = q[:, ::-1]
            pts.append(ijk.reshape(-1, 3))
            quads.append(q)
            base += (n + 1) ** 2
    ijk = np.concatenate(pts)
    key = (ijk[:, 0] * (n + 1) + ijk[:, 1]) * (n + 1) + ijk[:, 2]
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    F = inverse[np.concatenate(quads)].astype(np.int64)
    s = 2.0 * ijk[first] / n - 1.0
    X = np.where(np.abs(s) == 1.0, s, np.tan(np.pi / 4.0 * s))
    V = X / np.linalg.norm(X, axis=1, keepdims=True)
    return V, F


def _csr(faces):
    """(offsets, flat) of a list of index lists or an (F, k) array."""
    if isinstance(faces, np.ndarray) and faces.ndim == 2:
        k = faces.shape[1]
        return np.arange(faces.shape[0] + 1, dtype=np.int64) * k, faces.reshape(-1).astype(np.int64)
    counts = np.array([len(f) for f in faces], np.int64)
    offsets = np.zeros(counts.size + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    return offsets, np.fromiter((i for f in faces for i in f), np.int64, offsets[-1])


def catmull_clark(V, face_offsets, face_vertices):
    """One Catmull-Clark subdivision step; every n-gon becomes n quads.

    Parameters
    ----------
    V : (V, 3) float64
    face_offsets : (F + 1,) int
    face_vertices : (C,) int
        A manifold polygon mesh, faces consistently oriented; open boundaries are
        allowed (boundary edges get their midpoints, boundary vertices ``(6 v + a + b) / 8``).

    Returns
    -------
    V2 : (V + E + F, 3) float64
        Vertex points, then edge points, then face points.
    F2 : (C, 4) int64
        One quad per corner: vertex point, edge point of the outgoing edge, face point,
        edge point of the incoming edge — the orientation of the input.
    """
    V = np.asarray(V, np.float64)
    fo = np.asarray(face_offsets, np.int64)
    fv = np.asarray(face_vertices, np.int64)
    nV, nF, C = V.shape[0], fo.size - 1, fv.size
    sizes = np.diff(fo)
    corner_face = np.repeat(np.arange(nF), sizes)
    nxt = np.arange(C) + 1
    nxt[fo[1:] - 1] = fo[:-1]
    prv = np.arange(C) - 1
    prv[fo[:-1]] = fo[1:] - 1
    a, b = fv, fv[nxt]
    # Undirected edges: one id per {a, b}; a boundary edge has one halfedge.
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    ekey = lo * nV + hi
    ukey, edge_of, ecount = np.unique(ekey, return_inverse=True, return_counts=True)
    nE = ukey.size
    if np.any(ecount > 2):
        raise ValueError("catmull_clark needs a manifold mesh: an edge has more than two faces")
    fpt = np.add.reduceat(V[fv], fo[:-1], axis=0) / sizes[:, None]
    # Edge points: (a + b + f1 + f2) / 4 inside, (a + b) / 2 on the boundary.
    eu = np.zeros((nE, 3))
    np.add.at(eu, edge_of, fpt[corner_face])
    emid = 0.5 * (V[ukey // nV] + V[ukey % nV])
    boundary_edge = ecount == 1
    epts = np.where(boundary_edge[:, None], emid, 0.5 * emid + 0.5 * eu / np.maximum(ecount, 1)[:, None])
    # Vertex points: (Q + 2R + (n - 3) S) / n inside, (6 S + a + b) / 8 on the boundary.
    valence = np.bincount(fv, minlength=nV).astype(np.float64)
    Q = np.zeros((nV, 3))
    np.add.at(Q, fv, fpt[corner_face])
    R = np.zeros((nV, 3))
    np.add.at(R, a, 0.5 * (V[a] + V[b]))  # each interior edge leaves its vertices once
    with np.errstate(invalid="ignore", divide="ignore"):
        n = valence[:, None]
        vpts = (Q / n + 2.0 * R / n + (n - 3.0) * V) / n  # Q, R summed over the n faces / edges
    bhalf = boundary_edge[edge_of]
    on_boundary = np.zeros(nV, bool)
    on_boundary[a[bhalf]] = True
    if on_boundary.any():
        nb = np.zeros((nV, 3))
        np.add.at(nb, a[bhalf], V[b[bhalf]])
        np.add.at(nb, b[bhalf], V[a[bhalf]])
        vpts[on_boundary] = (6.0 * V[on_boundary] + nb[on_boundary]) / 8.0
    vpts[valence == 0] = V[valence == 0]
    V2 = np.concatenate([vpts, epts, fpt])
    F2 = np.stack([fv, nV + edge_of, nV + nE + corner_face, nV + edge_of[prv]], axis=1)
    return V2, F2.astype(np.int64)


def fan_triangles(face_offsets, face_vertices):
    """(T, 3) int64: each face ``c0 c1 … c(k-1)`` as the fan ``(c0, ci, ci+1)``."""
    fo = np.asarray(face_offsets, np.int64)
    fv = np.asarray(face_vertices, np.int64)
    sizes = np.diff(fo)
    ntri = sizes - 2
    face = np.repeat(np.arange(sizes.size), ntri)
    k = np.arange(face.size) - np.repeat(np.cumsum(ntri) - ntri, ntri)  # 0 .. size-3 within a face
    start = fo[face]
    return np.stack([fv[start], fv[start + k + 1], fv[start + k + 2]], axis=1)


def radius_for_count(V, handle: int, count: int, referenced=None) -> float:
    """The radius ``r`` for which exactly ``count`` vertices have ``|P - P0| < r``.

    Taken half way between the ``count``-th and the next sorted distance (from the
    handle, over the referenced vertices).
    """
    d = np.linalg.norm(V - V[handle], axis=1)
    if referenced is not None:
        d = d[referenced]
    count = int(min(max(count, 1), d.size))
    part = np.partition(d, count - 1 if count == d.size else (count - 1, count))
    if count == d.size:
        return float(part[-1] * 1.000001 + 1e-12)
    return float(0.5 * (part[count - 1] + part[count]))


def stroke_frames(P) -> list:
    """The positions the benchmark's strokes take turns to hand over: two read-only copies
    of ``P``, one scaled by ``1 + 1e-12``.

    Each stroke hands over positions that differ from the last, so nothing can be reused
    on the grounds that the positions did not change.  They are read-only, as a brush
    hands over its last result's positions and a deformer a frame it has read:
    ``with_positions`` then shares them instead of copying (a copy inside the timed
    stroke would be serial work that neither tool does)."""
    frames = [np.array(P, dtype=np.float64), np.asarray(P, dtype=np.float64) * (1.0 + 1e-12)]
    for f in frames:
        f.setflags(write=False)
    return frames


def nearest_vertex(V, point) -> int:
    """The vertex nearest to ``point``."""
    return int(np.argmin(np.linalg.norm(V - np.asarray(point, np.float64), axis=1)))


def real_mesh_path(name: str) -> pathlib.Path:
    return REAL_MESHES[name][0]
