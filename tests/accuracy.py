"""Accuracy against the continuous reference of docs/contract.md.

On the plane, the cylinder and the sphere the reference is the closed form; on the
torus, the ellipsoid and the saddle (``NUMERIC``) it is integrated numerically
(``reference.ImplicitSurface``), once a case, and kept for the process.

``CASES`` are the surfaces and regions of the engine's accuracy table, ``GEODESIC_CASES``
those of the surfaces whose geodesics are not normal sections; ``measure`` slides one
case and returns the tangential error statistics, ``measure_peer`` does the same for
the geodesic peer (potpourri3d).  Used by ``tests/test_accuracy.py``,
``tests/test_geodesic.py`` and ``benchmarks/accuracy.py`` (which writes the tables in
``docs/algorithm.md``).
"""

from __future__ import annotations

import hashlib

import numpy as np

import meshes as Z
import reference as R

#: The surfaces with a numerical reference: name -> what the case's options mean.
NUMERIC = ("torus", "latlong_ellipsoid", "cube_ellipsoid", "saddle")
#: Tube angles of the torus handles: K > 0 outside, K < 0 inside, K = 0 on top.
TORUS_AT = {"outer": 0.0, "inner": np.pi, "top": 0.5 * np.pi}
_REFERENCE_CACHE: dict = {}


def _nearest(V, direction):
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    return int(np.argmax(V @ u / np.linalg.norm(V, axis=1)))


def _direction_on_sphere(P0, angle):
    n = P0 / np.linalg.norm(P0)
    e = np.cross([0.0, 0.0, 1.0], n)
    if np.linalg.norm(e) < 1e-6:
        e = np.array([1.0, 0.0, 0.0])
    e /= np.linalg.norm(e)
    f = np.cross(n, e)
    return np.cos(angle) * e + np.sin(angle) * f


def case(name, **kw):
    """(mesh vertices, faces, handle, displacement, radius, reference(P, f), projection)."""
    if name == "plane":
        n = kw.get("n", 40)
        V, F = Z.plane_grid(n, n, 1.0)
        h = int(np.argmin(np.linalg.norm(V - [0.013, -0.008, 0], axis=1)))
        edge = 1.0 / n
        d = 1.5 * edge * np.array([np.cos(0.6), np.sin(0.6), 0.0])
        return V, F, h, d, kw.get("r", 0.3), (lambda P, f: R.plane_reference(P, f, d)), Z.project_to_plane
    if name == "cylinder":
        na = kw.get("n", 64)
        V, F = Z.cylinder(na, int(round(na * 40 / 64)))
        h = int(np.argmin(np.linalg.norm(V - [1.0, 0.0, 0.02], axis=1)))
        P0 = V[h]
        e_phi, e_z = R.cylinder_frame(P0)
        ang = np.deg2rad(kw.get("angle", 45.0))  # to the axis
        edge = 2 * np.pi / na
        d = 1.5 * edge * (np.cos(ang) * e_z + np.sin(ang) * e_phi)
        return V, F, h, d, kw.get("r", 0.7), (lambda P, f: R.cylinder_reference(P, f, d, P0, 1.0)), Z.project_to_cylinder
    if name in ("quad_sphere", "latlong_sphere"):
        if name == "quad_sphere":
            n = kw.get("n", 24)
            V, F = Z.quad_sphere(n)
            edge = np.pi / 2 / n
        else:
            n = kw.get("n", 32)
            V, F = Z.latlong_sphere(n, 2 * n)
            edge = np.pi / n
        h = _nearest(V, kw.get("at", (1.0, 0.6, 0.3)))
        P0 = V[h]
        d = 1.5 * edge * _direction_on_sphere(P0, kw.get("angle", 0.4))
        return V, F, h, d, kw.get("r", 0.7), (lambda P, f: R.sphere_reference(P, f, d, P0, 1.0)), Z.project_to_sphere
    if name in NUMERIC:
        V, F, h, d, r, surface = _numeric_case(name, **kw)
        key = (name, tuple(sorted(kw.items())))

        def ref(P, f):
            return _numeric_reference(key, surface, V[h], d, P, f)[0]

        return V, F, h, d, r, ref, surface.project
    raise KeyError(name)


def _numeric_case(name, **kw):
    """(V, F, handle, d, radius, surface) of a case on a surface without a closed form.

    Options: ``n`` (the resolution: quads round the torus's ring, segments of the
    lat-long ellipsoid, quads a side of the cube ellipsoid or of the saddle's grid),
    ``kind`` ("quad" or "tri", torus and saddle), ``at`` (the torus's handle: "outer",
    "inner" or "top"), ``r`` (the region's radius), ``angle`` (of ``d`` at the handle).
    """
    kind = kw.get("kind", "quad")
    if name == "torus":
        n = kw.get("n", 192)
        surface = R.Torus(1.0, 0.4)
        V, F = Z.torus(n, n // 2, 1.0, 0.4, kind=kind)
        X0 = surface.point(0.3, TORUS_AT[kw.get("at", "inner")])
        edge = 2 * np.pi * 0.4 / (n // 2)
        r = kw.get("r", 0.3)
    elif name in ("latlong_ellipsoid", "cube_ellipsoid"):
        surface = R.Ellipsoid(1.0, 0.7, 0.5)
        if name == "latlong_ellipsoid":
            n = kw.get("n", 192)
            V, F = Z.latlong_ellipsoid(n // 2, n)
            edge = 2 * np.pi * 0.7 / n
        else:
            n = kw.get("n", 48)
            V, F = Z.cube_ellipsoid(n)
            edge = 0.5 * np.pi * 0.7 / n
        X0 = surface.project(np.array([0.8, 0.45, 0.25]))[0]
        r = kw.get("r", 0.35)
    else:
        n = kw.get("n", 64)
        surface = R.Saddle(0.3)
        V, F = Z.saddle(n, 1.2, 0.3, kind=kind)
        X0 = np.array([0.05, 0.03, 0.3 * (0.05 ** 2 - 0.03 ** 2)])
        edge = 1.2 / n
        r = kw.get("r", 0.35)
    h = int(np.argmin(np.linalg.norm(V - X0, axis=1)))
    e1, e2 = surface.tangent_frame(surface.project(V[h])[0])
    ang = kw.get("angle", 0.4)
    d = 1.5 * edge * (np.cos(ang) * e1 + np.sin(ang) * e2)
    return V, F, h, d, r, surface


def _numeric_transport(key, surface, P0, d, P):
    """``surface.transport`` of ``d`` to the points ``P``, kept per case and point set
    (the shooting is the reference's costly part)."""
    P = np.ascontiguousarray(P, float)
    k = (key, "T", hashlib.sha1(P.tobytes()).hexdigest())
    if k not in _REFERENCE_CACHE:
        _REFERENCE_CACHE[k] = surface.transport(P0, P, d)
    return _REFERENCE_CACHE[k]


def _numeric_reference(key, surface, P0, d, P, f):
    """``surface.reference`` of the points ``P`` with falloff ``f``, kept per case and
    point set: (targets, carried ``d``)."""
    P = np.ascontiguousarray(P, float)
    f = np.ascontiguousarray(np.broadcast_to(np.asarray(f, float), (len(P),)))
    Td = _numeric_transport(key, surface, P0, d, P)
    k = (key, "X", hashlib.sha1(P.tobytes() + f.tobytes()).hexdigest())
    if k not in _REFERENCE_CACHE:
        _REFERENCE_CACHE[k] = surface.reference(P, f, d, P0, carried=Td)
    return _REFERENCE_CACHE[k], Td


def exact_frames(name, V, h, a1, ids, normals, **kw):
    """The handle's ``a1`` parallel-transported (closed form, or the numerical reference
    with the case's options ``kw``) to the vertices ``ids``, projected into their mesh
    tangent planes: (n, 2, 3)."""
    P = V[ids]
    if name in NUMERIC:
        _, _, _, d, r, surface = _numeric_case(name, **kw)
        # Transport is a rotation between the tangent planes that keeps the normals:
        # a1's part along d and along n0 x d are carried onto T(d) and n x T(d).
        P0 = surface.project(V[h])[0]
        n0 = surface.normal(P0)[0]
        u = d - (d @ n0) * n0
        Tu = _numeric_transport((name, tuple(sorted(kw.items()))), surface, V[h], d, P) / np.linalg.norm(u)
        u /= np.linalg.norm(u)
        nP = surface.normal(surface.project(P))
        t1 = (a1 @ u) * Tu + (a1 @ np.cross(n0, u)) * np.cross(nP, Tu)
    elif name == "plane":
        t1 = np.broadcast_to(a1, P.shape).copy()
    elif name == "cylinder":
        e_phi0, e_z0 = R.cylinder_frame(V[h])
        al, be = a1 @ e_phi0, a1 @ e_z0
        phi = np.arctan2(P[:, 1], P[:, 0])
        e_phi = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=1)
        t1 = al * e_phi + be * np.array([0.0, 0.0, 1.0])
    else:
        t1 = R.sphere_transport(a1, V[h], P)
    n = normals[ids]
    t1 = t1 - np.einsum("ij,ij->i", t1, n)[:, None] * n
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return np.stack([t1, np.cross(n, t1)], axis=1)


def transport_angle(name, *, transport=None, **kw):
    """Angle (degrees) between the carried region basis and exact parallel transport:
    mean and max over the vertices with falloff > 0.1."""
    import meshslide as ms

    V, F, h, d, r, ref, proj = case(name, **kw)
    mesh = ms.Mesh(V, F)
    space = ms.DeformationSpace(mesh, h, r, **({} if transport is None else {"transport": transport}))
    ex = exact_frames(name, V, h, space.region_basis[0], space.active, mesh.vertex_normals, **kw)
    c = np.clip(np.einsum("ij,ij->i", ex[:, 0], space.frames[:, 0]), -1, 1)
    s = np.einsum("ij,ij->i", np.cross(ex[:, 0], space.frames[:, 0]), mesh.vertex_normals[space.active])
    ang = np.degrees(np.abs(np.arctan2(s, c)))[space.falloff > 0.1]
    return {"mean": float(ang.mean()), "max": float(ang.max())}


def measure(name, *, chart="geodesic", transport=None, exact_transport=False, **kw):
    """Tangential error statistics of one case (see ``CASES``).

    With ``exact_transport`` the carried basis is replaced by the closed-form parallel
    transport, so what remains is the chart's and the locate step's part alone.
    """
    import meshslide as ms

    V, F, h, d, r, ref, proj = case(name, **kw)
    mesh = ms.Mesh(V, F)
    space = ms.DeformationSpace(mesh, h, r, chart=chart, **({} if transport is None else {"transport": transport}))
    if exact_transport:
        exact = exact_frames(name, V, h, space.region_basis[0], space.active, mesh.vertex_normals, **kw)
        space._frames2d = np.einsum("akx,abx->akb", exact, space.basis)[None]
    res = space.displace(d)
    f = res.falloff
    keep = f > 0.1
    n0 = mesh.vertex_normals[h]
    dt = d - (d @ n0) * n0
    dp = f * np.linalg.norm(dt)
    target = ref(V[res.active], f)
    err = R.tangential_error(res.positions[res.active], target, dp, proj)
    out = R.error_stats(err[keep])
    out["status"] = np.bincount(res.status, minlength=3).tolist()
    out["n_active"] = int(res.active.size)
    return out


# The engine's accuracy table: (label, case name, options, mean, max).
CASES = [
    ("plane, 40 x 40 quads", "plane", {}, 1e-12, 1e-12),
    ("cylinder 64 x 40, 30 deg to the axis", "cylinder", {"angle": 30.0}, 5e-4, 1e-3),
    ("cylinder 64 x 40, 45 deg to the axis", "cylinder", {"angle": 45.0}, 5e-4, 1e-3),
    ("cylinder 64 x 40, 60 deg to the axis", "cylinder", {"angle": 60.0}, 5e-4, 1e-3),
    ("quad sphere 24, region 0.3R", "quad_sphere", {"r": 0.3}, 5e-4, 1e-3),
    ("quad sphere 24, region 0.5R", "quad_sphere", {"r": 0.5}, 5e-4, 1e-3),
    ("quad sphere 24, region 0.7R", "quad_sphere", {"r": 0.7}, 5e-4, 1e-3),
    ("lat-long sphere 32 x 64, region 0.7R", "latlong_sphere", {"r": 0.7}, 1e-3, 2e-3),
    ("lat-long sphere 32 x 64, region 0.7R at the pole", "latlong_sphere", {"r": 0.7, "at": (0.05, 0.03, 1.0)}, 1e-3, 2e-3),
    ("quad sphere 24, region 1.2R", "quad_sphere", {"r": 1.2}, 5e-4, 1e-3),
]


def measure_peer(name, **kw):
    """:func:`measure` for the geodesic peer (``benchmarks/bench_peers.Geodesic``:
    potpourri3d's vector-heat transport, then an exact trace over the fan-triangulated
    mesh) on the same case, region and falloff."""
    import pathlib
    import sys

    import meshslide as ms

    bench = pathlib.Path(__file__).resolve().parent.parent / "benchmarks"
    if str(bench) not in sys.path:
        sys.path.append(str(bench))
    from bench_meshes import fan_triangles
    from bench_peers import Geodesic

    V, F, h, d, r, ref, proj = case(name, **kw)
    mesh = ms.Mesh(V, F)
    reg = R.region(V, h, r)
    peer = Geodesic(fan_triangles(mesh.face_offsets, mesh.face_vertices))
    peer.prepare(V)
    peer.mouse_down(h, reg.ids, reg.f, d)
    out = peer.drag(d)
    n0 = mesh.vertex_normals[h]
    dp = reg.f * np.linalg.norm(d - (d @ n0) * n0)
    err = R.tangential_error(out, ref(V[reg.ids], reg.f), dp, proj)
    stats = R.error_stats(err[reg.mask])
    stats["n_active"] = int(reg.ids.size)
    return stats


# Surfaces whose geodesics from the handle are not its normal sections, each at a coarse
# and a fine mesh (the edge halved): (label, case name, options, coarse n, fine n).  The
# torus's fine mesh, 384 x 192, has 73.7k vertices (tests/test_geodesic.py marks those
# cases heavy).
GEODESIC_CASES = [
    ("torus, inner equator (K < 0), quads", "torus", {"at": "inner"}, 192, 384),
    ("torus, inner equator (K < 0), triangles", "torus", {"at": "inner", "kind": "tri"}, 192, 384),
    ("torus, outer equator (K > 0), quads", "torus", {"at": "outer"}, 192, 384),
    ("torus, outer equator (K > 0), triangles", "torus", {"at": "outer", "kind": "tri"}, 192, 384),
    ("torus, top circle (K = 0), quads", "torus", {"at": "top"}, 192, 384),
    ("ellipsoid (1, 0.7, 0.5), lat-long", "latlong_ellipsoid", {}, 96, 192),
    ("ellipsoid (1, 0.7, 0.5), cube sphere (non-planar quads)", "cube_ellipsoid", {}, 24, 48),
    ("saddle z = 0.3 (x² - y²), quads", "saddle", {}, 48, 96),
    ("saddle z = 0.3 (x² - y²), triangles", "saddle", {"kind": "tri"}, 48, 96),
]
