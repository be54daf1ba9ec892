"""Checks of the mesh zoo (tests/meshes.py) and the continuous reference (tests/reference.py)."""

import pathlib
import sys
from collections import Counter, defaultdict

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import meshes as mz  # noqa: E402
import reference as ref  # noqa: E402


# ---------------------------------------------------------------------------
# topology helpers (independent of meshslide)
# ---------------------------------------------------------------------------

def face_list(F):
    return [list(map(int, f)) for f in F]


def directed_edges(F):
    return [(f[i], f[(i + 1) % len(f)]) for f in face_list(F) for i in range(len(f))]


def undirected_edges(F):
    return Counter(tuple(sorted(e)) for e in directed_edges(F))


def euler(V, F):
    used = {v for f in face_list(F) for v in f}
    return len(used) - len(undirected_edges(F)) + len(F)


def newell_normal(V, f):
    P = V[f]
    Q = np.roll(P, -1, axis=0)
    return np.sum(np.cross(P, Q), axis=0) / 2.0  # area vector


def boundary_loops(F):
    de = Counter(directed_edges(F))
    bnd = [e for e in de if (e[1], e[0]) not in de]
    nxt = {a: b for a, b in bnd}
    seen, loops = set(), 0
    for a in nxt:
        if a in seen:
            continue
        loops += 1
        while a not in seen:
            seen.add(a)
            a = nxt[a]
    return loops


def n_fans(F, v):
    """Number of edge-connected fans of faces around vertex v."""
    faces = [f for f in face_list(F) if v in f]
    parent = list(range(len(faces)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    by_edge = defaultdict(list)
    for k, f in enumerate(faces):
        i = f.index(v)
        for w in (f[i - 1], f[(i + 1) % len(f)]):
            by_edge[w].append(k)
    for ks in by_edge.values():
        for k in ks[1:]:
            parent[find(k)] = find(ks[0])
    return len({find(k) for k in range(len(faces))})


def n_components(V, F):
    parent = list(range(len(V)))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in directed_edges(F):
        parent[find(a)] = find(b)
    used = {v for f in face_list(F) for v in f}
    return len({find(v) for v in used})


def assert_good_mesh(V, F, closed):
    V = np.asarray(V)
    assert V.dtype == np.float64 and V.ndim == 2 and V.shape[1] == 3
    assert np.all(np.isfinite(V))
    if isinstance(F, np.ndarray):
        assert F.dtype == np.int64 and F.ndim == 2
    fl = face_list(F)
    assert all(len(f) >= 3 and len(set(f)) == len(f) for f in fl)
    assert min(min(f) for f in fl) >= 0 and max(max(f) for f in fl) < len(V)
    # no unreferenced vertex, no duplicated position (welded seams)
    assert {v for f in fl for v in f} == set(range(len(V)))
    assert len(np.unique(np.round(V, 9), axis=0)) == len(V)
    # each directed edge at most once -> consistent orientation; <= 2 faces per edge
    de = Counter(directed_edges(F))
    assert max(de.values()) == 1
    assert max(undirected_edges(F).values()) <= 2
    if closed:
        assert all((b, a) in de for a, b in de)
    # one fan per vertex (check a sample for speed)
    for v in np.linspace(0, len(V) - 1, 25).astype(int):
        assert n_fans(F, int(v)) == 1
    # no degenerate faces
    areas = [np.linalg.norm(newell_normal(V, f)) for f in fl]
    assert min(areas) > 0


# ---------------------------------------------------------------------------
# generator tests
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("kind,nf,k", [("quad", 1600, {4}), ("tri", 3200, {3}), ("mixed", 2400, {3, 4})])
def test_plane_grid(kind, nf, k):
    V, F = mz.plane_grid(kind=kind)
    assert V.shape == (41 * 41, 3) and len(F) == nf
    assert {len(f) for f in F} == k
    assert_good_mesh(V, F, closed=False)
    assert euler(V, F) == 1
    assert np.allclose(V[:, 2], 0) and np.allclose(V.min(0)[:2], -0.5) and np.allclose(V.max(0)[:2], 0.5)
    for f in face_list(F):
        nrm = newell_normal(V, f)
        assert nrm[2] > 0 and abs(nrm[0]) + abs(nrm[1]) < 1e-15
    assert boundary_loops(F) == 1


def test_plane_tri_alternates():
    V, F = mz.plane_grid(2, 1, kind="tri")
    diag = [tuple(sorted(e)) for e in undirected_edges(F) if undirected_edges(F)[e] == 2]
    assert sorted(diag) == [(0, 4), (1, 4), (2, 4)]  # diagonals 0-4 and 2-4 alternate


def test_ngon_plane():
    V, F = mz.ngon_plane()
    assert_good_mesh(V, F, closed=False)
    sizes = Counter(len(f) for f in F)
    assert set(sizes) >= {5, 6} and sizes[6] > sizes[5]
    assert euler(V, F) == 1 and boundary_loops(F) == 1
    assert np.all(V[:, 2] == 0)
    for f in face_list(F):
        P = V[f][:, :2]
        e = np.roll(P, -1, 0) - P
        cross = e[:, 0] * np.roll(e, -1, 0)[:, 1] - e[:, 1] * np.roll(e, -1, 0)[:, 0]
        assert np.all(cross > 1e-12)  # strictly convex, counter-clockwise
    assert np.isclose(V[:, 0].max() - V[:, 0].min(), 1.0)
    assert np.allclose(V.mean(0)[:2], 0, atol=1e-12)


@pytest.mark.parametrize("kind", ["quad", "tri"])
def test_cylinder(kind):
    V, F = mz.cylinder(kind=kind)
    assert V.shape == (41 * 64, 3) and len(F) == 64 * 40 * (1 if kind == "quad" else 2)
    assert_good_mesh(V, F, closed=False)
    assert euler(V, F) == 0 and boundary_loops(F) == 2
    assert np.allclose(np.hypot(V[:, 0], V[:, 1]), 1.0, rtol=0, atol=1e-15)
    h = 40 * 2 * np.pi / 64
    assert np.isclose(V[:, 2].min(), -h / 2) and np.isclose(V[:, 2].max(), h / 2)
    for f in face_list(F):
        c = V[f].mean(0)
        assert newell_normal(V, f) @ np.array([c[0], c[1], 0]) > 0


@pytest.mark.parametrize("angle", [0.0, 0.5, np.pi / 2, 2.0])
def test_bent_cylinder(angle):
    V0, F0 = mz.bent_cylinder(0.0)
    V, F = mz.bent_cylinder(angle)
    assert np.array_equal(F, F0) and V.shape == V0.shape
    assert_good_mesh(V, F, closed=False)
    assert euler(V, F) == 0
    # lengths along the centre-line direction at the tube axis are kept: edges of each ring keep length
    ring = np.arange(32)
    for k in (0, 20, 40):
        r0 = V0[ring + 32 * k]
        r1 = V[ring + 32 * k]
        d0 = np.linalg.norm(r0 - np.roll(r0, -1, 0), axis=1)
        d1 = np.linalg.norm(r1 - np.roll(r1, -1, 0), axis=1)
        assert np.allclose(d0, d1)
    # outward: face normal points away from its ring's centre
    for q, f in enumerate(face_list(F)):
        k = q // 32
        centre = 0.5 * (V[32 * k:32 * k + 32].mean(0) + V[32 * k + 32:32 * k + 64].mean(0))
        assert newell_normal(V, f) @ (V[f].mean(0) - centre) > 0


def test_quad_sphere():
    V, F = mz.quad_sphere(24)
    assert V.shape == (3458, 3) and F.shape == (3456, 4)
    assert_good_mesh(V, F, closed=True)
    assert euler(V, F) == 2
    assert np.max(np.abs(np.linalg.norm(V, axis=1) - 1.0)) <= 1e-15
    V2, _ = mz.quad_sphere(24, radius=2.5)
    assert np.max(np.abs(np.linalg.norm(V2, axis=1) - 2.5)) <= 2.5e-15
    for f in face_list(F):
        assert newell_normal(V, f) @ V[f].mean(0) > 0
    # equal-angle mapping: edge lengths vary much less than with the plain projection
    e = np.array(directed_edges(F))
    L = np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1)
    assert L.max() / L.min() < 1.5


def test_latlong_sphere():
    V, F = mz.latlong_sphere(32, 64)
    assert V.shape == (31 * 64 + 2, 3) and len(F) == 30 * 64 + 2 * 64
    assert Counter(len(f) for f in F) == {4: 30 * 64, 3: 128}
    assert_good_mesh(V, F, closed=True)
    assert euler(V, F) == 2
    assert np.allclose(np.linalg.norm(V, axis=1), 1.0, rtol=0, atol=1e-15)
    assert np.array_equal(V[0], [0, 0, 1]) and np.array_equal(V[-1], [0, 0, -1])
    for f in face_list(F):
        assert newell_normal(V, f) @ V[f].mean(0) > 0


def test_icosphere():
    for level in range(4):
        V, F = mz.icosphere(level)
        assert V.shape == (10 * 4 ** level + 2, 3) and F.shape == (20 * 4 ** level, 3)
        assert_good_mesh(V, F, closed=True)
        assert euler(V, F) == 2
        assert np.allclose(np.linalg.norm(V, axis=1), 1.0, rtol=0, atol=1e-15)
        assert all(newell_normal(V, f) @ V[f].mean(0) > 0 for f in face_list(F))


def test_cube():
    V, F = mz.cube(8, 2.0)
    assert V.shape == (386, 3) and F.shape == (384, 4)
    assert_good_mesh(V, F, closed=True)
    assert euler(V, F) == 2
    assert np.allclose(np.abs(V).max(1), 1.0)
    for f in face_list(F):
        n = newell_normal(V, f)
        c = V[f].mean(0)
        a = np.argmax(np.abs(c))
        assert n[a] * c[a] > 0 and np.isclose(np.abs(n).sum(), abs(n[a]))  # flat, axis-aligned, outward


def test_projections():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(50, 3))
    assert np.allclose(mz.project_to_plane(X)[:, :2], X[:, :2]) and np.all(mz.project_to_plane(X)[:, 2] == 0)
    assert np.all(mz.plane_normal(X) == [0, 0, 1])
    C = mz.project_to_cylinder(X, 2.0)
    assert np.allclose(np.hypot(C[:, 0], C[:, 1]), 2.0) and np.array_equal(C[:, 2], X[:, 2])
    assert np.allclose(np.cross(mz.cylinder_normal(X), X * [1, 1, 0]), 0)
    S = mz.project_to_sphere(X, 3.0)
    assert np.allclose(np.linalg.norm(S, axis=1), 3.0)
    assert np.allclose(mz.sphere_normal(X) * 3.0, S)
    V, _ = mz.quad_sphere(8, radius=3.0)
    assert np.allclose(mz.project_to_sphere(V, 3.0), V, atol=1e-15)
    with pytest.raises(ValueError):
        mz.project_to_cylinder([[0.0, 0.0, 1.0]])
    with pytest.raises(ValueError):
        mz.project_to_sphere([[0.0, 0.0, 0.0]])


# ---------------------------------------------------------------------------
# the zoo of bad / odd inputs: each has the defect its docstring names
# ---------------------------------------------------------------------------

def test_bad_nonmanifold_edge():
    V, F = mz.nonmanifold_edge()
    assert undirected_edges(F)[(0, 1)] == 3


def test_bad_nonmanifold_vertex():
    V, F = mz.nonmanifold_vertex()
    assert max(undirected_edges(F).values()) <= 2
    assert n_fans(F, 0) == 2
    assert all(n_fans(F, v) == 1 for v in range(1, len(V)))


def test_bad_inconsistent_orientation():
    V, F = mz.inconsistent_orientation()
    de = Counter(directed_edges(F))
    assert sorted(e for e, c in de.items() if c > 1) == [(4, 7), (5, 4)]


def test_bad_repeated_vertex():
    V, F = mz.repeated_vertex_face()
    assert [i for i, f in enumerate(face_list(F)) if len(set(f)) < len(f)] == [3]


def test_bad_out_of_range():
    V, F = mz.out_of_range_face()
    assert int(np.max(F)) == len(V) and list(F[3]) == [4, 5, 9, 7]


def test_bad_nan_vertex():
    V, F = mz.nan_vertex()
    assert np.argwhere(~np.isfinite(V)).tolist() == [[4, 1]]


def test_bad_degenerate_face():
    V, F = mz.degenerate_face()
    areas = [np.linalg.norm(newell_normal(V, f)) for f in face_list(F)]
    assert areas[4] == 0 and min(areas[:4]) > 0
    de = Counter(directed_edges(F))
    assert max(de.values()) == 1 and max(undirected_edges(F).values()) <= 2
    assert all(n_fans(F, v) == 1 for v in range(len(V)))
    assert euler(V, F) == 1
    assert all(newell_normal(V, f)[2] > 0 for f in face_list(F)[:4])


def test_odd_unreferenced():
    V, F = mz.unreferenced_vertices()
    assert set(range(len(V))) - {v for f in face_list(F) for v in f} == {25, 26, 27}


def test_odd_two_components():
    V, F = mz.two_components()
    assert n_components(V, F) == 2
    assert_good_mesh(V, F, closed=False)


def test_odd_with_hole():
    V, F = mz.with_hole()
    assert_good_mesh(V, F, closed=False)
    assert boundary_loops(F) == 2 and euler(V, F) == 0
    assert V.shape == (48, 3) and len(F) == 32


# ---------------------------------------------------------------------------
# reference tests
# ---------------------------------------------------------------------------

def test_cubic_and_region():
    x = np.array([-0.5, 0.0, 0.25, 0.5, 1.0, 2.0])
    assert np.allclose(ref.cubic(x), [1, 1, 1 - 3 / 16 + 2 / 64, 0.5, 0, 0])
    V, _ = mz.plane_grid(10, 10, size=1.0)
    h = 60  # the centre vertex (5, 5)
    assert np.allclose(V[h], 0)
    reg = ref.region(V, h, 0.3)
    ids, f, mask = reg[:3]
    d = np.linalg.norm(V, axis=1)
    assert np.array_equal(ids, np.flatnonzero(d < 0.3))
    assert np.allclose(f, ref.cubic(d[ids] / 0.3)) and np.array_equal(mask, f > 0.1)
    assert f[list(ids).index(h)] == 1.0
    assert np.array_equal(ref.region(V, V[h], 0.3).ids, ids)


def _sphere_case():
    V, _ = mz.quad_sphere(12, radius=2.0)
    h = 100
    P0 = V[h]
    reg = ref.region(V, h, 1.5)
    return V, h, P0, reg, np.array([0.3, -0.2, 0.5])


def test_zero_displacement_is_identity():
    z = np.zeros(3)
    V, _ = mz.plane_grid(8, 8)
    reg = ref.region(V, 40, 0.4)
    assert np.array_equal(ref.plane_reference(V[reg.ids], reg.f, z), V[reg.ids])
    C, _ = mz.cylinder(16, 8)
    reg = ref.region(C, 70, 1.0)
    assert np.allclose(ref.cylinder_reference(C[reg.ids], reg.f, z, C[70], 1.0), C[reg.ids], atol=0)
    V, h, P0, reg, _ = _sphere_case()
    assert np.allclose(ref.sphere_reference(V[reg.ids], reg.f, z, P0, 2.0), V[reg.ids], rtol=0, atol=1e-15)
    # and f = 0 is the identity too
    assert np.allclose(ref.sphere_reference(V[reg.ids], 0.0, [1, 2, 3], P0, 2.0), V[reg.ids], atol=1e-15)


def test_plane_reference():
    V, _ = mz.plane_grid(8, 8)
    reg = ref.region(V, 40, 0.4)
    d = np.array([0.1, -0.05, 0.7])
    out = ref.plane_reference(V[reg.ids], reg.f, d)
    assert np.allclose(out, V[reg.ids] + reg.f[:, None] * np.array([0.1, -0.05, 0.0]))
    assert np.all(out[:, 2] == 0)


def test_sphere_reference_at_handle_is_exp():
    V, h, P0, reg, d = _sphere_case()
    R = 2.0
    n0 = P0 / R
    dt = d - (d @ n0) * n0
    L = np.linalg.norm(dt)
    expected = np.cos(L / R) * P0 + R * np.sin(L / R) * dt / L
    out = ref.sphere_reference(P0[None], 1.0, d, P0, R)
    assert np.allclose(out[0], expected, rtol=0, atol=1e-14)
    # geodesic distance walked equals |d_t|; the end point stays on the sphere
    assert np.isclose(R * np.arccos(np.clip(out[0] @ P0 / R ** 2, -1, 1)), L)
    assert np.isclose(np.linalg.norm(out[0]), R)


def test_sphere_transport_is_tangent_and_isometric():
    V, h, P0, reg, d = _sphere_case()
    n0 = P0 / 2.0
    dt = d - (d @ n0) * n0
    P = V[reg.ids]
    T = ref.sphere_transport(d, P0, P)
    assert np.allclose(np.sum(T * P, axis=1), 0, atol=1e-14)
    assert np.allclose(np.linalg.norm(T, axis=1), np.linalg.norm(dt))
    assert np.allclose(T[list(reg.ids).index(h)], dt)
    # transport along a great circle keeps the angle with the circle's tangent
    for k in range(0, len(P), 7):
        u = P[k] / 2.0
        if np.allclose(u, n0):
            continue
        ax = np.cross(n0, u)
        ax /= np.linalg.norm(ax)
        assert np.isclose(dt @ ax, T[k] @ ax)  # the component along the rotation axis is kept
    # all results lie on the sphere
    out = ref.sphere_reference(P, reg.f, d, P0, 2.0)
    assert np.allclose(np.linalg.norm(out, axis=1), 2.0)
    # away from the handle the walked distance is f * |d_t|
    ang = np.arccos(np.clip(np.sum(out * P, axis=1) / 4.0, -1, 1))
    assert np.allclose(2.0 * ang, reg.f * np.linalg.norm(dt), atol=1e-7)


def test_sphere_antipode():
    P0 = np.array([0.0, 0.0, 1.0])
    P = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="antipodal"):
        ref.sphere_reference(P, 1.0, [0.1, 0, 0], P0, 1.0)
    out = ref.sphere_reference(P, 1.0, [0.1, 0, 0], P0, 1.0, on_antipode="nan")
    assert np.all(np.isnan(out[0])) and np.all(np.isfinite(out[1]))


def test_cylinder_reference_beta_is_z_shift():
    C, _ = mz.cylinder(32, 16, radius=1.5)
    h = 8 * 32 + 5
    reg = ref.region(C, h, 1.2)
    P = C[reg.ids]
    beta = 0.3
    out = ref.cylinder_reference(P, reg.f, [0.0, 0.0, beta], C[h], 1.5)
    assert np.allclose(out[:, :2], P[:, :2], rtol=0, atol=1e-15)
    assert np.allclose(out[:, 2], P[:, 2] + reg.f * beta)
    # a radial component is dropped
    radial = C[h] * np.array([1, 1, 0]) / 1.5
    out2 = ref.cylinder_reference(P, reg.f, 0.7 * radial + [0.0, 0.0, beta], C[h], 1.5)
    assert np.allclose(out2, out)


def test_cylinder_reference_alpha_is_rotation():
    R = 1.5
    C, _ = mz.cylinder(32, 16, radius=R)
    h = 8 * 32 + 5
    reg = ref.region(C, h, 1.2)
    P = C[reg.ids]
    e_phi, e_z = ref.cylinder_frame(C[h])
    assert np.allclose(e_phi @ C[h], 0) and np.isclose(np.cross(C[h] / R, e_phi)[2], 1)
    out = ref.cylinder_reference(P, reg.f, 0.4 * e_phi + 0.1 * e_z, C[h], R)
    phi = np.arctan2(P[:, 1], P[:, 0])
    phi2 = np.arctan2(out[:, 1], out[:, 0])
    assert np.allclose(np.angle(np.exp(1j * (phi2 - phi))), reg.f * 0.4 / R)
    assert np.allclose(out[:, 2], P[:, 2] + 0.1 * reg.f)
    assert np.allclose(np.hypot(out[:, 0], out[:, 1]), R)
    # at the handle: the helix's arc length equals |d|
    k = list(reg.ids).index(h)
    assert np.isclose(np.hypot(R * (phi2[k] - phi[k]), out[k, 2] - P[k, 2]), np.hypot(0.4, 0.1))


def test_tangential_error_and_stats():
    V, h, P0, reg, d = _sphere_case()
    P = V[reg.ids]
    R = 2.0
    target = ref.sphere_reference(P, reg.f, d, P0, R)
    dp = reg.f * np.linalg.norm(ref.tangent_part(d, P0))
    proj = lambda X: mz.project_to_sphere(X, R)  # noqa: E731
    err = ref.tangential_error(target, target, dp, proj)
    assert np.all(err[dp > 0] == 0)
    # a result off the surface along the normal has no tangential error
    err = ref.tangential_error(target * 1.01, target, dp, proj)
    assert np.allclose(err[dp > 0], 0, atol=1e-12)
    # a tangential offset of 0.01 * |d_p| gives error 0.01
    t = ref.tangent_part(np.array([1.0, 2.0, 3.0]), target)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    moved = target + 0.01 * dp[:, None] * t
    err = ref.tangential_error(moved, target, dp, proj)
    m = reg.mask
    assert np.allclose(err[m], 0.01, rtol=1e-3)
    s = ref.error_stats(err[m])
    assert set(s) >= {"mean", "max"} and np.isclose(s["mean"], 0.01, rtol=1e-3) and s["max"] >= s["mean"]
    assert s["n"] == int(m.sum())
    # dp == 0 gives NaN rather than inf
    assert np.isnan(ref.tangential_error(target[:1], target[:1] + 1, 0.0, proj)[0])
    assert np.isnan(ref.error_stats([])["mean"])
