"""Properties of the slide that hold on any mesh, and bad input."""

import os
import subprocess
import sys

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
from meshslide.errors import SlideError

pytestmark = pytest.mark.fast


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


MESHES = {
    "quad sphere": lambda: Z.quad_sphere(10),
    "lat-long sphere (tri fans)": lambda: Z.latlong_sphere(12, 24),
    "icosphere (triangles)": lambda: Z.icosphere(3),
    "cylinder (triangles)": lambda: Z.cylinder(24, 30, kind="tri"),
    "mixed plane": lambda: Z.plane_grid(24, 24, kind="mixed"),
    "n-gon plane": lambda: Z.ngon_plane(n_rings=12),
}


@pytest.fixture(params=sorted(MESHES), scope="module")
def case(request):
    V, F = MESHES[request.param]()
    m = ms.Mesh(V, F)
    h = int(np.argmin(np.linalg.norm(V - V.mean(axis=0) - [0.1, 0.05, 0.5], axis=1)))
    edge = m.mean_edge_length
    n = m.vertex_normals[h]
    t = np.cross(n, [0.3, 0.5, 0.8])
    d = 1.5 * edge * t / np.linalg.norm(t)
    return request.param, m, h, d, 5 * edge


def test_zero_displacement_is_the_identity(case):
    _, m, h, d, r = case
    res = ms.slide(m, h, [0, 0, 0], radius=r)
    assert np.array_equal(res.positions, m.vertices)


def test_inactive_vertices_are_bit_identical_and_evaluate_reproduces(case):
    _, m, h, d, r = case
    res = ms.slide(m, h, d, radius=r)
    inactive = np.setdiff1d(np.arange(m.n_vertices), res.active)
    assert np.array_equal(res.positions[inactive], m.vertices[inactive])
    assert np.array_equal(m.evaluate(res.face, res.face_coords), res.positions[res.active])
    assert np.all(res.status == ms.STATUS_OK)
    assert res.active.size > 20 and np.any(res.positions[res.active] != m.vertices[res.active])


def test_slid_vertices_lie_on_the_input_surface(case):
    name, m, h, d, r = case
    res = ms.slide(m, h, d, radius=r)
    sizes = m.face_sizes[res.face]
    u, v = res.face_coords.T
    tri, quad, ngon = sizes == 3, sizes == 4, sizes > 4
    tol = 1e-12
    assert np.all((u[tri] >= -tol) & (v[tri] >= -tol) & (u[tri] + v[tri] <= 1 + tol))
    assert np.all((u[quad] >= -tol) & (u[quad] <= 1 + tol) & (v[quad] >= -tol) & (v[quad] <= 1 + tol))
    assert np.all((u[ngon] >= 0) & (u[ngon] <= sizes[ngon]) & (v[ngon] >= 0) & (v[ngon] <= 1))
    # On triangles and planar faces: on the face's plane to 1e-9 of an edge.
    planar = tri | ("plane" in name)
    fn = m.face_normals[res.face[planar]]
    c0 = m.vertices[m.face_vertices[m.face_offsets[res.face[planar]]]]
    dist = np.abs(np.einsum("ij,ij->i", res.positions[res.active[planar]] - c0, fn))
    assert dist.max(initial=0) <= 1e-9 * m.mean_edge_length


def test_displace_calls_are_independent_and_equal_slide(case):
    _, m, h, d, r = case
    space = ms.DeformationSpace(m, h, r)
    d1 = np.array([d[1], -d[0], d[2]]) * 1.3
    first = space.displace(d1)
    a = space.displace(d)
    b = ms.DeformationSpace(m, h, r).displace(d)
    c = ms.slide(m, h, d, radius=r)
    for x in (a, b):
        assert np.array_equal(x.positions, c.positions)
        assert np.array_equal(x.face, c.face) and np.array_equal(x.face_coords, c.face_coords)
    assert not np.array_equal(first.positions, a.positions)


def test_rotating_mesh_and_displacement_rotates_the_result(case):
    _, m, h, d, r = case
    Q = _rotation(7)
    res = ms.slide(m, h, d, radius=r)
    rot = ms.slide(ms.Mesh(m.vertices @ Q.T, m.faces()), h, d @ Q.T, radius=r)
    assert np.array_equal(res.active, rot.active)
    assert np.abs(rot.positions - res.positions @ Q.T).max() <= 1e-9 * m.mean_edge_length


def test_face_and_corner_reindexing_changes_nothing(case):
    _, m, h, d, r = case
    rng = np.random.default_rng(3)
    faces = m.faces()
    order = rng.permutation(len(faces))
    shuffled = []
    for f in order:
        k = int(rng.integers(len(faces[f])))
        shuffled.append(faces[f][k:] + faces[f][:k])  # same face, another first corner
    m2 = ms.Mesh(m.vertices, shuffled)
    res = ms.slide(m, h, d, radius=r)
    res2 = ms.slide(m2, h, d, radius=r)
    assert np.abs(res2.positions - res.positions).max() <= 1e-9 * m.mean_edge_length


def test_the_normal_part_of_the_displacement_is_dropped(case):
    _, m, h, d, r = case
    res = ms.slide(m, h, d, radius=r)
    res2 = ms.slide(m, h, d + 0.7 * m.vertex_normals[h], radius=r)
    assert np.abs(res2.positions - res.positions).max() <= 1e-12 * m.mean_edge_length


def test_flat_grid_slide_is_the_weighted_planar_translation():
    for kind in ("quad", "tri", "mixed"):
        V, F = Z.plane_grid(30, 30, kind=kind)
        m = ms.Mesh(V, F)
        h = 465
        d = np.array([0.04, -0.03, 0.5])
        for falloff in ("cubic", "linear", "smooth", "gaussian", "constant"):
            res = ms.slide(m, h, d, radius=0.3, falloff=falloff)
            want = V[res.active] + res.falloff[:, None] * np.array([0.04, -0.03, 0.0])
            inner = ~m.topology.boundary_vertex[res.active]
            assert np.abs(res.positions[res.active[inner]] - want[inner]).max() < 1e-12
            # Boundary vertices (the constant falloff reaches the rim) move along the rim only.
            rim = res.positions[res.active[~inner]]
            assert np.all(np.isclose(np.abs(rim[:, :2]), 0.5).any(axis=1))


def test_falloff_values_and_callables():
    V, F = Z.plane_grid(20, 20)
    m = ms.Mesh(V, F)
    h = 210
    dist = np.linalg.norm(V - V[h], axis=1)
    x = dist / 0.4
    for name, f in ms.FALLOFFS.items():
        res = ms.slide(m, h, [0.01, 0, 0], radius=0.4, falloff=name)
        assert np.allclose(res.falloff, f(x[res.active]))
        assert res.falloff.max() == pytest.approx(1.0)
    res = ms.slide(m, h, [0.01, 0, 0], radius=0.4, falloff=lambda x: (1 - x) ** 2)
    assert np.allclose(res.falloff, (1 - x[res.active]) ** 2)
    assert ms.FALLOFFS["cubic"](np.array([0.0, 0.5, 1.0])).tolist() == [1.0, 0.5, 0.0]
    # A callable that hands back an array of its own: the space keeps a copy, read-only,
    # and the caller's array stays as it was (writeable, unchanged).
    kept = {}

    def mine(x):
        kept["f"] = 1.0 - x
        return kept["f"]

    res = ms.slide(m, h, [0.01, 0, 0], radius=0.4, falloff=mine)
    assert kept["f"].flags.writeable and np.array_equal(res.falloff, kept["f"])
    assert not np.shares_memory(res.falloff, kept["f"])


def test_weights_replace_the_falloff_and_set_the_region():
    V, F = Z.plane_grid(20, 20)
    m = ms.Mesh(V, F)
    w = np.clip(1 - 4 * np.abs(V[:, 0]), 0, 1) * (V[:, 1] > 0)
    res = ms.slide(m, 210, [0.02, 0.0, 0.0], weights=w)
    assert np.array_equal(res.active, np.flatnonzero(w > 0))
    assert np.allclose(res.positions[res.active], V[res.active] + w[res.active, None] * [0.02, 0, 0])


def test_the_ball_finds_exactly_the_vertices_inside_and_the_first_that_is_not_finite():
    """The ball's pass finds exactly the referenced vertices nearer than the radius, in
    id order, with their distances, and the first vertex that is not finite (a NaN
    before an infinity, at either end, beside the handle)."""
    from meshslide.core.region import ball_region

    BALL_BLOCK = 64
    rng = np.random.default_rng(3)
    P = rng.normal(size=(5 * BALL_BLOCK + 7, 3))
    referenced = rng.random(P.shape[0]) > 0.1
    d = np.linalg.norm(P - P[11], axis=1)
    for radius in (1e-9, 0.8, 1.5, 10.0):
        want = np.flatnonzero((d < radius) & referenced)
        ids, dist, bad = ball_region(P, referenced, 11, radius)
        assert np.array_equal(ids, want) and np.array_equal(dist, d[want]) and bad == -1
    everything = np.ones(P.shape[0], bool)
    for where in ([2 * BALL_BLOCK + 3], [P.shape[0] - 1], [BALL_BLOCK - 1, 4 * BALL_BLOCK], [12, 3 * BALL_BLOCK]):
        Q = P.copy()
        Q[where[0], 1] = np.nan
        for w in where[1:]:
            Q[w, 2] = -np.inf
        near = np.flatnonzero(np.linalg.norm(Q - Q[11], axis=1) < 1.5)  # the NaN row is not in it
        ids, dist, bad = ball_region(Q, everything, 11, 1.5)
        assert np.array_equal(ids, near) and bad == where[0]


def test_a_slide_off_an_open_boundary_stops_on_it():
    V, F = Z.plane_grid(20, 20, size=1.0)
    m = ms.Mesh(V, F)
    h = int(np.argmin(np.linalg.norm(V - [0.45, 0.0, 0.0], axis=1)))
    res = ms.slide(m, h, [0.2, 0.0, 0.0], radius=0.3)
    stopped = res.status == ms.STATUS_BOUNDARY
    assert stopped.any()
    assert np.allclose(res.positions[res.active[stopped], 0], 0.5)
    ok = res.status == ms.STATUS_OK
    want = V[res.active[ok]] + res.falloff[ok, None] * [0.2, 0, 0]
    assert np.abs(res.positions[res.active[ok]] - want).max() < 1e-12


def test_another_component_in_the_ball_slides_on_its_own_surface():
    V, F = Z.plane_grid(10, 10)
    V2 = V + [0, 0, 0.05]
    m = ms.Mesh(np.vstack([V, V2]), np.vstack([F, F + len(V)]))
    res = ms.slide(m, 60, [0.03, 0.01, 0], radius=0.3)
    other = res.active >= len(V)
    assert other.any()
    assert np.allclose(res.positions[res.active[other], 2], 0.05)
    want = m.vertices[res.active] + res.falloff[:, None] * [0.03, 0.01, 0]
    assert np.abs(res.positions[res.active] - want).max() < 1e-12


def test_results_do_not_depend_on_the_thread_count(tmp_path):
    code = (
        "import sys, numpy as np; sys.path.insert(0, 'tests'); import meshes as Z, meshslide as ms;"
        "V, F = Z.quad_sphere(16); m = ms.Mesh(V, F);"
        "r = ms.slide(m, 700, [0.05, 0.1, 0.02], radius=0.9);"
        f"np.save(r'{tmp_path}/' + sys.argv[1], np.c_[r.positions[r.active], r.face_coords, r.face])"
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for threads in ("1", "2"):
        env = dict(os.environ, NUMBA_NUM_THREADS=threads)
        subprocess.run([sys.executable, "-c", code, f"t{threads}.npy"], check=True, cwd=root, env=env)
    assert np.array_equal(np.load(tmp_path / "t1.npy"), np.load(tmp_path / "t2.npy"))


def test_threads_follow_the_measured_launch_cost(monkeypatch):
    """A slide runs on the pool when the launches cost less than the threads save, on
    the calling thread otherwise; either way the results are the same bits."""
    import numba

    from meshslide import _jit

    cost = _jit.launch_seconds()
    assert 0.0 < cost < 1.0 and _jit.launch_seconds() == cost  # measured once, then kept
    n = numba.get_num_threads()
    if n < 2:
        pytest.skip("numba has one thread here")
    V, F = Z.quad_sphere(16)
    m = ms.Mesh(V, F)
    inside = []
    real = _jit.threads_for

    def spy(*args, **kw):
        cm = real(*args, **kw)

        class Watch:
            def __enter__(self):
                n_threads = cm.__enter__()
                inside.append(numba.get_num_threads())
                assert n_threads == inside[-1]  # what it yields is what the kernels run on
                return n_threads

            def __exit__(self, *exc):
                return cm.__exit__(*exc)
        return Watch()

    results = {}
    for label, seconds in (("cheap", 1e-12), ("dear", 1.0)):
        monkeypatch.setattr(_jit, "launch_seconds", lambda n=None, s=seconds: s)
        inside.clear()
        with _jit.threads_for(10_000):
            assert numba.get_num_threads() == (n if label == "cheap" else 1)
        with _jit.threads_for(_jit.PARALLEL_MIN_WORK - 1):  # too little work to wake threads for
            assert numba.get_num_threads() == 1
        assert numba.get_num_threads() == n
        monkeypatch.setattr("meshslide.core.space.threads_for", spy)
        r = ms.slide(m, 700, [0.05, 0.1, 0.02], radius=0.9)
        assert inside and set(inside) == {n if label == "cheap" else 1}
        results[label] = np.c_[r.positions[r.active], r.face_coords, r.face]
    assert np.array_equal(results["cheap"], results["dear"])


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"handle": 99}, ["handle 99 is out of range", "25 vertices"]),
        ({"handle": -1}, ["handle -1 is out of range"]),
        ({"handle": 2.5}, ["vertex index"]),
        ({"handle": True}, ["vertex index"]),
        ({"handle": "3"}, ["vertex index"]),
        ({"radius": 0.0}, ["radius must be a finite number > 0"]),
        ({"radius": np.nan}, ["radius"]),
        ({"radius": "big"}, ["radius must be a number"]),
        ({"radius": None}, ["give a radius"]),
        ({"falloff": "quartic"}, ["unknown falloff 'quartic'"]),
        ({"falloff": 3}, ["falloff must be a name"]),
        ({"falloff": lambda x: x[:2]}, ["one value per input"]),
        ({"falloff": lambda x: x / 0}, ["non-finite"]),
        ({"falloff": lambda x: 1 / None}, ["raised TypeError"]),
        ({"weights": np.ones(3), "radius": None}, ["shape (25,)", "(3,)"]),
        ({"weights": np.full(25, 1.5), "radius": None}, ["in [0, 1]", "vertices 0, 1"]),
        ({"displacement": [1, 2]}, ["3-vector", "(2,)"]),
        ({"displacement": [1, np.inf, 0]}, ["finite"]),
        ({"displacement": "up"}, ["3-vector"]),
        ({"chart": "exact"}, ["unknown chart 'exact'"]),
        ({"transport": "heat"}, ["unknown transport 'heat'"]),
    ],
)
def test_bad_slide_arguments(kwargs, words):
    V, F = Z.plane_grid(4, 4)
    m = ms.Mesh(V, F)
    args = dict(handle=12, displacement=[0.1, 0, 0], radius=0.5)
    args.update(kwargs)
    with pytest.raises(SlideError) as info:
        ms.slide(m, **args)
    for w in words:
        assert w in str(info.value)


def test_slide_needs_a_mesh():
    with pytest.raises(SlideError, match="meshslide.Mesh"):
        ms.slide(np.zeros((3, 3)), 0, [0, 0, 0], radius=1)


def test_a_vertex_without_normal_is_refused():
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    m = ms.Mesh(V, [[0, 1, 2]])
    with pytest.raises(SlideError, match="no normal"):
        ms.slide(m, 0, [0.1, 0, 0], radius=5)


def test_local_normals_give_the_bits_of_the_whole_mesh_normals(case):
    """A space fills the normals round its region only (the kernels compute any other on
    the spot); the slide must not tell the difference, to the bit."""
    from meshslide.mesh.normals import local_normals

    _, m, h, d, r = case
    whole = ms.Mesh(m.vertices, m.faces())
    whole.vertex_normals  # computed for every vertex: the space uses them as they are
    fresh = ms.Mesh(m.vertices, m.faces())
    a = ms.DeformationSpace(whole, h, r).displace(2.0 * d)
    b = ms.DeformationSpace(fresh, h, r).displace(2.0 * d)
    assert "vertex_normals" not in fresh.__dict__
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.face_coords, b.face_coords)
    N, FN = local_normals(fresh.vertices, fresh.topology, b.active)
    rows, faces = np.any(N != 0, axis=1), np.any(FN != 0, axis=1)
    assert rows[b.active].all()
    assert np.array_equal(N[rows], whole.vertex_normals[rows])
    assert np.array_equal(FN[faces], whole.face_normals[faces])
    # The on-the-spot normal of a vertex far from the region is the whole mesh's too.
    from meshslide.mesh.normals import vertex_normal_at
    t = fresh.topology
    far = np.flatnonzero(~rows & t.referenced)[:50]
    got = np.array([vertex_normal_at(fresh.vertices, t.arrays, v) for v in far]).reshape(-1, 3)
    assert np.array_equal(got, whole.vertex_normals[far])


def test_a_space_pickles_and_displaces_the_same_after(case):
    import pickle

    _, m, h, d, r = case
    space = ms.DeformationSpace(m, h, r)
    first = space.displace(2.5 * d)  # grows some charts, which travel with the space
    copy = pickle.loads(pickle.dumps(space))
    for s in (space, copy):
        res = s.displace(2.5 * d)
        assert np.array_equal(res.positions, first.positions) and np.array_equal(res.face, first.face)
