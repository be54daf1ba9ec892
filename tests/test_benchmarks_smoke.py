"""Smoke test of the speed benchmark (``benchmarks/speed.py``): it runs end to end on a
tiny case and writes its outputs.  Peers that are not installed are skipped by the
benchmark itself; nothing here looks at a time.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import pathlib
import sys
import time

import numpy as np
import pytest

import meshslide as ms

BENCH = pathlib.Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.fixture
def bench(monkeypatch):
    """The benchmark's modules, loaded from ``benchmarks/`` without leaving it on ``sys.path``."""
    monkeypatch.setattr(sys, "path", list(sys.path))
    spec = importlib.util.spec_from_file_location("meshslide_bench_speed", BENCH / "speed.py")
    speed = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, speed)  # dataclasses look their module up
    spec.loader.exec_module(speed)
    return speed


def tiny_config(speed, **kw):
    return dataclasses.replace(speed.QUICK, spheres=(4,), real=(), fractions=(("small", 0.05), ("large", 0.35)),
                               fixed_count=20, repeats=1, drag_repeats=1, peer_budget=1.0, trace_sample=5,
                               subprocess=False, warmup_seconds=0.0, label="smoke", **kw)


def test_repeat_warms_up_for_a_count_and_a_time(bench):
    calls = []
    median, runs = bench.repeat(lambda: calls.append(time.perf_counter()), 2, warmup=1, warmup_seconds=0.05)
    assert len(runs) == 2 and len(calls) > 3  # the timed two, after untimed ones for 50 ms
    assert calls[-2] - calls[0] >= 0.045 and median >= 0  # the first timed call comes after them
    calls.clear()
    bench.repeat(lambda: calls.append(1), 2, warmup=3)
    assert len(calls) == 5


def test_generators(bench):
    BM = bench.BM
    V, F = BM.quad_sphere(24)
    assert V.shape == (3458, 3) and F.shape == (3456, 4)
    assert np.allclose(np.linalg.norm(V, axis=1), 1.0)
    m = ms.Mesh(V, F)
    assert m.n_components == 1 and not m.boundary_loops()
    # Outward: each face normal points away from the centre.
    centres = np.add.reduceat(V[m.face_vertices], m.face_offsets[:-1]) / 4
    assert np.all(np.einsum("ij,ij->i", m.face_normals, centres) > 0)

    V1, F1 = BM.quad_sphere(1)
    cube = ms.Mesh(V1, F1)
    V2, F2 = BM.catmull_clark(cube.vertices, cube.face_offsets, cube.face_vertices)
    once = ms.Mesh(V2, F2)  # validates: manifold and consistently oriented
    assert (once.n_vertices, once.n_faces) == (26, 24) and not once.boundary_loops()
    # The cube's corners (at radius 1) move to 5/9 of the way, the known Catmull-Clark limit step.
    assert np.allclose(np.linalg.norm(V2[:8], axis=1), 5.0 / 9.0)
    # An open mesh: the boundary rules keep it a valid quad mesh with the same boundary count.
    grid = ms.Mesh([[x, y, 0.0] for y in range(3) for x in range(3)],
                   [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]])
    V3, F3 = BM.catmull_clark(grid.vertices, grid.face_offsets, grid.face_vertices)
    assert len(ms.Mesh(V3, F3).boundary_loops()) == 1 and F3.shape == (16, 4)

    T = BM.fan_triangles(np.array([0, 3, 7, 12]), np.arange(12))
    assert T.shape == (1 + 2 + 3, 3) and T[1].tolist() == [3, 4, 5] and T[5].tolist() == [7, 10, 11]
    r = BM.radius_for_count(V, 0, 100)
    assert np.count_nonzero(np.linalg.norm(V - V[0], axis=1) < r) == 100


def test_speed_end_to_end(bench, tmp_path):
    available = bench.BP.available()
    results = bench.run(tiny_config(bench), tmp_path, log=lambda s: None)
    text = (tmp_path / "speed.md").read_text()
    assert "## Targets" in text and "## meshslide" in text
    saved = json.loads((tmp_path / "speed.json").read_text())
    assert saved["meshes"][0]["name"] == "quad sphere 4"
    installed = {p for p in ("floor", "snap", "geodesic") if available[p]}
    assert set(results["skipped_peers"]) == {"floor", "snap", "geodesic"} - installed
    for region in results["meshes"][0]["regions"]:
        assert region["n_active"] > 0 and region["stroke"] > 0 and region["drag"] > 0
        assert set(region["peers"]) == installed
    assert {r["region"] for r in results["meshes"][0]["regions"]} == {"small", "large", "20"}
    assert len(results["targets"]) >= 8
    if importlib.util.find_spec("PIL") is not None:
        assert results["plot"] and (tmp_path / "speed.png").stat().st_size > 0


def test_speed_without_peers(bench, tmp_path, monkeypatch):
    monkeypatch.setattr(bench.BP, "available", lambda: {"floor": True, "snap": False, "geodesic": False})
    results = bench.run(tiny_config(bench, plot=False, profile=False), tmp_path, log=lambda s: None)
    assert results["skipped_peers"] == ["snap", "geodesic"]
    assert all(set(r["peers"]) == {"floor"} for r in results["meshes"][0]["regions"])
    assert "not installed, skipped: snap, geodesic" in (tmp_path / "speed.md").read_text()


def test_child_modes_in_process(bench, tmp_path):
    """The fresh-process measurements' code, run here on a tiny mesh (no subprocess)."""
    import bench_child

    w = bench.sphere_workload(4)
    mesh = w.build()
    args = {"mesh": bench._save_mesh(tmp_path, w, "tiny"), "handle": w.handle,
            "radius": bench.BM.radius_for_count(w.V, w.handle, 20), "d": bench.drag_vector(mesh, w.handle).tolist()}
    first = bench_child.first_call(args)
    assert first["n_active"] == 20 and first["import_and_first_slide"] > 0
    th = bench_child.threads(dict(args, out=str(tmp_path / "t.npz"), repeats=1))
    assert th["n_active"] == 20 and set(np.load(tmp_path / "t.npz").files) >= {"positions", "face", "face_coords"}
    np.save(tmp_path / "V.npy", w.V)
    np.save(tmp_path / "F.npy", w.face_vertices.reshape(-1, 4))
    mem = bench_child.memory({"V": str(tmp_path / "V.npy"), "F": str(tmp_path / "F.npy"), "handle": w.handle,
                              "radius": args["radius"], "d": args["d"]})
    assert mem["n_vertices"] == w.n_vertices and mem["rss_peak_mib"] > 0


def test_the_folds_benchmark_runs_and_its_table_reads_its_rows(monkeypatch):
    """``benchmarks/folds.py`` on one mesh, one radius, two displacements: its rows hold the
    measures the table reports, and the table one line per mesh, radius and |d|."""
    monkeypatch.setattr(sys, "path", list(sys.path))
    spec = importlib.util.spec_from_file_location("meshslide_bench_folds", BENCH / "folds.py")
    folds = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, folds)
    spec.loader.exec_module(folds)
    path, point = folds.MESHES["Spot"]
    rows = folds.measure("Spot", path, point, fractions=(0.1, 1.0), radii=(7,), timing=False)
    assert len(rows) == 4  # two directions, two displacements
    for r in rows:
        assert r["flipped_fold_free"] == 0 and r["on_face_edges"] <= 1e-9
        # The region's shape: a slide squeezes some faces and stretches others, none to nothing.
        assert 0.0 < r["least_area"] < 1.0 < r["most_area"] and 0.0 < r["least_round"] < 1.0
    assert all(r["flipped_paper"] > 0 for r in rows if r["d_over_r"] == 1.0)
    assert all(r["least_area"] < 0.5 for r in rows if r["d_over_r"] == 1.0)  # the flow's snowplough ahead
    assert all("agree_pct" in r for r in rows if r["d_over_r"] == 0.1)
    text = folds.table(rows, "abc1234", "2026-01-01")
    assert "at abc1234" in text
    lines = [line for line in text.splitlines() if line.startswith("| Spot |")]
    assert len(lines) == 2 and lines[1].split("|")[6].strip() == "0 + 0"


def test_coldstart_measures_compiles_in_a_fresh_process_and_writes_its_table(tmp_path, monkeypatch):
    """benchmarks/coldstart.py: a child run records numba's compiles, the next process on
    the same cache compiles nothing, and the table lists both and the per-kernel rows."""
    monkeypatch.setattr(sys, "path", list(sys.path))
    spec = importlib.util.spec_from_file_location("meshslide_bench_coldstart", BENCH / "coldstart.py")
    cs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cs)
    src = pathlib.Path(ms.__file__).resolve().parent.parent
    mesh = str(pathlib.Path(__file__).parent / "data" / "spot_control_mesh.obj")
    cache = tmp_path / "cache"
    cold = cs._measure(src, cache, "cli", ["-q", "info", mesh], tmp_path)
    warm = cs._measure(src, cache, "cli", ["-q", "info", mesh], tmp_path)
    assert cold["n_compiled"] > 5 and warm["n_compiled"] == 0
    assert cold["cache_files"] > 5 and warm["cache_files"] == cold["cache_files"]
    assert all(c["seconds"] >= c["self"] >= 0 for c in cold["compiles"])
    assert any(c["name"].startswith("meshslide.io.") for c in cold["compiles"])
    results = {"label": "smoke", "src": str(src), "commit": "x", "date": "today", "cpus": 2,
               "runs": {"cold demo": cold, "warm demo": warm}}
    (tmp_path / "coldstart-smoke.json").write_text(json.dumps(results))
    table = cs.write_table(tmp_path).read_text()
    assert "| cold demo |" in table and "| warm demo |" in table
    assert "`io._scan." in table
