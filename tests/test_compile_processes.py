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
    assert {"locate_targets", "build_ring_charts", "trace_steps"} <= names  # the fold-free slide's
    assert "surface_distances" not in names  # the surface region is another feature's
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

    names = warmup.step_names()
    assert steps("demo") == names  # the fold-free slide runs nearly every step's kernels
    assert steps("slide", "a.obj", "b.obj", "--handle", "3", "-d", "0", "0", "1") == names
    assert steps("gather", "a.obj", "b.obj", "--handle", "3") == names
    assert set(steps("render", "a.obj", "b.png")) == {"mesh", "files", "picture"}
    assert steps("view", "a.obj") is None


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
