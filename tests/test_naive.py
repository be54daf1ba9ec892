"""The engine against the slow, obvious reference of ``tests/naive.py``.

For each small mesh, handle, chart mode and a few displacements of 0.5 to 2 mean edge
lengths, ``meshslide`` and the naive code must agree: the carried frames ``a1'`` to
1e-9, the slid positions to 1e-9 mean edge lengths, and the landing faces exactly,
except where the landing point lies on an edge or corner shared by several faces
(then any of the faces the naive search finds holding the target is accepted, and
the positions still have to agree).

Run ``python tests/test_naive.py`` for the table of the largest discrepancies.
"""

from __future__ import annotations

import functools
import pathlib
import sys
import time

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))

import meshes as mz  # noqa: E402
import naive  # noqa: E402

import meshslide as ms  # noqa: E402

pytestmark = pytest.mark.fast

SPOT = pathlib.Path(__file__).parent / "data" / "spot_quadrangulated.obj"

POS_TOL = 1e-9  # times the mean edge length
FRAME_TOL = 1e-9
COORD_TOL = 1e-9


def load_obj(path):
    """Positions and faces of an OBJ (``v`` and ``f`` lines; ``f a/b c/d ...``, 1-based)."""
    V, F = [], []
    for line in pathlib.Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            V.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            F.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
    return np.array(V), F


def nearest_vertex(V, x):
    return int(np.argmin(np.linalg.norm(V - np.asarray(x, float), axis=1)))


# --------------------------------------------------------------------------- the cases


@functools.lru_cache(maxsize=None)
def build(name):
    """(mesh, [(handle, radius, [displacements...]), ...]) of a named case."""
    rng = np.random.default_rng(sum(map(ord, name)))  # reproducible per case

    def tangent_ds(mesh, h, directions=None, scales=(0.5, 1.0, 2.0)):
        n = mesh.vertex_normals[h]
        e = mesh.mean_edge_length
        out = []
        for k, s in enumerate(scales):
            v = rng.normal(size=3) if directions is None else np.asarray(directions[k % len(directions)], float)
            v = v - (v @ n) * n
            out.append(s * e * v / np.linalg.norm(v))
        return out

    if name.startswith("quad_sphere"):
        n = int(name[len("quad_sphere"):])
        V, F = mz.quad_sphere(n)
        mesh = ms.Mesh(V, F)
        handles = [0,  # a cube corner, valence 3
                   nearest_vertex(V, [0.0, 0.0, 1.0]),  # a cube-face centre
                   nearest_vertex(V, [0.3, 0.7, 0.7])]
        return mesh, [(h, 0.8, tangent_ds(mesh, h)) for h in handles]
    if name == "latlong":
        V, F = mz.latlong_sphere(8, 16)
        mesh = ms.Mesh(V, F)
        # The pole (a fan of 16 triangles) and a vertex of the first ring next to it.
        return mesh, [(0, 0.9, tangent_ds(mesh, 0)), (1, 0.9, tangent_ds(mesh, 1))]
    if name == "cylinder":
        V, F = mz.cylinder(16, 10)
        mesh = ms.Mesh(V, F)
        h = 5 * 16 + 3
        phi = 2 * np.pi * 3 / 16
        e_phi = np.array([-np.sin(phi), np.cos(phi), 0.0])
        e_z = np.array([0.0, 0.0, 1.0])
        diag = (e_phi + e_z) / np.sqrt(2)  # 45 degrees
        e = mesh.mean_edge_length
        return mesh, [(h, 1.2, [0.5 * e * diag, 1.0 * e * diag, 2.0 * e * diag, -1.5 * e * diag])]
    if name == "plane_mixed":
        V, F = mz.plane_grid(10, 10, kind="mixed")
        mesh = ms.Mesh(V, F)
        h = nearest_vertex(V, [0, 0, 0])
        h2 = nearest_vertex(V, [0.1, -0.1, 0])
        # Generic directions, and grid-aligned / diagonal ones whose cuts run through vertices.
        return mesh, [(h, 0.3, tangent_ds(mesh, h)),
                      (h, 0.3, tangent_ds(mesh, h, [[1, 0, 0], [0, 1, 0], [1, 1, 0]])),
                      (h2, 0.25, tangent_ds(mesh, h2, [[-1, 1, 0], [0.3, -1, 0], [1, 0, 0]]))]
    if name == "ngon_plane":
        V, F = mz.ngon_plane()
        mesh = ms.Mesh(V, F)
        h = nearest_vertex(V, [0, 0, 0])
        return mesh, [(h, 0.3, tangent_ds(mesh, h)), (h, 0.3, tangent_ds(mesh, h, [[1, 0, 0], [0, 1, 0]]))]
    if name == "spot":
        V, F = load_obj(SPOT)
        mesh = ms.Mesh(V, F)
        r = 5 * mesh.mean_edge_length
        return mesh, [(h, r, tangent_ds(mesh, h)) for h in (0, 900, 2500)]
    raise KeyError(name)


CASES = ["quad_sphere6", "quad_sphere8", "latlong", "cylinder", "plane_mixed", "ngon_plane", "spot"]
CHARTS = ["geodesic", "paper"]


def _near_creases(mesh, rings=2):
    """Vertices within ``rings`` of a crease vertex: there the engine lays its charts out
    intrinsically and unfolds across sharp edges (tested against the exact unfolding on
    the cube in test_beyond.py), which this naive version does not model."""
    from meshslide.core.charts import is_sharp

    t = mesh.topology
    N, FN = mesh.vertex_normals, mesh.face_normals
    mask = np.array([bool(is_sharp(N, FN, t.arrays, v))
                     if t.vertex_offsets[v + 1] > t.vertex_offsets[v] else False for v in range(mesh.n_vertices)])
    a, b = t.face_vertices, t.face_vertices[t.next_corner]
    for _ in range(rings):
        grow = mask.copy()
        grow[a[mask[b]]] = True
        grow[b[mask[a]]] = True
        mask = grow
    return mask


def compare(name, chart):
    """Run both on every handle and displacement of a case; return the discrepancy record.

    A vertex is compared when the naive result is unambiguous: every normal curve behind
    it (its frame's, and those of its chart's corners) is *simple* (reached its target,
    left its start by the one crossing ahead, crossed no face cut more than twice), and
    every face holding its target gives the same point.  Elsewhere (folded fans, twisted
    quads and failed curves on a coarse mesh) the two implementations make different,
    documented choices, and within two rings of a crease the engine's intrinsic charts
    take over; those vertices are counted, not compared.
    """
    mesh, runs = build(name)
    e = mesh.mean_edge_length
    near_crease = _near_creases(mesh)
    rec = {"pos": 0.0, "frame": 0.0, "coords": 0.0, "vertices": 0, "compared": 0, "ties": 0,
           "frames": 0, "frames_compared": 0, "problems": [], "curves": 0, "failed_curves": 0,
           "pos_other": 0.0, "frame_other": 0.0}  # *_other: the largest gaps where not compared
    for h, r, ds in runs:
        space = ms.DeformationSpace(mesh, h, r, chart=chart, transport="normal-curve")
        ns = naive.NaiveSpace(mesh, h, r, chart=chart)
        assert np.array_equal(space.active, ns.active)
        fs = ns.frame_simple
        rec["frames"] += fs.size
        rec["frames_compared"] += int(fs.sum())
        gap = np.abs(space.frames[:, 0] - ns.frames).max(axis=1)
        rec["frame"] = max(rec["frame"], float(gap[fs].max(initial=0.0)))
        rec["frame_other"] = max(rec["frame_other"], float(gap[~fs].max(initial=0.0)))
        for d in ds:
            res = space.displace(d)
            nr = ns.displace(d)
            rec["vertices"] += res.active.size
            inactive = np.setdiff1d(np.arange(mesh.n_vertices), res.active)
            if not np.array_equal(res.positions[inactive], mesh.vertices[inactive]):
                rec["problems"].append(f"{name} {chart} handle {h}: inactive vertices moved")
            for i, p in enumerate(res.active):
                hits = nr.hits[i]
                where = f"{name} {chart} handle {h} d={np.round(d, 6).tolist()} vertex {int(p)}"
                if not np.any(nr.targets[i]):
                    continue
                if not hits:
                    rec["problems"].append(f"{where}: the naive search found no face holding the target")
                    continue
                spread = max(np.linalg.norm(hit[2] - hits[0][2]) for hit in hits) / e
                if not nr.simple[i] or spread > POS_TOL or near_crease[p]:
                    # Ambiguous by definition: counted, not compared.
                    gap = float(np.linalg.norm(res.positions[p] - nr.positions[p]) / e)
                    rec["pos_other"] = max(rec["pos_other"], gap)
                    continue
                rec["compared"] += 1
                if res.status[i] != ms.STATUS_OK:
                    rec["problems"].append(f"{where}: engine status {int(res.status[i])}")
                err = float(np.linalg.norm(res.positions[p] - nr.positions[p]) / e)
                rec["pos"] = max(rec["pos"], err)
                if err > POS_TOL:
                    rec["problems"].append(f"{where}: positions {err:.3g} edge lengths apart (engine face "
                                           f"{int(res.face[i])} {res.face_coords[i].tolist()}, naive "
                                           f"{[(hit[0], np.round(hit[1], 12).tolist()) for hit in hits]})")
                same = [hit for hit in hits if hit[0] == res.face[i]]
                if not same:
                    rec["problems"].append(f"{where}: engine face {int(res.face[i])} is not among the naive faces "
                                           f"{[hit[0] for hit in hits]}")
                    continue
                if res.face[i] != nr.face[i]:
                    rec["ties"] += 1  # on an edge or corner shared by several faces
                rec["coords"] = max(rec["coords"], float(np.abs(res.face_coords[i] - np.asarray(same[0][1])).max()))
        rec["curves"] += ns.curve_stats["curves"]
        rec["failed_curves"] += ns.curve_stats["failed"]
    return rec


@pytest.mark.parametrize("chart", CHARTS)
@pytest.mark.parametrize("name", CASES)
def test_engine_matches_naive(name, chart):
    if name == "spot" and not SPOT.exists():
        pytest.skip(f"{SPOT} not available")
    rec = compare(name, chart)
    assert not rec["problems"], f"{len(rec['problems'])} problems:\n" + "\n".join(rec["problems"][:20])
    if name != "spot":
        # The smooth test surfaces leave no choice anywhere: every vertex is compared.
        assert rec["compared"] == rec["vertices"] and rec["frames_compared"] == rec["frames"]
    else:
        assert rec["compared"] >= 0.5 * rec["vertices"], rec
    assert rec["frame"] <= FRAME_TOL, f"carried frames differ by {rec['frame']:.3g}"
    assert rec["pos"] <= POS_TOL, f"positions differ by {rec['pos']:.3g} mean edge lengths"
    assert rec["coords"] <= COORD_TOL, f"face coordinates differ by {rec['coords']:.3g}"


def _square_preimages(c, t):
    """Every (u, v) in the unit square that the bilinear map of ``c`` sends to ``t`` (Newton from a grid)."""
    found = []
    for u0 in (0.0, 0.5, 1.0):
        for v0 in (0.0, 0.5, 1.0):
            u, v = u0, v0
            for _ in range(30):
                F = naive.bilinear(c, u, v) - t
                du = (1 - v) * (c[1] - c[0]) + v * (c[2] - c[3])
                dv = (1 - u) * (c[3] - c[0]) + u * (c[2] - c[1])
                step = naive.solve2(du[0], dv[0], du[1], dv[1], F[0], F[1])
                if step is None or abs(u) > 1e3 or abs(v) > 1e3:
                    break
                u, v = u - step[0], v - step[1]
                if abs(step[0]) + abs(step[1]) < 1e-15:
                    break
            if (np.linalg.norm(naive.bilinear(c, u, v) - t) < 1e-13 and -1e-9 <= u <= 1 + 1e-9
                    and -1e-9 <= v <= 1 + 1e-9 and not any(abs(u - a) + abs(v - b) < 1e-7 for a, b in found)):
                found.append((u, v))
    return found


def test_engine_finds_the_quad_preimage_inside_the_square():
    """The engine's in-face test of a projected quad against Newton's method on the bilinear map.

    A chart quad need not be convex (the tangent-plane image of a twisted quad is often
    concave or a bow tie).  Wherever the target has exactly one preimage in the unit
    square the face holds it, and the engine must say so and return that preimage.
    The first quad is the chart of face 165 around vertex 182 of spot_control_mesh.obj (tests/data)
    (handle 0, see ``compare("spot", ...)``).
    """
    locate_in_face = pytest.importorskip("meshslide.core.locate").locate_in_face
    cases = [(np.array([[-0.02366423346389512, 0.07595122818276973], [0.0, 0.0],
                        [0.25428754692729716, 0.01049704603925757], [0.32014530507978073, -0.05553697470295553]]),
              np.array([0.00663281585506397, 0.00455184605009022]))]
    rng = np.random.default_rng(7)
    for _ in range(300):
        c = rng.normal(size=(4, 2))
        cases.append((c, naive.bilinear(c, *rng.uniform(0.02, 0.98, 2))))
    misses = []
    for c, t in cases:
        pre = _square_preimages(c, t)
        if len(pre) != 1:
            continue  # none, or a fold covering the point twice: no single right answer
        u, v, inside = locate_in_face(4, c[:, 0].copy(), c[:, 1].copy(), float(t[0]), float(t[1]), False)
        if not inside or abs(u - pre[0][0]) + abs(v - pre[0][1]) > 1e-9:
            misses.append((c.tolist(), t.tolist(), pre[0], (u, v, inside)))
    assert not misses, (f"{len(misses)} of {len(cases)} quads: the engine misses the one preimage in the square; "
                        f"first: corners {misses[0][0]}, target {misses[0][1]}, preimage {misses[0][2]}, "
                        f"engine (u, v, inside) = {misses[0][3]}")


def test_bounding_box_never_turns_away_a_point_the_face_holds():
    """The locate tries a projected face's bounding box before locating in it: a target
    the box turns away must be one the face does not hold, on triangles, quads (convex,
    concave, bow ties, nearly degenerate) and n-gons, for targets inside, on the rim and
    just outside, where the face coordinates' tolerance decides."""
    D = pytest.importorskip("meshslide.core.locate")
    rng = np.random.default_rng(11)
    checked = held = 0
    for trial in range(3000):
        n = (3, 4, 4, 5, 6)[trial % 5]
        c = rng.normal(size=(n, 2)) * 10.0 ** rng.uniform(-3, 3)
        if trial % 7 == 0:
            c[1] = c[0] + 1e-9 * rng.normal(size=2) * np.abs(c).max()  # a nearly degenerate edge
        k = rng.integers(n)
        # A corner, a point on an edge, and points near them by the tolerance's order.
        edge = c[k] + rng.uniform() * (c[(k + 1) % n] - c[k])
        size = np.ptp(c, axis=0).sum()
        for t in (c[k], edge, edge + size * 1e-11 * rng.normal(size=2), edge + size * 1e-7 * rng.normal(size=2),
                  c.mean(axis=0), rng.uniform(c.min(axis=0), c.max(axis=0))):
            cx, cy = c[:, 0].copy(), c[:, 1].copy()
            # With clamp the face's map is solved whatever the box says, and ``inside`` is
            # decided before the coordinates are clamped.
            inside = D.locate_in_face(n, cx, cy, float(t[0]), float(t[1]), True)[2]
            turned_away = D._beyond_box(n, cx, cy, float(t[0]), float(t[1]))
            checked += 1
            held += inside
            assert not (inside and turned_away), (f"the box turned away a point the {n}-gon holds: corners {c.tolist()}, "
                                                  f"target {t.tolist()}")
    assert held > checked // 4  # the cases do reach inside the faces
    # Far outside is turned away, and a NaN corner never makes a face hold anything.
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert D._beyond_box(4, sq[:, 0].copy(), sq[:, 1].copy(), 1.001, 0.5)
    assert not D._beyond_box(4, sq[:, 0].copy(), sq[:, 1].copy(), 1.0 + 1e-8, 0.5)
    assert D.locate_in_face(4, sq[:, 0].copy(), sq[:, 1].copy(), 1.001, 0.5, False) == (0.0, 0.0, False)
    u, v, inside = D.locate_in_face(4, sq[:, 0].copy(), sq[:, 1].copy(), 0.25, 0.5, False)
    assert inside and abs(u - 0.25) + abs(v - 0.5) < 1e-12
    sq[2, 0] = np.nan
    assert not D.locate_in_face(4, sq[:, 0].copy(), sq[:, 1].copy(), 0.5, 0.5, False)[2]


def test_naive_primitives():
    """The naive building blocks on cases with known answers."""
    # Rodrigues: the minimal rotation takes n1 to n2 and keeps n1 x n2.
    n1 = np.array([0.0, 0.0, 1.0])
    n2 = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    assert np.allclose(naive.rotate_minimal(n1, n1, n2), n2, atol=1e-15)
    assert np.allclose(naive.rotate_minimal(np.array([0.0, 1.0, 0.0]), n1, n2), [0, 1, 0], atol=1e-15)
    # Arc over chord of a quarter circle: (pi/4) / sin(pi/4).
    m = np.array([0.0, 1.0, 0.0])
    quarter = naive.arc_over_chord(n1, np.array([1.0, 0.0, 0.0]), m, np.array([1.0, 0.0, -1.0]))
    assert abs(quarter - (np.pi / 4) / np.sin(np.pi / 4)) < 1e-15
    # A chord on a flat face (perpendicular to its start normal) is never lengthened.
    assert naive.arc_over_chord(n1, np.array([1.0, 0.0, 0.0]), m, np.array([1.0, 0.0, 0.0])) == 1.0
    # Inverse bilinear on a skewed quad; centroid fan on a hexagon.
    quad = [np.array(c, float) for c in ([0, 0], [2, 0.2], [1.7, 1.5], [-0.1, 1.1])]
    u, v = 0.3, 0.8
    assert np.allclose(naive.in_quad(quad, naive.bilinear(quad, u, v), 1e-9), (u, v), atol=1e-12)
    assert naive.in_quad(quad, np.array([3.0, 3.0]), 1e-9) is None
    hexagon = [np.array([np.cos(a), np.sin(a)]) for a in np.arange(6) * np.pi / 3]
    uv = naive.in_ngon(hexagon, np.array([0.0, 0.0]), 1e-9)
    assert uv is not None and abs(uv[1] - 1.0) < 1e-12
    # A normal curve on a flat grid is the straight line; on a sphere its geodesic
    # length is close to the great-circle arc.
    V, F = mz.plane_grid(6, 6)
    D = naive.MeshData(ms.Mesh(V, F))
    a, b = 8, 8 + 2 * 7 + 3
    c = D.normal_curve(a, b, True)
    assert c.ok and abs(c.length - np.linalg.norm(V[b] - V[a])) < 1e-15
    V, F = mz.quad_sphere(16)
    D = naive.MeshData(ms.Mesh(V, F))
    a, b = nearest_vertex(V, [0, 0, 1]), nearest_vertex(V, [0.5, 0.2, 1])
    c = D.normal_curve(a, b, True)
    arc = np.arccos(np.clip(V[a] @ V[b], -1, 1))
    assert c.ok and abs(c.length - arc) < 1e-3 * arc


if __name__ == "__main__":
    total = time.perf_counter()
    print(f"{'mesh':13s} {'chart':9s} {'compared':>13s} {'frames':>9s} {'ties':>5s} {'curves':>6s} {'failed':>6s} "
          f"{'pos/edge':>9s} {'frame':>9s} {'coords':>9s} {'s':>5s}  problems  (not compared: pos/edge, frame)")
    for name in CASES:
        for chart in CHARTS:
            t0 = time.perf_counter()
            rec = compare(name, chart)
            print(f"{name:13s} {chart:9s} {rec['compared']:6d}/{rec['vertices']:<6d} "
                  f"{rec['frames_compared']:4d}/{rec['frames']:<4d} {rec['ties']:5d} {rec['curves']:6d} "
                  f"{rec['failed_curves']:6d} {rec['pos']:9.2g} {rec['frame']:9.2g} {rec['coords']:9.2g} "
                  f"{time.perf_counter() - t0:5.2f}  {len(rec['problems']):8d}  ({rec['pos_other']:.2g}, "
                  f"{rec['frame_other']:.2g})")
            for p in rec["problems"][:int(sys.argv[1]) if len(sys.argv) > 1 else 5]:
                print("    ", p)
    print(f"total {time.perf_counter() - total:.1f} s")
