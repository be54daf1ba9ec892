"""The deformer's figures in docs/deformer.md: the cost of a frame, and bakes on Dask.

    python examples/benchmark_bake.py [--frames 48] [--repeat 3]

1. Cost (the paper, §4: "less than 5% drop in frame rate while deforming 500
   vertices"): the whole ICT head (tests/data/generic_neutral_mesh.obj, 26,719
   vertices) nodding over 24 frames in a USD crate file, one slider of about 500
   active vertices.  Per frame: reading the points (and the locators) from the stage,
   the slide (per-frame mode: normals, deformation space and displacement on that
   frame's surface; rest mode: the displacement on the rest pose and its sliding map
   evaluated on the frame), and writing the frame's points (a time sample in the
   layer plus its share of exporting the layer).
2. Scale: the 48-frame sample shot (examples/brow_slide.toml) baked in this process,
   on a local Dask cluster of 1 worker and of 2 workers (wall time of the bake, the
   cluster started and warmed beforehand; its start-up is given apart), and whether
   every output file is byte-identical.

Writes examples/benchmark_results.md and prints it.  Timings on a shared machine are
noisy: each is the median (cost) or the best (scale) of --repeat runs.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # the cost is measured on one thread (before numba is imported)

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent


def cost(tmp: pathlib.Path, n_frames: int = 24, radius: float = 2.55):
    from pxr import Sdf, Usd, UsdGeom, Vt

    import meshslide as ms
    from meshslide.deform import Deformer, parse_rig
    from meshslide.deform.sample import sample_motion

    head = ms.load(ROOT / "tests" / "data" / "generic_neutral_mesh.obj")
    frames, _, _ = sample_motion(head.vertices, head.vertex_normals, n_frames)
    stage = Usd.Stage.CreateInMemory()
    m = UsdGeom.Mesh.Define(stage, "/head")
    m.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(head.face_sizes, np.int32)))
    m.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(head.face_vertices, np.int32)))
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(head.vertices, np.float32)))
    for i in range(n_frames):
        m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(frames[i]), i + 1.0)
    path = tmp / "head_anim.usdc"
    stage.GetRootLayer().Export(str(path))
    rig = {"mesh": "/head", "slider": [{"handle": 4234, "radius": radius, "start": [0, 0, 0],
                                        "end": {"keys": [[1, 0, 0, 0], [n_frames, 0, 0.8, 0]]}}]}
    per_frame = Deformer(parse_rig(rig), str(path))
    rest = Deformer(parse_rig({**rig, "mode": "rest"}), str(path))
    times = per_frame.times()
    per_frame.frame(times[0]), rest.frame(times[0])  # compile / load the kernels, build the rest space
    rows = {k: [] for k in ("read", "slide", "space", "slide_rest", "write")}
    active = []

    def timed(key, fn):
        w, c = time.perf_counter(), time.thread_time()
        out = fn()
        rows[key].append((time.thread_time() - c, time.perf_counter() - w))
        return out

    for t in times:
        P, D = timed("read", lambda: (per_frame.animation.points32(t), per_frame.displacements(t)))
        # The deformer's slide on this frame (its frame() less the reading it does itself):
        fr = timed("slide", lambda: per_frame.frame(t))
        rows["slide"][-1] = tuple(x - y for x, y in zip(rows["slide"][-1], rows["read"][-1]))
        active.append(fr.active.size)
        # The engine's part alone: the space and displacement on the frame's mesh (normals
        # round the region only), without the deformer's bookkeeping.
        P64 = P.astype(np.float64)
        P64.setflags(write=False)
        timed("space", lambda: ms.DeformationSpace.from_handles(per_frame.mesh.with_positions(P64),
                                                                list(per_frame.handles)).displace(D))
        timed("slide_rest", lambda: rest.frame(t))
        rows["slide_rest"][-1] = tuple(x - y for x, y in zip(rows["slide_rest"][-1], rows["read"][-1]))
    # Writing: every frame's points as a time sample of a layer holding the mesh, then the export.
    layer = Sdf.Layer.CreateAnonymous(".usdc")
    layer.TransferContent(stage.GetRootLayer())
    pts = per_frame.frame(times[0]).points32()
    attr = Sdf.Path("/head.points")

    def write_all():
        for t in times:
            layer.SetTimeSample(attr, t, Vt.Vec3fArray.FromNumpy(pts))
        layer.Export(str(tmp / "head_out.usdc"))

    timed("write", write_all)
    out = {"vertices": head.n_vertices, "active": int(np.median(active)), "frames": len(times)}
    for k, v in rows.items():
        cpu, wall = zip(*v)
        scale = 1e3 / (len(times) if k == "write" else 1)
        out[k] = (statistics.median(cpu) * scale, statistics.median(wall) * scale)
    return out


def _burn(n: int) -> float:
    """A pure-Python CPU task: the control for what parallelism the machine offers right now."""
    x = 0
    for i in range(n):
        x += i * i
    return float(x)


def scale(tmp: pathlib.Path, n_frames: int, repeat: int):
    """Serial, 1-worker and 2-worker bakes, interleaved (so a change in the machine's other load
    hits all three alike); the best of ``repeat`` of each."""
    import contextlib

    import distributed

    from meshslide.deform import bake, make_sample

    stage, rig = make_sample(tmp / "shot", n_frames)
    outs = {}
    with contextlib.ExitStack() as stack:
        clients, starts = {}, {}
        for n in (1, 2):
            t0 = time.perf_counter()
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0", env={"NUMBA_NUM_THREADS": "1"}))
            clients[n] = stack.enter_context(distributed.Client(cluster))
            starts[n] = time.perf_counter() - t0
            bake(rig, stage, tmp / f"warm{n}.usdc", frames=[1.0, 2.0, 3.0, 4.0], client=clients[n])  # kernels, stage
        ways = {"serial": dict(serial=True), "dask1": dict(client=clients[1]), "dask2": dict(client=clients[2])}
        best = {k: (float("inf"), float("inf")) for k in ways}
        control = {1: float("inf"), 2: float("inf")}
        for k in range(repeat):
            for name, options in ways.items():
                out = tmp / f"{name}_{k}.usdc"
                t0 = time.perf_counter()
                r = bake(rig, stage, out, **options)
                best[name] = min(best[name], (time.perf_counter() - t0, r.compute_seconds))
                outs[name] = out
            for n in (1, 2):
                t0 = time.perf_counter()
                clients[n].gather(clients[n].map(_burn, [2_000_000] * 8, pure=False))
                control[n] = min(control[n], time.perf_counter() - t0)
    rows = [("in this process (serial)", "", *best["serial"]),
            ("local Dask cluster, 1 worker", f"{starts[1]:.1f} s", *best["dask1"]),
            ("local Dask cluster, 2 workers", f"{starts[2]:.1f} s", *best["dask2"])]
    ref = outs["serial"].read_bytes()
    same = all(p.read_bytes() == ref for p in outs.values())
    return rows, same, os.path.getsize(outs["serial"]), control[1] / control[2]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=48)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--out", default=str(HERE / "benchmark_results.md"))
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        c = cost(tmp)
        rows, same, size, control = scale(tmp, args.frames, args.repeat)
    io = c["read"][0] + c["write"][0]
    lines = [
        "# The deformer's figures (examples/benchmark_bake.py)",
        "",
        f"Machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end of the run; Python "
        f"{sys.version.split()[0]}.",
        "",
        f"## Cost of a frame: the ICT head, {c['vertices']:,} vertices, {c['active']} active, {c['frames']} frames",
        "",
        "Median per frame; CPU time of the one thread doing it (numba on 1 thread), which other load on the "
        "machine barely changes, and wall time.",
        "",
        "| step | CPU ms | wall ms |",
        "| --- | --- | --- |",
        f"| read the frame's points and locators from the USD crate file | {c['read'][0]:.2f} | {c['read'][1]:.2f} |",
        f"| write the frame's points (a time sample + its share of the export) | {c['write'][0]:.2f} | {c['write'][1]:.2f} |",
        f"| slide, per-frame mode (normals, space and displacement on the frame) | {c['slide'][0]:.2f} | {c['slide'][1]:.2f} |",
        f"| of which the engine: space and displacement (normals round the region only) | {c['space'][0]:.2f} | "
        f"{c['space'][1]:.2f} |",
        f"| slide, rest mode (displacement on the rest pose, its map evaluated on the frame) | {c['slide_rest'][0]:.2f} | "
        f"{c['slide_rest'][1]:.2f} |",
        "",
        f"CPU time: the per-frame slide is {c['slide'][0] / io:.1f}x the frame's read + write "
        f"({100 * c['slide'][0] / (io + c['slide'][0]):.0f} % of read + slide + write), its space and displacement "
        f"alone {c['space'][0] / io:.1f}x, rest mode's "
        f"{c['slide_rest'][0] / io:.1f}x ({100 * c['slide_rest'][0] / (io + c['slide_rest'][0]):.0f} %).",
        "",
        f"## A bake of the {args.frames}-frame sample shot (9,409 vertices, two sliders; best of {args.repeat})",
        "",
        "| where | cluster start-up | bake wall time | of which the frames | speed-up over 1 worker (bake / frames) |",
        "| --- | --- | --- | --- | --- |",
    ]
    one = next(r for r in rows if r[0].endswith("1 worker"))
    for name, start, t, tf in rows:
        sp = f"{one[2] / t:.2f}x / {one[3] / tf:.2f}x" if "Dask" in name else ""
        lines.append(f"| {name} | {start} | {t:.2f} s | {tf:.2f} s | {sp} |")
    lines += ["", f"Control, run interleaved with the bakes: eight pure-Python CPU tasks on the same clusters ran "
                  f"{control:.2f}x as fast on 2 workers as on 1 (what the machine's other load left of its second core).",
              "", f"Every output file byte-identical ({size:,} bytes): {'yes' if same else 'NO'}.", ""]
    text = "\n".join(lines)
    pathlib.Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
