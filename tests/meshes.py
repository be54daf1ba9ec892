"""A generated zoo of test meshes (pure numpy, no meshslide import).

Every generator returns ``(V, F)``:

- ``V`` is an ``(n, 3)`` float64 array of vertex positions;
- ``F`` is an ``(m, k)`` int64 array when every face has ``k`` corners, and a
  list of lists of int otherwise.

Unless a function's docstring names a defect, the mesh is manifold, has
consistently oriented faces, counter-clockwise seen from outside (the
right-hand-rule normal points outward, and +z for planar meshes), has no
duplicated vertices (seams are welded) and no unreferenced vertices.

The analytic surfaces come with their smooth-surface projection and normal:
:func:`project_to_plane` / :func:`plane_normal`, :func:`project_to_cylinder` /
:func:`cylinder_normal`, :func:`project_to_sphere` / :func:`sphere_normal`.

The second half of the module is a zoo of small bad or odd inputs, each a
function whose docstring names the defect.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    # good meshes
    "plane_grid",
    "ngon_plane",
    "cylinder",
    "quad_sphere",
    "latlong_sphere",
    "icosphere",
    "cube",
    "bent_cylinder",
    "torus",
    "latlong_ellipsoid",
    "cube_ellipsoid",
    "saddle",
    # smooth surfaces
    "project_to_plane",
    "plane_normal",
    "project_to_cylinder",
    "cylinder_normal",
    "project_to_sphere",
    "sphere_normal",
    # bad / odd inputs
    "nonmanifold_edge",
    "nonmanifold_vertex",
    "inconsistent_orientation",
    "repeated_vertex_face",
    "out_of_range_face",
    "nan_vertex",
    "degenerate_face",
    "unreferenced_vertices",
    "two_components",
    "with_hole",
]


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def _faces_out(faces):
    """Return faces as an ``(m, k)`` int64 array if uniform, else a list of lists."""
    if isinstance(faces, np.ndarray):
        return faces.astype(np.int64, copy=False)
    faces = [[int(i) for i in f] for f in faces]
    if faces and all(len(f) == len(faces[0]) for f in faces):
        return np.asarray(faces, dtype=np.int64)
    return faces


def _grid_index(nx, ny):
    """Vertex index table ``idx[j, i] = j * (nx + 1) + i`` of an (nx x ny)-cell grid."""
    return np.arange((nx + 1) * (ny + 1), dtype=np.int64).reshape(ny + 1, nx + 1)


def _grid_quads(idx, wrap_i=False):
    """Counter-clockwise (in the (i, j) parameter plane) quads of an index table.

    Parameters
    ----------
    idx : (nj, ni) int array
        Vertex index table; ``i`` is the fast (column) direction.
    wrap_i : bool
        Whether the ``i`` direction is periodic (a seam from the last column
        back to the first).

    Returns
    -------
    quads : (m, 4) int64 array
        Corners ``(i, j), (i+1, j), (i+1, j+1), (i, j+1)``, so the normal is
        ``e_i x e_j``. Row-major order over ``(j, i)``.
    """
    if wrap_i:
        nxt = np.roll(idx, -1, axis=1)
        a, b, c, d = idx[:-1, :], nxt[:-1, :], nxt[1:, :], idx[1:, :]
    else:
        a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    return np.stack([a.ravel(), b.ravel(), c.ravel(), d.ravel()], axis=1)


def _split_quads(quads, parity):
    """Split quads into two triangles each.

    Parameters
    ----------
    quads : (m, 4) int array
        Quads ``(a, b, c, d)`` in counter-clockwise order.
    parity : (m,) bool array
        ``False`` splits along the diagonal ``a-c`` (triangles ``abc``, ``acd``),
        ``True`` along ``b-d`` (triangles ``abd``, ``bcd``).

    Returns
    -------
    tris : (2m, 3) int64 array
        The two triangles of quad ``q`` are rows ``2q`` and ``2q + 1``.
    """
    a, b, c, d = quads.T
    t1 = np.where(parity[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1))
    t2 = np.where(parity[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1))
    return np.stack([t1, t2], axis=1).reshape(-1, 3).astype(np.int64)


# ---------------------------------------------------------------------------
# planar meshes
# ---------------------------------------------------------------------------

def plane_grid(nx=40, ny=40, size=1.0, kind="quad"):
    """A flat grid in the plane z = 0, centred at the origin.

    Parameters
    ----------
    nx, ny : int
        Number of cells along x and y.
    size : float
        Side length of the (square) grid in both x and y; the cells are
        ``size/nx`` by ``size/ny``.
    kind : {"quad", "tri", "mixed"}
        ``"quad"``: ``nx*ny`` quads. ``"tri"``: every quad split along a
        diagonal, the diagonal's direction alternating in a checkerboard
        (``2*nx*ny`` triangles). ``"mixed"``: a checkerboard of quads (cells
        with ``(i + j)`` even) and triangle pairs (cells with ``(i + j)`` odd,
        split alternately along either diagonal).

    Returns
    -------
    V : (n, 3) float64 array
        ``n = (nx+1)*(ny+1)``; vertex ``j*(nx+1) + i`` is at
        ``(-size/2 + i*size/nx, -size/2 + j*size/ny, 0)``.
    F : (m, 4) or (m, 3) int64 array, or list of lists for ``"mixed"``
        Counter-clockwise seen from +z.
    """
    nx, ny = int(nx), int(ny)
    if nx < 1 or ny < 1:
        raise ValueError("plane_grid needs nx >= 1 and ny >= 1")
    x = np.linspace(-size / 2.0, size / 2.0, nx + 1)
    y = np.linspace(-size / 2.0, size / 2.0, ny + 1)
    X, Y = np.meshgrid(x, y)  # (ny+1, nx+1), X varies along axis 1
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    quads = _grid_quads(_grid_index(nx, ny))
    jj, ii = np.divmod(np.arange(nx * ny), nx)
    checker = (ii + jj) % 2 == 1
    if kind == "quad":
        return V, quads
    if kind == "tri":
        return V, _split_quads(quads, checker)
    if kind == "mixed":
        faces = []
        for q, (quad, odd) in enumerate(zip(quads, checker)):
            if not odd:
                faces.append(list(quad))
            else:
                # alternate the diagonal from one row of triangle pairs to the next
                par = np.array([jj[q] % 2 == 1])
                faces.extend(_split_quads(quad[None, :], par).tolist())
        return V, _faces_out(faces)
    raise ValueError(f"plane_grid: unknown kind {kind!r}; use 'quad', 'tri' or 'mixed'")


def _clip_polygon(poly, axis, value, keep_below):
    """Sutherland-Hodgman clip of a 2D polygon against ``x[axis] <= value`` (or ``>=``).

    Parameters
    ----------
    poly : (k, 2) float array
        Polygon corners in order.
    axis : int
        0 for x, 1 for y.
    value : float
        Position of the clip line.
    keep_below : bool
        Keep the half-plane ``x[axis] <= value`` if True, else ``>= value``.

    Returns
    -------
    clipped : (k', 2) float array
        Possibly empty; corner order preserved.
    """
    sign = 1.0 if keep_below else -1.0
    dist = sign * (value - poly[:, axis])  # >= 0 inside
    tol = 1e-12 * max(1.0, abs(value))
    dist = np.where(np.abs(dist) < tol, 0.0, dist)
    out = []
    k = len(poly)
    for i in range(k):
        p, q = poly[i], poly[(i + 1) % k]
        dp, dq = dist[i], dist[(i + 1) % k]
        if dp >= 0:
            out.append(p.copy())
            if dp == 0:
                out[-1][axis] = value
        if (dp > 0 and dq < 0) or (dp < 0 and dq > 0):
            t = dp / (dp - dq)
            x = p + t * (q - p)
            x[axis] = value
            out.append(x)
    return np.array(out).reshape(-1, 2)


def _polygon_area(poly):
    """Signed area of a 2D polygon ``(k, 2)`` (positive if counter-clockwise)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def ngon_plane(n_rings=6, size=1.0):
    """A planar n-gon mesh: a honeycomb of hexagons clipped to a square-ish rectangle.

    Pointy-top regular hexagons (circumradius ``s``) tile the plane with a
    hexagon centred at the origin; ``n_rings`` hexagons fit on either side of
    the central one along x. The honeycomb is clipped by the vertical lines
    through the centres of the outermost hexagons of the even rows and by the
    horizontal lines through the centres of the rows ``±m`` (``m`` chosen so the
    region is nearly square). The interior faces are hexagons; clipping leaves
    pentagons along the top and bottom, quads (half hexagons) along the left
    and right, and quads or pentagons in the corners. Clip lines only run
    through hexagon centres and vertical edges, so no slivers arise. All faces
    are planar (z = 0) and convex, counter-clockwise seen from +z.

    Parameters
    ----------
    n_rings : int
        Hexagons on each side of the central one along x (>= 1).
    size : float
        Width of the region along x; it is centred at the origin.

    Returns
    -------
    V : (n, 3) float64 array
    F : list of lists of int
        Hexagons, pentagons and quads.
    """
    n = int(n_rings)
    if n < 1:
        raise ValueError("ngon_plane needs n_rings >= 1")
    w = np.sqrt(3.0)  # hexagon width for circumradius s = 1
    m = max(1, int(round(n * w / 1.5)))  # rows on either side, nearly square
    xmax, ymax = n * w, 1.5 * m
    ang = np.deg2rad(30.0 + 60.0 * np.arange(6))
    hexagon = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # CCW corners
    keys: dict = {}
    pts = []
    faces = []
    quantum = 1e-9
    for r in range(-m - 1, m + 2):
        off = 0.5 * w * (r % 2)
        for k in range(-n - 2, n + 3):
            c = np.array([k * w + off, 1.5 * r])
            poly = c + hexagon
            poly = _clip_polygon(poly, 0, xmax, True)
            if len(poly):
                poly = _clip_polygon(poly, 0, -xmax, False)
            if len(poly):
                poly = _clip_polygon(poly, 1, ymax, True)
            if len(poly):
                poly = _clip_polygon(poly, 1, -ymax, False)
            if len(poly) < 3 or abs(_polygon_area(poly)) < 1e-9:
                continue
            face = []
            for p in poly:
                key = (int(round(p[0] / quantum)), int(round(p[1] / quantum)))
                if key not in keys:
                    keys[key] = len(pts)
                    pts.append(p)
                vid = keys[key]
                if not face or face[-1] != vid:
                    face.append(vid)
            if len(face) > 1 and face[0] == face[-1]:
                face.pop()
            if len(face) >= 3:
                faces.append(face)
    P = np.array(pts) * (size / (2.0 * xmax))
    V = np.column_stack([P, np.zeros(len(P))])
    return V, _faces_out(faces)


# ---------------------------------------------------------------------------
# cylinders
# ---------------------------------------------------------------------------

def cylinder(n_around=64, n_along=40, radius=1.0, height=None, kind="quad"):
    """An open cylinder about the z axis, centred at z = 0.

    Parameters
    ----------
    n_around : int
        Vertices per ring (>= 3). Vertex ``k*n_around + i`` sits at
        ``phi = 2*pi*i/n_around`` on ring ``k``; the seam phi = 0 = 2*pi is welded.
    n_along : int
        Number of bands along z (rings = ``n_along + 1``).
    radius : float
        All vertices lie exactly (to rounding) at this distance from the z axis.
    height : float, optional
        Defaults to ``n_along * 2*pi*radius/n_around`` so quads are square in
        arc length.
    kind : {"quad", "tri"}
        ``"tri"`` splits each quad along an alternating (checkerboard) diagonal;
        use an even ``n_around`` to keep the checkerboard consistent across the
        seam (odd also gives a valid mesh).

    Returns
    -------
    V : ((n_along+1)*n_around, 3) float64 array
    F : (n_along*n_around, 4) or (2*n_along*n_around, 3) int64 array
        Outward normals (``e_phi x e_z = e_r``).
    """
    n_around, n_along = int(n_around), int(n_along)
    if n_around < 3 or n_along < 1:
        raise ValueError("cylinder needs n_around >= 3 and n_along >= 1")
    if height is None:
        height = n_along * 2.0 * np.pi * radius / n_around
    phi = 2.0 * np.pi * np.arange(n_around) / n_around
    z = np.linspace(-height / 2.0, height / 2.0, n_along + 1)
    PHI, Z = np.meshgrid(phi, z)  # (n_along+1, n_around)
    V = np.stack([radius * np.cos(PHI).ravel(), radius * np.sin(PHI).ravel(), Z.ravel()], axis=1)
    idx = np.arange(V.shape[0], dtype=np.int64).reshape(n_along + 1, n_around)
    quads = _grid_quads(idx, wrap_i=True)
    if kind == "quad":
        return V, quads
    if kind == "tri":
        kk, ii = np.divmod(np.arange(n_along * n_around), n_around)
        return V, _split_quads(quads, (ii + kk) % 2 == 1)
    raise ValueError(f"cylinder: unknown kind {kind!r}; use 'quad' or 'tri'")


def bent_cylinder(bend_angle=np.pi / 2, n_around=32, n_along=40, radius=0.25, length=2.0):
    """A cylinder bent about the y direction; the same faces for every angle.

    The rest shape (``bend_angle = 0``) is the open cylinder of the given
    ``radius`` about the z axis with ``0 <= z <= length``. Bending maps its
    centre line onto a circular arc in the xz plane of arc length ``length``
    that turns by ``bend_angle`` (bend radius ``length / bend_angle``, centre of
    the bend on the +x side), and each cross-section stays perpendicular to the
    arc and keeps its shape. Rest and posed meshes share the faces, so vertex
    ``i`` of one pose corresponds to vertex ``i`` of another.

    Parameters
    ----------
    bend_angle : float
        Total turn of the centre line in radians; ``|bend_angle| <
        length/radius`` so the inside of the bend does not fold.
    n_around, n_along : int
        As in :func:`cylinder`.
    radius : float
        Tube radius.
    length : float
        Length of the centre line.

    Returns
    -------
    V : ((n_along+1)*n_around, 3) float64 array
    F : (n_along*n_around, 4) int64 array
        Outward normals.
    """
    if abs(bend_angle) * radius >= length:
        raise ValueError("bent_cylinder: |bend_angle| must be < length/radius")
    V, F = cylinder(n_around=n_around, n_along=n_along, radius=radius,
                    height=length, kind="quad")
    x, y, z = V[:, 0], V[:, 1], V[:, 2] + length / 2.0
    if bend_angle == 0:
        return np.stack([x, y, z], axis=1), F
    rb = length / bend_angle
    theta = z / rb
    # centre line C(theta) and the in-plane section axis X(theta)
    cx, cz = rb * (1.0 - np.cos(theta)), rb * np.sin(theta)
    Xx, Xz = np.cos(theta), -np.sin(theta)
    Vb = np.stack([cx + x * Xx, y, cz + x * Xz], axis=1)
    return Vb, F


# ---------------------------------------------------------------------------
# closed surfaces
# ---------------------------------------------------------------------------

def _cube_lattice(n):
    """Surface lattice of an n x n x n cube.

    Returns
    -------
    ijk : (6n^2+2, 3) int array
        Lattice coordinates in ``{0..n}^3`` of the surface points.
    faces : (6n^2, 4) int64 array
        Outward quads (counter-clockwise seen from outside).
    """
    n = int(n)
    if n < 1:
        raise ValueError("need n >= 1")
    g = np.arange(n + 1)
    I, J, K = np.meshgrid(g, g, g, indexing="ij")
    surf = (I == 0) | (I == n) | (J == 0) | (J == n) | (K == 0) | (K == n)
    ijk = np.stack([I[surf], J[surf], K[surf]], axis=1)
    lookup = -np.ones((n + 1,) * 3, dtype=np.int64)
    lookup[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = np.arange(len(ijk))
    quads = []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3  # e_b x e_c = e_a
        for side in (0, n):
            tab = np.empty((n + 1, n + 1), dtype=np.int64)  # tab[jc, ib]
            for ib in range(n + 1):
                for jc in range(n + 1):
                    p = [0, 0, 0]
                    p[a], p[b], p[c] = side, ib, jc
                    tab[jc, ib] = lookup[p[0], p[1], p[2]]
            q = _grid_quads(tab)  # normal e_b x e_c = +e_a
            if side == 0:
                q = q[:, ::-1]
            quads.append(q)
    return ijk, np.concatenate(quads).astype(np.int64)


def quad_sphere(n=24, radius=1.0):
    """A quad sphere: a cube with n x n quads per side projected onto the sphere.

    Uses the equal-angle (tangent) cube mapping: a lattice coordinate
    ``s in [-1, 1]`` on a cube face goes to ``tan(pi/4 * s)`` before the point
    is normalised, so the grid lines are equally spaced in angle and the quads
    are more uniform than with a plain cube projection. The cube's edges and
    corners are welded (shared lattice points), so the mesh is closed.

    Parameters
    ----------
    n : int
        Quads along each side of each cube face.
    radius : float
        Every vertex has ``|v| == radius`` to ~1e-15 relative.

    Returns
    -------
    V : (6n^2 + 2, 3) float64 array
    F : (6n^2, 4) int64 array
        Outward normals.
    """
    ijk, F = _cube_lattice(n)
    s = 2.0 * ijk / n - 1.0
    X = np.tan(np.pi / 4.0 * s)
    # the face coordinate (|s| == 1) must stay exactly +-1 (tan(pi/4) is 0.999..)
    X = np.where(np.abs(s) == 1.0, s, X)
    V = X / np.linalg.norm(X, axis=1, keepdims=True) * radius
    return V, F


def cube(n=8, size=2.0):
    """A subdivided cube with flat sides and sharp edges, centred at the origin.

    Parameters
    ----------
    n : int
        Quads along each side of each face.
    size : float
        Edge length.

    Returns
    -------
    V : (6n^2 + 2, 3) float64 array
    F : (6n^2, 4) int64 array
        Outward normals; the 12 edges and 8 corners are welded.
    """
    ijk, F = _cube_lattice(n)
    V = (ijk / n - 0.5) * size
    return V.astype(np.float64), F


def latlong_sphere(n_rings=32, n_segments=64, radius=1.0):
    """A UV (latitude/longitude) sphere.

    Parameters
    ----------
    n_rings : int
        Latitude bands (>= 2); there are ``n_rings - 1`` vertex rings at polar
        angles ``theta_k = pi*k/n_rings``, ``k = 1..n_rings-1``.
    n_segments : int
        Vertices per ring (>= 3); the seam is welded.
    radius : float

    Returns
    -------
    V : ((n_rings-1)*n_segments + 2, 3) float64 array
        Vertex 0 is the north pole (+z), the last vertex the south pole,
        vertex ``1 + (k-1)*n_segments + i`` is on ring ``k`` at
        ``phi = 2*pi*i/n_segments``.
    F : list of lists of int
        ``(n_rings-2)*n_segments`` quads between rings and ``n_segments``
        triangles in a fan at each pole; outward normals.
    """
    n_rings, n_segments = int(n_rings), int(n_segments)
    if n_rings < 2 or n_segments < 3:
        raise ValueError("latlong_sphere needs n_rings >= 2 and n_segments >= 3")
    theta = np.pi * np.arange(1, n_rings) / n_rings
    phi = 2.0 * np.pi * np.arange(n_segments) / n_segments
    T, PH = np.meshgrid(theta, phi, indexing="ij")  # (n_rings-1, n_segments)
    ring = np.stack([np.sin(T) * np.cos(PH), np.sin(T) * np.sin(PH), np.cos(T)], axis=-1)
    V = np.concatenate([[[0.0, 0.0, 1.0]], ring.reshape(-1, 3), [[0.0, 0.0, -1.0]]]) * radius
    south = V.shape[0] - 1
    idx = 1 + np.arange((n_rings - 1) * n_segments, dtype=np.int64).reshape(n_rings - 1, n_segments)
    nxt = np.roll(idx, -1, axis=1)
    faces = []
    # north fan: pole -> ring 1 at phi_i -> ring 1 at phi_{i+1}
    faces.extend([[0, int(a), int(b)] for a, b in zip(idx[0], nxt[0])])
    # quads: (k, i) -> (k+1, i) -> (k+1, i+1) -> (k, i+1); e_theta x e_phi = e_r
    q = np.stack([idx[:-1], idx[1:], nxt[1:], nxt[:-1]], axis=-1).reshape(-1, 4)
    faces.extend(q.tolist())
    # south fan
    faces.extend([[int(a), south, int(b)] for a, b in zip(idx[-1], nxt[-1])])
    return V, _faces_out(faces)


def icosphere(level=3, radius=1.0):
    """A triangle sphere: a regular icosahedron subdivided ``level`` times.

    Each subdivision splits every triangle into four at the (welded) edge
    midpoints, which are pushed onto the sphere.

    Parameters
    ----------
    level : int
        Subdivision steps (>= 0).
    radius : float

    Returns
    -------
    V : (10*4^level + 2, 3) float64 array
    F : (20*4^level, 3) int64 array
        Outward normals.
    """
    t = (1.0 + np.sqrt(5.0)) / 2.0
    V = np.array([
        [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
        [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
        [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
    ], dtype=np.float64)
    F = np.array([
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
        [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
        [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ], dtype=np.int64)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(int(level)):
        edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        inv = inv.ravel()
        mid = V[uniq[:, 0]] + V[uniq[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(F)
        ab, bc, ca = (inv[:m] + len(V), inv[m:2 * m] + len(V), inv[2 * m:] + len(V))
        a, b, c = F.T
        F = np.concatenate([
            np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1),
            np.stack([c, ca, bc], 1), np.stack([ab, bc, ca], 1),
        ]).astype(np.int64)
        V = np.concatenate([V, mid])
    V = V / np.linalg.norm(V, axis=1, keepdims=True) * radius
    return V, F



# ---------------------------------------------------------------------------
# surfaces without closed-form geodesics (reference.Torus, Ellipsoid, Saddle)
# ---------------------------------------------------------------------------

def torus(n_around=192, n_tube=96, R=1.0, r=0.4, kind="quad"):
    """A torus about z: ring radius ``R``, tube radius ``r``.

    Vertex ``j*n_around + i`` is at ring angle ``u = 2*pi*i/n_around`` and tube
    angle ``v = 2*pi*j/n_tube`` (``v = 0`` the outer equator, ``pi`` the inner):
    ``((R + r cos v) cos u, (R + r cos v) sin u, r sin v)``.  Both seams are welded.

    Parameters
    ----------
    kind : {"quad", "tri"}
        ``"tri"`` splits each quad along a checkerboard of diagonals (even counts keep
        it consistent across the seams).

    Returns
    -------
    V : (n_around*n_tube, 3) float64 array
    F : (n_around*n_tube, 4) or (2*n_around*n_tube, 3) int64 array
        Outward normals (``e_u x e_v`` points out of the tube).
    """
    n_around, n_tube = int(n_around), int(n_tube)
    if n_around < 3 or n_tube < 3:
        raise ValueError("torus needs n_around >= 3 and n_tube >= 3")
    u = 2.0 * np.pi * np.arange(n_around) / n_around
    v = 2.0 * np.pi * np.arange(n_tube) / n_tube
    V_, U_ = np.meshgrid(v, u, indexing="ij")  # (n_tube, n_around)
    w = R + r * np.cos(V_)
    V = np.stack([(w * np.cos(U_)).ravel(), (w * np.sin(U_)).ravel(), (r * np.sin(V_)).ravel()], axis=1)
    idx = np.arange(n_around * n_tube, dtype=np.int64).reshape(n_tube, n_around)
    quads = _grid_quads(np.concatenate([idx, idx[:1]]), wrap_i=True)
    if kind == "quad":
        return V, quads
    if kind == "tri":
        jj, ii = np.divmod(np.arange(n_around * n_tube), n_around)
        return V, _split_quads(quads, (ii + jj) % 2 == 1)
    raise ValueError(f"torus: unknown kind {kind!r}; use 'quad' or 'tri'")


def latlong_ellipsoid(n_rings=96, n_segments=192, axes=(1.0, 0.7, 0.5)):
    """:func:`latlong_sphere` scaled by ``axes``: quads between the rings (planar:
    each has two edges on parallel rings), triangles at the poles."""
    V, F = latlong_sphere(n_rings, n_segments)
    return V * np.asarray(axes, float), F


def cube_ellipsoid(n=48, axes=(1.0, 0.7, 0.5)):
    """:func:`quad_sphere` scaled by ``axes``: every quad off the three planes of
    symmetry is non-planar."""
    V, F = quad_sphere(n)
    return V * np.asarray(axes, float), F


def saddle(n=64, size=1.2, k=0.3, kind="quad"):
    """The height field ``z = k (x² - y²)`` over the square grid of :func:`plane_grid`."""
    V, F = plane_grid(n, n, size, kind=kind)
    V[:, 2] = k * (V[:, 0] ** 2 - V[:, 1] ** 2)
    return V, F


# ---------------------------------------------------------------------------
# smooth surfaces: projection and normal
# ---------------------------------------------------------------------------

def project_to_plane(X):
    """Closest point on the plane z = 0.

    Parameters
    ----------
    X : (..., 3) array_like

    Returns
    -------
    (..., 3) float64 array
        ``X`` with its z coordinate set to 0.
    """
    Y = np.array(X, dtype=np.float64)
    Y[..., 2] = 0.0
    return Y


def plane_normal(X):
    """Unit normal of the plane z = 0 at ``X``.

    Parameters
    ----------
    X : (..., 3) array_like

    Returns
    -------
    (..., 3) float64 array
        ``(0, 0, 1)`` everywhere.
    """
    X = np.asarray(X, dtype=np.float64)
    N = np.zeros(X.shape)
    N[..., 2] = 1.0
    return N


def _radial(X):
    """Unit radial direction (x, y, 0)/rho about the z axis; errors on the axis."""
    X = np.asarray(X, dtype=np.float64)
    rho = np.hypot(X[..., 0], X[..., 1])
    if np.any(rho == 0):
        raise ValueError("project_to_cylinder: a point lies on the z axis (no radial direction)")
    N = np.zeros(X.shape)
    N[..., 0] = X[..., 0] / rho
    N[..., 1] = X[..., 1] / rho
    return N


def project_to_cylinder(X, radius=1.0):
    """Closest point on the cylinder of ``radius`` about z: radial, keeping z.

    Parameters
    ----------
    X : (..., 3) array_like
        No point may lie on the z axis.
    radius : float

    Returns
    -------
    (..., 3) float64 array
    """
    X = np.asarray(X, dtype=np.float64)
    Y = radius * _radial(X)
    Y[..., 2] = X[..., 2]
    return Y


def cylinder_normal(X):
    """Outward unit normal of a cylinder about z at (the radial projection of) ``X``.

    Parameters
    ----------
    X : (..., 3) array_like

    Returns
    -------
    (..., 3) float64 array
        ``(cos phi, sin phi, 0)``.
    """
    return _radial(X)


def sphere_normal(X):
    """Outward unit normal of a sphere about the origin at (the projection of) ``X``.

    Parameters
    ----------
    X : (..., 3) array_like
        No point may be the origin.

    Returns
    -------
    (..., 3) float64 array
        ``X / |X|``.
    """
    X = np.asarray(X, dtype=np.float64)
    nrm = np.linalg.norm(X, axis=-1, keepdims=True)
    if np.any(nrm == 0):
        raise ValueError("project_to_sphere: a point is the sphere's centre (no direction)")
    return X / nrm


def project_to_sphere(X, radius=1.0):
    """Closest point on the sphere of ``radius`` about the origin.

    Parameters
    ----------
    X : (..., 3) array_like
        No point may be the origin.
    radius : float

    Returns
    -------
    (..., 3) float64 array
        ``radius * X / |X|``.
    """
    return radius * sphere_normal(X)


# ---------------------------------------------------------------------------
# bad / odd inputs
# ---------------------------------------------------------------------------

def nonmanifold_edge():
    """Defect: edge (0, 1) is shared by three faces (0-1-2, 1-0-3 and 1-0-4).

    Returns
    -------
    V : (5, 3) float64 array
    F : (3, 3) int64 array
    """
    V = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]], dtype=np.float64)
    F = np.array([[0, 1, 2], [1, 0, 3], [1, 0, 4]], dtype=np.int64)
    return V, F


def nonmanifold_vertex():
    """Defect: a bowtie; two triangle fans touch only at vertex 0.

    Fan A (faces 0, 1) lies at x > 0, fan B (faces 2, 3) at x < 0; every edge
    has one or two faces, but the faces around vertex 0 form two fans.

    Returns
    -------
    V : (7, 3) float64 array
    F : (4, 3) int64 array
    """
    V = np.array([
        [0, 0, 0],
        [1, -1, 0], [1.5, 0, 0], [1, 1, 0],
        [-1, 1, 0], [-1.5, 0, 0], [-1, -1, 0],
    ], dtype=np.float64)
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 5], [0, 5, 6]], dtype=np.int64)
    return V, F


def inconsistent_orientation():
    """Defect: face 3 of a 2 x 2 quad grid is reversed (clockwise): [7, 8, 5, 4].

    It disagrees with its neighbours across the edges it shares with them:
    the directed edge 5->4 is also in face 1 and 4->7 is also in face 2.

    Returns
    -------
    V : (9, 3) float64 array
    F : (4, 4) int64 array
    """
    V, F = plane_grid(2, 2, size=2.0)
    F = F.copy()
    F[3] = F[3][::-1]
    return V, F


def repeated_vertex_face():
    """Defect: face 3 of a 2 x 2 quad grid lists vertex 4 twice: [4, 5, 8, 4].

    Returns
    -------
    V : (9, 3) float64 array
    F : (4, 4) int64 array
    """
    V, F = plane_grid(2, 2, size=2.0)
    F = F.copy()
    F[3] = [4, 5, 8, 4]
    return V, F


def out_of_range_face():
    """Defect: face 3 of a 2 x 2 quad grid refers to vertex 9, but there are only 9 (0..8).

    Face 3 is [4, 5, 9, 7] (vertex 8 is left unreferenced).

    Returns
    -------
    V : (9, 3) float64 array
    F : (4, 4) int64 array
    """
    V, F = plane_grid(2, 2, size=2.0)
    F = F.copy()
    F[3, 2] = 9
    return V, F


def nan_vertex():
    """Defect: vertex 4 (the centre of a 2 x 2 quad grid) has a NaN y coordinate.

    Returns
    -------
    V : (9, 3) float64 array
    F : (4, 4) int64 array
    """
    V, F = plane_grid(2, 2, size=2.0)
    V = V.copy()
    V[4, 1] = np.nan
    return V, F


def degenerate_face():
    """Defect: face 4, [0, 1, 4], has zero area (its three corners are collinear).

    The mesh is otherwise fine and manifold: a unit square (corners 0, 1, 2,
    3) whose bottom edge is split at its midpoint 4 into three triangles, a
    triangle 1-0-5 below it, and the zero-area triangle 0-1-4 closing the gap
    between the long edge 0-1 and the split edge 0-4-1.

    Returns
    -------
    V : (6, 3) float64 array
    F : (5, 3) int64 array
    """
    V = np.array([
        [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],  # square
        [0.5, 0, 0],                                   # midpoint of 0-1
        [0.5, -1, 0],                                  # apex below
    ], dtype=np.float64)
    F = np.array([[0, 4, 3], [4, 2, 3], [4, 1, 2], [1, 0, 5], [0, 1, 4]], dtype=np.int64)
    return V, F


def unreferenced_vertices():
    """Odd but legal: a 4 x 4 quad grid plus 3 extra vertices (25, 26, 27) no face uses.

    Returns
    -------
    V : (28, 3) float64 array
    F : (16, 4) int64 array
    """
    V, F = plane_grid(4, 4, size=1.0)
    extra = np.array([[2.0, 0.0, 0.0], [2.0, 1.0, 0.5], [-3.0, 0.0, 1.0]])
    return np.concatenate([V, extra]), F


def two_components():
    """Odd but legal: two disjoint 4 x 4 quad grids, the second shifted by +2 in x.

    Returns
    -------
    V : (50, 3) float64 array
        Vertices 0..24 belong to the first grid, 25..49 to the second.
    F : (32, 4) int64 array
    """
    V, F = plane_grid(4, 4, size=1.0)
    V2 = V + np.array([2.0, 0.0, 0.0])
    return np.concatenate([V, V2]), np.concatenate([F, F + len(V)])


def with_hole():
    """Odd but legal: a 6 x 6 quad grid with its central 2 x 2 block of faces removed.

    The hole's centre vertex is dropped too (the vertices are re-indexed), so
    there are no unreferenced vertices; the mesh has two boundary loops, the
    outer one (24 edges) and the hole's (8 edges), and Euler characteristic 0.

    Returns
    -------
    V : (48, 3) float64 array
    F : (32, 4) int64 array
    """
    nx = ny = 6
    V, F = plane_grid(nx, ny, size=1.0)
    jj, ii = np.divmod(np.arange(nx * ny), nx)
    keep = ~((ii >= 2) & (ii <= 3) & (jj >= 2) & (jj <= 3))
    F = F[keep]
    used = np.unique(F)
    remap = -np.ones(len(V), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return V[used], remap[F]
