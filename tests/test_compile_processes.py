"""Compiling a cold run's kernels in worker processes: the plan, the schedule, the workers."""

import inspect
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

from meshslide import warmup

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _env(cache, **extra):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), **extra)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_the_plan_names_live_kernels_with_their_argument_counts():
    plan = json.loads(warmup.PLAN_FILE.read_text())
    jobs = plan["jobs"]
    assert len(jobs) > 50
    step_names = {name for name, _, _ in warmup._steps()}
    for i, job in enumerate(jobs):
        d = warmup._dispatcher(job["kernel"])
        types = warmup._job_types(job)
        assert len(types) == len(inspect.signature(d.py_func).parameters), job["kernel"]
        assert job["step"] in step_names
        assert all(c < i for c in job["callees"]), "a specialization comes after the ones it calls"
        assert job["seconds"] >= 0.0


def test_the_schedule_takes_callees_first_the_longest_chain_first_one_kernel_at_a_time():
    jobs = [{"kernel": "a", "callees": [], "seconds": 1.0},
            {"kernel": "a", "callees": [], "seconds": 1.0},
            {"kernel": "b", "callees": [0, 1], "seconds": 5.0},
            {"kernel": "c", "callees": [], "seconds": 0.1}]
    s = warmup._Schedule(jobs, [0, 1, 2, 3])
    assert s.rank == {0: 6.0, 1: 6.0, 2: 5.0, 3: 0.1}
    first = s.take()
    assert first == 0
    # 1 is the same kernel as the running 0, and 2 waits for both: only 3 is ready.
    assert s.take() == 3
    s.finish(3)
    s.finish(0)
    assert s.take() == 1
    s.finish(1, "TypingError: gone")  # a failed callee does not hold its caller back
    assert s.take() == 2
    s.finish(2)
    assert s.take() is None
    assert s.failed == {1: "TypingError: gone"}


def test_the_schedule_takes_the_first_set_before_any_other():
    jobs = [{"kernel": "a", "callees": [], "seconds": 0.1},
            {"kernel": "b", "callees": [], "seconds": 5.0},
            {"kernel": "c", "callees": [0], "seconds": 1.0},
            {"kernel": "d", "callees": [], "seconds": 0.2}]
    s = warmup._Schedule(jobs, [0, 1, 2, 3], first={0, 2})
    assert s.first_left() == 2
    assert s.take() == 0  # b has the longest chain, but the run waits for a and c alone
    assert s.take() == 1  # c waits for a: a free worker takes the rest rather than idle
    s.finish(0)
    assert s.take() == 2
    assert s.first_left() == 1
    s.finish(2)
    assert s.first_left() == 0
    s.finish(1)
    assert s.take() == 3


def test_the_demo_compiles_its_own_specializations_first():
    plan = json.loads(warmup.PLAN_FILE.read_text())
    demo = warmup._wanted(["demo"])
    assert plan["needs"]["demo"] and all(0 <= i < len(plan["jobs"]) for i in plan["needs"]["demo"])
    assert 0 < len(demo) < len(plan["jobs"])
    names = {plan["jobs"][i]["kernel"].rsplit(".", 1)[1] for i in demo}
    # The fold-free slide's parallel kernels, by their serial twins (a fraction of the compile).
    assert {"locate_targets:serial", "build_ring_charts:serial", "trace_steps:serial"} <= names
    assert not {"locate_targets", "build_ring_charts", "trace_steps"} & names
    assert "surface_distances" not in names  # the surface region is another feature's
    parallel = {j["kernel"] for j in plan["jobs"] if j["step"] == "parallel loops"}
    assert {"meshslide.core.displace.locate_targets", "meshslide.core.trace.trace_steps"} <= parallel
    assert warmup._wanted(["demo", *warmup.step_names()]) == warmup._wanted(None)


def test_a_plan_without_the_demo_s_needs_has_the_demo_wait_for_all(monkeypatch):
    plan = json.loads(warmup.PLAN_FILE.read_text())
    monkeypatch.setattr(warmup, "pending_jobs", lambda steps=None: sorted(warmup._wanted(steps)))  # a cold cache
    monkeypatch.setattr(warmup, "_plan_cache", {k: v for k, v in plan.items() if k != "needs"})
    c = warmup.compile_in_background(None, processes=1, first=["demo"])
    # One process compiles nothing ahead: nothing is waited for.
    assert c.first_done.is_set() and c.done.is_set() and c.join()["processes"] == 0
    assert c.schedule.first == set(range(len(plan["jobs"])))
    monkeypatch.setattr(warmup, "_plan_cache", plan)
    c = warmup.compile_in_background(None, processes=1, first=["demo"])
    assert c.schedule.first == warmup._wanted(["demo"]) and len(c.schedule.first) < len(plan["jobs"])


_CHILD = r"""
import json, sys, time
from numba.core import event
from meshslide import warmup
r = warmup.compile_in_processes(["mesh"], processes=2)
compiled = []
class L(event.Listener):
    def on_start(self, ev): pass
    def on_end(self, ev): compiled.append(ev.data["dispatcher"].py_func.__qualname__)
event.register("numba:compile", L())
m = warmup.warm_up_mesh()
m.vertex_normals, m.mean_edge_length, m.topology.boundary_loops()
again = warmup.compile_in_processes(["mesh"], processes=2)
print(json.dumps({"pool": r, "compiled_after": compiled, "again": again}))
"""


def test_worker_processes_fill_the_cache_and_the_process_then_compiles_nothing(tmp_path):
    cache = tmp_path / "cache"
    p = subprocess.run([sys.executable, "-c", _CHILD], env=_env(cache), capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    pool = out["pool"]
    assert pool["processes"] == 2 and pool["failed"] == {}
    assert pool["compiled"] == pool["total"] > 5
    assert out["compiled_after"] == []  # all loaded from the cache the workers wrote
    assert out["again"]["total"] == 0 and out["again"]["processes"] == 0  # warm: no process started
    assert not list(cache.rglob("*.tmp.*"))


def _workers_of(pid):
    found = []
    for d in pathlib.Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().decode(errors="replace")
            except OSError:
                continue
            if f"_worker({pid})" in cmd:
                found.append(int(d.name))
    return found


@pytest.mark.skipif(not pathlib.Path("/proc/self/cmdline").exists(), reason="reads /proc")
def test_killing_the_process_ends_its_compile_workers(tmp_path):
    code = "from meshslide import warmup; warmup.compile_in_processes(None, processes=2)"
    p = subprocess.Popen([sys.executable, "-c", code], env=_env(tmp_path / "cache"))
    try:
        deadline = time.monotonic() + 120
        while len(_workers_of(p.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(_workers_of(p.pid)) == 2
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    deadline = time.monotonic() + 20
    while _workers_of(p.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _workers_of(p.pid) == []


_NEED = r"""
import json, sys
from numba.core import event
from meshslide import warmup
compiled = []
class L(event.Listener):
    def on_start(self, ev): pass
    def on_end(self, ev): compiled.append(ev.data["dispatcher"].py_func.__qualname__)
event.register("numba:compile", L())
c = warmup.compile_in_background(["mesh"], processes=2, stay=True, lazy=True)
before = len(c.procs)  # lazy: none until a call needs one
waits = []
c.on_wait = waits.append
# At once, before the workers are done: each kernel the cache lacks waits for them, and
# those of another step ("files") are taken as the calls come.
steps = dict((name, fn) for name, _, fn in warmup._steps())
m = warmup.warm_up_mesh()
steps["mesh"](m, 0)
steps["files"](m, 0)
r = c.end()
print(json.dumps({"compiled_here": compiled, "pool": r, "waits": len(waits), "before": before,
                  "exit": [p.returncode for p in c.procs], "total": len(c.schedule.done)}))
"""


def test_a_call_waits_for_the_workers_rather_than_compile_and_they_end_with_the_run(tmp_path):
    """The workers start at the first call the cache cannot serve (``lazy``), compile what
    each call needs before the rest, and end with the run."""
    cache = tmp_path / "cache"
    p = subprocess.run([sys.executable, "-c", _NEED], env=_env(cache), capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["before"] == 0
    assert out["compiled_here"] == []  # every specialization came from the workers
    assert out["waits"] > 0 and out["waits"] % 2 == 0  # each wait started and ended
    assert out["pool"]["failed"] == {} and out["pool"]["processes"] == 2
    files = {j["name"].rsplit(".", 1)[0] for j in out["pool"]["jobs"]}
    assert "meshslide.io._scan" in files  # the "files" step's, taken when called
    assert all(code is not None for code in out["exit"])
    assert not list(cache.rglob("*.tmp.*"))


_END = r"""
import json, time
from meshslide import warmup
c = warmup.compile_in_background(None, processes=2, stay=True)
while c.result["compiled"] < 3:
    time.sleep(0.05)
t = time.perf_counter()
r = c.end()
print(json.dumps({"seconds": time.perf_counter() - t, "exit": [p.returncode for p in c.procs],
                  "compiled": r["compiled"], "failed": r["failed"], "total": r["total"]}))
"""


def test_ending_the_workers_leaves_the_rest_and_no_half_written_file(tmp_path):
    cache = tmp_path / "cache"
    p = subprocess.run([sys.executable, "-c", _END], env=_env(cache), capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["seconds"] < 10.0 and all(code is not None for code in out["exit"])
    assert 3 <= out["compiled"] < out["total"] and out["failed"] == {}
    assert not list(cache.rglob("*.tmp.*"))
    # What they saved is whole: a process on the cache loads it.
    code = "from meshslide import warmup; print(len(warmup.pending_jobs()), len(warmup._load_plan()['jobs']))"
    left, total = map(int, subprocess.run([sys.executable, "-c", code], env=_env(cache), capture_output=True, text=True,
                                          check=True).stdout.split())
    assert 0 < left <= total - 3


def test_a_cache_found_whole_is_not_read_again(monkeypatch, tmp_path):
    monkeypatch.setattr(warmup._jit, "kernel_cache_dir", lambda: tmp_path)
    missing, calls = {0}, []
    monkeypatch.setattr(warmup, "_missing", lambda jobs, i: calls.append(i) or i in missing)
    assert warmup.pending_jobs(["mesh"]) == [0]
    assert not list(tmp_path.glob("complete-*"))  # a specialization is missing: no mark
    missing.clear()
    assert warmup.pending_jobs(["mesh"]) == []
    n = len(calls)
    assert warmup.pending_jobs(["mesh"]) == [] and len(calls) == n  # the mark answers
    assert warmup.pending_jobs(["mesh", "files"]) == [] and len(calls) > n  # another set is read


def test_processes_setting(monkeypatch):
    monkeypatch.setenv("MESHSLIDE_COMPILE_PROCESSES", "0")
    assert warmup.compile_processes() == 0
    monkeypatch.setenv("MESHSLIDE_COMPILE_PROCESSES", "3")
    assert warmup.compile_processes() == 3
    monkeypatch.delenv("MESHSLIDE_COMPILE_PROCESSES")
    assert warmup.compile_processes() == (os.cpu_count() or 1)


def test_the_command_line_compiles_ahead_what_its_command_runs():
    from meshslide.cli import _kernel_steps, _parser

    def steps(*argv):
        return _kernel_steps(_parser().parse_args(list(argv)))

    names = set(warmup.step_names())
    # The demo: every feature's (its own first), but the parallel specializations.
    assert steps("demo") == [name for name in warmup.step_names() if name != "parallel loops"]
    slide = ["slide", "a.obj", "b.obj", "--handle", "3", "-d", "0", "0", "1"]
    base = {"mesh", "files", "slide", "two components"}
    assert set(steps(*slide)) == base | {"fold-free slide", "slide in parts"}
    assert set(steps(*slide, "--paper")) == base
    assert set(steps(*slide, "--paper", "--steps", "3")) == base | {"slide in parts"}
    assert set(steps(*slide, "--region", "surface", "--transport", "upwind")) == base | {
        "fold-free slide", "slide in parts", "surface region", "upwind transport"}
    assert set(steps("gather", "a.obj", "b.obj", "--handle", "3")) == base | {"gather and spread"}
    assert set(steps("render", "a.obj", "b.png")) == {"mesh", "files", "picture"}
    assert steps("view", "a.obj") is None
    for argv in (slide, slide + ["--paper", "--steps", "3", "--boundary", "slide", "--chart", "paper"]):
        assert set(steps(*argv)) <= names


def test_a_cold_render_compiles_in_processes_and_says_so(tmp_path):
    mesh = ROOT / "tests" / "data"
    src = next(p for p in sorted(mesh.glob("*.obj")) if p.stat().st_size < 2_000_000)
    out = tmp_path / "picture.png"
    env = _env(tmp_path / "cache", MESHSLIDE_COMPILE_PROCESSES="2")
    p = subprocess.run([sys.executable, "-m", "meshslide.cli", "render", str(src), str(out)], env=env,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "in 2 processes" in p.stdout and out.stat().st_size > 1000
    out.unlink()
    p = subprocess.run([sys.executable, "-m", "meshslide.cli", "render", str(src), str(out)], env=env,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0 and "processes" not in p.stdout and out.exists()
