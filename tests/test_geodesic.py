"""The region basis carried along geodesics (``transport="geodesic"``, the default):
the numerical reference it is measured against, validated first; then, on surfaces
whose geodesics are not normal sections (a torus, an ellipsoid, a saddle), second-order
convergence and the comparison with the geodesic peer (potpourri3d's vector heat and
exact tracing)."""

import numpy as np
import pytest

import accuracy as A
import meshes as Z
import reference as R

# ---------------------------------------------------------------------------
# the numerical reference
# ---------------------------------------------------------------------------


def _sphere_points(n=400, seed=0):
    rng = np.random.default_rng(seed)
    P0 = np.array([1.0, 0.6, 0.3]) / np.linalg.norm([1.0, 0.6, 0.3])
    P = rng.normal(size=(4 * n, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    P = P[P @ P0 > 0.5][:n]
    return P0, P


def test_numerical_reference_matches_the_sphere_closed_form():
    S = R.ImplicitSphere(1.0)
    P0, P = _sphere_points()
    f = R.cubic(np.linalg.norm(P - P0, axis=1) / 1.0)
    d = np.array([0.03, -0.05, 0.02])
    dt = d - (d @ P0) * P0
    assert np.abs(S.transport(P0, P, d) - R.sphere_transport(d, P0, P)).max() < 1e-10 * np.linalg.norm(dt)
    assert np.abs(S.reference(P, f, d, P0) - R.sphere_reference(P, f, d, P0, 1.0)).max() < 1e-10
    # The log map is the inverse of the exponential map, and its length the great circle's.
    V = S.log(P0, P)
    assert np.allclose(np.linalg.norm(V, axis=1), np.arccos(np.clip(P @ P0, -1, 1)), rtol=0, atol=1e-11)


def test_numerical_reference_matches_the_cylinder_closed_form():
    C = R.ImplicitCylinder(1.0)
    rng = np.random.default_rng(1)
    phi, z = rng.uniform(-0.8, 0.8, 300), rng.uniform(-0.6, 0.6, 300)
    P = np.stack([np.cos(phi), np.sin(phi), z], axis=1)
    P0 = np.array([1.0, 0.0, 0.02])
    f = R.cubic(np.linalg.norm(P - P0, axis=1) / 1.2)
    for d in ([0.0, 0.04, 0.03], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]):
        assert np.abs(C.reference(P, f, d, P0) - R.cylinder_reference(P, f, d, P0, 1.0)).max() < 1e-10


def test_torus_geodesics_keep_clairauts_constant_and_stay_on_the_surface():
    """On a surface of revolution ``ρ cos ψ`` (ψ the angle to the parallel) is constant
    along every geodesic: an invariant the integration is not told about."""
    T = R.Torus(1.0, 0.4)
    rng = np.random.default_rng(2)
    X = T.project(np.stack([T.point(u, v) for u, v in rng.uniform(0, 2 * np.pi, (50, 2))]))
    a = rng.normal(size=(50, 3))
    n = T.normal(X)
    V = a - np.einsum("ij,ij->i", a, n)[:, None] * n
    V *= (rng.uniform(0.2, 1.5, 50) / np.linalg.norm(V, axis=1))[:, None]
    W0 = np.cross(n, V)
    Y, U, W = T.walk(X, V, W0[:, None])

    def clairaut(X, V):
        e_par = np.stack([-X[:, 1], X[:, 0], np.zeros(len(X))], axis=1)  # ρ e_φ
        return np.einsum("ij,ij->i", e_par, V) / np.linalg.norm(V, axis=1)

    assert np.abs(clairaut(Y, U) - clairaut(X, V)).max() < 1e-11
    assert np.abs(T.F(Y)).max() < 1e-11
    # Parallel transport keeps lengths and the angle to the geodesic's own tangent.
    W = W[:, 0]
    assert np.allclose(np.linalg.norm(W, axis=1), np.linalg.norm(W0, axis=1), rtol=1e-11, atol=0)
    assert np.abs(np.einsum("ij,ij->i", W, U)).max() < 1e-11
    assert np.abs(np.einsum("ij,ij->i", W, T.normal(Y))).max() < 1e-11


@pytest.mark.parametrize("surface", [R.Torus(1.0, 0.4), R.Ellipsoid(1.0, 0.7, 0.5), R.Saddle(0.3)],
                         ids=["torus", "ellipsoid", "saddle"])
def test_the_log_map_inverts_the_exponential_map(surface):
    X0 = surface.project(np.array([[0.8, 0.45, 0.25]]))[0] if not isinstance(surface, R.Saddle) \
        else np.array([0.05, 0.03, 0.3 * (0.05 ** 2 - 0.03 ** 2)])
    e1, e2 = surface.tangent_frame(X0)
    rng = np.random.default_rng(3)
    c = rng.uniform(-0.25, 0.25, (60, 2))
    V = c @ np.stack([e1, e2])
    Q = surface.exp(np.broadcast_to(X0, V.shape), V)
    assert np.abs(surface.F(Q)).max() < 1e-11
    assert np.abs(surface.log(X0, Q) - V).max() < 1e-10


def test_closest_point_projection():
    E = R.Ellipsoid(1.0, 0.7, 0.5)
    rng = np.random.default_rng(4)
    u = rng.normal(size=(40, 3))
    Y = E.axes * u / np.linalg.norm(u, axis=1, keepdims=True)
    X = Y + rng.uniform(-0.01, 0.01, (40, 1)) * E.normal(Y)
    assert np.abs(E.project(X) - Y).max() < 1e-12


# ---------------------------------------------------------------------------
# the slide on surfaces whose geodesics are not normal sections
# ---------------------------------------------------------------------------

FLOOR = 1e-4  # figures below 0.01 % of |d_p| count as met


def _marked(cases):
    return [pytest.param(*c, id=c[0], marks=[pytest.mark.heavy] if c[1] == "torus" else []) for c in cases]


@pytest.mark.parametrize("label, name, kw, coarse, fine", _marked(A.GEODESIC_CASES))
def test_the_default_converges_at_second_order_and_matches_the_peer(label, name, kw, coarse, fine):
    pytest.importorskip("potpourri3d")
    ours = {n: A.measure(name, n=n, **kw) for n in (coarse, fine)}
    peer = {n: A.measure_peer(name, n=n, **kw) for n in (coarse, fine)}
    for n in (coarse, fine):
        assert ours[n]["status"][1:] == [0, 0], ours[n]
        for stat in ("mean", "max"):
            assert ours[n][stat] <= max(peer[n][stat], FLOOR), (n, stat, ours[n], peer[n])
    a, b = ours[coarse], ours[fine]
    assert b["mean"] < FLOOR or a["mean"] >= 2.5 * b["mean"], (a, b)
    assert b["max"] < FLOOR or a["max"] >= 2.0 * b["max"], (a, b)


@pytest.mark.parametrize("name, kw, n", [pytest.param("torus", {"at": "inner"}, 384, marks=pytest.mark.heavy),
                                         ("cube_ellipsoid", {}, 48)])
def test_normal_sections_are_not_geodesics(name, kw, n):
    """The fan of normal sections carries the basis along the wrong curves: at the fine
    mesh its error is several times the geodesic fan's and does not fall fourfold with
    the edge; its angle to parallel transport is several times the geodesic fan's."""
    fan = {m: A.measure(name, n=m, transport="fan", **kw) for m in (n // 2, n)}
    geo = A.measure(name, n=n, **kw)
    assert fan[n]["max"] > 4 * geo["max"] and fan[n]["mean"] > 2 * geo["mean"]
    assert fan[n // 2]["max"] < 2.0 * fan[n]["max"]  # not consistent: no second order
    a_fan = A.transport_angle(name, n=n, transport="fan", **kw)
    a_geo = A.transport_angle(name, n=n, **kw)
    assert a_fan["max"] > 5 * a_geo["max"] and a_fan["mean"] > 2 * a_geo["mean"]


def test_on_spheres_and_cylinders_the_geodesic_fan_is_the_normal_curves_transport():
    """Where normal sections are geodesics the two fans carry the same frames (to the
    walk's rounding of where the curves cross the edges)."""
    import meshslide as ms

    for name, kw in [("quad_sphere", {"r": 0.7}), ("cylinder", {"angle": 45.0}),
                     ("latlong_sphere", {"r": 0.7, "at": (0.05, 0.03, 1.0)})]:
        V, F, h, d, r, ref, proj = A.case(name, **kw)
        mesh = ms.Mesh(V, F)
        geo = ms.DeformationSpace(mesh, h, r)
        fan = ms.DeformationSpace(mesh, h, r, transport="fan")
        assert geo.transport == "geodesic"
        s = np.linalg.norm(np.cross(geo.frames[:, 0], fan.frames[:, 0]), axis=1)
        assert np.degrees(np.arcsin(np.minimum(s, 1.0))).max() < 0.02, name


def test_torus_mesh_is_closed_and_outward():
    import meshslide as ms

    for kind in ("quad", "tri"):
        V, F = Z.torus(24, 12, kind=kind)
        m = ms.Mesh(V, F)
        assert m.boundary_loops() == []
        n = m.vertex_normals
        assert np.all(np.einsum("ij,ij->i", n, R.Torus().normal(V)) > 0.95)
