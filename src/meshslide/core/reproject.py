"""Points taken back onto the reference surface: the closest point of the reference
faces round where each point's neighbours lie (:func:`reproject`), a slide computed on
the current positions taken back so (:func:`take_back`), and the state a history of
slides keeps, ``(positions, face, face_coords)`` (:func:`state_after`,
:func:`home_locations`)."""

from __future__ import annotations

import math
import threading
import weakref

import numpy as np

from .._jit import kernel, prange, threads_for
from ..mesh import Mesh
from .closest import closest_on_face
from .displace import corner_coords
from .result import SlideResult

__all__ = ["reproject", "home_locations", "frozen", "state_after", "take_back", "SEARCH_RINGS"]

# Faces a landing point's search takes in: its seeds (the faces where the corners of
# the face it landed on lie on the reference) and this many rings of faces round them.
SEARCH_RINGS = 2
MAX_CANDIDATES = 512


@kernel(nrt=False)
def _add_unique(cand, m, f):
    """Append face ``f`` to the first ``m`` candidates unless it is there (or they are full)."""
    for j in range(m):
        if cand[j] == f:
            return m
    if m < cand.size:
        cand[m] = f
        m += 1
    return m


@kernel  # serial: a koala stroke's take-back costs the same on one thread; compiles 3x faster
def _reproject(P, face_offsets, face_vertices, corner_face, twin, X, seed_offsets, seeds, rings):
    n = X.shape[0]
    face = np.full(n, -1, np.int64)
    coords = np.zeros((n, 2))
    dist = np.full(n, np.inf)
    for i in prange(n):
        cand = np.empty(MAX_CANDIDATES, np.int64)
        m = 0
        for k in range(seed_offsets[i], seed_offsets[i + 1]):
            if seeds[k] >= 0:
                m = _add_unique(cand, m, seeds[k])
        lo = 0
        for _ in range(rings):
            hi = m
            for j in range(lo, hi):
                f = cand[j]
                for c in range(face_offsets[f], face_offsets[f + 1]):
                    if twin[c] >= 0:
                        m = _add_unique(cand, m, corner_face[twin[c]])
            lo = hi
        for j in range(m):
            f = cand[j]
            u, v, e = closest_on_face(P, face_offsets, face_vertices, f, X[i, 0], X[i, 1], X[i, 2])
            if e < dist[i]:
                dist[i] = e
                face[i] = f
                coords[i, 0] = u
                coords[i, 1] = v
        dist[i] = math.sqrt(dist[i])
    return face, coords, dist


def reproject(reference: Mesh, points, seed_offsets, seeds, rings: int = SEARCH_RINGS):
    """The closest point of the reference surface to each point, searched over the faces
    ``seeds[seed_offsets[i]:seed_offsets[i+1]]`` and ``rings`` rings of faces round them.

    Returns ``(face, face_coords, distance)``; the point on the reference is
    ``reference.evaluate(face, face_coords)``.  The search is local (a landing point is
    within a face or two of where its neighbours lie on the reference), so its cost
    follows the points, not the mesh.
    """
    t = reference.topology
    X = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    with threads_for(X.shape[0], 1e-6, 1):  # a local search a point, one loop
        return _reproject(reference.vertices, t.face_offsets, t.face_vertices, t.corner_face, t.twin, X,
                          np.ascontiguousarray(seed_offsets, dtype=np.int64),
                          np.ascontiguousarray(seeds, dtype=np.int64), int(rings))


@kernel
def _homes(face_offsets, vertex_offsets, vertex_corners, corner_face):
    V = vertex_offsets.size - 1
    face = np.full(V, -1, np.int64)
    coords = np.zeros((V, 2))
    for v in range(V):
        if vertex_offsets[v + 1] == vertex_offsets[v]:
            continue
        h = vertex_corners[vertex_offsets[v]]
        f = corner_face[h]
        face[v] = f
        coords[v, 0], coords[v, 1] = corner_coords(face_offsets[f + 1] - face_offsets[f], h - face_offsets[f])
    return face, coords


# Home places depend on the connectivity alone: kept per topology, since making them is
# a pass over the whole mesh that a small fold-free slide would pay again every time.
_HOMES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_HOMES_LOCK = threading.Lock()


def home_locations(mesh: Mesh):
    """Every vertex's place on its own mesh as a sliding map: a face of its fan and the
    face coordinates of its corner there ((V,) face, -1 for an unreferenced vertex, and
    (V, 2) coordinates, read-only); ``mesh.evaluate`` gives the vertices back bit for bit."""
    t = mesh.topology
    with _HOMES_LOCK:
        kept = _HOMES.get(t)
    if kept is None:
        kept = _homes(t.face_offsets, t.vertex_offsets, t.vertex_corners, t.corner_face)
        for a in kept:
            a.setflags(write=False)
        with _HOMES_LOCK:
            _HOMES[t] = kept
    return kept


def frozen(a):
    """``a`` made read-only (a state's arrays are shared, never written)."""
    a.setflags(write=False)
    return a


def state_after(state, act, moved, face, coords):
    """The state ``(positions, face, face_coords)`` with the active vertices' rows replaced."""
    P, home_f, home_c = state
    newP, new_f, new_c = P.copy(), home_f.copy(), home_c.copy()
    newP[act] = moved
    new_f[act] = face
    new_c[act] = coords
    return frozen(newP), frozen(new_f), frozen(new_c)


def take_back(reference, state, res, rings=SEARCH_RINGS):
    """A slide computed on the current positions, its landing points taken back to the
    reference (searched ``rings`` rings of faces round the seeds): the result relative to
    the reference, and the new state."""
    P, home_f, home_c = state
    tp = reference.topology
    act = res.active
    # Seeds: the reference faces of the landing face's corners, and the vertex's own.
    g = res.face
    sizes = tp.face_offsets[g + 1] - tp.face_offsets[g]
    seed_offsets = np.zeros(act.size + 1, np.int64)
    np.cumsum(sizes + 1, out=seed_offsets[1:])
    within = np.arange(seed_offsets[-1]) - np.repeat(seed_offsets[:-1], sizes + 1)
    owner = np.repeat(np.arange(act.size), sizes + 1)
    corner = tp.face_offsets[g][owner] + within
    last = within == sizes[owner]
    seed_vertex = np.where(last, act[owner], tp.face_vertices[np.minimum(corner, tp.n_corners - 1)])
    seeds = home_f[seed_vertex]
    face, coords, _ = reproject(reference, res.moved, seed_offsets, seeds, rings)
    # A vertex that did not move keeps its place exactly.
    still = np.all(res.moved == P[act], axis=1)
    face[still] = home_f[act[still]]
    coords[still] = home_c[act[still]]
    moved = reference.evaluate(face, coords)
    moved[still] = P[act[still]]
    out = SlideResult(moved, act, face, coords, res.falloff, res.displacement, res.status, res.walked, reference,
                      base=P, held=res.held)
    return out, state_after(state, act, moved, face, coords)
