"""Compile the kernels before they are needed: :func:`warm_up`.

meshslide's kernels are compiled by numba on their first call and kept in the kernel
cache (see :mod:`meshslide._jit`), so only the first run after an install or an edit
pays the compile.  :func:`warm_up` pays it up front, on a tiny mesh built here, by
running what a slide, a drag and the other features run: a tool calls it when it starts
(``background=True``: in a daemon thread, the interface stays live) and takes strokes
once :attr:`WarmUp.ready`; the command line shows its progress.  With the cache full it
loads the compiled code and returns in a fraction of a second.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

# This module defines no kernel: taking the module itself rather than names from it, it
# stays out of the digest naming the kernel cache (meshslide._jit.kernel_sources_digest),
# so that editing it does not throw the compiled kernels away.
from . import _jit

__all__ = ["WarmUp", "warm_up", "warm_up_mesh", "compile_in_processes", "compile_processes", "pending_jobs", "step_names",
           "PLAN_FILE"]


def warm_up_mesh():
    """A small open patch of a curved surface with triangles, quads and one hexagon.

    9 x 9 vertices on the paraboloid ``z = 0.3 (x^2 + y^2)`` over ``[-1, 1]^2``: the
    quads of one row are split into triangles, and two quads of another are merged into
    a hexagon, so every face kind and the open boundary take their code paths.
    """
    from .mesh import Mesh

    n = 9
    x = np.linspace(-1.0, 1.0, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.column_stack([X.ravel(), Y.ravel(), 0.3 * (X.ravel() ** 2 + Y.ravel() ** 2)])
    faces = []
    for i in range(n - 1):
        j = 0
        while j < n - 1:
            a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
            if i == 2:
                faces += [[a, b, c], [a, c, d]]
            elif i == 5 and j == 2:
                e, f = (i + 1) * n + j + 2, i * n + j + 2
                faces.append([a, b, c, e, f, d])
                j += 1
            else:
                faces.append([a, b, c, d])
            j += 1
    return Mesh(V, faces)


_HANDLE = 4 * 9 + 4  # the warm-up patch's centre vertex


class WarmUp:
    """The state of a :func:`warm_up`: read it from any thread.

    Attributes
    ----------
    ready : bool
        The kernels are compiled (or loaded from the cache) and the warm-up ended
        without error.
    error : BaseException or None
        What stopped the warm-up, if anything did (the features then compile on first
        use, as without a warm-up).
    progress : float
        The fraction of the warm-up done, 0 to 1.
    message : str
        What it is doing, for a status line: ``"compiling kernels 3/12: charts"``.
    """

    def __init__(self, n_steps: int):
        self._done = threading.Event()
        self._n = n_steps
        self._step = 0
        self._weight_done = 0.0
        self.error: BaseException | None = None
        self.message = f"compiling kernels 0/{n_steps}"
        self.compiled = 0  # functions numba compiled (not loaded from the cache) so far
        self.seconds = 0.0
        self.step_seconds: dict[str, float] = {}  # what each step took
        self.thread: threading.Thread | None = None
        self.processes = 0  # compile processes started (0: compiled in this process)
        self._stop = threading.Event()

    @property
    def ready(self) -> bool:
        return self._done.is_set() and self.error is None

    @property
    def done(self) -> bool:
        """Ended, with or without an error."""
        return self._done.is_set()

    @property
    def progress(self) -> float:
        return 1.0 if self._done.is_set() else min(self._weight_done, 0.99)

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the warm-up ends (at most ``timeout`` seconds); returns :attr:`ready`."""
        self._done.wait(timeout)
        return self.ready

    def __repr__(self) -> str:
        state = "ready" if self.ready else ("failed" if self.error is not None else self.message)
        return f"<WarmUp {state}, {self.progress:.0%}>"


def _steps():
    """What the warm-up runs, in order: (name, relative compile weight, function of the mesh).

    The weights are the steps' shares of a cold warm-up (``WarmUp.step_seconds`` in
    ``benchmarks/results/coldstart.md``), so that the progress moves at an even pace.
    """
    from .core.result import Handle
    from .core.space import DeformationSpace
    from .core.strokes import Strokes, slide
    from .viewer.session import BrushSession

    def mesh_facts(m, h):
        m.vertex_normals, m.mean_edge_length, m.topology.boundary_loops()
        _jit.launch_seconds()  # what a parallel loop's launch costs: a kernel of its own, run by larger slides

    def files(m, h):
        from .io import load, save

        with tempfile.TemporaryDirectory(prefix="meshslide-warmup-") as tmp:
            for suffix in (".obj", ".ply", ".off"):
                p = Path(tmp) / f"warmup{suffix}"
                save(p, m)
                load(p)

    def space(m, h, **options):
        s = DeformationSpace(m, h, 0.9, **options)
        s.displace(np.zeros(3))
        s.displace([0.05, 0.02, 0.0])
        r = s.displace([0.9, 0.3, 0.0])  # beyond the rings: the charts grow, some reach the boundary
        return s, r

    def slide_default(m, h):
        s, r = space(m, h)
        m.evaluate(r.face, r.face_coords)
        r.quality()
        r.carry(m.vertices)
        r.apply_to(m.vertices)

    def components(m, h):
        # A piece of another component inside the ball (an eyeball under a brow, as on the
        # ICT face): no normal curve reaches its vertices, their frames are settled.
        from .mesh import Mesh

        t = m.topology
        piece = m.vertices[h] + np.array([[0.3, -0.3, 0.4], [0.4, -0.3, 0.4], [0.3, -0.2, 0.4]])
        two = Mesh.from_arrays(np.vstack([m.vertices, piece]), np.append(np.diff(t.face_offsets), 3),
                               np.append(t.face_vertices, m.n_vertices + np.arange(3)))
        space(two, h)

    def radial(m, h):
        s = DeformationSpace(m, h, 0.9)
        s.displace_radial(0.5)
        s.displace_radial(-0.5)

    def handles(m, h):
        w = np.zeros(m.n_vertices)
        w[h] = 1.0
        w[m.topology.face_vertices[:12]] = 0.5
        DeformationSpace.from_handles(m, [Handle(h, 0.6), Handle(h + 1, None, "cubic", w)]).displace(
            [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])

    def parts(m, h):
        slide(m, h, [1.2, 0.5, 0.0], 0.9, steps=3)

    def fold_free(m, h):
        s = DeformationSpace(m, h, 0.9)
        s.displace([0.9, 0.3, 0.0], fold_free=True).quality()
        strokes = Strokes(m)
        strokes.commit(strokes.take_back(DeformationSpace(strokes.mesh, h, 0.9).displace([0.2, 0.1, 0.0], fold_free=True)))

    def rest_deformer(m, h):
        from .deform.deformer import handle_bases, rest_slide

        s = DeformationSpace.from_handles(m, [Handle(h, 0.9)])
        rest_slide(s, handle_bases(m, s.handles), m.with_positions(m.vertices * 1.1), [[0.1, 0.05, 0.0]])

    def brush(m, h):
        b = BrushSession(m, radius=0.9)
        b.press(np.array([0.05, 0.05, 3.0]), np.array([0.0, 0.0, -1.0]))
        b.drag([0.1, 0.05, 0.0])
        b.drag([0.3, 0.1, 0.0])
        b.release()
        b.undo()
        b.redo()

    def picture(m, h):
        import importlib.util

        if importlib.util.find_spec("PIL") is None:  # the picture needs pillow (the render and cli extras)
            return
        from .render import render_before_after
        moved = m.with_positions(slide(m, h, [0.2, 0.1, 0.0], 0.9).positions)
        with tempfile.TemporaryDirectory(prefix="meshslide-warmup-") as tmp:
            try:
                render_before_after(Path(tmp) / "warmup.png", m, moved, size=(320, 240), title="")
            except ImportError:
                return

    return [
        ("mesh", 2.0, mesh_facts),
        ("slide", 45.0, slide_default),
        ("two components", 2.0, components),
        ("surface region", 3.0, lambda m, h: space(m, h, region="surface")),
        ("boundary slide", 0.5, lambda m, h: space(m, h, boundary="slide")),
        ("normal-curve transport", 0.5, lambda m, h: space(m, h, transport="normal-curve")),
        ("upwind transport", 4.0, lambda m, h: space(m, h, transport="upwind")),
        ("paper's steps", 3.0, lambda m, h: space(m, h, transport="paper", chart="paper")),
        ("gather and spread", 7.0, radial),
        ("several handles", 0.5, handles),
        ("slide in parts", 20.0, parts),
        ("fold-free slide", 8.0, fold_free),
        ("rest-mode deformer", 1.0, rest_deformer),
        ("brush drag", 0.5, brush),
        ("files", 8.0, files),
        ("picture", 5.0, picture),
        # Last: the parallel specializations of the kernels the steps above ran serial
        # (meshslide._jit.ParallelKernel); from then on the calls run them.
        (PARALLEL_STEP, 20.0, lambda m, h: _jit.compile_parallel()),
    ]


# --------------------------------------------------------------------------- compiling in processes
#
# numba compiles one function at a time in a process (its compiler lock and LLVM's lock
# serialise threads), and a cold demo is two minutes of one core compiling.  Processes
# compile in parallel: each worker compiles a disjoint share of the specializations a run
# needs into the kernel cache folder, and the process that needs them then loads them
# from the cache.  Which specializations a feature needs is only known by running it (a
# kernel called from a kernel is compiled for the caller's argument types), so the plan
# (PLAN_FILE) is recorded once from a cold warm-up (``python benchmarks/coldstart.py
# --write-plan``): every meshslide kernel specialization it compiled, with its argument
# types, the warm-up step that first needed it, its own compile seconds and the
# specializations it calls.  A worker compiles one by ``dispatcher.compile(types)``,
# after the ones it calls (they are then loaded from the cache, not compiled again), the
# longest chain of compiles first.  An entry that no longer types (the kernel's
# arguments changed since the plan was written) is skipped: the run compiles it on
# first use, as without the plan.
PLAN_FILE = Path(__file__).with_name("compile_plan.json")
last_compile: dict | None = None  # what the last compile_in_processes did (for the benchmarks)
PROCESS_SHARE = 0.9  # the share of a cold warm-up's progress bar the compile processes take
_plan_cache: dict | None = None


def _load_plan() -> dict:
    global _plan_cache
    if _plan_cache is None:
        try:
            _plan_cache = json.loads(PLAN_FILE.read_text())
        except (OSError, ValueError):
            _plan_cache = {"jobs": []}
    return _plan_cache


def compile_processes() -> int:
    """How many worker processes compile a cold run's kernels: ``MESHSLIDE_COMPILE_PROCESSES``
    when set (0 or 1: compile in the process itself, as numba does), else the machine's cores."""
    env = os.environ.get("MESHSLIDE_COMPILE_PROCESSES", "").strip()
    if env:
        try:
            return max(0, int(env))
        except ValueError:
            pass
    return os.cpu_count() or 1


def _dispatcher(name: str):
    """The numba dispatcher a plan's kernel name (:func:`meshslide._jit.kernel_name`) names."""
    import importlib

    path, _, twin = name.partition(":")
    module, _, attr = path.rpartition(".")
    d = getattr(importlib.import_module(module), attr)
    if isinstance(d, _jit.ParallelKernel):
        return d.serial if twin == "serial" else d.parallel
    return d


def _job_types(job: dict) -> tuple:
    return pickle.loads(base64.b64decode(job["types"]))


def _wanted(names=None) -> set[int]:
    """The plan's specializations that ``names`` need, with the ones they call: warm-up step
    names, or ``"demo"`` for what ``meshslide demo`` runs (the plan's ``needs``); None: all."""
    plan = _load_plan()
    jobs = plan["jobs"]
    if names is None:
        return set(range(len(jobs)))
    needs = plan.get("needs", {})
    stack = [i for i, j in enumerate(jobs) if j["step"] in names]
    for name in names:
        stack.extend(i for i in needs.get(name, ()) if i < len(jobs))
    return _closure(jobs, stack)


def _closure(jobs: list[dict], stack: list[int]) -> set[int]:
    """The specializations ``stack`` names and every one they call."""
    want = set()
    while stack:
        i = stack.pop()
        if i not in want:
            want.add(i)
            stack.extend(jobs[i]["callees"])
    return want


def pending_jobs(steps=None) -> list[int]:
    """The plan's specializations that ``steps`` (warm-up step names, or ``"demo"``; None:
    all) need and the kernel cache does not hold yet, with the ones they call, in the plan's
    order."""
    jobs = _load_plan()["jobs"]
    wanted = sorted(_wanted(steps))
    # A warm run asks this before it starts: reading every wanted specialization's cache
    # index (some 200 files for the demo) took 0.12-0.18 s at load 8, a warm demo being
    # 3 s; once they were all there, a file named by the set says so.
    import hashlib

    key = hashlib.sha256(json.dumps([(jobs[i]["kernel"], jobs[i]["args"]) for i in wanted]).encode()).hexdigest()
    mark = _jit.kernel_cache_dir() / f"complete-{key[:24]}"
    if mark.exists():
        return []
    out = [i for i in wanted if _missing(jobs, i)]
    if not out:
        with contextlib.suppress(OSError):
            mark.touch()
    return out


def _missing(jobs: list[dict], i: int) -> bool:
    """Whether job ``i`` names a live kernel whose specialization the kernel cache lacks."""
    try:
        return not _jit.is_cached(_dispatcher(jobs[i]["kernel"]), _job_types(jobs[i]))
    except Exception:  # a kernel the plan names that is gone, or types that no longer unpickle
        return False


def _ranks(jobs: list[dict], pending) -> dict[int, float]:
    """Each pending job's longest chain of compile seconds: its own and its callers' above it."""
    callers: dict[int, list[int]] = {i: [] for i in pending}
    for i in pending:
        for c in jobs[i]["callees"]:
            if c in callers:
                callers[c].append(i)
    rank: dict[int, float] = {}
    for i in sorted(pending, reverse=True):  # callers come after their callees in the plan
        rank[i] = jobs[i]["seconds"] + max((rank.get(c, 0.0) for c in callers[i]), default=0.0)
    return rank


class _Schedule:
    """Which job a free worker takes next: one whose callees are all done, the one with the
    longest chain of compile seconds above it first, never two specializations of one
    kernel at once (numba's cache index of a function is read, updated and written whole).
    With a ``first`` set, a free worker takes one of it whenever one is ready and another
    only when none is: the run waits for those alone, and no worker idles."""

    def __init__(self, jobs: list[dict], pending: list[int], first=None):
        self.jobs = jobs
        self.todo = set(pending)
        self.first = set(pending) if first is None else set(first) & set(pending)
        self.running: set[int] = set()
        self.done: set[int] = set()
        self.failed: dict[int, str] = {}
        self.cond = threading.Condition()
        self.rank = _ranks(jobs, pending)

    def add(self, new) -> None:
        """Take ``new`` jobs into the ``first`` set (those not done, running or waiting yet
        into the schedule too), ahead of all others: what the run needs now."""
        with self.cond:
            fresh = set(new) - self.todo - self.running - self.done
            self.rank.update(_ranks(self.jobs, fresh))
            self.todo |= fresh
            self.first |= set(new) - self.done
            self.cond.notify_all()

    def _ready(self, i: int) -> bool:  # under self.cond
        busy = {self.jobs[r]["kernel"] for r in self.running}
        return (self.jobs[i]["kernel"] not in busy and
                all(c not in self.todo and c not in self.running for c in self.jobs[i]["callees"]))

    def take(self, stop: threading.Event | None = None, stay: bool = False) -> int | None:
        """The next job for a worker, waiting while the ready ones wait for running ones;
        None when nothing is left (``stay``: when ``stop`` is set, waiting for jobs
        :meth:`add` brings until then) or ``stop`` is set."""
        with self.cond:
            while True:
                if stop is not None and stop.is_set():
                    return None
                if not self.todo and not stay:
                    return None
                ready = [i for i in self.todo & self.first if self._ready(i)] or [
                    i for i in self.todo - self.first if self._ready(i)]
                if ready:
                    i = max(ready, key=lambda k: (self.rank[k], -k))
                    self.todo.discard(i)
                    self.running.add(i)
                    return i
                self.cond.wait(0.5)

    def first_left(self) -> int:
        """How many of the ``first`` set are not compiled yet."""
        with self.cond:
            return len(self.first - self.done)

    def finish(self, i: int, error: str | None = None) -> None:
        with self.cond:
            self.running.discard(i)
            self.done.add(i)
            if error is not None:
                self.failed[i] = error
            self.cond.notify_all()


def _start_worker() -> subprocess.Popen:
    env = dict(os.environ)
    # The worker imports this very package (not another install on its path) and compiles
    # into the same cache folder: NUMBA_CACHE_DIR and the folder's digest come with it.
    env["PYTHONPATH"] = str(Path(__file__).resolve().parent.parent) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, "-c", "import sys; from meshslide.warmup import _worker; "
                             f"sys.exit(_worker({os.getpid()}))"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                            text=True, bufsize=1)


class Compiling:
    """Worker processes compiling plan specializations into the kernel cache, fed from
    threads of this process (:func:`compile_in_background`).

    ``first_done`` is set when the specializations of the ``first`` set (and the ones they
    call) are all in the cache, ``done`` when every one is; :meth:`stop` lets each worker
    finish the specialization in hand and take no other, :meth:`join` waits for the
    workers to end and returns the result (see :func:`compile_in_processes`),
    :meth:`end` ends them at once.

    While the workers run, a kernel this process calls that the cache lacks is not
    compiled here: the workers take it (and what it calls) before any other, and the call
    waits for it (:meth:`need`, meshslide._jit.compile_elsewhere), so a run goes on as
    far as its kernels are in the cache, however far the rest is.  ``lazy``: the workers
    start at the first such call (none when the run finds all it calls in the cache).
    """

    def __init__(self, jobs: list[dict], pending: list[int], processes: int, first=None, on_progress=None,
                 stop=None, started=None, stay=False, lazy=False):
        self.t0 = time.perf_counter()
        self.jobs = jobs
        self.result = {"compiled": 0, "failed": {}, "seconds": 0.0, "first_seconds": 0.0, "processes": 0,
                       "total": len(pending), "jobs": []}
        self.first_done = threading.Event()
        self.done = threading.Event()
        self._stop = stop if stop is not None else threading.Event()
        self._on_progress = on_progress
        self._lock = threading.Lock()
        self._joined = False
        self._ending = False
        self._stay = stay  # the workers wait for what need() brings until stop() or end()
        self.on_wait = None  # called with True when a call starts waiting for the workers, False when it ends
        self.index = {(j["kernel"], j["args"]): i for i, j in enumerate(jobs)}
        self.schedule = _Schedule(jobs, pending, first)
        if self.schedule.first_left() == 0:
            self.first_done.set()
        self.procs: list[subprocess.Popen] = []
        self._feeding = 0
        self._started = started
        self._n_procs = 0 if not pending or processes < 2 else min(processes, len(pending))
        if not self._n_procs:
            self.first_done.set()
            self.done.set()
            return
        if _jit.compile_elsewhere is None:
            _jit.compile_elsewhere = self.need
        if not lazy:
            self._start()

    def _start(self) -> None:
        """Start the workers and the threads that feed them."""
        with self._lock:
            if self.procs or self._joined:
                return
            self.procs = [_start_worker() for _ in range(self._n_procs)]
            self._feeding = len(self.procs)
        self.result["processes"] = len(self.procs)
        if self._started is not None:
            self._started(len(self.procs), self.result["total"])
        self.threads = [threading.Thread(target=self._feed, args=(p,), name="meshslide-compile-feed", daemon=True)
                        for p in self.procs]
        for t in self.threads:
            t.start()

    def _feed(self, proc: subprocess.Popen) -> None:
        jobs, schedule = self.jobs, self.schedule
        try:
            while True:
                i = schedule.take(self._stop, self._stay)
                if i is None:
                    return
                try:
                    proc.stdin.write(f"{i}\n")
                    proc.stdin.flush()
                    reply = proc.stdout.readline()
                except (OSError, ValueError):
                    reply = ""
                if not reply:  # the worker died (or was ended): its job is left to the run itself
                    schedule.finish(i, None if self._ending else "the worker process ended")
                    return
                ok = reply.split(" ", 2)
                schedule.finish(i, None if ok[1] == "ok" else ok[2].strip())
                with self._lock:
                    self.result["compiled"] += 1
                    if ok[1] == "ok":
                        self.result["jobs"].append({"name": jobs[i]["kernel"], "args": jobs[i]["args"],
                                                    "seconds": float(ok[2]), "process": self.procs.index(proc)})
                if schedule.first_left() == 0 and not self.first_done.is_set():
                    self.result["first_seconds"] = time.perf_counter() - self.t0
                    self.first_done.set()
                if self._on_progress is not None:
                    self._on_progress(len(schedule.done), self.result["total"])
        finally:
            try:  # the end of its input ends the worker
                proc.stdin.close()
            except OSError:
                pass
            with self._lock:
                self._feeding -= 1
                last = self._feeding == 0
            if last:
                self.first_done.set()
                self.done.set()
                with schedule.cond:
                    schedule.cond.notify_all()

    def need(self, name: str, types: tuple) -> bool:
        """A call of this process needs ``name``'s specialization for ``types``, which the
        cache lacks: if the plan has it, the workers compile it (and the ones it calls that
        the cache lacks) before any other and this waits for them; True when they compiled
        it, False when the call is to compile it itself (not in the plan, failed, or the
        workers are gone)."""
        i = self.index.get((name, str(types)))
        s = self.schedule
        if i is None or self.done.is_set() or self._joined:
            return False
        self._start()
        with s.cond:
            known = s.todo | s.running | s.done
        s.add(j for j in _closure(self.jobs, [i]) if j in known or _missing(self.jobs, j))
        if self.on_wait is not None:
            self.on_wait(True)
        try:
            with s.cond:
                while i not in s.done and not self.done.is_set():
                    s.cond.wait(0.2)
                return i in s.done and i not in s.failed
        finally:
            if self.on_wait is not None:
                self.on_wait(False)

    def end(self) -> dict:
        """End the workers now, leaving what they have not compiled to a later run: each ends
        between two saves into the cache (SIGTERM, held back while one saves), nothing half
        written is left.  Returns the result, as :meth:`join`."""
        if not self._joined:
            self._ending = True
            self.stop()
            for p in self.procs:
                with contextlib.suppress(OSError):
                    p.terminate()
        return self.join()

    def wait(self, event: threading.Event) -> None:
        """Wait for ``event`` (``first_done`` or ``done``), interruptibly (Ctrl+C reaches the
        main thread between short waits)."""
        while not event.wait(0.2):
            pass

    def stop(self) -> None:
        """Take no further specialization: each worker ends after the one in hand."""
        self._stop.set()
        with self.schedule.cond:
            self.schedule.cond.notify_all()

    def join(self, killed: bool = False) -> dict:
        """Wait for the workers to end (``killed``: end them at once, and sweep what they were
        writing) and return the result."""
        if self._joined:
            return self.result
        if not self.procs:  # none started (a lazy start no call asked for)
            self._joined = True
            if _jit.compile_elsewhere == self.need:
                _jit.compile_elsewhere = None
            self.first_done.set()
            self.done.set()
            return self.result
        try:
            if not killed:
                self.wait(self.done)
        except BaseException:
            killed = True
            raise
        finally:
            self._joined = True
            if _jit.compile_elsewhere == self.need:
                _jit.compile_elsewhere = None
            if killed:
                self.stop()
            for p in self.procs:
                try:
                    p.stdin.close()
                except (OSError, ValueError):
                    pass
            for p in self.procs:
                try:
                    p.wait(timeout=0 if killed else 30)
                except subprocess.TimeoutExpired:
                    killed = True
                    p.kill()
                    p.wait()
            if killed and self.procs:
                _sweep_partial_writes()
            self.result["failed"] = {self.jobs[i]["kernel"]: msg for i, msg in self.schedule.failed.items()}
            self.result["seconds"] = time.perf_counter() - self.t0
        return self.result


def compile_in_background(steps=None, processes: int | None = None, first=None, on_progress=None, stop=None,
                          started=None, stay=False, lazy=False) -> Compiling:
    """Start compiling what ``steps`` need (warm-up step names, see :func:`warm_up`; None:
    every feature) into the kernel cache in ``processes`` worker processes (default
    :func:`compile_processes`), and return at once.

    ``first`` names a set of the plan's specializations compiled before any other: a
    warm-up step's name, or ``"demo"`` (what ``meshslide demo`` runs); its
    :attr:`Compiling.first_done` is set once they are all in the cache, so that the run can
    go on while the workers compile the rest.  The caller ends it with
    :meth:`Compiling.join` (after :meth:`Compiling.stop` to leave the rest to a later run),
    or :meth:`Compiling.end`.  ``stay``: the workers do not end when they have compiled
    ``steps``' specializations, but wait for those the process's calls need
    (:meth:`Compiling.need`) until it ends them; ``lazy``: they start at the first call
    that needs one.
    """
    global last_compile
    processes = compile_processes() if processes is None else processes
    jobs = _load_plan()["jobs"]
    pending = pending_jobs(steps)
    first = _wanted(first) if first is not None else None
    # A plan that names none of ``first`` (recorded before it was) has the run wait for all.
    c = Compiling(jobs, pending, processes, first or None, on_progress, stop, started, stay, lazy)
    last_compile = c.result
    return c


def compile_in_processes(steps=None, processes: int | None = None, on_progress=None, stop=None, started=None) -> dict:
    """Compile what ``steps`` need (warm-up step names, see :func:`warm_up`; None: every
    feature) into the kernel cache, in ``processes`` worker processes (default
    :func:`compile_processes`), and return when they are there.

    ``started(n, total)`` is called with the processes started and the specializations
    to compile, ``on_progress(done, total)`` (from a worker's thread) after each
    specialization; ``stop`` (a ``threading.Event``) ends it early.  Nothing is loaded
    into this process: its kernels load from the cache on their first call.  Returns
    ``{"compiled": n, "failed": {kernel: message}, "seconds": s, "first_seconds": s, "processes": p,
    "total": n, "jobs": [{"name", "args", "seconds", "process"}]}`` (``first_seconds``: when the
    ``first`` set of :func:`compile_in_background` was in the cache); with the cache already holding
    everything, or fewer than two processes, it starts none.
    """
    c = compile_in_background(steps, processes, on_progress=on_progress, stop=stop, started=started)
    return c.join()


def _sweep_partial_writes() -> None:
    """Remove the temporary files a killed worker may have left in the cache folder (numba
    writes ``NAME.tmp.UID`` and renames it); a minute old, no writer is still on them."""
    now = time.time()
    for p in _jit.kernel_cache_dir().rglob("*.tmp.*"):
        try:
            if now - p.stat().st_mtime > 60:
                p.unlink()
        except OSError:
            pass


def _worker(parent: int) -> int:
    """A compile worker: reads job numbers on stdin, compiles each, answers ``N ok SECONDS``
    or ``N fail MESSAGE`` on its own line; ends at the end of its input or when its parent
    process is gone."""
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # whatever else prints goes to stderr, not into the answers

    def watchdog():
        while True:
            if os.getppid() != parent:
                if _jit.hold_sigterm_in_saves:  # ends the process between two saves (below)
                    os.kill(os.getpid(), signal.SIGTERM)
                    time.sleep(60)
                os._exit(1)
            time.sleep(0.5)

    # SIGTERM (Compiling.end) ends the worker at once, unless it is saving into the cache:
    # then when the save is done (meshslide._jit.hold_sigterm_in_saves).  A process-wide
    # signal goes to any thread not holding it back, so the watchdog always does.
    _jit.hold_sigterm_in_saves = hasattr(signal, "pthread_sigmask")
    if _jit.hold_sigterm_in_saves:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    threading.Thread(target=watchdog, daemon=True).start()
    if _jit.hold_sigterm_in_saves:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    jobs = _load_plan()["jobs"]
    for line in sys.stdin:
        i = int(line)
        t = time.perf_counter()
        try:
            _dispatcher(jobs[i]["kernel"]).compile(_job_types(jobs[i]))
            answer = f"{i} ok {time.perf_counter() - t:.3f}"
        except Exception as exc:  # reported to the parent, which goes on without this one
            answer = f"{i} fail {type(exc).__name__}: {exc}".replace("\n", " ")[:500]
        proto.write(answer + "\n")
        proto.flush()
    return 0


def _record_plan() -> dict:
    """Run the warm-up's steps in this process (its cache folder empty) and record what
    each compiles: the plan of :data:`PLAN_FILE`."""
    from numba.core import event

    jobs: list[dict] = []
    seen: dict[tuple, int] = {}
    libraries: dict[int, tuple] = {}  # id of a specialization's code library -> (its job, the library)

    def _linked(lib) -> set:
        """The jobs whose code ``lib`` links in: the kernels it calls, also those compiled
        before it (which compile no nested event), through the libraries of its parallel
        loops' bodies."""
        found, stack, visited = set(), list(getattr(lib, "_linking_libraries", ())), set()
        while stack:
            other = stack.pop()
            if id(other) in visited:
                continue
            visited.add(id(other))
            if id(other) in libraries:
                found.add(libraries[id(other)][0])
            else:
                stack.extend(getattr(other, "_linking_libraries", ()))
        return found
    local = threading.local()
    current = {"step": None}

    class Record(event.Listener):
        def on_start(self, ev):
            s = getattr(local, "s", None)
            if s is None:
                s = local.s = []
            s.append([time.perf_counter(), 0.0, []])

        def on_end(self, ev):
            t0, inner, callees = local.s.pop()
            dt = time.perf_counter() - t0
            d = ev.data["dispatcher"]
            name = _jit.kernel_name(d)
            mine = d.py_func.__module__.startswith("meshslide") and getattr(d, "_cache", None) is not None
            if mine:
                key = (name, str(ev.data["args"]))
                i = seen.get(key)
                if i is None:
                    i = seen[key] = len(jobs)
                    cres = d.overloads.get(tuple(ev.data["args"]))
                    lib = getattr(cres, "library", None)
                    if lib is not None:
                        libraries[id(lib)] = (i, lib)
                    jobs.append({"kernel": name, "args": str(ev.data["args"]), "step": current["step"],
                                 "seconds": round(dt - inner, 3), "callees": sorted(set(callees) | _linked(lib)),
                                 "types": base64.b64encode(pickle.dumps(tuple(ev.data["args"]))).decode()})
            if local.s:
                local.s[-1][1] += dt
                local.s[-1][2].extend([i] if mine else callees)

    listener = Record()
    event.register("numba:compile", listener)
    try:
        steps = _steps()
        current["step"] = steps[0][0]  # building the patch runs the first step's kernels
        mesh = warm_up_mesh()
        for name, _, fn in steps:
            current["step"] = name
            fn(mesh, _HANDLE)
    finally:
        event.unregister("numba:compile", listener)
    import numba

    return {"about": "what each warm-up step compiles (python benchmarks/coldstart.py --write-plan)",
            "digest": _jit.kernel_sources_digest(), "numba": numba.__version__, "jobs": jobs}


def _used_jobs() -> list[int]:
    """The plan's specializations this process has loaded or compiled, called from Python
    (the ones they call are linked into them)."""
    from numba.core.registry import CPUDispatcher

    jobs = _load_plan()["jobs"]
    index = {(j["kernel"], j["args"]): i for i, j in enumerate(jobs)}
    used = set()
    for name, module in list(sys.modules.items()):
        if not name.startswith("meshslide"):
            continue
        for value in list(vars(module).values()):
            both = [value.parallel, value.serial] if isinstance(value, _jit.ParallelKernel) else [value]
            for d in both:
                if isinstance(d, CPUDispatcher) and d.py_func.__module__ == name:
                    for types in d.overloads:
                        i = index.get((_jit.kernel_name(d), str(types)))
                        if i is not None:
                            used.add(i)
    return sorted(used)


def _write_plan() -> int:
    """Record the plan in a fresh process with an empty cache folder, then what the demo needs
    of it in another on that cache, and write it whole."""
    with tempfile.TemporaryDirectory(prefix="meshslide-plan-") as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp, MESHSLIDE_COMPILE_PROCESSES="0")
        env["PYTHONPATH"] = str(Path(__file__).resolve().parent.parent) + os.pathsep + env.get("PYTHONPATH", "")
        out = Path(tmp) / "plan.json"
        # The steps run as the command line's first run does: the serial twins of the
        # parallel kernels, the parallel ones in the last step alone.
        code = ("import json, pathlib; from meshslide import _jit; _jit.serial_first = True; "
                "from meshslide.warmup import _record_plan; "
                f"pathlib.Path({str(out)!r}).write_text(json.dumps(_record_plan(), indent=1) + '\\n')")
        subprocess.run([sys.executable, "-c", code], env=env, check=True)
        partial = PLAN_FILE.with_name(PLAN_FILE.name + ".partial")
        partial.write_text(out.read_text())
        partial.replace(PLAN_FILE)
        # The demo in a process of its own, on the recorded cache: the plan's specializations it
        # used are the ``demo`` set the command compiles first.
        # It runs the serial twins of the parallel kernels, as a first run does (the cache
        # holds both: the warm-up's last step compiled the parallel ones).
        code = ("import json, sys, tempfile; from meshslide.cli import main; from meshslide.warmup import _used_jobs\n"
                "from meshslide import _jit; _jit.serial_only = True\n"
                "with tempfile.TemporaryDirectory(prefix='meshslide-plan-demo-') as d:\n"
                "    if main(['-q', 'demo', d]):\n"
                "        sys.exit('the demo failed')\n"
                "print(json.dumps(_used_jobs()))")
        used = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
        plan = json.loads(PLAN_FILE.read_text())
        plan["needs"] = {"demo": json.loads(used.stdout.strip().splitlines()[-1])}
        partial.write_text(json.dumps(plan, indent=1) + "\n")
        partial.replace(PLAN_FILE)
    plan = json.loads(PLAN_FILE.read_text())
    demo = _closure(plan["jobs"], list(plan["needs"]["demo"]))
    print(f"wrote {PLAN_FILE} ({len(plan['jobs'])} specializations, {len(demo)} of them the demo's)")
    return 0


def step_names() -> list[str]:
    """The warm-up's steps, in order (what :func:`compile_in_processes` takes)."""
    return [name for name, _, _ in _steps()]


# The last step compiles the parallel kernels (their serial twins serve until then, with
# the same bits): the warm-up is ready before it, and it runs after, in the same thread.
PARALLEL_STEP = "parallel loops"


def _run(state: WarmUp, steps, processes: int = 0) -> None:
    """The warm-up's steps but the last, ready, then the parallel kernels."""
    first = [s for s in steps if s[0] != PARALLEL_STEP]
    _run_steps(state, first, processes)
    late = [s for s in steps if s[0] == PARALLEL_STEP]
    if late and state.ready:
        extra = WarmUp(len(late))
        _run_steps(extra, late, processes)
        state.step_seconds.update(extra.step_seconds)
        state.compiled += extra.compiled
        if extra.error is not None:  # the twins go on serving: a slower run, not a failed one
            state.message = f"kernels ready; the parallel loops failed: {type(extra.error).__name__}: {extra.error}"


def _run_steps(state: WarmUp, steps, processes: int = 0) -> None:
    from numba.core import event

    class _Count(event.Listener):  # counts the functions numba compiles while warming up
        def on_start(self, ev):
            pass

        def on_end(self, ev):
            state.compiled += 1

    listener = _Count()
    event.register("numba:compile", listener)
    t0 = time.perf_counter()
    try:
        share = 0.0
        if processes >= 2:
            # The workers compile into the cache; the steps below then load what they made.
            share = PROCESS_SHARE

            def progress(done, total):
                state.message = f"compiling kernels in {state.processes} processes: {done}/{total}"
                state._weight_done = share * done / max(total, 1)

            state.message = "compiling kernels: starting the compile processes"
            t = time.perf_counter()
            pool = compile_in_processes([name for name, _, _ in steps], processes, on_progress=progress,
                                        stop=state._stop, started=lambda n, total: setattr(state, "processes", n))
            state.compiled += pool["compiled"]
            if pool["processes"]:
                state.step_seconds["compile processes"] = time.perf_counter() - t
            else:  # the cache held everything: the steps below are the whole warm-up
                share = 0.0
            state._weight_done = share
        mesh = warm_up_mesh()
        handle = _HANDLE
        total = sum(w for _, w, _ in steps) / (1.0 - share)
        for k, (name, weight, fn) in enumerate(steps):
            state.message = f"compiling kernels {k + 1}/{len(steps)}: {name}"
            t = time.perf_counter()
            fn(mesh, handle)
            state.step_seconds[name] = time.perf_counter() - t
            state._weight_done += weight / total
        state.message = "kernels ready"
        state._weight_done = 1.0
    except BaseException as exc:  # reported on the state, never raised in a thread
        state.error = exc
        state.message = f"warm-up failed: {type(exc).__name__}: {exc}"
    finally:
        event.unregister("numba:compile", listener)
        state.seconds = time.perf_counter() - t0
        state._done.set()


def warm_up(*, background: bool = False, processes: int | None = None) -> WarmUp:
    """Compile (or load from the kernel cache) the kernels meshslide's features need.

    Runs a slide, a drag, the other regions, transports and boundary modes, gather and
    spread, a slide in parts, the brush's strokes, the file formats and a picture on a
    tiny built-in mesh (:func:`warm_up_mesh`), so that the first real use of each runs
    at full speed.

    Parameters
    ----------
    background : bool
        False (default): return when done.  True: run in a daemon thread and return at
        once (the kernels release the GIL; the caller polls :attr:`WarmUp.ready` or
        :attr:`WarmUp.progress`, or calls :meth:`WarmUp.wait`).
    processes : int, optional
        Compile what the kernel cache lacks in this many worker processes first (see
        :func:`compile_in_processes`); 0 or 1 compiles in this process.  Default:
        :func:`compile_processes` (the machine's cores, or ``MESHSLIDE_COMPILE_PROCESSES``).
        The workers hold neither this process's GIL nor its compiler lock, so an
        interface warming up in the background stays responsive.

    Returns
    -------
    WarmUp
        ``.ready``, ``.wait(timeout)``, ``.error``, ``.progress`` (0..1), ``.message``.
        A failure is reported in ``.error``, not raised, in either mode.
    """
    steps = _steps()
    state = WarmUp(len(steps))
    processes = compile_processes() if processes is None else int(processes)
    _jit.serial_first = True  # the twins serve until the last step has the parallel kernels
    if background:
        state.thread = threading.Thread(target=_run, args=(state, steps, processes), name="meshslide-warm-up",
                                        daemon=True)
        state.thread.start()
    else:
        _run(state, steps, processes)
    return state

