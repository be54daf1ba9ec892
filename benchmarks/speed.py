"""Speed of meshslide against its peers, measured in one process.

Run: ``python benchmarks/speed.py [--quick] [--out DIR] [--no-subprocess] [--cold/--no-cold]``.
Writes ``speed.md`` (the tables, with each target marked met or not),
``speed.json`` (every figure) and ``speed.png`` (strokes and drag per active vertex) to
``benchmarks/results/``.  Needs the ``bench`` extra for the peers (potpourri3d,
libigl; a missing one is skipped and said so) and Pillow for the plot.

What is timed (``time.perf_counter``, the median of several runs after untimed ones: for
what is timed per region at least three and at least 0.25 s of them, after the garbage is
collected; one for the connectivity and the peers' per-mesh preparation):

stroke
    Everything a brush stroke or an animation frame redoes when the positions change.
    meshslide: ``mesh.with_positions(P)`` (fresh normals and derived geometry, the
    connectivity shared) + ``DeformationSpace(mesh, handle, radius)`` (region, charts,
    carried basis) + ``displace(d)``.  The peers: what they rebuild for new positions
    (libigl normals and AABB tree; potpourri3d's vector heat solver and geodesic tracer,
    which precompute on construction, and the first transport solve from the handle,
    which factors the solver) + the region + the drag.  Connectivity (``ms.Mesh``) is
    per topology and reported apart.
drag
    One ``displace(d)`` on a built space; for the peers their per-drag work.
per active vertex
    Stroke and drag divided by the active count.

The geodesic peer traces a random subsample of the active vertices when there are
more than ``trace_sample`` of them and extrapolates per vertex (marked ``*``); its
solvers are built once or a few times per mesh within a time budget, and the stroke
adds up the medians of its parts.  ``|d|`` is 1.5 mean edge lengths, tangent at the
handle; the falloff is the default cubic.  Regions are set by radius to make a given
number of vertices active (2 % and 35 % of the mesh, and 500).
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import datetime
import gc
import importlib.metadata
import json
import os
import pathlib
import platform
import pstats
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # appended, so that the tests' own modules keep their names
    sys.path.append(str(HERE))

import bench_meshes as BM  # noqa: E402
import bench_peers as BP  # noqa: E402

import meshslide as ms  # noqa: E402
from meshslide.io.atomic import atomic_write  # noqa: E402

RESULTS = HERE / "results"
SPHERE_POINT = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)  # the spheres' handle: off the cube's edges
DRAG_DIRECTION = np.array([1.0, 0.3, -0.2])  # projected into the handle's tangent plane


@dataclasses.dataclass
class Config:
    """What to measure; :data:`FULL` and :data:`QUICK` are the two presets."""

    spheres: tuple = (24, 96, 192)
    real: tuple = ("koala", "ICT head", "Blub, Catmull-Clark ×2")
    fractions: tuple = (("small", 0.02), ("large", 0.35))
    fixed_count: int = 500  # also on the smallest and the largest sphere
    peers: tuple = ("floor", "snap", "geodesic")
    repeats: int = 7  # strokes (and the peers' per-mesh preparation, within the budget)
    drag_repeats: int = 15
    # Timed runs of a region (meshslide's and the peers' alike) start after this many
    # untimed ones, and not before ``warmup_seconds`` of them: after a peer's long run the
    # first strokes on a shared machine are slower for the machine's state, not the work
    # (docs/benchmarks.md), and a brush or a playback runs dozens of drags a second.
    warmup: int = 3
    warmup_seconds: float = 0.25
    peer_budget: float = 20.0  # seconds of repeats per peer step before stopping
    trace_sample: int = 400
    subprocess: bool = True
    cold: bool = True
    fresh_sphere: int = 24
    thread_sphere: int = 192
    memory_sphere: int = 408  # 6·408² + 2 = 998 786 vertices
    profile: bool = True
    plot: bool = True
    label: str = "full"


FULL = Config()
QUICK = Config(spheres=(24, 96), real=("koala",), repeats=3, drag_repeats=5, peer_budget=5.0, trace_sample=100,
               cold=False, thread_sphere=96, memory_sphere=192, label="quick")


# ---------------------------------------------------------------------------- timing

def repeat(fn, n: int, *, warmup: int = 1, warmup_seconds: float = 0.0, budget: float | None = None):
    """(median seconds, all runs) of ``fn()`` after ``warmup`` calls and at least
    ``warmup_seconds`` of them; stops early past ``budget`` s.

    The garbage is collected before the untimed runs, not after them: in a process
    holding as many objects as this one, the strokes right after a ``gc.collect()`` are
    slower (docs/benchmarks.md), and they would be the first of every small region's
    timed runs."""
    if n >= 3:
        gc.collect()
    t_end = time.perf_counter() + warmup_seconds
    k = 0
    while k < warmup or (k > 0 and time.perf_counter() < t_end):
        fn()
        k += 1
    times = []
    for _ in range(max(int(n), 1)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if budget is not None and sum(times) > budget:
            break
    return statistics.median(times), times


def numpy_region(P, handle, radius):
    """The peers' region: active ids and cubic falloff, as meshslide's default."""
    dist = np.linalg.norm(P - P[handle], axis=1)
    active = np.flatnonzero(dist < radius)
    x = dist[active] / radius
    return active, 1.0 - 3.0 * x * x + 2.0 * x * x * x


# ---------------------------------------------------------------------------- workloads

@dataclasses.dataclass
class Workload:
    name: str
    V: np.ndarray
    face_offsets: np.ndarray
    face_vertices: np.ndarray
    handle: int
    kind: str  # "sphere" or "real"

    @property
    def n_vertices(self):
        return int(self.V.shape[0])

    def build(self):
        """The meshslide mesh (this is the connectivity build that is timed)."""
        sizes = np.diff(self.face_offsets)
        if sizes.size and np.all(sizes == sizes[0]):
            return ms.Mesh(self.V, self.face_vertices.reshape(-1, int(sizes[0])))
        return ms.Mesh.from_arrays(self.V, sizes, self.face_vertices)


def sphere_workload(n: int) -> Workload:
    V, F = BM.quad_sphere(n)
    return Workload(f"quad sphere {n}", V, np.arange(F.shape[0] + 1, dtype=np.int64) * 4, F.reshape(-1),
                    BM.nearest_vertex(V, SPHERE_POINT), "sphere")


def real_workload(name: str) -> Workload:
    path, point = BM.REAL_MESHES[name]
    mesh = ms.load(path)
    V, fo, fv = np.array(mesh.vertices), np.array(mesh.face_offsets), np.array(mesh.face_vertices)
    if name.startswith("Blub"):
        for _ in range(2):
            V, F = BM.catmull_clark(V, fo, fv)
            fo, fv = np.arange(F.shape[0] + 1, dtype=np.int64) * 4, F.reshape(-1)
    return Workload(name, V, fo, fv, BM.nearest_vertex(V, point), "real")


def drag_vector(mesh, handle) -> np.ndarray:
    """``d``: 1.5 mean edge lengths along DRAG_DIRECTION projected into the handle's tangent plane."""
    n = mesh.vertex_normals[handle]
    t = DRAG_DIRECTION - (DRAG_DIRECTION @ n) * n
    return 1.5 * mesh.mean_edge_length * t / np.linalg.norm(t)


# ---------------------------------------------------------------------------- profile

# The stages of meshslide's stroke, by function name (the largest cumulative time of
# any function of that name counts, so nested namesakes are not counted twice).
STAGES = (
    ("with_positions", ("with_positions",)),
    ("normals", ("vertex_normals",)),
    ("region", ("support_region",)),
    ("charts", ("build_ring_charts",)),
    ("transport", ("carry_region_basis",)),
    ("displace", ("displace",)),
)


def profile_stroke(stroke) -> dict:
    """One stroke under cProfile: seconds per stage, and the top functions by own time."""
    stroke()
    pr = cProfile.Profile()
    pr.enable()
    stroke()
    pr.disable()
    st = pstats.Stats(pr)
    total = max((v[3] for v in st.stats.values()), default=0.0)
    stages = {}
    for label, names in STAGES:
        cum = [v[3] for (_, _, fn), v in st.stats.items() if fn in names]
        stages[label] = max(cum) if cum else None
    known = sum(v for v in stages.values() if v)
    stages["other"] = max(total - known, 0.0)
    own = sorted(((v[2], f"{pathlib.Path(file).name}:{line}({fn})") for (file, line, fn), v in st.stats.items()),
                 reverse=True)[:10]
    return {"total": total, "stages": stages, "top_own_time": [[name, t] for t, name in own]}


# ---------------------------------------------------------------------------- one mesh

def measure_mesh(w: Workload, cfg: Config, available: dict, log) -> dict:
    """Every figure for one mesh and each of its regions."""
    out = {"name": w.name, "kind": w.kind, "n_vertices": w.n_vertices, "n_faces": int(w.face_offsets.size - 1),
           "handle": w.handle, "regions": []}
    t_conn, _ = repeat(w.build, min(cfg.repeats, 3), warmup=1, budget=cfg.peer_budget)
    mesh = w.build()
    out["connectivity"] = t_conn
    d = drag_vector(mesh, w.handle)
    out["d"] = d.tolist()
    out["mean_edge_length"] = float(mesh.mean_edge_length)
    P = np.array(mesh.vertices)  # the "new" positions each stroke hands over
    log(f"{w.name}: {w.n_vertices} vertices, connectivity {1e3 * t_conn:.1f} ms")

    # The peers' per-mesh preparation (their part of a stroke that does not depend on the region).
    tris = BM.fan_triangles(w.face_offsets, w.face_vertices)
    peers, prep = {}, {}
    for name in cfg.peers:
        if not available.get(name):
            continue
        peer = BP.PEERS[name](tris)
        if name == "geodesic":
            prep[name] = measure_geodesic_prepare(peer, P, w.handle, cfg)
        else:
            t, runs = repeat(lambda: peer.prepare(P), cfg.repeats, warmup=1, budget=cfg.peer_budget)
            prep[name] = {"seconds": t, "runs": len(runs)}
        peers[name] = peer
        log(f"  {name}: prepare {prep[name]['seconds']:.3f} s" +
            (f", transport {prep[name]['transport']:.3f} s" if name == "geodesic" else ""))
    out["peer_prepare"] = prep

    counts = [(label, max(int(round(frac * w.n_vertices)), 1)) for label, frac in cfg.fractions]
    if w.kind == "sphere" and w.n_vertices >= cfg.fixed_count and cfg.fixed_count and (
            w.name in (f"quad sphere {min(cfg.spheres)}", f"quad sphere {max(cfg.spheres)}")):
        counts.append((str(cfg.fixed_count), cfg.fixed_count))
    for label, count in counts:
        out["regions"].append(measure_region(w, mesh, P, d, label, count, peers, prep, cfg, log))
    return out


def measure_geodesic_prepare(peer, P, handle, cfg) -> dict:
    """potpourri3d's part of a stroke: construct both solvers, then the first transport.

    The vector heat solver factors its connection Laplacian lazily, on the first
    transport after construction, so that first solve belongs to the stroke; a
    transport on the same solver again (what a new handle on an unchanged mesh costs)
    is reported apart.
    """
    construct, parts, first, again = [], [], [], []
    start = time.perf_counter()
    for _ in range(3):
        t0 = time.perf_counter()
        peer.prepare(P)
        t1 = time.perf_counter()
        peer.transport(handle)
        t2 = time.perf_counter()
        peer._carried_for = None
        peer.transport(handle)
        t3 = time.perf_counter()
        construct.append(t1 - t0)
        parts.append(dict(peer.construct_seconds))
        first.append(t2 - t1)
        again.append(t3 - t2)
        if time.perf_counter() - start > cfg.peer_budget:
            break
    med = statistics.median
    return {"seconds": med(construct), "transport": med(first), "transport_again": med(again), "runs": len(construct),
            "parts": {k: med(p[k] for p in parts) for k in parts[0]}}


def measure_region(w, mesh, P, d, label, count, peers, prep, cfg, log) -> dict:
    r = BM.radius_for_count(P, w.handle, count)
    row = {"region": label, "radius": r}
    warm = {"warmup": cfg.warmup, "warmup_seconds": cfg.warmup_seconds}  # untimed runs first, for all alike

    frames = BM.stroke_frames(P)
    calls = [0]

    def stroke():
        calls[0] += 1
        return ms.DeformationSpace(mesh.with_positions(frames[calls[0] % 2]), w.handle, r).displace(d)

    t_stroke, runs = repeat(stroke, cfg.repeats, **warm)
    space = ms.DeformationSpace(mesh.with_positions(P), w.handle, r)
    res = space.displace(d)
    A = int(res.active.size)
    t_drag, druns = repeat(lambda: space.displace(d), cfg.drag_repeats, **warm)
    row.update({"n_active": A, "active_fraction": A / w.n_vertices, "stroke": t_stroke, "stroke_runs": runs,
                "drag": t_drag, "drag_runs": druns, "stroke_per_active": t_stroke / A, "drag_per_active": t_drag / A,
                "status_counts": np.bincount(np.asarray(getattr(res, "status", []), np.int64), minlength=3).tolist()})
    if cfg.profile:
        row["profile"] = profile_stroke(stroke)
        row["drag_profile"] = profile_stroke(lambda: space.displace(d))

    t_region, _ = repeat(lambda: numpy_region(P, w.handle, r), cfg.drag_repeats, **warm)
    active, wts = numpy_region(P, w.handle, r)
    row["numpy_region"] = t_region
    moved = np.linalg.norm(res.displacement, axis=1)
    row["peers"] = {}
    for name, peer in peers.items():
        pr = {}
        t_md, _ = repeat(lambda: peer.mouse_down(w.handle, active, wts, d), 3, **warm)
        pr["mouse_down"] = t_md
        if name == "geodesic":
            per_trace, n_traced = peer.trace_sample(d, cfg.trace_sample)
            t_vec, _ = repeat(lambda: peer._vectors(d), 3, **warm)
            pr.update({"per_trace": per_trace, "traced": n_traced, "extrapolated": n_traced < A,
                       "drag": t_vec + per_trace * A})
            pr["stroke"] = prep[name]["seconds"] + prep[name]["transport"] + t_region + t_md + pr["drag"]
            rows = np.sort(np.random.default_rng(1).choice(A, min(A, cfg.trace_sample), replace=False))
            Q = peer.drag(d, rows)
            same = np.array_equal(active, res.active)
        else:
            t_drag_p, _ = repeat(lambda: peer.drag(d), cfg.drag_repeats, **warm, budget=cfg.peer_budget)
            pr["drag"] = t_drag_p
            pr["stroke"] = prep.get(name, {}).get("seconds", 0.0) + t_region + t_md + t_drag_p
            rows = np.arange(A)
            Q = peer.drag(d)
            same = np.array_equal(active, res.active)
        if same and moved[rows].mean() > 0:
            # How far the peer lands from meshslide, relative to the mean slide length.
            pr["distance_to_meshslide"] = float(np.linalg.norm(Q - res.positions[res.active[rows]], axis=1).mean()
                                                / moved[rows].mean())
        pr["stroke_ratio"] = pr["stroke"] / t_stroke
        pr["drag_ratio"] = pr["drag"] / t_drag
        row["peers"][name] = pr
    log(f"  {label}: {A} active, stroke {1e3 * t_stroke:.2f} ms, drag {1e3 * t_drag:.2f} ms" +
        "".join(f", {n} ×{p['stroke_ratio']:.3g}" for n, p in row["peers"].items()))
    return row


# ---------------------------------------------------------------------------- fresh processes

def _child(mode: str, args: dict, env: dict | None = None, timeout: float = 1800.0) -> dict:
    e = dict(os.environ)
    e.update(env or {})
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, str(HERE / "bench_child.py"), mode, json.dumps(args)], env=e,
                       capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"bench_child {mode} failed ({p.returncode}):\n{p.stderr[-2000:]}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["process_wall"] = wall
    return out


def _save_mesh(tmp: pathlib.Path, w: Workload, name: str) -> str:
    path = tmp / f"{name}.npz"
    np.savez(path, V=w.V, F=w.face_vertices.reshape(-1, 4))
    return str(path)


def measure_fresh(cfg: Config, tmp: pathlib.Path, log) -> dict:
    """Import + first slide in a fresh process: numba cache warm (median of 3) and cold."""
    w = sphere_workload(cfg.fresh_sphere)
    mesh = w.build()
    args = {"mesh": _save_mesh(tmp, w, "fresh"), "handle": w.handle,
            "radius": BM.radius_for_count(w.V, w.handle, int(0.02 * w.n_vertices)),
            "d": drag_vector(mesh, w.handle).tolist()}
    _child("first-call", args)  # prime the cache (an edited kernel recompiles here)
    warm = [_child("first-call", args) for _ in range(3)]
    out = {"mesh": w.name, "n_vertices": w.n_vertices, "warm_runs": warm,
           "warm": {k: statistics.median(r[k] for r in warm) for k in warm[0] if isinstance(warm[0][k], float)}}
    log(f"fresh process, warm cache: import + first slide {out['warm']['import_and_first_slide']:.3f} s")
    if cfg.cold:
        with tempfile.TemporaryDirectory(prefix="meshslide-numba-cold-") as cache:
            out["cold"] = _child("first-call", args, env={"NUMBA_CACHE_DIR": cache})
        log(f"fresh process, cold cache: import + first slide {out['cold']['import_and_first_slide']:.1f} s")
    return out


def measure_threads(cfg: Config, tmp: pathlib.Path, log) -> dict:
    """Strokes on the large region at 1 and 2 numba threads, and whether the outputs agree bit for bit."""
    w = sphere_workload(cfg.thread_sphere)
    mesh = w.build()
    frac = dict(cfg.fractions).get("large", 0.35)
    args = {"mesh": _save_mesh(tmp, w, "threads"), "handle": w.handle,
            "radius": BM.radius_for_count(w.V, w.handle, int(round(frac * w.n_vertices))),
            "d": drag_vector(mesh, w.handle).tolist(), "repeats": max(cfg.repeats, 3)}
    # Two processes at each count, taking turns (1, 2, 1, 2), their runs pooled: the shared
    # machine's second core comes and goes over seconds, so one process after the other
    # would measure the machine's load rather than the threads (docs/benchmarks.md).
    runs = {1: {"stroke": [], "drag": []}, 2: {"stroke": [], "drag": []}}
    for n in (1, 2, 1, 2):
        a = dict(args, out=str(tmp / f"threads{n}.npz"))
        r = _child("threads", a, env={"NUMBA_NUM_THREADS": str(n)})
        runs[n]["stroke"] += r["stroke"]
        runs[n]["drag"] += r["drag"]
        runs[n].update({k: r[k] for k in r if k not in ("stroke", "drag")})
    r1, r2 = np.load(tmp / "threads1.npz"), np.load(tmp / "threads2.npz")
    identical = all(r1[k].shape == r2[k].shape and r1[k].tobytes() == r2[k].tobytes() for k in r1.files)
    s1, s2 = statistics.median(runs[1]["stroke"]), statistics.median(runs[2]["stroke"])
    d1, d2 = statistics.median(runs[1]["drag"]), statistics.median(runs[2]["drag"])
    out = {"mesh": w.name, "n_vertices": w.n_vertices, "n_active": runs[1]["n_active"], "runs": runs,
           "stroke_1": s1, "stroke_2": s2, "drag_1": d1, "drag_2": d2,
           "stroke_speedup": s1 / s2, "drag_speedup": d1 / d2, "identical": identical,
           "threads_seen": [runs[1]["threads"], runs[2]["threads"]], "layer": runs[2]["layer"]}
    log(f"threads: stroke ×{out['stroke_speedup']:.2f}, drag ×{out['drag_speedup']:.2f}, identical {identical}")
    return out


def measure_memory(cfg: Config, tmp: pathlib.Path, log) -> dict:
    """Peak memory of connectivity + one slide (2 % active) on the largest sphere, in a fresh process."""
    def arguments(n, name):
        V, F = BM.quad_sphere(n)
        np.save(tmp / f"{name}V.npy", V)
        np.save(tmp / f"{name}F.npy", F)
        h = BM.nearest_vertex(V, SPHERE_POINT)
        edge = float(np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1).mean())
        t = DRAG_DIRECTION - (DRAG_DIRECTION @ V[h]) * V[h]
        return {"V": str(tmp / f"{name}V.npy"), "F": str(tmp / f"{name}F.npy"), "handle": h,
                "radius": BM.radius_for_count(V, h, max(int(0.02 * V.shape[0]), 2)),
                "d": (1.5 * edge * t / np.linalg.norm(t)).tolist()}

    # A small run first, so that a kernel edited since the last run compiles there, not in the measured one.
    _child("memory", arguments(8, "prime"))
    out = _child("memory", arguments(cfg.memory_sphere, "mem"))
    out["mesh"] = f"quad sphere {cfg.memory_sphere}"
    log(f"memory: {out['n_vertices']} vertices, peak {out['rss_peak_mib']:.0f} MiB")
    return out


# ---------------------------------------------------------------------------- targets

def _find(results, mesh_prefix, region):
    for m in results["meshes"]:
        if m["name"] == mesh_prefix:
            for r in m["regions"]:
                if r["region"] == region:
                    return m, r
    return None, None


def _x(v):
    return "—" if v is None else (f"{v:,.0f}×" if v >= 100 else f"{v:.3g}×")


def _t(s):
    """A time in adaptive units."""
    if s is None:
        return "—"
    if s >= 1.0:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{1e3 * s:.3g} ms"
    return f"{1e6 * s:.3g} µs"


def evaluate_targets(results: dict, cfg: Config) -> list[tuple[str, str, str, str]]:
    """Rows (target, required, measured, met) of the targets table."""
    rows = []
    ok = {True: "met", False: "**missed**", None: "not measured"}
    big = f"quad sphere {max(cfg.spheres, default=0)}"
    small_sphere = f"quad sphere {min(cfg.spheres, default=0)}"

    def ratio_row(title, mesh_name, region, geo_min, snap_min):
        m, r = _find(results, mesh_name, region)
        if r is None:
            rows.append((title, f"≥ {geo_min}× geodesic, ≥ {snap_min}× snap", "not in this run", ok[None]))
            return
        g = r["peers"].get("geodesic", {}).get("stroke_ratio")
        s = r["peers"].get("snap", {}).get("stroke_ratio")
        met = None if g is None or s is None else (g >= geo_min and s >= snap_min)
        rows.append((f"{title} ({m['n_vertices']:,} vertices, {r['n_active']:,} active)",
                     f"≥ {geo_min}× geodesic, ≥ {snap_min}× snap",
                     f"{_t(r['stroke'])}: {_x(g)} geodesic, {_x(s)} snap", ok[met]))

    ratio_row(f"stroke, {big}", big, "small", 1000, 30)
    ratio_row("stroke, koala", "koala", "small", 300, 30)

    # Drag per active vertex, over every measured region.
    per = []
    for m in results["meshes"]:
        for r in m["regions"]:
            g = r["peers"].get("geodesic")
            f = r["peers"].get("floor")
            if g and f:
                per.append((m["name"], r, g["per_trace"] / r["drag_per_active"], r["drag"] / f["drag"]))
    if per:
        n_geo = sum(p[2] >= 10 for p in per)
        n_floor = sum(p[3] <= 5 for p in per)
        worst_g = min(per, key=lambda p: p[2])
        worst_f = max(per, key=lambda p: p[3])
        best_f = min(per, key=lambda p: p[3])
        rows.append(("drag, per active vertex", "≥ 10× faster than a geodesic trace; ≤ 5× the floor",
                     f"vs trace: ≥ 10× in {n_geo}/{len(per)} regions, worst {worst_g[2]:.2g}× "
                     f"({worst_g[0]} {worst_g[1]['region']}: {_t(worst_g[1]['drag_per_active'])} vs "
                     f"{_t(worst_g[1]['peers']['geodesic']['per_trace'])}); vs floor: ≤ 5× in {n_floor}/{len(per)}, "
                     f"{best_f[3]:.3g}× to {worst_f[3]:.3g}× the floor",
                     ok[n_geo == len(per) and n_floor == len(per)]))
    else:
        rows.append(("drag, per active vertex", "≥ 10× faster than a geodesic trace; ≤ 5× the floor",
                     "needs the geodesic peer", ok[None]))

    fixed = str(cfg.fixed_count)
    _, ra = _find(results, small_sphere, fixed)
    _, rb = _find(results, big, fixed)
    if ra and rb and small_sphere != big:
        q = max(ra["stroke"], rb["stroke"]) / min(ra["stroke"], rb["stroke"])
        rows.append((f"stroke for {fixed} active on the {small_sphere.split()[-1]} and the {big.split()[-1]} sphere",
                     "≤ 1.5× apart", f"{_t(ra['stroke'])} vs {_t(rb['stroke'])}: {q:.3g}× apart", ok[q <= 1.5]))
    else:
        rows.append((f"stroke for {fixed} active on two sphere sizes", "≤ 1.5× apart", "not in this run", ok[None]))
    got = [(n, r) for n, r in ((small_sphere, ra), (big, rb) if big != small_sphere else (None, None)) if r]
    if got:
        worst = max(r["stroke"] for _, r in got)
        rows.append((f"{fixed} active vertices, per frame (stroke)", "report; budget 2 ms at 24 fps, aim 0.5 ms",
                     ", ".join(f"{_t(r['stroke'])} ({n}, {r['n_active']} active)" for n, r in got),
                     ("budget met" + (", aim met" if worst <= 5e-4 else ", aim missed")) if worst <= 2e-3
                     else "**budget missed**"))
    else:
        rows.append((f"{fixed} active vertices, per frame (stroke)", "report; budget 2 ms, aim 0.5 ms",
                     "not in this run", ok[None]))

    fr = results.get("fresh")
    if fr:
        warm = fr["warm"]["import_and_first_slide"]
        cold = fr.get("cold", {}).get("import_and_first_slide")
        rows.append(("import + first slide in a fresh process, numba cache warm", "≤ 1 s",
                     f"{_t(warm)} warm (interpreter start to result {_t(fr['warm']['since_interpreter'])}); "
                     f"cold cache {_t(cold)}", ok[warm <= 1.0]))
    else:
        rows.append(("import + first slide in a fresh process, numba cache warm", "≤ 1 s", "not in this run", ok[None]))

    mem = results.get("memory")
    if mem:
        rows.append((f"{mem['n_vertices']:,}-vertex mesh: connectivity + one slide", "report peak memory; aim ≤ 1 GiB",
                     f"peak {mem['rss_peak_mib']:.0f} MiB ({mem['rss_peak_mib'] - mem['rss_after_warmup_mib']:.0f} MiB "
                     f"above the warmed-up process); connectivity {_t(mem['connectivity_seconds'])}, "
                     f"slide {_t(mem['slide_seconds'])} ({mem['n_active']:,} active)",
                     ok[mem["rss_peak_mib"] <= 1024] if mem["n_vertices"] >= 900_000 else "not at 1M (--quick)"))
    else:
        rows.append(("1M-vertex mesh: connectivity + one slide", "report peak memory; aim ≤ 1 GiB", "not in this run", ok[None]))

    th = results.get("threads")
    if th:
        rows.append((f"2 threads vs 1 on the large region ({th['mesh']}, {th['n_active']:,} active)",
                     "≥ 1.6×, results identical",
                     f"stroke {_t(th['stroke_1'])} → {_t(th['stroke_2'])} (×{th['stroke_speedup']:.2f}), "
                     f"drag ×{th['drag_speedup']:.2f}; identical: {'yes' if th['identical'] else 'NO'}",
                     ok[th["stroke_speedup"] >= 1.6 and th["identical"]]))
    else:
        rows.append(("2 threads vs 1 on the large region", "≥ 1.6×, results identical", "not in this run", ok[None]))
    return rows


# ---------------------------------------------------------------------------- outputs

def _environment() -> dict:
    def ver(pkg):
        try:
            return importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            return None

    cpu = None
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    git = {}
    try:
        root = HERE.parent
        git["head"] = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                     text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "src"], capture_output=True,
                               text=True, timeout=10).stdout.strip().splitlines()
        git["src_modified"] = len(dirty)
    except (OSError, subprocess.SubprocessError):
        pass
    import numba

    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "python": platform.python_version(),
            "platform": platform.platform(), "cpu": cpu, "cpu_count": os.cpu_count(),
            "numba_threads": numba.get_num_threads(),
            "versions": {p: ver(p) for p in ("numpy", "numba", "potpourri3d", "libigl", "meshslide", "pillow")},
            "meshslide_path": str(pathlib.Path(ms.__file__).parent), "git": git,
            "in_checkout": pathlib.Path(ms.__file__).resolve().is_relative_to(HERE.parent)}


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def write_markdown(results: dict, cfg: Config, path: pathlib.Path) -> str:
    env = results["environment"]
    L = ["# Speed: meshslide against its peers", "",
         f"`python benchmarks/speed.py{' --quick' if cfg.label == 'quick' else ''}` — {env['date']}, "
         f"{env['cpu'] or platform.machine()}, {env['cpu_count']} CPUs, numba threads {env['numba_threads']}, "
         f"Python {env['python']}, " + ", ".join(f"{k} {v}" for k, v in env["versions"].items() if v) + ".",
         (f"meshslide imported from `{env['meshslide_path']}`, not this checkout; " if not env["in_checkout"] else "")
         + f"Code: git {env['git'].get('head', '?')}"
         + (f" with {env['git']['src_modified']} modified files under src/ (work in progress)"
            if env["git"].get("src_modified") else "") + ".",
         "", f"Load before: `{results['load_before']}`  ", f"Load after: `{results['load_after']}`", "",
         "The machine is shared; the ratios are measured in one run, side by side.", ""]
    if results.get("skipped_peers"):
        L += [f"Peers not installed, skipped: {', '.join(results['skipped_peers'])} (`pip install -e \".[bench]\"`).", ""]

    L += ["## Targets", "", "| target | required | measured | |", "| --- | --- | --- | --- |"]
    L += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in results["targets"]]

    L += ["", "## meshslide", "",
          "stroke = `with_positions` + `DeformationSpace` + `displace`; drag = one `displace`; "
          "connectivity (`ms.Mesh`, once per topology) apart.  Medians of the timed runs, which follow untimed "
          f"ones (at least {cfg.warmup}, and at least {cfg.warmup_seconds:g} s of them; the peers' alike); the "
          "fastest run beside them shows the spread on a shared machine.", "",
          "| mesh | vertices | region | active | connectivity | stroke | stroke, fastest run | drag | drag, fastest run "
          "| stroke / active | drag / active |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for m in results["meshes"]:
        for r in m["regions"]:
            L.append(f"| {m['name']} | {m['n_vertices']:,} | {r['region']} | {r['n_active']:,} | {_t(m['connectivity'])} | "
                     f"{_t(r['stroke'])} | {_t(min(r['stroke_runs']))} | {_t(r['drag'])} | {_t(min(r['drag_runs']))} | "
                     f"{_t(r['stroke_per_active'])} | {_t(r['drag_per_active'])} |")

    names = [p for p in ("geodesic", "snap", "floor") if p not in results.get("skipped_peers", [])]
    if names:
        L += ["", "## Against the peers", "",
              "Each peer's time and, in brackets, meshslide's advantage (peer time ÷ meshslide time; below 1× the "
              "peer is faster).  `*`: geodesic traces extrapolated from a random subsample.  *off*: the mean "
              "distance between where the peer and meshslide put a vertex, relative to the mean slide length "
              "(a check that the peers do the same job; it is large where a 3D ball takes in surface that is far "
              "from the handle over the surface, a limb or another component, where no transport is meaningful).",
              "",
              "| mesh | region | active | meshslide stroke | " + " | ".join(f"{n} stroke" for n in names)
              + " | meshslide drag | " + " | ".join(f"{n} drag" for n in names) + " | "
              + " | ".join(f"{n} off" for n in names if n != "floor") + " |",
              "| --- | --- | --- | --- | " + " | ".join("---" for _ in names) + " | --- | "
              + " | ".join("---" for _ in names) + " | " + " | ".join("---" for n in names if n != "floor") + " |"]

        def cell(p, key):
            if p is None:
                return "—"
            star = "*" if p.get("extrapolated") else ""
            return f"{_t(p[key])}{star} ({_x(p[key + '_ratio'])})"

        for m in results["meshes"]:
            for r in m["regions"]:
                ps = [r["peers"].get(n) for n in names]
                offs = []
                for n, p in zip(names, ps):
                    if n == "floor":
                        continue
                    off = None if p is None else p.get("distance_to_meshslide")
                    offs.append("—" if off is None else f"{100 * off:.2g} %")
                L.append(f"| {m['name']} | {r['region']} | {r['n_active']:,} | {_t(r['stroke'])} | "
                         + " | ".join(cell(p, "stroke") for p in ps) + f" | {_t(r['drag'])} | "
                         + " | ".join(cell(p, "drag") for p in ps) + " | " + " | ".join(offs) + " |")

    if any("geodesic" in m["peer_prepare"] or "snap" in m["peer_prepare"] for m in results["meshes"]):
        L += ["", "### What the peers rebuild when the positions change", "",
              "| mesh | snap: normals + AABB tree | geodesic: vector heat solver | geodesic tracer | first transport "
              "from the handle (factors the solver) | transport again | one geodesic trace | runs |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for m in results["meshes"]:
            s = m["peer_prepare"].get("snap", {})
            g = m["peer_prepare"].get("geodesic", {})
            traces = [r["peers"]["geodesic"]["per_trace"] for r in m["regions"] if "geodesic" in r["peers"]]
            parts = g.get("parts", {})
            L.append(f"| {m['name']} | {_t(s.get('seconds'))} | {_t(parts.get('vector heat solver'))} | "
                     f"{_t(parts.get('geodesic tracer'))} | {_t(g.get('transport'))} | {_t(g.get('transport_again'))} | "
                     f"{_t(statistics.median(traces)) if traces else '—'} | {s.get('runs', '—')} / {g.get('runs', '—')} |")

    prof = [(m, r) for m in results["meshes"] for r in m["regions"] if r.get("profile")]
    if prof:
        labels = [s for s, _ in STAGES] + ["other"]
        L += ["", "## Where meshslide's stroke goes (cProfile of one stroke)", "",
              "Seconds by stage (cumulative time of the stage's function; *other* is the rest of the stroke).", "",
              "| mesh | region | active | total | " + " | ".join(labels) + " |",
              "| --- | --- | --- | --- | " + " | ".join("---" for _ in labels) + " |"]
        for m, r in prof:
            st = r["profile"]["stages"]
            L.append(f"| {m['name']} | {r['region']} | {r['n_active']:,} | {_t(r['profile']['total'])} | "
                     + " | ".join(_t(st.get(s)) for s in labels) + " |")
        head = max(prof, key=lambda mr: mr[0]["n_vertices"] * (mr[1]["region"] == "small"))
        top_s = head[1]["profile"]["top_own_time"]
        top_d = head[1].get("drag_profile", {}).get("top_own_time", [])
        L += ["", f"Top functions by own time in one stroke and in one drag, {head[0]['name']}, region "
              f"{head[1]['region']} ({head[1]['n_active']:,} active):", "",
              "| stroke: function | own time | drag: function | own time |", "| --- | --- | --- | --- |"]
        for k in range(max(len(top_s), len(top_d))):
            a = f"`{top_s[k][0]}` | {_t(top_s[k][1])}" if k < len(top_s) else " | "
            b = f"`{top_d[k][0]}` | {_t(top_d[k][1])}" if k < len(top_d) else " | "
            L.append(f"| {a} | {b} |")

    fr = results.get("fresh")
    if fr:
        L += ["", "## A fresh process", "",
              f"`import numpy, meshslide`, `ms.Mesh` and the first `DeformationSpace` + `displace` on the "
              f"{fr['mesh']} ({fr['n_vertices']:,} vertices), then a second slide.  Warm: median of 3 processes "
              "after one that fills the cache; cold: `NUMBA_CACHE_DIR` set to an empty folder.", "",
              "| numba cache | import | connectivity | first slide | import + first slide | interpreter start to result | "
              "second slide | process wall time |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for label, r in (("warm", fr["warm"]), ("cold", fr.get("cold"))):
            if r:
                L.append(f"| {label} | {_t(r['import'])} | {_t(r['connectivity'])} | {_t(r['first_slide'])} | "
                         f"{_t(r['import_and_first_slide'])} | {_t(r['since_interpreter'])} | {_t(r['second_slide'])} | "
                         f"{_t(r['process_wall'])} |")
    th = results.get("threads")
    if th:
        L += ["", "## Threads", "",
              f"{th['mesh']}, large region ({th['n_active']:,} active), `NUMBA_NUM_THREADS` 1 and 2 in fresh "
              f"processes, two at each count taking turns, their runs pooled (threading layer {th['layer']}); "
              "outputs (positions, faces, face coordinates of a stroke and of a drag) compared byte for byte.", "",
              "| threads | stroke | drag |", "| --- | --- | --- |",
              f"| 1 | {_t(th['stroke_1'])} | {_t(th['drag_1'])} |", f"| 2 | {_t(th['stroke_2'])} | {_t(th['drag_2'])} |",
              f"| speed-up | ×{th['stroke_speedup']:.2f} | ×{th['drag_speedup']:.2f} |", "",
              f"Identical: {'yes' if th['identical'] else 'NO'}."]
    mem = results.get("memory")
    if mem:
        L += ["", "## Memory", "",
              f"{mem['mesh']} ({mem['n_vertices']:,} vertices, {mem['n_faces']:,} quads) in a fresh process: "
              "`ms.Mesh` then `ms.slide` (2 % active), after a warm-up slide on a cube (a small run before it "
              "compiles any kernel edited since the cache was filled).  The peak is Linux's `VmHWM`: `ru_maxrss` "
              "would report the forking parent's size, since it survives `exec`.", "",
              "| | after import + warm-up | after loading the arrays | after connectivity | after the slide |",
              "| --- | --- | --- | --- | --- |",
              f"| peak so far (`VmHWM`) | {mem['rss_after_warmup_mib']:.0f} MiB | {mem['rss_after_load_mib']:.0f} MiB | "
              f"{mem['rss_after_connectivity_mib']:.0f} MiB | {mem['rss_peak_mib']:.0f} MiB |"]
        if mem.get("now_after_slide_mib") is not None:
            L.append(f"| current (`VmRSS`) | {mem['now_after_warmup_mib']:.0f} MiB | {mem['now_after_load_mib']:.0f} MiB | "
                     f"{mem['now_after_connectivity_mib']:.0f} MiB | {mem['now_after_slide_mib']:.0f} MiB |")
    if __doc__ and "What is timed" in __doc__:
        L += ["", "## How it is measured", "", "What is timed" + __doc__.split("What is timed", 1)[1].rstrip()]
    text = "\n".join(L) + "\n"
    _atomic_write(path, text.encode())
    return text


def _atomic_write(path: pathlib.Path, data: bytes) -> None:
    """Write ``data`` whole or not at all (meshslide's own atomic writes), making the folder first."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as f:
        f.write(data)


def _ascii(text: str) -> str:
    """Pillow's default font has no µ or ×."""
    return text.replace("µ", "u").replace("×", "x").replace("→", "->")


def write_plot(results: dict, path: pathlib.Path) -> bool:
    """Two panels of horizontal bars, log scale, drawn with Pillow: the strokes, and the drag
    per active vertex.  Returns False (and draws nothing) without Pillow."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError:
        return False
    series = [("meshslide", (31, 119, 180)), ("snap", (255, 127, 14)), ("geodesic", (44, 160, 44)),
              ("floor", (150, 150, 150))]
    strokes, per_vertex = [], []
    for m in results["meshes"]:
        for r in m["regions"]:
            label = f"{m['name']}, {r['region']} ({r['n_active']:,} active)"
            A = r["n_active"]
            strokes.append((label, {"meshslide": r["stroke"],
                                    **{n: p["stroke"] for n, p in r["peers"].items()}}))
            per_vertex.append((label, {"meshslide": r["drag"] / A,
                                       **{n: p["drag"] / A for n, p in r["peers"].items()}}))
    if not strokes:
        return False
    try:
        font = ImageFont.load_default(size=14)
        small = ImageFont.load_default(size=12)
    except TypeError:  # Pillow < 10.1
        font = small = ImageFont.load_default()
    bar, gap, left, right, head, foot = 9, 10, 330, 40, 56, 40
    group = bar * len(series) + gap
    panel = head + group * len(strokes) + foot
    W, H = 1100, 40 + 2 * panel
    img = Image.new("RGB", (W, H), "white")
    g = ImageDraw.Draw(img)
    lx = 10
    for name, color in series:
        g.rectangle([lx, 14, lx + 12, 26], fill=color)
        g.text((lx + 16, 12), name, fill="black", font=small)
        lx += 110

    def draw(rows, top, title):
        vals = [v for _, d in rows for v in d.values() if v > 0]
        lo = 10.0 ** np.floor(np.log10(min(vals)))
        hi = 10.0 ** np.ceil(np.log10(max(vals)))
        x0, x1 = left, W - right
        span = max(np.log10(hi) - np.log10(lo), 1.0)

        def X(v):
            return x0 + (x1 - x0) * (np.log10(v) - np.log10(lo)) / span

        g.text((10, top + 10), _ascii(title), fill="black", font=font)
        y_axis = top + head + group * len(rows)
        dec = lo
        while dec <= hi * 1.0001:
            x = X(dec)
            g.line([x, top + head - 4, x, y_axis], fill=(220, 220, 220))
            g.text((x - 18, y_axis + 5), _ascii(_t(dec)), fill="black", font=small)
            dec *= 10.0
        for i, (label, d) in enumerate(rows):
            y = top + head + i * group
            g.text((10, y + 2), _ascii(label), fill="black", font=small)
            for k, (name, color) in enumerate(series):
                if d.get(name, 0) > 0:
                    yy = y + k * bar
                    g.rectangle([x0, yy, max(X(d[name]), x0 + 1), yy + bar - 2], fill=color)
        g.line([x0, top + head - 4, x0, y_axis], fill="black")

    draw(strokes, 30, "Stroke: positions changed, then slid (log scale; lower is better)")
    draw(per_vertex, 30 + panel, "Drag per active vertex (geodesic: one trace; log scale)")
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as f:
        img.save(f, format="PNG")
    return True


# ---------------------------------------------------------------------------- driver

def run(cfg: Config, out_dir: pathlib.Path = RESULTS, log=print) -> dict:
    """Measure everything ``cfg`` asks for, write ``speed.md``, ``speed.json``, ``speed.png``; return the results."""
    available = BP.available()
    results = {"config": dataclasses.asdict(cfg), "load_before": _uptime(), "environment": _environment(),
               "skipped_peers": [p for p in cfg.peers if not available.get(p)], "meshes": []}
    if results["skipped_peers"]:
        log(f"peers not installed, skipped: {', '.join(results['skipped_peers'])}")
    for n in cfg.spheres:
        results["meshes"].append(measure_mesh(sphere_workload(n), cfg, available, log))
    for name in cfg.real:
        results["meshes"].append(measure_mesh(real_workload(name), cfg, available, log))
    if cfg.subprocess:
        with tempfile.TemporaryDirectory(prefix="meshslide-bench-") as tmp:
            tmp = pathlib.Path(tmp)
            results["fresh"] = measure_fresh(cfg, tmp, log)
            results["threads"] = measure_threads(cfg, tmp, log)
            results["memory"] = measure_memory(cfg, tmp, log)
    results["load_after"] = _uptime()
    results["targets"] = evaluate_targets(results, cfg)
    out_dir = pathlib.Path(out_dir)
    write_markdown(results, cfg, out_dir / "speed.md")
    _atomic_write(out_dir / "speed.json", json.dumps(results, indent=1, default=float).encode())
    results["plot"] = write_plot(results, out_dir / "speed.png") if cfg.plot else False
    return results


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--quick", action="store_true", help="a fast subset: two small spheres, koala, no cold start")
    ap.add_argument("--out", type=pathlib.Path, default=RESULTS, help="folder for speed.md/.json/.png")
    ap.add_argument("--no-subprocess", action="store_true", help="skip the fresh-process, thread and memory runs")
    ap.add_argument("--cold", action=argparse.BooleanOptionalAction, default=None,
                    help="also time a cold numba cache (about a minute; default on, off with --quick)")
    ap.add_argument("--no-profile", action="store_true", help="skip the cProfile stage breakdown")
    ap.add_argument("--threads", type=int, default=None,
                    help="numba threads for the in-process runs (default: numba's, one per core)")
    a = ap.parse_args(argv)
    if a.threads is not None:
        import numba

        numba.set_num_threads(a.threads)
    cfg = dataclasses.replace(QUICK if a.quick else FULL)
    if a.no_subprocess:
        cfg.subprocess = False
    if a.cold is not None:
        cfg.cold = a.cold
    if a.no_profile:
        cfg.profile = False
    t0 = time.perf_counter()
    results = run(cfg, a.out, log=lambda s: print(s, flush=True))
    print()
    for row in results["targets"]:
        print(" | ".join(row))
    print(f"\nwrote {a.out / 'speed.md'}, speed.json" + (", speed.png" if results["plot"] else "")
          + f" in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
