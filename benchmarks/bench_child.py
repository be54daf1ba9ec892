"""The parts of the speed benchmark that need a fresh process of their own.

``python benchmarks/bench_child.py MODE JSON-ARGS`` prints one JSON line.  Only the
standard library is imported at module level, so that ``first-call`` times the import
of numpy and meshslide too.

Modes
-----
``first-call``
    Import meshslide, build a mesh from an ``.npz`` (``V``, ``F``), build a
    :class:`~meshslide.DeformationSpace` and displace once; then a second slide for
    comparison.  Run by the parent with the numba cache warm, and with
    ``NUMBA_CACHE_DIR`` pointing at an empty folder (cold: everything compiles).
``threads``
    Strokes and drags on a mesh from an ``.npz`` at the thread count set by the parent
    (``NUMBA_NUM_THREADS``); writes the results to an ``.npz`` so that the parent can
    compare them bit for bit across thread counts.
``memory``
    Peak resident memory (``VmHWM``, see :func:`_maxrss_mib`) for connectivity plus one
    slide of a large mesh from ``.npy`` files, after a warm-up slide on a tiny mesh.
"""

from __future__ import annotations

import json
import sys
import time

T_START = time.perf_counter()


def _proc_status_mib(key: str) -> float | None:
    """A memory line of ``/proc/self/status`` (Linux) in MiB, or None."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def _maxrss_mib() -> float:
    """The peak resident set of this process.

    Linux's ``ru_maxrss`` survives ``exec``: a child forked from a large parent reports
    the parent's size (here the benchmark with its peers loaded, 1.4 GiB).  ``VmHWM``,
    the high-water mark of this process's own memory map, does not, so it is used
    where there is a ``/proc``; ``ru_maxrss`` elsewhere.
    """
    hwm = _proc_status_mib("VmHWM")
    if hwm is not None:
        return hwm
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / (1024.0 * 1024.0) if sys.platform == "darwin" else r / 1024.0  # bytes on macOS, KiB on Linux


def _rss_now_mib() -> float | None:
    """The current resident set (Linux ``VmRSS``), or None where /proc is missing."""
    return _proc_status_mib("VmRSS")


def first_call(args: dict) -> dict:
    t0 = time.perf_counter()
    import numpy as np

    import meshslide as ms

    t1 = time.perf_counter()
    data = np.load(args["mesh"])
    t2 = time.perf_counter()
    mesh = ms.Mesh(data["V"], data["F"])
    t3 = time.perf_counter()
    space = ms.DeformationSpace(mesh, int(args["handle"]), float(args["radius"]))
    res = space.displace(np.asarray(args["d"], np.float64))
    t4 = time.perf_counter()
    m2 = mesh.with_positions(res.positions)
    ms.DeformationSpace(m2, int(args["handle"]), float(args["radius"])).displace(np.asarray(args["d"], np.float64))
    t5 = time.perf_counter()
    return {"since_interpreter": t4 - T_START, "import": t1 - t0, "load_npz": t2 - t1, "connectivity": t3 - t2,
            "first_slide": t4 - t3, "import_and_first_slide": (t1 - t0) + (t4 - t2), "second_slide": t5 - t4,
            "n_active": int(space.n_active)}


def threads(args: dict) -> dict:
    import os

    import numpy as np
    import numba

    import bench_meshes  # beside this file, on the path as the script's folder
    import meshslide as ms

    data = np.load(args["mesh"])
    mesh = ms.Mesh(data["V"], data["F"])
    h, r, d = int(args["handle"]), float(args["radius"]), np.asarray(args["d"], np.float64)
    P = np.array(mesh.vertices)
    frames = bench_meshes.stroke_frames(P)  # as the in-process runs hand them over
    calls = [0]

    def stroke():
        calls[0] += 1
        return ms.DeformationSpace(mesh.with_positions(frames[calls[0] % 2]), h, r).displace(d)

    stroke()  # warm up (load the kernels)
    strokes, drags = [], []
    for _ in range(int(args.get("repeats", 5))):
        t0 = time.perf_counter()
        res = stroke()
        strokes.append(time.perf_counter() - t0)
    space = ms.DeformationSpace(mesh.with_positions(P.copy()), h, r)
    space.displace(d)
    for _ in range(int(args.get("repeats", 5))):
        t0 = time.perf_counter()
        res2 = space.displace(d)
        drags.append(time.perf_counter() - t0)
    np.savez(args["out"], positions=res.positions, face=res.face, face_coords=res.face_coords,
             drag_positions=res2.positions, drag_face=res2.face, drag_face_coords=res2.face_coords)
    return {"threads": int(numba.get_num_threads()), "env": os.environ.get("NUMBA_NUM_THREADS"),
            "layer": numba.threading_layer(), "stroke": strokes, "drag": drags, "n_active": int(res.active.size)}


def memory(args: dict) -> dict:
    import numpy as np

    import meshslide as ms

    # Warm up on a tiny closed quad mesh (a cube) so the kernels are loaded before measuring.
    cube_v = np.array([[x, y, z] for z in (-1.0, 1.0) for y in (-1.0, 1.0) for x in (-1.0, 1.0)])
    cube_f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    ms.slide(ms.Mesh(cube_v, cube_f), 0, [0.1, 0.0, 0.0], radius=1.5)
    rss_warm, now_warm = _maxrss_mib(), _rss_now_mib()
    V = np.load(args["V"])
    F = np.load(args["F"])
    rss_loaded, now_loaded = _maxrss_mib(), _rss_now_mib()
    t0 = time.perf_counter()
    mesh = ms.Mesh(V, F)
    t1 = time.perf_counter()
    rss_connectivity, now_connectivity = _maxrss_mib(), _rss_now_mib()
    res = ms.slide(mesh, int(args["handle"]), np.asarray(args["d"], np.float64), radius=float(args["radius"]))
    t2 = time.perf_counter()
    rss_slide, now_slide = _maxrss_mib(), _rss_now_mib()
    return {"n_vertices": int(mesh.n_vertices), "n_faces": int(mesh.n_faces), "n_active": int(res.active.size),
            "rss_after_warmup_mib": rss_warm, "rss_after_load_mib": rss_loaded,
            "rss_after_connectivity_mib": rss_connectivity, "rss_peak_mib": rss_slide,
            "now_after_warmup_mib": now_warm, "now_after_load_mib": now_loaded,
            "now_after_connectivity_mib": now_connectivity, "now_after_slide_mib": now_slide,
            "connectivity_seconds": t1 - t0, "slide_seconds": t2 - t1}


MODES = {"first-call": first_call, "threads": threads, "memory": memory}


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2 or argv[0] not in MODES:
        raise SystemExit(f"usage: bench_child.py {{{','.join(MODES)}}} JSON-ARGS")
    out = MODES[argv[0]](json.loads(argv[1]))
    sys.stdout.write("\n" + json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
