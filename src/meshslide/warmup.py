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

import tempfile
import threading
import time
from pathlib import Path

import numpy as np

__all__ = ["WarmUp", "warm_up", "warm_up_mesh"]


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
    from . import DeformationSpace, Handle, slide
    from .core.strokes import Strokes
    from .viewer.session import BrushSession

    def mesh_facts(m, h):
        m.vertex_normals, m.mean_edge_length, m.topology.boundary_loops()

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
    ]


def _run(state: WarmUp, steps) -> None:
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
        mesh = warm_up_mesh()
        handle = 4 * 9 + 4  # the patch's centre
        total = sum(w for _, w, _ in steps)
        for k, (name, weight, fn) in enumerate(steps):
            state.message = f"compiling kernels {k + 1}/{len(steps)}: {name}"
            t = time.perf_counter()
            fn(mesh, handle)
            state.step_seconds[name] = time.perf_counter() - t
            state._weight_done += weight / total
        state.message = "kernels ready"
    except BaseException as exc:  # reported on the state, never raised in a thread
        state.error = exc
        state.message = f"warm-up failed: {type(exc).__name__}: {exc}"
    finally:
        event.unregister("numba:compile", listener)
        state.seconds = time.perf_counter() - t0
        state._done.set()


def warm_up(*, background: bool = False) -> WarmUp:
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

    Returns
    -------
    WarmUp
        ``.ready``, ``.wait(timeout)``, ``.error``, ``.progress`` (0..1), ``.message``.
        A failure is reported in ``.error``, not raised, in either mode.
    """
    steps = _steps()
    state = WarmUp(len(steps))
    if background:
        state.thread = threading.Thread(target=_run, args=(state, steps), name="meshslide-warm-up", daemon=True)
        state.thread.start()
    else:
        _run(state, steps)
    return state
