"""A default stroke of this checkout against another version of meshslide, side by side
in one process.

Run: ``python benchmarks/ab_stroke.py BASE_SRC [--rounds N]``, where ``BASE_SRC`` is a
folder holding the other version's ``meshslide`` package (for the main branch:
``git archive main src | tar -x -C /tmp/base`` and ``/tmp/base/src``).  That package is
copied under the name ``meshslide_base`` into a temporary folder (its imports are all
relative, so it runs as it is) and both are warmed up; then the two take turns, stroke
for stroke, so that both see the same load on a shared machine.  A stroke is what
``speed.py`` times: ``mesh.with_positions(P)``, ``DeformationSpace(mesh, handle, r)``,
``displace(d)``, with the positions alternating between two read-only copies.

The workloads: 4.4k active vertices on the 221k-vertex quad sphere (speed.py's handle) and
1k on the koala.  Prints the medians and their ratio this / base, for the stroke and for a
drag (one space displaced again and again); and, for this checkout, each transport's
stroke beside the default's.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import pathlib
import shutil
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.append(str(HERE))

import bench_meshes as BM  # noqa: E402

import meshslide as ms  # noqa: E402
from meshslide.core import transports as T  # noqa: E402

SPHERE_POINT = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)  # as speed.py's


def workloads():
    V, F = BM.quad_sphere(192)
    yield "quad sphere 192, 4.4k active", V, F, BM.nearest_vertex(V, SPHERE_POINT), 4400
    path, point = BM.REAL_MESHES["koala"]
    m = ms.load(path)
    yield "koala, 1k active", np.array(m.vertices), m, BM.nearest_vertex(m.vertices, point), 1000


def _setup(pkg, V, faces, handle, count):
    """The workload's mesh in ``pkg``, the region's radius and the drag vector."""
    mesh = pkg.Mesh(V, faces) if not isinstance(faces, ms.Mesh) else pkg.Mesh.from_arrays(
        V, np.diff(faces.face_offsets), faces.face_vertices)
    r = BM.radius_for_count(V, handle, count)
    n = mesh.vertex_normals[handle]
    t = np.array([1.0, 0.3, -0.2]) - (np.array([1.0, 0.3, -0.2]) @ n) * n
    return mesh, r, 1.5 * mesh.mean_edge_length * t / np.linalg.norm(t)


def stroke_fn(pkg, V, faces, handle, count, options):
    mesh, r, d = _setup(pkg, V, faces, handle, count)
    frames = BM.stroke_frames(V)
    calls = [0]

    def stroke():
        calls[0] += 1
        return pkg.DeformationSpace(mesh.with_positions(frames[calls[0] % 2]), handle, r, **options).displace(d)

    return stroke


def drag_fn(pkg, V, faces, handle, count):
    """A drag: one space, displaced again and again (two displacements in turn), as the
    brush does between mouse-down and mouse-up."""
    mesh, r, d = _setup(pkg, V, faces, handle, count)
    space = pkg.DeformationSpace(mesh, handle, r)
    calls = [0]

    def drag():
        calls[0] += 1
        return space.displace(d * (1.0 + 0.25 * (calls[0] % 2)))

    return drag


def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


@contextlib.contextmanager
def base_package(src: pathlib.Path):
    """The other version's ``meshslide`` (in the folder ``src``) imported as
    ``meshslide_base`` from a copy in a temporary folder (its imports are all relative, so
    it runs as it is), the copy removed afterwards."""
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="meshslide-ab-"))
    try:
        shutil.copytree(src / "meshslide", tmp / "meshslide_base",
                        ignore=shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc"))
        sys.path.insert(0, str(tmp))
        print(f"this: {pathlib.Path(ms.__file__).parent}   base: {src / 'meshslide'}")
        yield importlib.import_module("meshslide_base")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("base", type=pathlib.Path, help="folder holding the other version's meshslide package")
    ap.add_argument("--rounds", type=int, default=41)
    args = ap.parse_args(argv)
    with base_package(args.base) as base:
        for label, V, faces, h, count in workloads():
            runs = {"this": stroke_fn(ms, V, faces, h, count, {}),
                    "base": stroke_fn(base, V, faces, h, count, {}),
                    "this, drag": drag_fn(ms, V, faces, h, count),
                    "base, drag": drag_fn(base, V, faces, h, count)}
            for name in T.TRANSPORTS:
                if name != T.DEFAULT_TRANSPORT and name not in ("paper", "normal-curve"):
                    runs[f"this, {name}"] = stroke_fn(ms, V, faces, h, count, {"transport": name})
            for fn in runs.values():  # compile and warm up
                for _ in range(3):
                    fn()
            times = {k: [] for k in runs}
            keys = list(runs)
            for i in range(args.rounds):
                order = keys if i % 2 == 0 else keys[::-1]
                for k in order:
                    times[k].append(timed(runs[k]))
            med = {k: statistics.median(v) for k, v in times.items()}
            print(f"\n{label} ({args.rounds} rounds, taking turns)")
            for k, v in med.items():
                ref = med["base, drag"] if k.endswith("drag") else med["base"]
                print(f"  {k:<22} {1e3 * v:8.2f} ms   {v / ref:5.2f}x base{' drag' if k.endswith('drag') else ''}")


if __name__ == "__main__":
    main()
