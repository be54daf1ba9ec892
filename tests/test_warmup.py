"""warm_up: compiles (or loads) the kernels on a tiny mesh, in the foreground or a thread."""

import subprocess
import sys
import threading

import numpy as np
import pytest

import meshslide as ms
from meshslide import warmup


def test_warm_up_mesh_has_every_face_kind_and_a_boundary():
    m = warmup.warm_up_mesh()
    sizes = set(np.diff(m.topology.face_offsets).tolist())
    assert sizes == {3, 4, 6}
    assert len(m.topology.boundary_loops()) == 1


def test_warm_up_in_the_foreground_is_ready_when_it_returns():
    w = ms.warm_up()
    assert w.error is None, w.message
    assert w.ready and w.done and w.wait(0) is True
    assert w.progress == 1.0
    assert w.message == "kernels ready"
    assert "ready" in repr(w)


def test_warm_up_in_the_background_returns_at_once_and_reports_progress():
    w = ms.warm_up(background=True)
    assert isinstance(w.thread, threading.Thread) and w.thread.daemon
    seen = [w.progress]
    assert w.wait(600)
    seen.append(w.progress)
    assert seen == sorted(seen) and seen[-1] == 1.0
    assert w.error is None and w.ready


def test_a_failing_step_is_reported_not_raised(monkeypatch):
    def boom(m, h):
        raise RuntimeError("no kernels today")

    monkeypatch.setattr(warmup, "_steps", lambda: [("mesh", 1.0, lambda m, h: None), ("boom", 1.0, boom)])
    for background in (False, True):
        w = ms.warm_up(background=background)
        assert w.wait(60) is False
        assert w.done and not w.ready
        assert isinstance(w.error, RuntimeError)
        assert "boom" not in w.message and "no kernels today" in w.message
        assert w.progress == 1.0


def test_importing_meshslide_does_not_warm_up():
    code = ("import meshslide, threading, sys; "
            "sys.exit(any(t.name == 'meshslide-warm-up' for t in threading.enumerate()))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_the_warm_up_is_ready_before_it_compiles_the_parallel_loops():
    # The serial twins serve the brush and Blender while the parallel kernels compile: the
    # state is ready when the last step starts, and the step still runs.
    from meshslide import warmup

    seen = []
    state = warmup.WarmUp(2)
    steps = [("mesh", 1.0, lambda m, h: seen.append(("mesh", state.ready))),
             (warmup.PARALLEL_STEP, 1.0, lambda m, h: seen.append(("parallel", state.ready)))]
    warmup._run(state, steps, processes=0)
    assert seen == [("mesh", False), ("parallel", True)]
    assert state.ready and set(state.step_seconds) == {"mesh", warmup.PARALLEL_STEP}


def test_a_failed_parallel_step_leaves_the_warm_up_ready():
    from meshslide import warmup

    def fail(m, h):
        raise RuntimeError("no parallel code here")

    state = warmup.WarmUp(2)
    warmup._run(state, [("mesh", 1.0, lambda m, h: None), (warmup.PARALLEL_STEP, 1.0, fail)], processes=0)
    assert state.ready and state.error is None and "parallel loops failed" in state.message
