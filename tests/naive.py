"""A slow, obvious reference implementation of the slide, to cross-check the engine.

Plain Python and numpy; it never imports ``meshslide.core``.  It uses
:class:`meshslide.Mesh` only for its connectivity (faces, the first corner of each
vertex fan), its vertex normals and :meth:`meshslide.Mesh.evaluate`.  It computes
what ``meshslide.slide(mesh, handle, d, radius, chart=..., transport="normal-curve")``
computes, for both chart modes (``"geodesic"`` and ``"paper"``), by different means
wherever the engine walks:

1. **Normal curves by brute force.**  The cutting plane through ``P[S]`` with normal
   ``m = normalize(n_S x (P[T] - P[S]))`` is intersected with *every* face of the
   mesh at once: every edge whose two ends lie on opposite sides of the plane (a
   vertex exactly on the plane counts as the positive side) gets its crossing
   point, and every face its list of crossed edges.  That is a graph of segments;
   the curve is the chain of it that leaves ``S`` toward ``T`` (its first segment
   has a positive dot with the tangent-plane projection of ``T - S``), followed face
   by face until a face holding ``T`` is reached, then straight to ``T``.  If ``T``
   shares a face with ``S`` the curve is the chord.  In ``"geodesic"`` mode each
   segment is lengthened by ``(phi/2)/sin(phi/2)``, ``phi`` the angle between its end
   normals (vertex normals interpolated linearly along the crossed edges and
   normalised) projected into the cutting plane.

   Where the plane leaves ``S`` forward into several faces (a fan that folds over in
   the tangent plane) every branch is followed and the shortest that reaches ``T`` is
   the curve, in the naive code as in the engine.

   Where the definition leaves a choice the naive code takes the obvious one, which
   is not always the engine's (:meth:`NaiveSpace.is_simple` tells the curves that
   leave no choice, on which the two must agree):

   * a face cut more than twice (a twisted quad, a folded n-gon): the crossings are
     paired as the face's own surface joins them (:meth:`MeshData.partner`: the
     bilinear patch's saddle value for a quad, the centroid fan for an n-gon; the
     engine takes the crossing nearest ahead);
   * a chain that comes back to a face of ``S``, leaves the mesh, runs past 256 faces
     (4096 for the transport) or grows longer than 4 chords fails, as the engine's.
2. **Chart coordinates** of ``Q`` in the chart of ``P``: the direction of ``Q - P``
   projected into ``P``'s tangent plane (``"geodesic"``: minus ``(h/3) Pi(n_Q - n_P)``),
   normalised, times the normal-curve length (the chord where the curve fails), in
   ``P``'s tangent basis ``b1`` (its first fan edge projected), ``b2 = n x b1``.
   (The engine also unfolds a grown face across its entry edge where a curve fails
   or folds; the naive code does not.)
3. **Region basis**: the handle's ``b1`` carried along the normal curve from the
   handle to each active vertex, turned at every crossing by the minimal rotation
   between consecutive normals (Rodrigues, explicit axis and angle), projected into
   the vertex's tangent plane; ``a2' = n x a1'``.  Vertices whose curve fails are
   settled upwind from their neighbours (the engine first tries the reverse curve).
4. **Locate by brute force**: every face within ``k`` rings of ``P`` is put in ``P``'s
   chart and tested for containment of the target (triangles by barycentric
   coordinates from a 2x2 solve, quads by Newton's method on the bilinear map from
   several starts, n-gons by the centroid fan of ``meshslide.mesh.evaluate``), ``k``
   growing until some face holds it.  All faces of that ring that hold it are
   returned; on a well-behaved chart they share the landing point (an edge or corner).
5. **The lift** (``"geodesic"`` only): in each face found, the face coordinates are
   solved again so that the point of the smooth surface over them — the face point
   raised along the interpolated normal by the edges' circle-arc sagittas
   ``(n_j - n_i)·(p_j - p_i)`` blended over the face — has the target's chart
   coordinates, those of a point being the corners' interpolated ones plus its chord
   place (the 1-ring's placement) less the corners' interpolated chord places.  Newton's
   method with a central-difference Jacobian, to convergence; a solution beyond a side of
   the face is taken in the face across that side if it lies there, else clamped onto
   the face.  Not on a crease vertex or a face with a corner normal 40 degrees off its
   own, nor on n-gons.
6. The face coordinates are mapped back with ``mesh.evaluate``.

It is written for obviousness, not speed: milliseconds per vertex.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["NaiveSpace", "NaiveResult", "Curve", "naive_slide"]

# Budgets of the engine's normal curves (charts: 256 faces; transport: 4096), and the
# stretch (curve length / chord) beyond which a curve counts as lost.
CHART_STEPS = 256
TRANSPORT_STEPS = 4096
STRETCH = 4.0

INSIDE_TOL = 1e-9  # on face coordinates: a point this close to a face counts as in it
SHARP_COS = math.cos(math.radians(40.0))  # a vertex normal this far from a face normal: a crease


# ----------------------------------------------------------------------------- vectors


def norm(v):
    return math.sqrt(float(v[0]) * v[0] + float(v[1]) * v[1] + float(v[2]) * v[2])


def cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def dot(a, b):
    return float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


def project_out(v, n):
    """``v`` minus its component along unit ``n``."""
    return v - dot(v, n) * n


def normalize(v):
    L = norm(v)
    return v / L if L > 0 else v


def rotate_minimal(v, n1, n2):
    """Rotate ``v`` by the smallest rotation taking unit ``n1`` to unit ``n2``.

    Rodrigues' formula with an explicit axis ``k = n1 x n2 / |n1 x n2|`` and angle
    ``theta = atan2(|n1 x n2|, n1 . n2)``.  Parallel normals: no rotation.  Opposite
    normals have no smallest rotation; ``v`` is left alone (as the engine does).
    """
    c = cross(n1, n2)
    s = norm(c)
    cos_t = dot(n1, n2)
    if s == 0.0 or cos_t <= -1.0 + 1e-12:
        return v.copy()
    k = c / s
    theta = math.atan2(s, cos_t)
    return v * math.cos(theta) + cross(k, v) * math.sin(theta) + k * dot(k, v) * (1.0 - math.cos(theta))


def arc_over_chord(n1, n2, m, chord):
    """``(phi/2)/sin(phi/2)`` for the circle arc over ``chord`` with end normals ``n1``, ``n2``
    seen in the plane of normal ``m``.  A circle turns by ``phi`` between its end normals
    and its chord meets each end's tangent at ``phi/2``; the smallest of those three
    estimates of ``phi`` is used (a flat face next to a crease vertex gets no stretch)."""
    a = project_out(n1, m)
    b = project_out(n2, m)
    estimates = [math.atan2(norm(cross(a, b)), dot(a, b))]
    L = norm(chord)
    for n in (a, b):
        if L > 0 and norm(n) > 0:
            estimates.append(2.0 * math.asin(min(abs(dot(chord, n)) / (L * norm(n)), 1.0)))
    phi = min(estimates)
    if phi == 0.0:
        return 1.0
    return (phi / 2.0) / math.sin(phi / 2.0)


# ----------------------------------------------------------------------------- curves


@dataclass(eq=False)
class Curve:
    """A normal curve: its polyline, the normals at its nodes, and its length."""

    ok: bool
    points: list = field(default_factory=list)
    normals: list = field(default_factory=list)
    length: float = 0.0
    reason: str = ""
    n_start_candidates: int = 0  # forward crossings found around S (1 on a convex fan)
    n_good_branches: int = 0  # of the branches leaving S that way, those reaching T
    branch: int = 0  # the one taken (the shortest that arrives), in S's fan order
    multi_crossing_faces: int = 0  # faces on the way cut more than twice


class MeshData:
    """The few plain-Python views of a ``meshslide.Mesh`` that the naive code needs."""

    def __init__(self, mesh):
        self.mesh = mesh
        self.P = np.array(mesh.vertices, dtype=np.float64)
        self.N = np.array(mesh.vertex_normals, dtype=np.float64)
        self.faces = [list(map(int, f)) for f in mesh.faces()]
        self.n_vertices = self.P.shape[0]
        self.vertex_faces = [[] for _ in range(self.n_vertices)]
        self.edge_faces = {}
        for fi, f in enumerate(self.faces):
            for j, v in enumerate(f):
                self.vertex_faces[v].append(fi)
                w = f[(j + 1) % len(f)]
                self.edge_faces.setdefault((min(v, w), max(v, w)), []).append(fi)
        # Every corner of every face as (vertex, next vertex), for the vectorised cut.
        self.corner_a = np.array([v for f in self.faces for v in f], dtype=np.int64)
        self.corner_b = np.array([f[(j + 1) % len(f)] for f in self.faces for j in range(len(f))], dtype=np.int64)
        self.corner_face = np.array([fi for fi, f in enumerate(self.faces) for _ in f], dtype=np.int64)
        # Newell normals (only used to order the crossings of a face cut more than twice).
        self.face_normal = []
        for f in self.faces:
            n = np.zeros(3)
            for j in range(len(f)):
                n += cross(self.P[f[j]], self.P[f[(j + 1) % len(f)]])
            self.face_normal.append(normalize(n))
        topo = mesh.topology
        self.first_fan_neighbour = np.full(self.n_vertices, -1, np.int64)
        for v in range(self.n_vertices):
            if topo.vertex_offsets[v + 1] > topo.vertex_offsets[v]:
                h0 = topo.vertex_corners[topo.vertex_offsets[v]]
                self.first_fan_neighbour[v] = topo.face_vertices[topo.next_corner[h0]]

    def tangent_basis(self, p):
        """``b1`` = the first fan edge of ``p`` projected into its tangent plane; ``b2 = n x b1``."""
        n = self.N[p]
        e = self.P[self.first_fan_neighbour[p]] - self.P[p]
        b1 = normalize(project_out(e, n))
        return b1, cross(n, b1)

    # ------------------------------------------------------------------ normal curve

    def normal_curve(self, S, T, arc, max_steps=CHART_STEPS, stretch=STRETCH):
        P, N = self.P, self.N
        X0 = P[S].copy()
        nS = N[S]
        d = P[T] - X0
        chord = norm(d)
        m = cross(nS, d)
        if norm(m) <= 1e-14 * chord or norm(nS) == 0.0:
            return Curve(False, reason="degenerate")
        m = m / norm(m)
        w = project_out(d, nS)  # the way to T, in S's tangent plane

        def seg_length(X, Y, n1, n2):
            L = norm(Y - X)
            return L * arc_over_chord(n1, n2, m, Y - X) if arc else L

        # T on a face of S: the chord.
        if any(T in self.faces[f] for f in self.vertex_faces[S]):
            return Curve(True, [X0, P[T].copy()], [nS, N[T]], seg_length(X0, P[T], nS, N[T]))

        # Cut every edge of the mesh with the plane (vertices on it count as positive).
        sd = m[0] * (P[:, 0] - X0[0]) + m[1] * (P[:, 1] - X0[1]) + m[2] * (P[:, 2] - X0[2])
        positive = sd >= 0.0
        cut = positive[self.corner_a] != positive[self.corner_b]
        crossings = {}  # edge (lo, hi) -> (point, normal)
        face_cuts = {}  # face -> list of cut edges (lo, hi), in the face's order
        for a, b, f in zip(self.corner_a[cut], self.corner_b[cut], self.corner_face[cut]):
            e = (int(min(a, b)), int(max(a, b)))
            if e not in crossings:
                lo, hi = e
                tau = sd[lo] / (sd[lo] - sd[hi])
                Y = P[lo] + tau * (P[hi] - P[lo])
                nY = normalize((1.0 - tau) * N[lo] + tau * N[hi])
                crossings[e] = (Y, nY)
            face_cuts.setdefault(int(f), []).append(e)

        # Leave S: the crossings on the far edges of S's faces, ahead toward T.  On a
        # convex fan there is one; where the fan folds over (seen in the tangent plane)
        # the cut leaves S ahead on several branches, and the curve is the shortest of
        # those that reach T.  They are listed in S's fan order.
        starts = []
        for f in self.fan_faces(S):
            for e in face_cuts.get(f, []):
                if S in e:
                    continue
                Y = crossings[e][0]
                if dot(Y - X0, w) > 0.0:
                    starts.append((f, e))
        if not starts:
            return Curve(False, reason="no way out of S")
        branches = [self._follow(S, T, f, e, crossings, face_cuts, sd, seg_length, max_steps, stretch * chord)
                    for f, e in starts]
        good = [c for c in branches if c.ok]
        k = min((i for i, c in enumerate(branches) if c.ok), key=lambda i: branches[i].length, default=0)
        best = branches[k]
        best.n_start_candidates = len(starts)
        best.n_good_branches = len(good)
        best.branch = k
        return best

    def partner(self, face, edge, sd):
        """The cut edge that the cut entering ``face`` through ``edge`` leaves it by.

        Decided by the face's own surface, as ``mesh.evaluate`` defines it: the plane's
        signed distance ``sd`` is linear in 3D, so over a bilinear quad it is the bilinear
        interpolant of its corner values, and over an n-gon's centroid fan it is linear
        on each fan triangle with the corner mean at the centroid.  (Only needed where a
        face is cut more than twice; a triangle never is.)
        """
        f = self.faces[face]
        n = len(f)
        pos = [sd[v] >= 0.0 for v in f]
        key = lambda j: (min(f[j], f[(j + 1) % n]), max(f[j], f[(j + 1) % n]))  # noqa: E731
        j_in = [j for j in range(n) if key(j) == edge][0]
        if n == 4:
            # Four cuts: the signs alternate round the quad.  The saddle value of the
            # bilinear interpolant says which diagonal pair of corners is joined.
            s0, s1, s2, s3 = (sd[v] for v in f)
            saddle = (s0 * s2 - s1 * s3) / (s0 - s1 + s2 - s3)
            if (saddle >= 0.0) == pos[0]:
                # Corners 0 and 2 are joined through the middle: the cuts round corners 1 and 3.
                pairs = {0: 1, 1: 0, 2: 3, 3: 2}
            else:
                pairs = {3: 0, 0: 3, 1: 2, 2: 1}
            return key(pairs[j_in])
        # n-gon: fan triangle t = (c_t, c_t+1, centroid) has spokes t and t+1 (spoke k runs
        # from c_k to the centroid and borders triangles k-1 and k).  From the entry edge,
        # cross spokes until the cut reaches the perimeter again.
        mid_pos = float(np.mean([sd[v] for v in f])) >= 0.0
        t = j_in
        k = t if pos[t] != mid_pos else (t + 1) % n  # the spoke the cut leaves triangle t by
        for _ in range(n):
            t = (k - 1) % n if t == k else k  # the triangle beyond spoke k
            if pos[t] != pos[(t + 1) % n]:
                return key(t)
            k = (t + 1) % n if k == t else t  # in by one spoke, out by the other
        raise RuntimeError("n-gon cut walk did not close")

    def fan_faces(self, v):
        """The faces around ``v`` in its fan order (as ``mesh.topology`` stores it)."""
        t = self.mesh.topology
        return [int(t.corner_face[h]) for h in t.vertex_corners[t.vertex_offsets[v]:t.vertex_offsets[v + 1]]]

    def _follow(self, S, T, face, edge, crossings, face_cuts, sd, seg_length, max_steps, max_length):
        """Follow the cut from S through the crossing on ``edge`` of S's ``face`` until a face holds T."""
        P, N = self.P, self.N
        Y, nY = crossings[edge]
        curve = Curve(True, [P[S].copy(), Y], [N[S], nY], seg_length(P[S], Y, N[S], nY))
        for _ in range(max_steps):
            beyond = [g for g in self.edge_faces[edge] if g != face]
            if not beyond:
                curve.ok, curve.reason = False, "boundary"
                return curve
            face = beyond[0]
            if S in self.faces[face]:
                # The cut closed on itself round S without meeting T.
                curve.ok, curve.reason = False, "back at S"
                return curve
            X, nX = curve.points[-1], curve.normals[-1]
            if T in self.faces[face]:
                curve.points.append(P[T].copy())
                curve.normals.append(N[T])
                curve.length += seg_length(X, P[T], nX, N[T])
                return curve
            cuts = face_cuts[face]
            others = [e for e in cuts if e != edge]
            if len(others) == 1:
                nxt = others[0]
            else:
                # A face cut more than twice (a twisted quad, a folded n-gon).
                curve.multi_crossing_faces += 1
                nxt = self.partner(face, edge, sd)
            Y, nY = crossings[nxt]
            curve.points.append(Y)
            curve.normals.append(nY)
            curve.length += seg_length(X, Y, nX, nY)
            edge = nxt
            if curve.length > max_length:
                curve.ok, curve.reason = False, "too long"
                return curve
        curve.ok, curve.reason = False, "step budget"
        return curve


# ----------------------------------------------------------------------------- locate


def solve2(a11, a12, a21, a22, r1, r2):
    """Solve the 2x2 system by Cramer's rule; None if singular."""
    det = a11 * a22 - a12 * a21
    if det == 0.0:
        return None
    return (r1 * a22 - a12 * r2) / det, (a11 * r2 - a21 * r1) / det


def outside_box(c, t, tol):
    """True when ``t`` is clearly outside the bounding box of the points ``c``."""
    xs = [float(p[0]) for p in c]
    ys = [float(p[1]) for p in c]
    pad = tol * (max(xs) - min(xs) + max(ys) - min(ys)) + 1e-300
    return not (min(xs) - pad <= t[0] <= max(xs) + pad and min(ys) - pad <= t[1] <= max(ys) + pad)


def in_triangle(c, t, tol):
    """``(u, v)`` with ``t = (1-u-v) c0 + u c1 + v c2`` if inside (within ``tol``), else None."""
    uv = solve2(c[1][0] - c[0][0], c[2][0] - c[0][0], c[1][1] - c[0][1], c[2][1] - c[0][1],
                t[0] - c[0][0], t[1] - c[0][1])
    if uv is None:
        return None
    u, v = float(uv[0]), float(uv[1])
    if u >= -tol and v >= -tol and u + v <= 1.0 + tol:
        return u, v
    return None


def bilinear(c, u, v):
    return (1 - u) * (1 - v) * c[0] + u * (1 - v) * c[1] + u * v * c[2] + (1 - u) * v * c[3]


def in_quad(c, t, tol):
    """``(u, v)`` in the unit square with ``bilinear(c, u, v) = t``, by Newton's method.

    A generic 2D Newton iteration with the analytic Jacobian, from the centre of the
    square and, if that does not converge into it, from its corners and two more points.
    """
    if outside_box(c, t, tol):
        return None
    c = [(float(p[0]), float(p[1])) for p in c]
    tx, ty = float(t[0]), float(t[1])
    size = max(math.hypot(p[0] - c[0][0], p[1] - c[0][1]) for p in c) + 1e-300

    def F(u, v):
        w = ((1 - u) * (1 - v), u * (1 - v), u * v, (1 - u) * v)
        return (sum(w[k] * c[k][0] for k in range(4)) - tx, sum(w[k] * c[k][1] for k in range(4)) - ty)

    for u, v in ((0.5, 0.5), (0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.25, 0.75), (0.75, 0.25)):
        for _ in range(60):
            fx, fy = F(u, v)
            # dF/du and dF/dv
            ux = (1 - v) * (c[1][0] - c[0][0]) + v * (c[2][0] - c[3][0])
            uy = (1 - v) * (c[1][1] - c[0][1]) + v * (c[2][1] - c[3][1])
            vx = (1 - u) * (c[3][0] - c[0][0]) + u * (c[2][0] - c[1][0])
            vy = (1 - u) * (c[3][1] - c[0][1]) + u * (c[2][1] - c[1][1])
            step = solve2(ux, vx, uy, vy, fx, fy)
            if step is None:
                break
            u -= step[0]
            v -= step[1]
            if abs(step[0]) + abs(step[1]) < 1e-16 or abs(u) > 1e3 or abs(v) > 1e3:
                break
        fx, fy = F(u, v)
        if math.hypot(fx, fy) <= 1e-12 * size and -tol <= u <= 1 + tol and -tol <= v <= 1 + tol:
            return u, v
    return None


def in_ngon(c, t, tol):
    """Centroid-fan coordinates ``(u, v)`` (``meshslide.mesh.evaluate``) if inside, else None."""
    if outside_box(c, t, tol):
        return None
    n = len(c)
    mid = np.mean(np.asarray(c, dtype=np.float64), axis=0)
    for i in range(n):
        a, b = np.asarray(c[i]), np.asarray(c[(i + 1) % n])
        # t = (1-x-y) a + x b + y mid
        xy = solve2(b[0] - a[0], mid[0] - a[0], b[1] - a[1], mid[1] - a[1], t[0] - a[0], t[1] - a[1])
        if xy is None:
            continue
        x, y = float(xy[0]), float(xy[1])
        if x >= -tol and y >= -tol and x + y <= 1.0 + tol:
            # (1-x-y) a + x b + y m = (1-y) ((1-s) a + s b) + y m with s = x / (1-y)
            s = x / (1.0 - y) if y < 1.0 else 0.0
            return i + min(max(s, 0.0), 1.0), y
    return None


def locate_in_chart_face(c, t, tol=INSIDE_TOL):
    if len(c) == 3:
        return in_triangle(c, t, tol)
    if len(c) == 4:
        return in_quad(c, t, tol)
    return in_ngon(c, t, tol)


# ----------------------------------------------------------------------------- the slide


@dataclass
class NaiveResult:
    positions: np.ndarray  # (V, 3)
    active: np.ndarray  # (A,)
    face: np.ndarray  # (A,) the chosen landing face (-1 if none found)
    face_coords: np.ndarray  # (A, 2)
    frames: np.ndarray  # (A, 3): the carried a1'
    targets: np.ndarray  # (A, 2): the target in each chart
    hits: list  # per active vertex: every (face, (u, v), point) holding the target
    rings: np.ndarray  # (A,) rings searched before a face held the target
    simple: np.ndarray  # (A,) bool: every normal curve behind this vertex's result is simple


class NaiveSpace:
    """The naive deformation space of one handle (charts and frames), displaced on demand."""

    def __init__(self, mesh, handle, radius, chart="geodesic", transport="normal-curve"):
        if chart not in ("geodesic", "paper"):
            raise ValueError(f"chart {chart!r}")
        if transport != "normal-curve":
            raise ValueError("the naive reference implements the normal-curve transport only")
        self.data = D = MeshData(mesh)
        self.mesh = mesh
        self.handle = int(handle)
        self.geodesic = chart == "geodesic"
        P = D.P
        dist = np.linalg.norm(P - P[self.handle], axis=1)
        referenced = np.array([len(fs) > 0 for fs in D.vertex_faces])
        self.active = np.flatnonzero((dist < radius) & referenced)
        x = np.clip(dist[self.active] / radius, 0.0, 1.0)
        self.falloff = 1.0 - 3.0 * x**2 + 2.0 * x**3
        self.a1, self.a2 = D.tangent_basis(self.handle)
        self.failed_transport = []
        self.curve_stats = {"curves": 0, "failed": 0, "ambiguous_start": 0, "multi_crossing": 0}
        self.frame_simple = np.zeros(self.active.size, bool)
        self.frames = np.array([self._carry(i, p) for i, p in enumerate(self.active)]).reshape(-1, 3)
        if self.failed_transport:
            self._settle_upwind()
        self._charts = {}  # p -> {q: (x, y)}
        self._chart_simple = {}  # p -> {q: bool}

    # ------------------------------------------------------------------ curves with bookkeeping

    def _curve(self, s, t, arc, steps):
        c = self.data.normal_curve(s, t, arc, steps)
        self.curve_stats["curves"] += 1
        self.curve_stats["failed"] += not c.ok
        self.curve_stats["ambiguous_start"] += c.n_start_candidates > 1
        self.curve_stats["multi_crossing"] += c.multi_crossing_faces
        return c

    @staticmethod
    def is_simple(c):
        """A curve whose definition leaves no choice: it reached its target, left S by the one
        crossing ahead, and met no face cut more than twice."""
        return c.ok and c.n_start_candidates <= 1 and c.multi_crossing_faces == 0

    # ------------------------------------------------------------------ region basis

    def _carry(self, i, p):
        D = self.data
        if p == self.handle:
            self.frame_simple[i] = True
            return self.a1.copy()
        c = self._curve(self.handle, p, False, TRANSPORT_STEPS)
        self.frame_simple[i] = self.is_simple(c)
        if not c.ok:
            self.failed_transport.append(p)
            return np.zeros(3)
        a = self.a1.copy()
        for n1, n2 in zip(c.normals[:-1], c.normals[1:]):
            a = rotate_minimal(a, n1, n2)
        return normalize(project_out(a, D.N[p]))

    def _settle_upwind(self):
        """Vertices no curve reached: mean of settled neighbours' frames carried by the minimal rotation."""
        D = self.data
        index = {int(v): i for i, v in enumerate(self.active)}
        settled = {int(v) for v in self.active} - set(self.failed_transport)
        P0 = D.P[self.handle]
        for p in sorted(self.failed_transport, key=lambda v: (norm(D.P[v] - P0), v)):
            acc = np.zeros(3)
            for f in D.vertex_faces[p]:
                face = D.faces[f]
                j = face.index(p)
                for q in (face[(j + 1) % len(face)], face[j - 1]):
                    if q in settled:
                        acc += rotate_minimal(self.frames[index[q]], D.N[q], D.N[p])
            if norm(acc) == 0.0:
                acc = self.a1.copy()
            f1 = normalize(project_out(acc, D.N[p]))
            if norm(f1) == 0.0:
                f1 = normalize(project_out(self.a1 + cross(D.N[self.handle], self.a1), D.N[p]))
            self.frames[index[p]] = f1
            settled.add(p)

    # ------------------------------------------------------------------ charts

    def chart_point(self, p, q):
        """Chart coordinates of vertex ``q`` in the chart of ``p`` (cached)."""
        chart = self._charts.setdefault(p, {})
        if q in chart:
            return chart[q]
        D = self.data
        simple = self._chart_simple.setdefault(p, {})
        if q == p:
            chart[q] = (0.0, 0.0)
            simple[q] = True
            return chart[q]
        n = D.N[p]
        d = D.P[q] - D.P[p]
        direction = project_out(d, n)
        if self.geodesic:
            h = dot(d, n)
            direction = direction - (h / 3.0) * project_out(D.N[q] - n, n)
        c = self._curve(p, q, self.geodesic, CHART_STEPS)
        simple[q] = self.is_simple(c)
        L = c.length if c.ok else norm(d)
        if norm(direction) == 0.0:
            chart[q] = (0.0, 0.0)
            return chart[q]
        u = direction / norm(direction) * L
        b1, b2 = D.tangent_basis(p)
        chart[q] = (dot(u, b1), dot(u, b2))
        return chart[q]

    def ring_faces(self, p, k):
        """Faces within ``k`` rings of ``p``: ring 1 its own faces, ring j+1 those sharing a vertex with ring j."""
        D = self.data
        faces = set(D.vertex_faces[p])
        for _ in range(k - 1):
            verts = {v for f in faces for v in D.faces[f]}
            faces = {g for v in verts for g in D.vertex_faces[v]}
        return faces

    def locate(self, p, target, max_rings=12):
        """Every face within the fewest rings of ``p`` whose chart image holds ``target``.

        Returns (hits, rings searched, the vertices put in the chart on the way).
        """
        D = self.data
        tested = set()
        used = set()
        previous = None
        for k in range(1, max_rings + 1):
            faces = self.ring_faces(p, k)
            hits = []
            for f in sorted(faces - tested):
                used.update(D.faces[f])
                corners = [self.chart_point(p, q) for q in D.faces[f]]
                uv = locate_in_chart_face(corners, target)
                if uv is not None:
                    X = self.mesh.evaluate(np.array([f]), np.array([uv], dtype=np.float64))[0]
                    hits.append((f, uv, X))
            tested |= faces
            if hits:
                return hits, k, used
            if faces == previous:
                break
            previous = faces
        return [], -1, used

    # ------------------------------------------------------------------ the lift (geodesic chart)

    @staticmethod
    def weights(n, u, v):
        """The corner weights of face coordinates ``(u, v)`` on a triangle or a quad."""
        if n == 3:
            return [1.0 - u - v, u, v]
        return [(1 - u) * (1 - v), u * (1 - v), u * v, (1 - u) * v]

    def on_crease(self, p):
        """A face round ``p`` whose normal is more than 40 degrees from ``p``'s."""
        D = self.data
        return any(dot(D.face_normal[f], D.N[p]) < SHARP_COS for f in D.vertex_faces[p])

    def liftable(self, f):
        """A triangle or a quad with no corner normal more than 40 degrees from its normal."""
        D = self.data
        face = D.faces[f]
        return len(face) <= 4 and all(dot(D.N[q], D.face_normal[f]) >= SHARP_COS for q in face)

    def surface_point(self, f, u, v):
        """The point over ``(u, v)`` on face ``f`` lifted by the height of the smooth surface
        (each edge bent as a circle arc by its end normals), and its normal."""
        D = self.data
        face = D.faces[f]
        w = self.weights(len(face), u, v)
        X = sum(wi * D.P[q] for wi, q in zip(w, face))
        n = normalize(sum(wi * D.N[q] for wi, q in zip(w, face)))

        def bend(i, j):  # L^2 / R on a circle of radius R
            a, b = face[i], face[j]
            return dot(D.N[b] - D.N[a], D.P[b] - D.P[a])

        if len(face) == 3:
            h = 0.5 * (w[0] * w[1] * bend(0, 1) + w[0] * w[2] * bend(0, 2) + w[1] * w[2] * bend(1, 2))
        else:
            h = 0.5 * ((1 - v) * u * (1 - u) * bend(0, 1) + v * u * (1 - u) * bend(3, 2)
                       + (1 - u) * v * (1 - v) * bend(0, 3) + u * v * (1 - v) * bend(1, 2))
        return X + h * n, n

    def chord_place(self, p, Y, nY):
        """The point ``Y`` of normal ``nY`` in the chart of ``p`` by its chord (as a 1-ring
        vertex is placed: the arc's length, the third-order direction)."""
        D = self.data
        n = D.N[p]
        d = Y - D.P[p]
        if norm(d) == 0.0:
            return np.zeros(2)
        direction = project_out(d, n) - (dot(d, n) / 3.0) * project_out(nY - n, n)
        L = norm(d) * arc_over_chord(n, nY, normalize(cross(n, d)), d)
        a = normalize(direction) * L
        b1, b2 = D.tangent_basis(p)
        return np.array([dot(a, b1), dot(a, b2)])

    def lifted_chart(self, p, f, u, v):
        """Chart coordinates of the lifted point over ``(u, v)`` on face ``f``: the corners'
        chart coordinates interpolated, plus what the chord places of the point and of the
        corners leave over beyond the interpolation."""
        D = self.data
        face = D.faces[f]
        w = self.weights(len(face), u, v)
        S, nS = self.surface_point(f, u, v)
        c = self.chord_place(p, S, nS)
        for wi, q in zip(w, face):
            c = c + wi * (np.asarray(self.chart_point(p, q)) - self.chord_place(p, D.P[q], D.N[q]))
        return c

    def solve_lifted(self, p, f, uv, target):
        """``(u, v)``, not confined to the face, whose lifted point has the chart coordinates
        ``target``: Newton's method with a central-difference Jacobian."""
        u, v = float(uv[0]), float(uv[1])
        e = 1e-6
        for _ in range(40):
            r = self.lifted_chart(p, f, u, v) - target
            Ju = (self.lifted_chart(p, f, u + e, v) - self.lifted_chart(p, f, u - e, v)) / (2 * e)
            Jv = (self.lifted_chart(p, f, u, v + e) - self.lifted_chart(p, f, u, v - e)) / (2 * e)
            step = solve2(Ju[0], Jv[0], Ju[1], Jv[1], r[0], r[1])
            if step is None:
                return None
            u, v = u - step[0], v - step[1]
            if abs(step[0]) + abs(step[1]) < 1e-15:
                break
        return u, v

    @staticmethod
    def beyond(n, u, v):
        """How far ``(u, v)`` lies beyond each side of a triangle or a quad (side ``j`` runs
        from corner ``j`` to corner ``j + 1``)."""
        if n == 3:
            return [-v, -(1.0 - u - v), -u]
        return [-v, u - 1.0, v - 1.0, -u]

    @staticmethod
    def clamp(n, u, v):
        u, v = min(max(u, 0.0), 1.0), min(max(v, 0.0), 1.0)
        if n == 3 and u + v > 1.0:
            u, v = u / (u + v), v / (u + v)
        return u, v

    def lift(self, p, f, uv, X, target, used):
        """The hit ``(f, uv, X)`` with the face coordinates refined so that the lifted point
        has the target's chart coordinates; where the solution lies beyond a side of
        ``f``, taken in the face across that side if it lies there, else clamped onto ``f``."""
        D = self.data
        if not self.liftable(f):
            return f, uv, X
        sol = self.solve_lifted(p, f, uv, target)
        if sol is None:
            return f, uv, X
        n = len(D.faces[f])
        out = self.beyond(n, *sol)
        j = int(np.argmax(out))
        if out[j] > 1e-10:
            a, b = D.faces[f][j], D.faces[f][(j + 1) % n]
            across = [g for g in D.edge_faces[(min(a, b), max(a, b))] if g != f]
            if across and self.liftable(across[0]):
                g = across[0]
                used.update(D.faces[g])
                sg = self.solve_lifted(p, g, (0.5, 0.25), target)
                if sg is not None and max(self.beyond(len(D.faces[g]), *sg)) <= 1e-10:
                    ug, vg = self.clamp(len(D.faces[g]), *sg)
                    return g, (ug, vg), self.mesh.evaluate(np.array([g]), np.array([[ug, vg]]))[0]
        u, v = self.clamp(n, *sol)
        return f, (u, v), self.mesh.evaluate(np.array([f]), np.array([[u, v]]))[0]

    # ------------------------------------------------------------------ displace

    def displace(self, d):
        D = self.data
        d = np.asarray(d, dtype=np.float64)
        s, t = dot(d, self.a1), dot(d, self.a2)
        A = self.active.size
        positions = D.P.copy()
        face = np.full(A, -1, np.int64)
        coords = np.zeros((A, 2))
        targets = np.zeros((A, 2))
        rings = np.zeros(A, np.int64)
        simple = self.frame_simple.copy()
        all_hits = []
        for i, p in enumerate(self.active):
            p = int(p)
            a1 = self.frames[i]
            a2 = cross(D.N[p], a1)
            b1, b2 = D.tangent_basis(p)
            a1c = np.array([dot(a1, b1), dot(a1, b2)])
            a2c = np.array([dot(a2, b1), dot(a2, b2)])
            target = self.falloff[i] * (s * a1c + t * a2c)
            targets[i] = target
            if target[0] == 0.0 and target[1] == 0.0:
                all_hits.append([])
                continue
            hits, k, used = self.locate(p, target)
            if self.geodesic and not self.on_crease(p):
                hits = [self.lift(p, f, uv, X, target, used) for f, uv, X in hits]
            simple[i] &= all(self._chart_simple[p][q] for q in used)
            all_hits.append(hits)
            rings[i] = k
            if hits:
                # Prefer a face of the innermost ring, then (for ties on shared edges,
                # which all give the same point) the lowest face id.
                f, uv, X = hits[0]
                face[i] = f
                coords[i] = uv
                positions[p] = X
        return NaiveResult(positions, self.active.copy(), face, coords, self.frames.copy(), targets, all_hits, rings,
                           simple)


def naive_slide(mesh, handle, d, radius, chart="geodesic", transport="normal-curve"):
    """The naive counterpart of ``meshslide.slide(mesh, handle, d, radius, chart=..., transport=...)``."""
    return NaiveSpace(mesh, handle, radius, chart, transport).displace(d)
