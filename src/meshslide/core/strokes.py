"""Strokes one after another, and large slides in steps, without drift off the surface.

A slide lands every vertex on the surface it was computed on.  A second slide computed
on the first one's result lands on *that* mesh's faces, which are chords of the
original surface: on a curved patch they cut its corners by about ``h²κ/8`` (h the edge,
κ the curvature), and stroke after stroke the surface shrinks.  :class:`Strokes` keeps
the original mesh as the reference and every vertex's place on it (its face and face
coordinates, the sliding map); each stroke is computed on the current positions as
the paper's brush does, and its landing points are then taken back to the reference
surface — the closest point of the reference faces round the landing face's corners —
so that the vertices never leave the original surface, however many strokes, and
undo and redo restore the previous positions exactly.

The same machinery gives a large slide in steps (``steps=k``): the displacement is
applied in ``k`` parts, each computed on the positions the previous part left (the
local parameterization re-built at the intermediate landing points), the handle's
displacement carried along to the handle's new tangent plane by the minimal rotation
between its normals, every vertex keeping the falloff it had at the start.  As ``k``
grows the result converges (first order: the differences halve as ``k`` doubles) to
what an incremental brush gives, one that re-builds its space at every mouse move.  One
step is the paper's brush (the space built at mouse-down, every drag measured from
there) and the default: its walk across faces stays accurate to a displacement as long
as the radius (0.05 % mean tangential error on the sphere), while the incremental
result is another deformation, which the handle's moving tangent plane turns by a
second-order amount (2.7 % of the slide from the paper's at ``|d| = r/2`` on the
sphere; none on developable surfaces).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel, prange
from ..errors import SlideError
from ..mesh import Mesh
from ..mesh.normals import vertex_normal_at
from .displace import corner_coords
from .space import DeformationSpace, SlideResult, _check_displacements

__all__ = ["Strokes", "reproject", "home_locations"]

# Faces a landing point's search takes in: its seeds (the faces where the corners of
# the face it landed on lie on the reference) and this many rings of faces round them.
SEARCH_RINGS = 2
MAX_CANDIDATES = 512


@kernel
def _closest_on_triangle(ax, ay, az, bx, by, bz, cx, cy, cz, px, py, pz):
    """Closest point of triangle abc to p (Ericson, Real-Time Collision Detection 5.1.5):
    ``(u, v, squared distance)`` with the point ``(1-u-v) a + u b + v c``."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    u = 0.0
    v = 0.0
    if d1 <= 0.0 and d2 <= 0.0:
        u, v = 0.0, 0.0
    else:
        bpx, bpy, bpz = px - bx, py - by, pz - bz
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        cpx, cpy, cpz = px - cx, py - cy, pz - cz
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        vc = d1 * d4 - d3 * d2
        vb = d5 * d2 - d1 * d6
        va = d3 * d6 - d5 * d4
        if d3 >= 0.0 and d4 <= d3:
            u, v = 1.0, 0.0
        elif d6 >= 0.0 and d5 <= d6:
            u, v = 0.0, 1.0
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            u, v = d1 / (d1 - d3), 0.0
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            u, v = 0.0, d2 / (d2 - d6)
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            u, v = 1.0 - w, w
        else:
            den = va + vb + vc
            if den != 0.0:
                u, v = vb / den, vc / den
    qx = ax + u * abx + v * acx
    qy = ay + u * aby + v * acy
    qz = az + u * abz + v * acz
    return u, v, (qx - px) ** 2 + (qy - py) ** 2 + (qz - pz) ** 2


@kernel
def _closest_on_face(P, face_offsets, face_vertices, f, px, py, pz):
    """Closest point of reference face ``f`` to ``p``: ``(u, v, squared distance)`` in the
    face coordinates of :meth:`Mesh.evaluate` (bilinear quads, centroid-fan n-gons)."""
    s = face_offsets[f]
    n = face_offsets[f + 1] - s
    if n == 3:
        a, b, c = face_vertices[s], face_vertices[s + 1], face_vertices[s + 2]
        return _closest_on_triangle(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], P[c, 0], P[c, 1], P[c, 2],
                                    px, py, pz)
    if n == 4:
        c0, c1, c2, c3 = face_vertices[s], face_vertices[s + 1], face_vertices[s + 2], face_vertices[s + 3]
        # A start from the nearer of the two triangles, then Gauss-Newton on the bilinear patch.
        a1, b1, e1 = _closest_on_triangle(P[c0, 0], P[c0, 1], P[c0, 2], P[c1, 0], P[c1, 1], P[c1, 2],
                                          P[c2, 0], P[c2, 1], P[c2, 2], px, py, pz)
        a2, b2, e2 = _closest_on_triangle(P[c0, 0], P[c0, 1], P[c0, 2], P[c2, 0], P[c2, 1], P[c2, 2],
                                          P[c3, 0], P[c3, 1], P[c3, 2], px, py, pz)
        if e1 <= e2:
            u, v = a1 + b1, b1
        else:
            u, v = a2, a2 + b2
        err = 0.0
        for _ in range(8):
            bx = (1 - u) * (1 - v) * P[c0, 0] + u * (1 - v) * P[c1, 0] + u * v * P[c2, 0] + (1 - u) * v * P[c3, 0]
            by = (1 - u) * (1 - v) * P[c0, 1] + u * (1 - v) * P[c1, 1] + u * v * P[c2, 1] + (1 - u) * v * P[c3, 1]
            bz = (1 - u) * (1 - v) * P[c0, 2] + u * (1 - v) * P[c1, 2] + u * v * P[c2, 2] + (1 - u) * v * P[c3, 2]
            rx, ry, rz = px - bx, py - by, pz - bz
            err = rx * rx + ry * ry + rz * rz
            # The partial derivatives of the patch.
            ux = (1 - v) * (P[c1, 0] - P[c0, 0]) + v * (P[c2, 0] - P[c3, 0])
            uy = (1 - v) * (P[c1, 1] - P[c0, 1]) + v * (P[c2, 1] - P[c3, 1])
            uz = (1 - v) * (P[c1, 2] - P[c0, 2]) + v * (P[c2, 2] - P[c3, 2])
            vx = (1 - u) * (P[c3, 0] - P[c0, 0]) + u * (P[c2, 0] - P[c1, 0])
            vy = (1 - u) * (P[c3, 1] - P[c0, 1]) + u * (P[c2, 1] - P[c1, 1])
            vz = (1 - u) * (P[c3, 2] - P[c0, 2]) + u * (P[c2, 2] - P[c1, 2])
            a11 = ux * ux + uy * uy + uz * uz
            a12 = ux * vx + uy * vy + uz * vz
            a22 = vx * vx + vy * vy + vz * vz
            g1 = ux * rx + uy * ry + uz * rz
            g2 = vx * rx + vy * ry + vz * rz
            det = a11 * a22 - a12 * a12
            if det <= 0.0:
                break
            du = (a22 * g1 - a12 * g2) / det
            dv = (a11 * g2 - a12 * g1) / det
            u = min(max(u + du, 0.0), 1.0)
            v = min(max(v + dv, 0.0), 1.0)
            if abs(du) + abs(dv) < 1e-15:
                break
        bx = (1 - u) * (1 - v) * P[c0, 0] + u * (1 - v) * P[c1, 0] + u * v * P[c2, 0] + (1 - u) * v * P[c3, 0]
        by = (1 - u) * (1 - v) * P[c0, 1] + u * (1 - v) * P[c1, 1] + u * v * P[c2, 1] + (1 - u) * v * P[c3, 1]
        bz = (1 - u) * (1 - v) * P[c0, 2] + u * (1 - v) * P[c1, 2] + u * v * P[c2, 2] + (1 - u) * v * P[c3, 2]
        return u, v, (px - bx) ** 2 + (py - by) ** 2 + (pz - bz) ** 2
    # n-gon: the centroid fan, corner i at u = i, the centroid at v = 1.
    mx = 0.0
    my = 0.0
    mz = 0.0
    for j in range(n):
        q = face_vertices[s + j]
        mx += P[q, 0]
        my += P[q, 1]
        mz += P[q, 2]
    mx /= n
    my /= n
    mz /= n
    best_u = 0.0
    best_v = 0.0
    best = np.inf
    for j in range(n):
        a = face_vertices[s + j]
        b = face_vertices[s + (j + 1) % n]
        al, be, e = _closest_on_triangle(P[a, 0], P[a, 1], P[a, 2], P[b, 0], P[b, 1], P[b, 2], mx, my, mz,
                                         px, py, pz)
        if e < best:
            best = e
            best_v = be
            best_u = j + (al / (1.0 - be) if be < 1.0 else 0.0)
    return best_u, best_v, best


@kernel
def _add_unique(cand, m, f):
    """Append face ``f`` to the first ``m`` candidates unless it is there (or they are full)."""
    for j in range(m):
        if cand[j] == f:
            return m
    if m < cand.size:
        cand[m] = f
        m += 1
    return m


@kernel(parallel=True)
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
            u, v, e = _closest_on_face(P, face_offsets, face_vertices, f, X[i, 0], X[i, 1], X[i, 2])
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
    return _reproject(reference.vertices, t.face_offsets, t.face_vertices, t.corner_face, t.twin, X,
                      np.ascontiguousarray(seed_offsets, dtype=np.int64), np.ascontiguousarray(seeds, dtype=np.int64),
                      int(rings))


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


def home_locations(mesh: Mesh):
    """Every vertex's place on its own mesh as a sliding map: a face of its fan and the
    face coordinates of its corner there ((V,) face, -1 for an unreferenced vertex, and
    (V, 2) coordinates); ``mesh.evaluate`` gives the vertices back bit for bit."""
    t = mesh.topology
    return _homes(t.face_offsets, t.vertex_offsets, t.vertex_corners, t.corner_face)


def _check_steps(steps) -> int:
    if isinstance(steps, (bool, np.bool_)) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise SlideError(f"steps must be a whole number >= 1; got {steps!r}")
    return int(steps)


class Strokes:
    """Slides one after another on one surface: the brush's stroke history.

    Parameters
    ----------
    mesh : Mesh
        The reference surface.  Every stroke keeps every vertex on it.
    **options
        ``chart``, ``transport``, ``region``, ``boundary`` for every stroke's
        :class:`DeformationSpace`.

    Attributes
    ----------
    reference : Mesh
    positions : (V, 3) float64, read-only
        The current positions; each active vertex of every stroke so far lies on the
        reference surface, at ``reference.evaluate(face[v], face_coords[v])``.
    face : (V,) int64
    face_coords : (V, 2) float64
        The sliding map of every vertex to the reference (the composition of all the
        strokes' maps).
    """

    def __init__(self, mesh: Mesh, *, history: int | None = None, **options):
        if not isinstance(mesh, Mesh):
            raise SlideError(f"mesh must be a meshslide.Mesh; got {type(mesh).__name__}")
        unknown = set(options) - {"chart", "transport", "region", "boundary"}
        if unknown:
            raise SlideError(f"unknown options {sorted(unknown)}; expected chart, transport, region, boundary")
        self.reference = mesh
        self.options = dict(options)
        self.history = history
        face, coords = home_locations(mesh)
        self._state = (mesh.vertices, _frozen(face), _frozen(coords))
        self._undo: list = []
        self._redo: list = []

    @property
    def positions(self) -> np.ndarray:
        return self._state[0]

    @property
    def face(self) -> np.ndarray:
        return self._state[1]

    @property
    def face_coords(self) -> np.ndarray:
        return self._state[2]

    @property
    def mesh(self) -> Mesh:
        """The reference mesh at the current positions."""
        return self.reference.with_positions(self.positions)

    def stroke(self, handle, displacement, radius=None, falloff="cubic", weights=None, *, steps=1) -> SlideResult:
        """Slide the current positions round ``handle`` by ``displacement``, onto the reference.

        Parameters are those of :func:`meshslide.slide`, ``steps`` included.  The result's
        sliding map refers to the reference mesh; its ``positions`` are every vertex's new
        position.
        """
        res, state = _stepped(self.reference, self._state, handle, displacement, radius, falloff, weights,
                              _check_steps(steps), self.options)
        self._push(state)
        return res

    def take_back(self, result: SlideResult) -> SlideResult:
        """A slide computed on :attr:`mesh` (a brush's drag, a gather) with its landing
        points taken back onto the reference: its sliding map then refers to the
        reference and its positions lie on it.  Changes nothing; :meth:`commit` does."""
        if result.mesh.topology is not self.reference.topology or not np.array_equal(result.mesh.vertices,
                                                                                     self.positions):
            raise SlideError("take_back and commit take a slide computed on this history's current mesh (Strokes.mesh)")
        return _take_back(self.reference, self._state, result)[0]

    def commit(self, result: SlideResult) -> SlideResult:
        """Make a slide the current state: one computed on :attr:`mesh`, or one that
        :meth:`take_back` returned (committed as it is, so the positions are exactly
        those it had).  Returns it relative to the reference."""
        if result.mesh is self.reference and result.base is self.positions:
            P, f, c = self._state
            newP, new_f, new_c = result.positions.copy(), f.copy(), c.copy()
            new_f[result.active] = result.face
            new_c[result.active] = result.face_coords
            state = (_frozen(newP), _frozen(new_f), _frozen(new_c))
            res = result
        else:
            self.take_back(result)  # checks
            res, state = _take_back(self.reference, self._state, result)
        self._push(state)
        return res

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def _push(self, state) -> None:
        self._undo.append(self._state)
        if self.history is not None and len(self._undo) > self.history:
            del self._undo[0]
        self._redo.clear()
        self._state = state

    def undo(self) -> bool:
        """Go back one stroke (exactly); False when there is none."""
        if not self._undo:
            return False
        self._redo.append(self._state)
        self._state = self._undo.pop()
        return True

    def redo(self) -> bool:
        """Re-apply the stroke undone last (exactly); False when there is none."""
        if not self._redo:
            return False
        self._undo.append(self._state)
        self._state = self._redo.pop()
        return True


def _frozen(a):
    a.setflags(write=False)
    return a


def _one_step(reference, state, space, d):
    """One slide on the current positions, its landing points taken back to the reference."""
    return _take_back(reference, state, space.displace(d))


def _take_back(reference, state, res):
    """A slide computed on the current positions, its landing points taken back to the
    reference: the result relative to the reference, and the new state."""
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
    face, coords, _ = reproject(reference, res.moved, seed_offsets, seeds)
    # A vertex that did not move keeps its place exactly.
    still = np.all(res.moved == P[act], axis=1)
    face[still] = home_f[act[still]]
    coords[still] = home_c[act[still]]
    moved = reference.evaluate(face, coords)
    moved[still] = P[act[still]]
    newP = P.copy()
    newP[act] = moved
    new_f = home_f.copy()
    new_f[act] = face
    new_c = home_c.copy()
    new_c[act] = coords
    out = SlideResult(moved, act, face, coords, res.falloff, res.displacement, res.status, res.walked, reference,
                      base=P)
    return out, (_frozen(newP), _frozen(new_f), _frozen(new_c))


def _stepped(reference, state, handle, displacement, radius, falloff, weights, steps, options):
    current = reference.with_positions(state[0])
    space = DeformationSpace(current, handle, radius, falloff, weights, **options)
    d = _check_displacements(displacement, 1)[0]
    n0 = space._N[space.handle]
    d = d - (d @ n0) * n0
    if steps == 1:
        return _one_step(reference, state, space, d)
    V = reference.n_vertices
    W = np.zeros(V)
    W[space.active] = space.falloff
    P0 = state[0]
    total = np.zeros((V, 3))
    status = np.zeros(V, np.int8)
    walked = np.zeros(V, np.int32)
    t = reference.topology
    for k in range(steps):
        if k:
            current = reference.with_positions(state[0])
            space = DeformationSpace(current, space.handle, weights=W, **options)
        part, state = _one_step(reference, state, space, d / steps)
        total[part.active] += part.displacement
        status[part.active] = np.maximum(status[part.active], part.status)
        walked[part.active] += part.walked
        # The handle's displacement carried to its new tangent plane (minimal rotation).
        n1 = np.array(vertex_normal_at(state[0], t.face_offsets, t.face_vertices, t.corner_face, t.next_corner,
                                       t.prev_corner, t.vertex_offsets, t.vertex_corners, space.handle))
        n_prev = space._N[space.handle]
        c = float(n_prev @ n1)
        if c > -1.0 + 1e-12:
            s = n_prev + n1
            d = d + 2.0 * (n_prev @ d) * n1 - ((s @ d) / (1.0 + c)) * s
    act = np.flatnonzero(W > 0)
    res = SlideResult(state[0][act], act, state[1][act], state[2][act], W[act], total[act], status[act],
                      walked[act], reference, base=P0)
    return res, state
