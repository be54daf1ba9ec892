"""The fast-marching fronts alone, this checkout against another version of meshslide,
side by side in one process: ``region.surface_distances`` (the surface region's front,
to 1.5 times the region's radius) and ``transport.upwind_transport`` (the front carrying
frames over the active vertices).

Run: ``python benchmarks/ab_fronts.py BASE_SRC [--calls N]`` (``BASE_SRC`` as for
``ab_stroke.py``, whose workloads and copy of the other package it takes).  Both results
are checked equal first; then the calls take turns, each timed on the wall clock (the
upwind transport's seeds are normal curves walked in parallel).  Prints the minimum
and the median of each and their ratios this / base.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import statistics
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.append(str(HERE))

import ab_stroke as AB  # noqa: E402

import meshslide as ms  # noqa: E402


def fronts(pkg, V, faces, handle, count):
    """The two fronts of ``pkg`` on the workload, as calls of no argument."""
    region = importlib.import_module(pkg.__name__ + ".core.region")
    transport = importlib.import_module(pkg.__name__ + ".core.transport")
    mesh, r, _ = AB._setup(pkg, V, faces, handle, count)
    space = pkg.DeformationSpace(mesh, handle, r, transport="upwind")
    a1, a2 = space.region_bases[0]
    P, arrays, N, active = mesh.vertices, mesh.topology.arrays, mesh.vertex_normals, space.active
    return {"surface": lambda: region.surface_distances(P, arrays, handle, 1.5 * r),
            "upwind": lambda: transport.upwind_transport(mesh, N, handle, a1, a2, active, 2.0)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("base", type=pathlib.Path, help="folder holding the other version's meshslide package")
    ap.add_argument("--calls", type=int, default=151)
    args = ap.parse_args(argv)
    with AB.base_package(args.base) as base:
        for label, V, faces, h, count in AB.workloads():
            this, other = fronts(ms, V, faces, h, count), fronts(base, V, faces, h, count)
            for what in this:
                a, b = this[what](), other[what]()
                assert all(np.array_equal(x, y) for x, y in zip(a, b)), f"the {what} fronts differ"
            runs = {f"this {k}": f for k, f in this.items()} | {f"base {k}": f for k, f in other.items()}
            times = {k: [] for k in runs}
            keys = list(runs)
            for i in range(args.calls):
                for k in (keys if i % 2 == 0 else keys[::-1]):
                    t0 = time.perf_counter()
                    runs[k]()
                    times[k].append(time.perf_counter() - t0)
            print(f"\n{label} ({args.calls} calls each, taking turns)")
            for what in this:
                tm, tb = times[f"this {what}"], times[f"base {what}"]
                print(f"  {what:<8} this {1e3 * min(tm):7.3f} / {1e3 * statistics.median(tm):7.3f} ms   "
                      f"base {1e3 * min(tb):7.3f} / {1e3 * statistics.median(tb):7.3f} ms (min / median)   "
                      f"{min(tm) / min(tb):5.3f}x / {statistics.median(tm) / statistics.median(tb):5.3f}x base")


if __name__ == "__main__":
    main()
