"""The ``meshslide`` command: look at, slide, render and demo meshes without writing Python.

Every error that bad input can cause is printed as one line, ``meshslide: error: ...``,
with no traceback, and the command exits with status 2.  An output path that is also an
input (or another output) of the command is refused before any work; a command's
outputs are written to temporary files beside them and renamed together once all are
whole, so a failure, Ctrl+C or SIGTERM leaves every target as it was and no temporary
file behind (:mod:`meshslide.io.atomic`); an input file is never modified.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from .errors import MeshslideError

__all__ = ["main"]


# A negative number in any notation (-1, -.5, -1e-3, -1E+20, -inf, -nan) is a value, not
# an option: argparse's own pattern knows only -1 and -0.5, so "-d -1e-3 0 0" failed.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the problem (and the command's --help),
    and negative numbers in any notation are values."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):  # noqa: D401 - argparse's API
        raise MeshslideError(f"{message} (see '{self.prog} --help')")


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that the writes under way clean up after themselves."""


# --------------------------------------------------------------------------- argument types
# Every number is checked here, with the option's name (argparse adds it), before any
# of it reaches a kernel: finite, in range, whole numbers within int64.

_INT64 = 2**63 - 1


def _number(lo: float | None = None, hi: float | None = None, *, above: bool = False, below: bool = False):
    """An argparse type: a finite float in [lo, hi] (``above``/``below``: the end excluded)."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"must be a finite number; got {text!r}")
        if lo is not None and (x <= lo if above else x < lo):
            raise argparse.ArgumentTypeError(f"must be {'above' if above else 'at least'} {lo:g}; got {text}")
        if hi is not None and (x >= hi if below else x > hi):
            raise argparse.ArgumentTypeError(f"must be {'below' if below else 'at most'} {hi:g}; got {text}")
        return x

    parse.__name__ = "number"
    return parse


def _whole(lo: int = 0, hi: int = _INT64):
    """An argparse type: a whole number in [lo, hi] (at most int64)."""

    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number; got {text!r}") from None
        if not lo <= x <= hi:
            raise argparse.ArgumentTypeError(f"must be a whole number from {lo} to {hi}; got {text}")
        return x

    parse.__name__ = "whole number"
    return parse


def _steps(text: str):
    from .core.space import MAX_STEPS

    if text == "auto":
        return text
    return _whole(1, MAX_STEPS)(text)


_steps.__name__ = "steps"


def _add_quiet(parser) -> None:
    """``-q`` on a sub-command too (``meshslide slide ... -q``), without overriding the one before it."""
    parser.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="print nothing but errors")


# --------------------------------------------------------------------------- paths and signals


def _same_file(a, b) -> bool:
    a, b = os.fspath(a), os.fspath(b)
    if os.path.exists(a) and os.path.exists(b):
        return os.path.samefile(a, b)
    return os.path.realpath(a) == os.path.realpath(b)


def _check_paths(inputs: dict, outputs: dict) -> None:
    """Refuse, before any work, an output that is an input or another output.

    ``inputs`` and ``outputs`` map an option's name (``"input"``, ``"--sliding-map"``) to
    its path (or ``None``).  An output is never written over an input: a command's input
    stays byte-identical whatever happens to it.
    """
    outs = [(k, v) for k, v in outputs.items() if v is not None]
    for j, (name, path) in enumerate(outs):
        for iname, ipath in inputs.items():
            if ipath is not None and _same_file(path, ipath):
                raise MeshslideError(f"{name} {path} is the {iname}; an input is never written over: "
                                     "give another output path")
        for other, opath in outs[:j]:
            if _same_file(path, opath):
                raise MeshslideError(f"{name} {path} is also the {other}; give each output its own path")


def _on_sigterm(signum, frame):  # noqa: ARG001 - signal's API
    raise _Terminated()


@contextlib.contextmanager
def _signals():
    """SIGTERM raises :class:`_Terminated` (in the main thread) while a command runs, so that
    its temporary files are removed as on Ctrl+C; restored afterwards."""
    try:
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _interrupted(args, what: str, replaced_before: int) -> str:
    """The line for an interrupted command: what happened to its outputs."""
    from .io.atomic import replaced

    command = getattr(args, "command", None)
    if command == "bake":
        return f"meshslide: {what} (the frames baked so far are kept: the same command continues the bake)"
    if command == "view":
        return f"meshslide: {what}"
    if replaced() != replaced_before:
        return f"meshslide: {what} after its outputs were written (each is whole)"
    return f"meshslide: {what}; nothing was written (every output is as it was)"


class _Out:
    """Console output: rich when it is installed and the output is a terminal, plain text otherwise.

    On a terminal a spinner shows what takes time, and, on a first run, how many kernels
    numba has compiled so far (:meth:`watch_compiles`): a cold start is a minute of
    compiling on a small machine, which the user should see moving.
    """

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.console = None
        if not quiet:
            try:
                from rich.console import Console

                self.console = Console(stderr=False, highlight=False)
            except ImportError:
                self.console = None
        self._live = None  # the rich Status on screen, if any
        self._label = None  # what the current step is
        self.compiled = 0  # functions numba compiled during the command
        self._compile_t0 = None
        self._compiling = None  # the compile workers compile_ahead started, while they run
        self._compile_ahead_t0 = None
        self._compile_label = None
        self._compile_wait = False  # the command waits for its compile workers at its end
        self._compile_lock = threading.Lock()

    @property
    def _terminal(self) -> bool:
        return self.console is not None and self.console.is_terminal

    def print(self, *parts):
        if self.quiet:
            return
        text = " ".join(str(p) for p in parts)
        if self.console is not None:
            self.console.print(text, markup=False)
        else:
            print(text)

    def _show(self):
        from rich.text import Text

        text = Text(self._label or "compiling kernels")
        if self._compile_t0 is not None:
            seconds = time.perf_counter() - self._compile_t0
            text.append(f"{'  compiling kernels' if self._label else ''} (first run only): {self.compiled} compiled, "
                        f"{seconds:.0f} s", style="dim" if self._label else None)
        if self._live is None:
            self._live = self.console.status(text)
            self._live.start()
        else:
            self._live.update(text)

    def _hide(self):
        if self._live is not None:
            self._live.stop()
            self._live = None

    @contextlib.contextmanager
    def status(self, message: str):
        """A spinner (rich) for steps that may take over a second, with their time printed after."""
        t0 = time.perf_counter()
        if self.quiet:
            yield
            return
        if self._terminal:
            self._label = message
            self._show()
            try:
                yield
            finally:
                self._hide()
                self._label = None
        else:
            yield
        self.print(f"{message} ... {time.perf_counter() - t0:.2f} s")

    @contextlib.contextmanager
    def watch_compiles(self):
        """Count what numba compiles while the command runs, shown on the spinner (a
        terminal only), and say at the end what the first run compiled and where it is kept."""
        if not self._terminal:
            yield
            return
        from numba.core import event

        out = self

        class Compiles(event.Listener):
            def on_start(self, ev):
                if out._compile_t0 is None:
                    out._compile_t0 = time.perf_counter()
                    out._show()

            def on_end(self, ev):
                out.compiled += 1
                out._show()

        listener = Compiles()
        event.register("numba:compile", listener)
        try:
            yield
        finally:
            event.unregister("numba:compile", listener)
            self._hide()
            if self.compiled:
                from . import _jit  # the module, not a name of it: cli.py stays out of the kernel cache's digest

                self.print(f"compiled {self.compiled} kernels in {time.perf_counter() - self._compile_t0:.0f} s, once: "
                           f"the next runs load them from {_jit.kernel_cache_dir()}")

    def compile_ahead(self, steps, first=None) -> None:
        """Compile what the command's kernels need and the kernel cache lacks (the plan's
        specializations of the warm-up ``steps``), in worker processes
        (:func:`meshslide.warmup.compile_in_background`), and return at once: the command
        runs as far as its kernels are in the cache, and a call of one that is not waits
        for the workers to compile it, before any other (the spinner shows how far they
        are).  With ``first`` (``["demo"]``, what the command runs) the workers start at
        once, on those first, and the command waits for the rest of ``steps`` at its end
        (:meth:`end_compile`), so that the next feature compiles nothing; without, they
        start at the first call the cache cannot serve, and the command ends them when it
        ends: what they have not compiled is left to the run that needs it.  With the
        cache warm it starts nothing."""
        from .warmup import compile_in_background, compile_processes, pending_jobs

        if compile_processes() < 2 or not pending_jobs(steps):
            return
        t0 = time.perf_counter()
        lock = threading.Lock()
        processes = [0]
        counts = [0, 0]

        def show(done=None, total=None):
            if done is not None:
                counts[:] = [done, total]
            if not self._terminal:
                return
            from rich.text import Text

            with lock:
                if self._compile_label is None:
                    return
                text = Text(f"{self._compile_label} in {processes[0]} processes: {counts[0]}/{counts[1]} compiled, "
                            f"{time.perf_counter() - t0:.0f} s")
                if self._live is None:
                    self._live = self.console.status(text)
                    self._live.start()
                else:
                    self._live.update(text)

        def started(n, total):
            processes[0] = n
            counts[:] = [0, total]

        def waiting(now: bool):
            # While a call waits for the workers the spinner shows their progress; after,
            # the command's own step again.
            with lock:
                self._compile_label = f"{self._label + ': ' if self._label else ''}compiling kernels (first run only)" \
                    if now else None
            if now:
                show()
            elif self._terminal:
                with lock:
                    if self._label is not None:
                        self._show()
                    else:
                        self._hide()

        self._compile_lock = lock
        self._compile_ahead_t0 = t0
        if self._compile_t0 is None:
            self._compile_t0 = t0
        # The demo's set is what it runs: compiled from the start.  Another command's steps
        # hold more than one run calls (other file formats, options): its workers start at
        # the first call the cache cannot serve, so that a warm run starts none.
        wait = first is not None
        c = compile_in_background(steps, first=first, on_progress=show, started=started, stay=not wait, lazy=not wait)
        self._compile_wait = wait
        c.on_wait = waiting
        self._compiling = c
        self._compile_show = show

    def end_compile(self, killed: bool = False) -> None:
        """Wait for the compile workers :meth:`compile_ahead` started to compile the rest
        (the spinner says so), or end them, each after the save in hand; ``killed``: end
        them at once."""
        c, self._compiling = self._compiling, None
        if c is None:
            return
        if not killed and self._compile_wait and not c.done.is_set():
            with self._compile_lock:
                self._compile_label = "compiling the other features' kernels for the next runs (first run only)"
            self._compile_show()
        try:
            r = c.join(killed=True) if killed else c.join() if self._compile_wait else c.end()
        finally:
            with self._compile_lock:
                self._compile_label = None
                if self._label is None:
                    self._hide()
        self.compiled += r["compiled"]
        if r["processes"] and not self._terminal and not killed:  # on a terminal watch_compiles says it at the end
            self.print(f"compiled {r['compiled']} kernels in {r['processes']} processes ... "
                       f"{time.perf_counter() - self._compile_ahead_t0:.2f} s")

    def table(self, title: str, rows: list[tuple[str, str]]):
        if self.quiet:
            return
        if self.console is not None:
            from rich.table import Table

            t = Table(title=title, show_header=False, title_justify="left")
            t.add_column(style="bold")
            t.add_column()
            for k, v in rows:
                t.add_row(k, v)
            self.console.print(t)
        else:
            print(title)
            for k, v in rows:
                print(f"  {k:<22} {v}")


# --------------------------------------------------------------------------- helpers


def _load(path, time=None):
    """The mesh at ``path`` (at the USD time code ``time``, when given)."""
    from .io import format_for, load

    if not Path(path).exists():
        raise MeshslideError(f"{path}: no such file")
    if Path(path).is_dir():
        raise MeshslideError(f"{path}: is a folder, not a mesh file")
    if time is not None and "time" not in format_for(path).read_options:
        raise MeshslideError(f"--time {time:g}: {path} is not a USD file; --time picks a time code of a USD stage")
    return load(path, time=time)


def _handle(mesh, args) -> int:
    if args.near is not None:
        near = np.asarray(args.near, float)
        if not np.all(np.isfinite(near)):
            raise MeshslideError(f"--near must be 3 finite numbers; got {near.tolist()}")
        referenced = np.flatnonzero(np.diff(mesh.topology.vertex_offsets) > 0)
        if referenced.size == 0:
            raise MeshslideError("the mesh has no faces, so no handle can be picked")
        with np.errstate(over="ignore", invalid="ignore"):
            d = np.linalg.norm(mesh.vertices[referenced] - near, axis=1)
        if not np.isfinite(d).any():
            raise MeshslideError(f"--near {near.tolist()} is too far from the mesh to measure which vertex is nearest")
        return int(referenced[np.nanargmin(np.where(np.isfinite(d), d, np.inf))])
    return args.handle


def _weights(path, mesh):
    if path is None:
        return None
    from .io.weights import read_weights

    return read_weights(path, mesh.n_vertices)


def _save_npz_atomic(path, **arrays):
    from .io.atomic import atomic_write

    with atomic_write(path) as fh:
        np.savez_compressed(fh, **arrays)


def _save_sliding_map(path, res):
    _save_npz_atomic(path, active=res.active, face=res.face, face_coords=res.face_coords,
                     status=res.status, falloff=res.falloff)


def _slid_mesh(mesh, res, carry_uv, out):
    """The slid mesh; with ``carry_uv`` its UVs re-sampled at the landing points."""
    if not carry_uv:
        return mesh.with_positions(res.positions)
    if "uv" in mesh.corner_data:
        uv, kept = res.carry(mesh.corner_data["uv"])
        if kept:
            out.print(f"{kept} UV corners kept their value: their vertex crossed a UV seam")
        return mesh.with_positions(res.positions, corner_data={"uv": uv})
    if "uv" in mesh.vertex_data:
        uv, _ = res.carry(mesh.vertex_data["uv"])
        return mesh.with_positions(res.positions, vertex_data={"uv": uv})
    raise MeshslideError("--carry-uv: the input mesh has no UVs (no 'vt' in the OBJ, 'st' primvar, or u/v in the PLY)")


def _summary(res, mesh, seconds, q=None) -> list[tuple[str, str]]:
    """The summary's rows; ``q`` is ``res.quality()`` when the caller has it already."""
    moved = np.linalg.norm(res.positions[res.active] - mesh.vertices[res.active], axis=1)
    st = np.bincount(res.status, minlength=3)
    q = res.quality() if q is None else q
    rows = [
        ("active vertices", f"{res.active.size:,} of {mesh.n_vertices:,}"),
        ("largest move", f"{moved.max(initial=0):.6g} ({moved.max(initial=0) / mesh.mean_edge_length:.2f} mean edges)"),
        ("landed / boundary / stopped", f"{st[0]:,} / {st[1]:,} / {st[2]:,}"),
        ("flipped faces", f"{q['flipped_faces'].size:,}"),
    ]
    if res.held is not None:
        rows.append(("held back (fold-free guard)", f"{q['held_back'].size:,}"))
    return rows + [("time", f"{seconds * 1e3:.1f} ms")]


# --------------------------------------------------------------------------- commands


def _facts(mesh) -> dict:
    """What ``meshslide info`` tells of a mesh, as numbers (``--json`` prints them as they are)."""
    sizes = np.bincount(np.minimum(mesh.face_sizes, 5), minlength=6)
    loops = mesh.boundary_loops()
    box = None
    if mesh.n_vertices:
        box = [mesh.vertices.min(axis=0).tolist(), mesh.vertices.max(axis=0).tolist()]
    return {
        "vertices": mesh.n_vertices,
        "unreferenced_vertices": int(np.sum(np.diff(mesh.topology.vertex_offsets) == 0)),
        "faces": mesh.n_faces,
        "triangles": int(sizes[3]),
        "quads": int(sizes[4]),
        "ngons": int(sizes[5]),
        "components": mesh.n_components,
        "boundary_loops": len(loops),
        "boundary_edges": int(sum(len(loop) for loop in loops)),
        "manifold": True,  # a mesh that loads is manifold and consistently oriented
        "mean_edge_length": mesh.mean_edge_length,
        "bounding_box": box,
        "attributes": [f"corner {k}" for k in mesh.corner_data] + [f"vertex {k}" for k in mesh.vertex_data]
                      + [f"face {k}" for k in mesh.face_data],
    }


def cmd_info(args, out: _Out) -> int:
    facts = _facts(_load(args.mesh, args.time))
    if args.json:
        print(json.dumps(facts))
        return 0
    f = facts
    box = f["bounding_box"]
    rows = [
        ("vertices", f"{f['vertices']:,}" + (f" ({f['unreferenced_vertices']:,} unreferenced)"
                                            if f["unreferenced_vertices"] else "")),
        ("faces", f"{f['faces']:,}: {f['triangles']:,} triangles, {f['quads']:,} quads, {f['ngons']:,} n-gons"),
        ("components", f"{f['components']:,}"),
        ("boundary loops", f"{f['boundary_loops']:,}" + (f" ({f['boundary_edges']:,} edges)" if f["boundary_loops"]
                                                          else " (closed)")),
        ("manifold", "yes, consistently oriented"),
        ("mean edge length", f"{f['mean_edge_length']:.6g}"),
        ("bounding box", "none (no vertices)" if box is None else
         f"{np.array2string(np.array(box[0]), precision=4)} to {np.array2string(np.array(box[1]), precision=4)}"),
        ("attributes", ", ".join(f["attributes"]) or "none"),
    ]
    out.table(str(args.mesh) + (f" at time {args.time:g}" if args.time is not None else ""), rows)
    return 0


def _read_handles(path, mesh, need_displacement=True):
    """The --handles file: a JSON list (or {"handles": [...]}) of objects with ``vertex``
    (or ``near``: [x, y, z]), ``displacement`` [dx, dy, dz], and ``radius``, ``falloff``
    or ``weights`` (a file path) each."""
    from . import Handle
    from .core.checks import check_radius
    from .core.falloff import check_falloff

    p = Path(path)
    if not p.exists():
        raise MeshslideError(f"{path}: no such handles file")
    try:
        doc = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MeshslideError(f"{path}: not valid JSON ({exc})") from None
    items = doc.get("handles") if isinstance(doc, dict) else doc
    if not isinstance(items, list) or not items:
        raise MeshslideError(f"{path}: expected a non-empty list of handles (or {{\"handles\": [...]}})")
    handles, ds = [], []
    for k, it in enumerate(items):
        where = f"{path}: handle {k}"
        if not isinstance(it, dict):
            raise MeshslideError(f"{where}: expected an object with 'vertex' and 'displacement'")
        unknown = set(it) - {"vertex", "near", "displacement", "radius", "falloff", "weights", "amount"}
        if unknown:
            raise MeshslideError(f"{where}: unknown field(s) {sorted(unknown)}")
        if ("vertex" in it) == ("near" in it):
            raise MeshslideError(f"{where}: give exactly one of 'vertex' or 'near'")
        if "near" in it:
            near = it["near"]
            if not (isinstance(near, list) and len(near) == 3 and all(isinstance(x, (int, float)) for x in near)):
                raise MeshslideError(f"{where}: 'near' must be 3 numbers")
            vertex = _handle(mesh, argparse.Namespace(near=near, handle=None))
        else:
            vertex = it["vertex"]
            if isinstance(vertex, bool) or not isinstance(vertex, int):
                raise MeshslideError(f"{where}: 'vertex' must be an integer; got {vertex!r}")
        if need_displacement:
            disp = it.get("displacement")
            if not (isinstance(disp, list) and len(disp) == 3 and all(isinstance(x, (int, float)) for x in disp)):
                raise MeshslideError(f"{where}: 'displacement' must be 3 numbers; got {disp!r}")
            ds.append(disp)
        else:
            amount = it.get("amount")
            if amount is not None and (isinstance(amount, bool) or not isinstance(amount, (int, float))):
                raise MeshslideError(f"{where}: 'amount' must be a number; got {amount!r}")
            ds.append(amount)
        falloff = it.get("falloff", "cubic")
        radius = it.get("radius")
        if radius is not None and (isinstance(radius, bool) or not isinstance(radius, (int, float))):
            raise MeshslideError(f"{where}: 'radius' must be a number; got {radius!r}")
        weights = _weights(it["weights"], mesh) if "weights" in it else None
        try:
            check_falloff(falloff, callable_ok=False)
            check_radius(radius, weights, names=("'radius'", "'weights'"))
        except MeshslideError as exc:
            raise MeshslideError(f"{where}: {exc}") from None
        handles.append(Handle(vertex, radius, falloff, weights))
    return handles, ds


def _space(mesh, args, handles=None):
    from . import DeformationSpace
    from .core.checks import check_radius

    opts = dict(chart=args.chart, transport=args.transport, region=args.region, boundary=args.boundary)
    if handles is not None:
        return DeformationSpace.from_handles(mesh, handles, **opts)
    handle = _handle(mesh, args)
    weights = _weights(args.weights, mesh)
    check_radius(args.radius, weights, names=("--radius", "--weights"))
    return DeformationSpace(mesh, handle, args.radius, args.falloff, weights, **opts)


def _write_outputs(args, res, slid) -> None:
    """The slid mesh and (``--sliding-map``) the sliding map: both, or neither."""
    from .io import save
    from .io.atomic import committed_together

    with committed_together():
        save(args.output, slid)
        if args.sliding_map:
            _save_sliding_map(args.sliding_map, res)


def _check_slide_paths(args) -> None:
    from .io import format_for

    _check_paths({"input": args.input, "--handles file": args.handles, "--weights file": args.weights},
                 {"output": args.output, "--sliding-map": args.sliding_map})
    format_for(args.output)  # an unknown suffix is refused before the slide, not after it
    if args.sliding_map is not None and Path(args.sliding_map).suffix.lower() != ".npz":
        raise MeshslideError(f"--sliding-map {args.sliding_map}: the sliding map is written as a numpy .npz archive; "
                             "give a path ending in .npz")
    _check_folders({"output": args.output, "--sliding-map": args.sliding_map})


def _check_folders(outputs: dict) -> None:
    """Refuse, before any work, an output whose folder does not exist."""
    for name, path in outputs.items():
        if path is not None and not Path(path).resolve().parent.is_dir():
            raise MeshslideError(f"{name} {path}: no such folder {str(Path(path).resolve().parent)!r}")


def cmd_slide(args, out: _Out) -> int:
    _check_slide_paths(args)
    mesh = _load(args.input)
    handles = ds = None
    if args.handles:
        if args.handle is not None or args.near is not None or args.displacement is not None:
            raise MeshslideError("--handles gives the handles and their displacements; drop --handle/--near/--displacement")
        handles, ds = _read_handles(args.handles, mesh)
    elif args.displacement is None or (args.handle is None and args.near is None):
        raise MeshslideError("give --handle ID (or --near X Y Z) and --displacement DX DY DZ, or --handles FILE.json")
    with out.status("deformation space and slide"):
        t0 = time.perf_counter()
        steps = args.steps
        space = _space(mesh, args, handles)
        if not args.paper:
            # The flow: no face turns over; --steps is the least number of its sub-steps.
            d = np.array(ds, float) if handles is not None else args.displacement
            res = space.displace(d, fold_free=True, steps=None if steps == "auto" else steps)
        elif handles is not None:
            if steps not in ("auto", 1):
                raise MeshslideError("--steps works with one handle (--handle or --near), not with --handles")
            res = space.displace(np.array(ds, float))
        else:
            from .core.strokes import displace_in_parts

            res = displace_in_parts(space, args.displacement, steps)
        seconds = time.perf_counter() - t0
    _write_outputs(args, res, _slid_mesh(mesh, res, args.carry_uv, out))
    q = res.quality()
    out.table(f"slid {args.input} -> {args.output} (handles {', '.join(map(str, space.handles))})",
              _summary(res, mesh, seconds, q))
    folded = q["flipped_faces"].size
    if args.paper and folded:
        out.print(f"{folded} faces folded; drop --paper to slide without folding")
    return 0


def cmd_radial(args, out: _Out) -> int:
    """gather / spread: vertices slide toward or away from the handle (§1 of the paper)."""
    _check_slide_paths(args)
    mesh = _load(args.input)
    sign = 1.0 if args.command == "gather" else -1.0
    handles = None
    if args.handles:
        handles, amounts = _read_handles(args.handles, mesh, need_displacement=False)
        amount = [sign * (args.amount if a is None else a) for a in amounts]
    else:
        if args.handle is None and args.near is None:
            raise MeshslideError("give --handle ID (or --near X Y Z), or --handles FILE.json")
        amount = sign * args.amount
    with out.status(args.command):
        t0 = time.perf_counter()
        space = _space(mesh, args, handles)
        res = space.displace_radial(amount)
        seconds = time.perf_counter() - t0
    _write_outputs(args, res, _slid_mesh(mesh, res, args.carry_uv, out))
    out.table(f"{args.command} {args.input} -> {args.output}", _summary(res, mesh, seconds))
    return 0


def cmd_render(args, out: _Out) -> int:
    from .render import picture_format, render_before_after, render_png

    _check_paths({"input": args.input, "--before mesh": args.before}, {"output": args.output})
    picture_format(args.output)  # .png, .jpg or .jpeg: refused before the render
    _check_folders({"output": args.output})
    mesh = _load(args.input, args.time)
    before = _load(args.before, args.time) if args.before else None
    opts = dict(view=tuple(args.view) if args.view else None, size=tuple(args.size) if args.size else None,
                focus="moved" if args.focus_moved else None, title=args.title)
    opts = {k: v for k, v in opts.items() if v is not None}
    with out.status(f"render {args.output}"):
        if before is not None and args.side_by_side:
            render_before_after(args.output, before, mesh, **opts)
        else:
            render_png(args.output, mesh, before=before, **opts)
    return 0


def cmd_view(args, out: _Out) -> int:
    """The paper's modelling brush in the browser (the ``viewer`` extra)."""
    try:
        from .viewer import run
    except ImportError as exc:
        raise MeshslideError(f"the brush needs the viewer extra: pip install \"meshslide[viewer]\" ({exc})") from None
    _load(args.mesh)  # a bad file is a one-line error before the server starts
    return run(args.mesh, host=args.host, port=args.port, radius=args.radius, falloff=args.falloff,
               region=args.region, fold_free=not args.paper, print_fn=out.print) or 0


def _new_folder(base: Path) -> Path:
    for k in range(1, 1000):
        p = base if k == 1 else base.with_name(f"{base.name}-{k}")
        if not p.exists():
            return p
    raise MeshslideError(f"{base}: could not find a free folder name")


def cmd_demo(args, out: _Out) -> int:
    """Slide the bundled ICT face: the brow skin up the forehead, as the paper's deformer does."""
    folder = Path(args.folder) if args.folder else _new_folder(Path.cwd() / "meshslide-demo")
    if folder.exists() and not folder.is_dir():
        raise MeshslideError(f"{folder}: is a file, not a folder for the demo's files")
    created = [p for p in [folder, *folder.parents] if not p.exists()]
    folder.mkdir(parents=True, exist_ok=True)
    try:
        return _demo(folder, out)
    except BaseException:
        # Nothing left behind: the folders this run made go again while they are empty.
        for p in created:
            with contextlib.suppress(OSError):
                p.rmdir()
        raise


def _demo(folder: Path, out: _Out) -> int:
    from . import DeformationSpace
    from .data import ict_face
    from .io import save
    from .io.atomic import committed_together

    with out.status("load the ICT face"):
        mesh = ict_face()
    P = mesh.vertices
    lo, hi = P.min(axis=0), P.max(axis=0)
    # The handle: the forehead skin above the left brow (x > 0 is the face's left, +y up, +z forward).
    target = np.array([lo[0] + 0.64 * (hi[0] - lo[0]), lo[1] + 0.80 * (hi[1] - lo[1]), hi[2]])
    front = np.flatnonzero(mesh.vertex_normals[:, 2] > 0.5)
    handle = int(front[np.argmin(np.linalg.norm(P[front] - target, axis=1))])
    radius = 0.12 * float(np.linalg.norm(hi - lo))
    edge = mesh.mean_edge_length
    n = mesh.vertex_normals[handle]
    up = np.array([0.0, 1.0, 0.0]) - n[1] * n
    d = 3.0 * edge * up / np.linalg.norm(up)
    with out.status("build the deformation space"):
        space = DeformationSpace(mesh, handle, radius)
        space.displace(np.zeros(3))
    t0 = time.perf_counter()
    space = DeformationSpace(mesh, handle, radius)
    t1 = time.perf_counter()
    res = space.displace(d, fold_free=True)  # as `meshslide slide` does by default: no face turns over
    t2 = time.perf_counter()
    slid = mesh.with_positions(res.positions)
    out_mesh = folder / "ict_face_slid.obj"
    picture = folder / "before_after.png"
    with committed_together():  # the demo's files appear together, or none of them
        save(out_mesh, slid)
        save(folder / "ict_face.obj", mesh)
        _save_sliding_map(folder / "sliding_map.npz", res)
        try:
            from .render import render_before_after

            with out.status("render the before/after picture"):
                render_before_after(picture, mesh, slid, focus=(P[handle], 1.6 * radius), view=(15.0, 5.0),
                                    title="meshslide demo: the brow skin slides up the forehead; the shape stays")
        except MeshslideError as exc:
            picture = None
            out.print(f"no picture: {exc}")
    rows = _summary(res, mesh, t2 - t0) + [
        ("deformation space", f"{(t1 - t0) * 1e3:.1f} ms (charts + region basis)"),
        ("fold-free slide", f"{(t2 - t1) * 1e3:.2f} ms"),
        ("handle", f"vertex {handle}, radius {radius:.4g}, |d| = {np.linalg.norm(d):.4g}"),
        ("wrote", f"{out_mesh.name}, ict_face.obj, sliding_map.npz" + (", before_after.png" if picture else "")),
        ("folder", str(folder)),
    ]
    out.table("meshslide demo: the ICT face", rows)
    return 0


# --------------------------------------------------------------------------- parser


def _parser() -> argparse.ArgumentParser:
    from . import __version__
    from .deform import add_bake_command

    p = _Parser(prog="meshslide", description="Slide mesh vertices over their own surface without changing its shape "
                                              "(Pinskiy, Sliding Deformation, EG 2010).")
    p.add_argument("--version", action="version", version=f"meshslide {__version__}")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    _add_slide_commands(sub)
    _add_other_commands(sub)
    add_bake_command(sub)
    for s in sub.choices.values():
        _add_quiet(s)
    return p


def _add_slide_commands(sub) -> None:
    """``info``, ``slide``, ``gather`` and ``spread``."""
    from .io.registry import suffixes

    s = sub.add_parser("info", help="counts, face kinds, components, boundary loops, manifold check")
    s.add_argument("mesh", help=f"a mesh file ({' '.join(suffixes())})")
    s.add_argument("--json", action="store_true", help="print the facts as one JSON object (numbers as numbers)")
    s.add_argument("--time", type=_number(), metavar="T", help="USD input: the time code to read (default: the stage's)")
    s.set_defaults(run=cmd_info)

    s = sub.add_parser("slide", help="slide the vertices around a handle by a displacement")
    s.add_argument("input", help="the mesh to slide")
    s.add_argument("output", help="where to write the slid mesh (any supported format)")
    s.add_argument("--displacement", "-d", type=_number(), nargs=3, metavar=("DX", "DY", "DZ"),
                   help="the handle's displacement (its part along the normal is dropped)")
    _region_options(s)
    s.add_argument("--paper", action="store_true",
                   help="the paper's map, one jump per vertex (folds once |d| > r / 1.5 with the cubic falloff); "
                        "default: the fold-free flow")
    s.add_argument("--steps", default="auto", type=_steps, metavar="K",
                   help="fold-free (the default): at least K sub-steps of the flow (the count is automatic); "
                        "with --paper: make the slide in K parts, each traced on the surface from where the last "
                        "landed (converges as K grows); default auto: one part while the longest move is within "
                        "four edge lengths, one more for every four beyond; at most 1024")
    s.set_defaults(run=cmd_slide)

    for name, what in (("gather", "toward"), ("spread", "away from")):
        s = sub.add_parser(name, help=f"slide the vertices {what} the handle: more (or less) resolution there, same shape")
        s.add_argument("input")
        s.add_argument("output")
        s.add_argument("--amount", "-a", type=_number(hi=1.0, below=True), default=0.5,
                       help="the fraction of each vertex's distance to the handle it moves, times the falloff (default 0.5)")
        _region_options(s, displacement=False)
        s.set_defaults(run=cmd_radial)


def _add_other_commands(sub) -> None:
    """``render``, ``view`` and ``demo``."""
    from . import FALLOFFS
    from .core.region import REGIONS

    s = sub.add_parser("render", help="a picture of a mesh; with --before, moved vertices coloured by distance")
    s.add_argument("input")
    s.add_argument("output", help="the picture to write: .png, or .jpg/.jpeg for JPEG")
    s.add_argument("--before", metavar="MESH", help="the same mesh before it moved")
    s.add_argument("--side-by-side", action="store_true", help="with --before: two panels, before and after")
    s.add_argument("--focus-moved", action="store_true", help="frame the vertices that moved")
    s.add_argument("--view", type=_number(), nargs=2, metavar=("AZIMUTH", "ELEVATION"), help="degrees; default 0 10")
    s.add_argument("--size", type=_whole(32, 16384), nargs=2, metavar=("W", "H"), help="pixels (32 to 16384)")
    s.add_argument("--time", type=_number(), metavar="T", help="USD input: the time code to render (default: the stage's)")
    s.add_argument("--title", help="the title line ('' for none)")
    s.set_defaults(run=cmd_render)

    s = sub.add_parser("view", help="the brush: slide vertices interactively in a local web page")
    s.add_argument("mesh")
    s.add_argument("--port", type=_whole(0, 65535), default=8080,
                   help="the first port to try (0: any free one; default 8080, or the next free one)")
    s.add_argument("--host", default="127.0.0.1", help="listen address (default 127.0.0.1: this machine only)")
    s.add_argument("--radius", type=_number(0.0, above=True), help="first brush size (default: 8 mean edge lengths)")
    s.add_argument("--falloff", default="cubic", choices=sorted(FALLOFFS))
    s.add_argument("--region", default="ball", choices=list(REGIONS),
                   help="the brush's first region: within the radius in 3D (default) or over the surface")
    s.add_argument("--paper", action="store_true",
                   help="start with the paper's map instead of the fold-free slide (the page has a toggle)")
    s.set_defaults(run=cmd_view)

    s = sub.add_parser("demo", help="slide the bundled ICT face and write the result and a picture")
    s.add_argument("folder", nargs="?", help="where to write (default: a new folder meshslide-demo here)")
    s.set_defaults(run=cmd_demo)


def _region_options(s, displacement=True) -> None:
    """The options of the commands that slide a region: the handle, the region, the engine's modes."""
    from . import FALLOFFS
    from .core.charts import CHARTS
    from .core.region import REGIONS
    from .core.space import BOUNDARY_MODES
    from .core.transports import DEFAULT_TRANSPORT, TRANSPORTS

    g = s.add_mutually_exclusive_group()
    g.add_argument("--handle", type=_whole(), metavar="ID", help="the handle vertex")
    g.add_argument("--near", type=_number(), nargs=3, metavar=("X", "Y", "Z"), help="take the vertex nearest this point")
    g.add_argument("--handles", metavar="FILE.json",
                   help="several handles: a JSON list of {vertex|near, " + ("displacement, " if displacement else "amount, ")
                   + "radius|weights, falloff}")
    s.add_argument("--radius", "-r", type=_number(0.0, above=True),
                   help="region radius (may be omitted with --weights)")
    s.add_argument("--falloff", default="cubic", choices=sorted(FALLOFFS), help="default: cubic")
    s.add_argument("--weights", metavar="FILE", help="per-vertex weights in [0, 1] (.npy, or text: one per vertex)")
    s.add_argument("--region", default="ball", choices=list(REGIONS),
                   help="ball: within the radius in 3D (the paper's; default); surface: over the surface")
    s.add_argument("--boundary", default="stop", choices=list(BOUNDARY_MODES),
                   help="at an open boundary: stop on it (default) or slide along it")
    s.add_argument("--chart", default="geodesic", choices=list(CHARTS), help="default: geodesic")
    s.add_argument("--transport", default=DEFAULT_TRANSPORT, choices=list(TRANSPORTS),
                   help="default: geodesic")
    s.add_argument("--sliding-map", metavar="OUT.npz", help="also write the sliding map (active, face, face_coords)")
    s.add_argument("--carry-uv", action="store_true",
                   help="re-sample the UVs where each vertex lands, so the texture stays on the surface "
                        "(without it the UVs move with the vertices: the texture slides)")


def _kernel_steps(args) -> list[str] | None:
    """The warm-up steps (:func:`meshslide.warm_up`) whose kernels the command runs (the
    demo: every feature's, its own first): what a first run compiles in processes while it
    runs (None: none).  A kernel the command calls beyond them is compiled by the workers
    too, when the call comes (:meth:`_Out.compile_ahead`)."""
    from .warmup import PARALLEL_STEP, step_names

    command = getattr(args, "command", None)
    if command == "demo":
        # What the demo runs first, then what the other features run (not the parallel
        # specializations: the serial twins serve them, warm_up() compiles those).
        return [name for name in step_names() if name != PARALLEL_STEP]
    if command == "render":
        return ["mesh", "files", "picture"]
    if command not in ("slide", "gather", "spread"):
        return None
    steps = ["mesh", "files", "slide", "two components"]
    if command != "slide":
        steps.append("gather and spread")
    elif not args.paper:
        steps += ["fold-free slide", "slide in parts"]  # the flow's sub-steps trace as a slide in parts does
    elif args.steps not in ("auto", 1):
        steps.append("slide in parts")
    if getattr(args, "handles", None):
        steps.append("several handles")
    options = {("region", "surface"): "surface region", ("boundary", "slide"): "boundary slide",
               ("transport", "normal-curve"): "normal-curve transport", ("transport", "upwind"): "upwind transport",
               ("transport", "paper"): "paper's steps", ("chart", "paper"): "paper's steps"}
    for (option, value), step in options.items():
        if getattr(args, option, None) == value and step not in steps:
            steps.append(step)
    return steps


@contextlib.contextmanager
def _serial_first():
    """A command waits on its first run: its parallel kernels run their serial twins until
    the parallel code is in the kernel cache (meshslide._jit.serial_first)."""
    from . import _jit  # the module, not a name of it: cli.py stays out of the kernel cache's digest

    saved, _jit.serial_first = _jit.serial_first, True
    try:
        yield
    finally:
        _jit.serial_first = saved


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0, 2 for bad input, 130 on Ctrl+C, 143 on SIGTERM)."""
    from .io.atomic import replaced

    args = None
    written = replaced()
    try:
        with _signals(), warnings.catch_warnings():
            # The promise is one line on stderr: what a library warns of is either an error
            # below or nothing the user can act on.
            warnings.simplefilter("ignore")
            args = _parser().parse_args(argv)
            out = _Out(args.quiet)
            with out.watch_compiles(), _serial_first():
                steps = _kernel_steps(args)
                try:
                    if steps:
                        out.compile_ahead(steps, ["demo"] if args.command == "demo" else None)
                    status = args.run(args, out)
                except BaseException:
                    out.end_compile(killed=True)
                    raise
                out.end_compile()
                return status
    except MeshslideError as exc:
        print(f"meshslide: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"meshslide: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(_interrupted(args, "interrupted", written), file=sys.stderr)
        return 130
    except _Terminated:
        print(_interrupted(args, "terminated", written), file=sys.stderr)
        return 143


def _exit(status: int) -> None:
    """Leave with ``status``: what the command did is decided and said, so a Ctrl+C or
    SIGTERM during the interpreter's exit changes nothing and is not reported."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    sys.exit(status)


if __name__ == "__main__":
    _exit(main())
