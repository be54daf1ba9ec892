"""A parallel kernel and its serial twin (meshslide._jit.ParallelKernel): which one a call
runs, and that the two give the same bits."""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np

import meshslide as ms
from meshslide import _jit, warmup
from meshslide.core import charts, displace, fan, geodesic_fan, trace, transport
from meshslide.mesh import normals

ROOT = pathlib.Path(__file__).resolve().parents[1]
TWINS = [normals._fill_normals, displace.locate_targets, transport._fan_frames, trace.trace_steps, fan.plan_fan,
         fan.walk_fan, geodesic_fan._geodesic_frames, charts.build_ring_charts]


def _env(cache):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MESHSLIDE_COMPILE_PROCESSES="0")
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_every_parallel_kernel_has_a_serial_twin_of_the_same_function():
    assert set(map(id, TWINS)) <= set(map(id, _jit.parallel_kernels()))
    for k in TWINS:
        assert isinstance(k, _jit.ParallelKernel)
        assert k.parallel.py_func is k.serial.py_func is k.__wrapped__
        assert k.parallel.targetoptions["parallel"] and not k.serial.targetoptions.get("parallel")
        assert _jit.kernel_name(k.serial) == _jit.kernel_name(k.parallel) + ":serial"
        assert warmup._dispatcher(_jit.kernel_name(k.serial)) is k.serial
        assert warmup._dispatcher(_jit.kernel_name(k.parallel)) is k.parallel
    # The launch cost is measured on a parallel loop itself, never on a twin.
    assert not isinstance(_jit._wake, _jit.ParallelKernel) and _jit._wake.targetoptions["parallel"]


def _every_twin_once(path):
    """Results of runs that call every parallel kernel (normals, charts, locate, the fan and
    geodesic transports, the trace of a slide in parts)."""
    out = {}
    m = ms.load(path)  # a mesh of its own: its normals are computed again
    out["normals"] = m.vertex_normals
    h = m.n_vertices // 3
    out["local normals"], out["local face normals"] = normals.local_normals(m.vertices, m.topology,
                                                                            np.arange(h, h + 40))
    d = 2.0 * m.mean_edge_length * np.array([0.6, 0.8, 0.0])
    for t in ("geodesic", "fan"):
        r = ms.DeformationSpace(m, h, 6.0 * m.mean_edge_length, transport=t).displace(d)
        out[f"{t} positions"], out[f"{t} coords"] = r.positions, r.face_coords
    r = ms.slide(m, h, 3.0 * d, 6.0 * m.mean_edge_length, steps=3)
    out["parts"] = r.positions
    return out


def _mode(serial: bool):
    for k in TWINS:
        k._parallel_ready = not serial
        k._serial_until = np.inf if serial else -np.inf
        if not serial:
            k.compile_parallel()


def test_the_serial_twins_give_the_parallel_kernels_bits():
    mesh = ROOT / "tests" / "data" / "spot_quadrangulated.obj"
    saved = [(k._parallel_ready, k._serial_until) for k in TWINS]
    try:
        _mode(serial=True)
        serial = _every_twin_once(mesh)
        ran_serial = {k.__name__ for k in TWINS if k.serial.overloads}
        _mode(serial=False)
        parallel = _every_twin_once(mesh)
    finally:
        for k, (ready, until) in zip(TWINS, saved):
            k._parallel_ready, k._serial_until = ready, until
    assert ran_serial == {k.__name__ for k in TWINS}  # every twin ran
    for key in serial:
        assert np.array_equal(serial[key], parallel[key]), key


_WHICH = r"""
import json, sys
import meshslide as ms
from meshslide import _jit, warmup
from meshslide.mesh import normals
import numpy as np
_jit.serial_first = sys.argv[2] == "serial-first"
k = normals._fill_normals
m = warmup.warm_up_mesh()
normals.local_normals(m.vertices, m.topology, np.arange(5))
out = {"parallel": k.runs_parallel, "serial_types": len(k.serial.overloads), "parallel_types": len(k.parallel.overloads)}
if sys.argv[1] == "compile":
    out["compiled"] = k.compile_parallel()
    out["parallel_after"] = k.runs_parallel
print(json.dumps(out))
"""


def _which(cache, what, mode="serial-first"):
    p = subprocess.run([sys.executable, "-c", _WHICH, what, mode], env=_env(cache), capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_the_command_line_runs_the_serial_twin_until_the_parallel_kernel_is_compiled(tmp_path):
    cache = tmp_path / "cache"
    # An empty cache: the serial twin compiles and runs; the parallel kernel is not compiled.
    first = _which(cache, "compile")
    assert first["parallel"] is False and first["serial_types"] == 1 and first["parallel_types"] == 0
    # Asked for, the parallel specialization of the same types compiles, and the calls run it.
    assert first["compiled"] == 1 and first["parallel_after"] is True
    # The next process finds it in the cache: its calls run it, the serial twin is not loaded.
    second = _which(cache, "run")
    assert second == {"parallel": True, "serial_types": 0, "parallel_types": 1}


def test_the_python_api_runs_the_parallel_kernel_compiling_it_on_the_first_call(tmp_path):
    # Without serial_first (the Python API, a bake's workers), an empty cache compiles the
    # parallel kernel itself: a long computation never runs serial for want of a compile.
    first = _which(tmp_path / "cache", "run", mode="parallel")
    assert first == {"parallel": True, "serial_types": 0, "parallel_types": 1}


def test_the_command_line_asks_for_the_serial_twins_and_gives_the_setting_back():
    from meshslide import cli

    seen = []
    before = _jit.serial_first
    saved = cli._kernel_steps
    cli._kernel_steps = lambda args: seen.append(_jit.serial_first) or []
    try:
        assert cli.main(["info", str(ROOT / "tests" / "data" / "spot_quadrangulated.obj")]) == 0
    finally:
        cli._kernel_steps = saved
    assert seen == [True] and _jit.serial_first is before
