"""The bake: a rig evaluated over a shot's frames and written to a USD layer.

How a bake runs
---------------
1. The client reads the rig and the stage and checks the rig against it (every error
   names its field), and works out the frames (``--frames``, or the points' time
   samples).
2. The bake's *key* is a SHA-256 of everything the result depends on: the rig (in
   canonical form), the bytes of every layer file the stage is composed of and of
   every weights file, the frames, the output format and meshslide's version.
3. The work folder ``OUT.partial/`` beside the output holds ``manifest.json`` (the key
   and what went into it) and one ``frame-NNNNNN.npz`` per finished frame (the ids of
   the vertices the slide moved and their float32 points), each written to a
   temporary name and moved into place, so a frame file is whole or absent.  A re-run
   with the same key skips the frames that are there; a different key is refused
   (``restart=True`` / ``--restart`` discards the folder and starts over).
4. The frames still to do go out in chunks: in this process, or as tasks on Dask
   (a ``LocalCluster`` of worker processes, or a scheduler at an address).  Workers
   get paths and frame times, not arrays: each opens the stage itself and keeps its
   :class:`~meshslide.deform.Deformer` for the next chunk.  Results come back to the
   client, which alone writes the work folder.
5. When every frame is there, the output is assembled deterministically: by default a
   sparse layer over the input stage (its sublayer, by a path relative to the output)
   that holds only the mesh's ``points`` (and ``extent``, where the input authors one)
   as time samples, the baked frames slid and the input's other samples as they are;
   with ``flatten`` the whole input stage flattened to one layer with the baked
   frames' samples set.  Either has a fixed documentation string (no time stamps, no
   absolute paths) and is exported to a temporary file beside the output and moved over
   it with ``os.replace``.  The work folder is then removed.
   An interrupted bake therefore finishes with a file byte-identical to an
   uninterrupted one, and the output is never half written.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import shutil
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import FormatError, MeshslideError
from ..io.atomic import atomic_path, atomic_write
from .deformer import Deformer
from .rig import Rig, load_rig
from .stage import Animation, file_digest

__all__ = ["bake", "bake_shots", "BakeJob", "BakeReport", "parse_frames", "compute_frames", "BakeError"]

MANIFEST = "manifest.json"
_FORMAT = 1
# The most frames one bake may take (a day of film at 24 fps is about two million): a
# typo such as 1:1e12 is refused at once rather than filling the memory with frame times.
MAX_FRAMES = 10_000_000


class BakeError(MeshslideError):
    """A bake cannot run as asked: bad frames, a work folder from other arguments, no Dask."""


# --------------------------------------------------------------------------- frames


def parse_frames(text: str) -> list[float]:
    """Frames from ``"A:B"`` (inclusive), ``"A:B:STEP"``, ``"F"``, or a comma list of those.

    Raises
    ------
    BakeError
        Naming the part that is not a frame range.
    """
    out = set()
    for part in str(text).split(","):
        part = part.strip()
        bits = part.split(":")
        try:
            nums = [float(b) for b in bits]
        except ValueError:
            nums = None
        if not part or nums is None or len(nums) > 3 or not all(math.isfinite(x) for x in nums):
            raise BakeError(f"--frames: {part!r} is not a frame range; expected A:B (inclusive), A:B:STEP, F or a comma list")
        if len(nums) == 1:
            out.add(nums[0])
            continue
        a, b = nums[0], nums[1]
        step = nums[2] if len(nums) == 3 else 1.0
        if step <= 0 or b < a:
            raise BakeError(f"--frames: {part!r} is empty; expected A <= B and STEP > 0")
        n = int(math.floor((b - a) / step + 1e-9)) + 1
        if n + len(out) > MAX_FRAMES:
            raise BakeError(f"--frames: {part!r} is {n:,} frames; a bake takes at most MAX_FRAMES = {MAX_FRAMES:,}")
        out.update(a + k * step for k in range(n))
    return sorted(out)


def _frame_label(frames: Sequence[float]) -> str:
    if not frames:
        return "no frames"
    f = lambda x: f"{x:g}"  # noqa: E731
    return f"{len(frames)} frames, {f(frames[0])} to {f(frames[-1])}" if len(frames) > 1 else f"frame {f(frames[0])}"


# --------------------------------------------------------------------------- worker side

_DEFORMERS: dict = {}


def _deformer_for(spec: dict) -> Deformer:
    """The worker's deformer for a rig on a stage, kept for later tasks (of this bake or another
    over the same rig and input files)."""
    d = _DEFORMERS.get(spec["deformer"])
    if d is None:
        if len(_DEFORMERS) >= 4:
            _DEFORMERS.pop(next(iter(_DEFORMERS)))
        d = Deformer(Rig.from_json(spec["rig"]), Animation(spec["input"], spec["rig"]["mesh"]))
        _DEFORMERS[spec["deformer"]] = d
    return d


def compute_frames(spec: dict, items: Sequence[tuple[int, float]], delay: float = 0.0) -> list[tuple]:
    """The task a bake sends out: evaluate the deformer at each ``(index, time)``.

    ``spec`` is ``{"key", "deformer" (a hash of the rig and the input files), "rig"
    (canonical JSON form), "input" (the stage's path)}``: the worker opens the stage
    itself and keeps the deformer for later chunks.  Returns ``(index, time, ids (A,) int32, points (A, 3) float32,
    read_seconds, slide_seconds, flipped_faces)`` per frame.  ``delay`` sleeps after each frame (for
    tests that interrupt a bake).
    """
    d = _deformer_for(spec)
    out = []
    for index, t in items:
        t0 = _time.perf_counter()
        r = d.frame(t)
        t1 = _time.perf_counter()
        ids = r.active
        out.append((int(index), float(t), ids.astype(np.int32), r.positions[ids].astype(np.float32), r.read_seconds,
                    t1 - t0 - r.read_seconds, int(r.slide.quality()["flipped_faces"].size)))
        if delay:
            _time.sleep(delay)
    return out


# --------------------------------------------------------------------------- the plan of one shot


@dataclass
class BakeJob:
    """One shot to bake: a rig, the input stage, the output layer, the frames (``None``: all)."""

    rig: Rig | str
    input: str | None
    output: str
    frames: Sequence[float] | None = None


@dataclass
class BakeReport:
    """What a bake did.

    Attributes
    ----------
    output : str
    frames : list of float
        Every frame in the output's baked range.
    computed : int
        Frames computed by this run (the others were there from an interrupted run).
    resumed : int
    seconds : float
        Wall time of the whole run.
    read_seconds, slide_seconds : float
        Summed over the frames computed by this run: reading the base points and locators,
        and the slide.
    write_seconds : float
        Assembling and writing the output layer.
    compute_seconds : float
        Wall time of the frames' part of the run: from sending out the first task to
        storing the last result (with several shots, the same for each).
    runner : str
        Where the frames ran ("in this process", "on a local Dask cluster of 2 workers", ...).
    worst_frame : float or None
        Of the frames computed by this run, the one with the most faces turned over
        (``SlideResult.quality``), and ``worst_flipped`` how many; None and 0: no fold.
    fold_free : bool
        Whether the rig slides fold-free.
    """

    output: str
    frames: list
    computed: int = 0
    resumed: int = 0
    seconds: float = 0.0
    read_seconds: float = 0.0
    slide_seconds: float = 0.0
    write_seconds: float = 0.0
    compute_seconds: float = 0.0
    runner: str = ""
    worst_frame: float | None = None
    worst_flipped: int = 0
    fold_free: bool = False


@dataclass
class _Plan:
    job: BakeJob
    deformer: Deformer
    output: Path
    partial: Path
    frames: list
    key: str
    spec: dict
    done: set = field(default_factory=set)
    report: BakeReport | None = None

    def frame_file(self, index: int) -> Path:
        return self.partial / f"frame-{index:06d}.npz"

    def pending(self) -> list[tuple[int, float]]:
        return [(i, t) for i, t in enumerate(self.frames) if i not in self.done]

    def store(self, index, t, ids, points) -> None:
        buf = _npz_bytes(time=np.float64(t), ids=ids, points=points)
        with atomic_write(self.frame_file(index)) as f:
            f.write(buf)
        self.done.add(index)


def _npz_bytes(**arrays) -> bytes:
    import io

    b = io.BytesIO()
    np.savez(b, **arrays)
    return b.getvalue()


def _load_frame(path: Path, t: float, V: int):
    """(ids, points) from a frame file, or ``None`` if it is not a whole, matching frame."""
    try:
        with np.load(path, allow_pickle=False) as z:
            ids, pts, tt = z["ids"], z["points"], float(z["time"])
    except Exception:  # noqa: BLE001 - any unreadable file is just redone
        return None
    if tt != t or ids.ndim != 1 or pts.shape != (ids.size, 3) or pts.dtype != np.float32:
        return None
    if ids.size and (ids.min() < 0 or ids.max() >= V):
        return None
    return ids, pts


def _make_plan(job: BakeJob, restart: bool) -> _Plan:
    from .. import __version__

    rig = load_rig(job.rig) if not isinstance(job.rig, Rig) else job.rig
    src = job.input if job.input is not None else rig.stage
    if src is None:
        raise BakeError("give --in: the rig names no stage")
    src = os.path.abspath(os.fspath(src))
    output = Path(os.path.abspath(os.fspath(job.output)))
    if output.suffix.lower() not in (".usd", ".usda", ".usdc"):
        raise BakeError(f"--out {job.output}: the output is a USD layer (.usd, .usda or .usdc); got {output.suffix or 'no suffix'!r}")
    if os.path.exists(output) and os.path.exists(src) and os.path.samefile(output, src):
        raise BakeError(f"--out {job.output} is the input stage; a bake never modifies its input")
    others = [("the rig file", rig.path)] + [("a weights file", sl.weights_file) for sl in rig.sliders]
    for what, p in others:
        if p is not None and os.path.exists(output) and os.path.exists(p) and os.path.samefile(output, p):
            raise BakeError(f"--out {job.output} is {what}; a bake never modifies its input")
    if not output.parent.is_dir():
        raise BakeError(f"--out {job.output}: no such folder {str(output.parent)!r}")
    deformer = Deformer(rig, Animation(src, rig.mesh))
    frames = sorted(float(t) for t in job.frames) if job.frames is not None else deformer.times()
    if not frames:
        raise BakeError(f"{src}: the points have no time samples and the stage no start and end time codes; give --frames A:B")
    deformer.displacements(frames[0])  # the locators can be read (their prims were checked by the Deformer)
    rig_json = rig.to_json()
    rig_json["mesh"] = deformer.animation.prim_path
    inputs = {p: file_digest(p) for p in deformer.animation.layer_files()}
    for s in rig.sliders:
        if s.weights_file is not None:
            inputs[s.weights_file] = file_digest(s.weights_file)
    keyed = {"format": _FORMAT, "meshslide": __version__, "rig": {k: v for k, v in rig_json.items() if k != "stage"},
             "inputs": sorted(inputs.values()), "frames": frames, "output_format": output.suffix.lower()}
    key = hashlib.sha256(json.dumps(keyed, sort_keys=True).encode()).hexdigest()
    same_deformer = json.dumps([keyed["meshslide"], keyed["rig"], keyed["inputs"], src], sort_keys=True)
    deformer_key = hashlib.sha256(same_deformer.encode()).hexdigest()
    partial = output.with_name(output.name + ".partial")
    manifest = partial / MANIFEST
    done = set()
    if partial.exists():
        if not partial.is_dir():
            raise BakeError(f"{partial} is in the way of the bake's work folder; remove it")
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError):
            old = None
        if old is not None and old.get("key") != key and not restart:
            what = [name for name, a, b in (("the rig", old.get("rig"), keyed["rig"]),
                                            ("the input files", old.get("inputs"), keyed["inputs"]),
                                            ("the frames", old.get("frames"), keyed["frames"]),
                                            ("the output format", old.get("output_format"), keyed["output_format"]),
                                            ("the meshslide version", old.get("meshslide"), keyed["meshslide"]))
                    if a != b]
            raise BakeError(f"{partial} holds an interrupted bake with other arguments (changed: {', '.join(what) or 'the inputs'}); "
                            "re-run with the same arguments to continue it, or with --restart to discard it")
        if restart or old is None:
            shutil.rmtree(partial)
    if not partial.exists():
        partial.mkdir()
        with atomic_write(manifest) as f:
            f.write(json.dumps({**keyed, "key": key, "input": src, "output": str(output)}, indent=1,
                               sort_keys=True).encode())
    V = deformer.mesh.n_vertices
    plan = _Plan(job, deformer, output, partial, frames, key,
                 {"key": key, "deformer": deformer_key, "rig": rig_json, "input": src})
    for i, t in enumerate(frames):
        if plan.frame_file(i).exists():
            if _load_frame(plan.frame_file(i), t, V) is not None:
                done.add(i)
            else:
                plan.frame_file(i).unlink()
    for stray in partial.glob(".*.tmp*"):
        stray.unlink()
    plan.done = done
    plan.report = BakeReport(str(output), frames, resumed=len(done))
    return plan


# --------------------------------------------------------------------------- assembling the output


# The input root layer's metadata a sparse bake repeats in its own root layer: a stage
# reads them from its root layer only (time codes, frame rate, axis, units, default prim).
_STAGE_METADATA = ("defaultPrim", "startTimeCode", "endTimeCode", "timeCodesPerSecond", "framesPerSecond", "upAxis",
                   "metersPerUnit")


def _baked_points(plan: _Plan, with_input: bool):
    """Yield ``(t, points (V, 3) float32, baked)`` in time order: every baked frame with its
    slid points, and (``with_input``: for a sparse layer, whose samples hide all of the
    input's) every other time sample of the input's points as the input has it."""
    a = plan.deformer.animation
    V = a.n_vertices
    baked = {t: i for i, t in enumerate(plan.frames)}
    times = set(baked) | ({float(x) for x in a._points.GetTimeSamples()} if with_input else set())
    for t in sorted(times):
        P = a.points32(t)
        if t in baked:
            got = _load_frame(plan.frame_file(baked[t]), t, V)
            if got is None:
                raise BakeError(f"{plan.frame_file(baked[t])}: the frame file went missing or is damaged; "
                                "re-run the bake to redo it")
            ids, pts = got
            P[ids] = pts
        yield t, P, t in baked


def _assemble(plan: _Plan, flatten: bool = False) -> float:
    """Write the output layer from the frame files; returns the seconds it took.

    By default the layer is sparse: the input stage is its sublayer (by a path relative to
    the output), and it holds only what the bake changed, the mesh's ``points`` (and
    ``extent``, where the input authors one) as time samples, over the input's prims.
    Opening it shows the input's animation with the skin slid.  ``flatten``: the whole
    input stage flattened into the one layer, with the same samples set.
    """
    from ..io.usd import pxr_modules

    from .. import __version__

    t0 = _time.perf_counter()
    pxr = pxr_modules()
    Sdf, Vt = pxr.Sdf, pxr.Vt
    a = plan.deformer.animation
    stage = a.stage
    root = stage.GetRootLayer()
    rig = plan.deformer.rig
    rig_name = os.path.basename(rig.path) if rig.path else "a rig"
    note = (f"Baked by meshslide {__version__} (the sliding deformer): {rig_name} on {os.path.basename(a.path)}, "
            f"{_frame_label(plan.frames)}, mode {rig.mode}.")
    prim = Sdf.Path(a.prim_path)
    points_path = prim.AppendProperty("points")
    extent_path = prim.AppendProperty("extent")
    has_extent = stage.GetPrimAtPath(a.prim_path).GetAttribute("extent").HasAuthoredValue()
    if flatten:
        layer = stage.Flatten()
        doc = root.documentation
        layer.documentation = f"{doc}\n\n{note}" if doc else note
    else:
        layer = Sdf.Layer.CreateAnonymous(plan.output.suffix.lower())
        for key in _STAGE_METADATA:
            if root.pseudoRoot.HasInfo(key):
                layer.pseudoRoot.SetInfo(key, root.pseudoRoot.GetInfo(key))
        layer.documentation = note
        layer.subLayerPaths.append(Path(os.path.relpath(a.path, plan.output.parent)).as_posix())
        spec = Sdf.CreatePrimInLayer(layer, prim)
        Sdf.AttributeSpec(spec, "points", Sdf.ValueTypeNames.Point3fArray)
        if has_extent:
            Sdf.AttributeSpec(spec, "extent", Sdf.ValueTypeNames.Float3Array)
    # The flattened layer has the input's own samples already; a sparse one repeats them.
    for t, P, _ in _baked_points(plan, with_input=not flatten):
        layer.SetTimeSample(points_path, t, Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(P)))
        if has_extent:
            layer.SetTimeSample(extent_path, t, Vt.Vec3fArray.FromNumpy(np.stack([P.min(0), P.max(0)])))
    args = {}
    if plan.output.suffix.lower() == ".usd":
        args["format"] = "usdc"
    with atomic_path(plan.output) as tmp:
        if not layer.Export(tmp, args=args):
            raise FormatError(f"cannot write {plan.output}")
    shutil.rmtree(plan.partial, ignore_errors=True)
    return _time.perf_counter() - t0


# --------------------------------------------------------------------------- runners


def _chunks(items: list, n: int) -> list[list]:
    if not items:
        return []
    size = max(1, math.ceil(len(items) / n))
    return [items[k:k + size] for k in range(0, len(items), size)]


def _dask():
    """``dask.distributed``, or ``None`` when the ``dask`` extra is not installed."""
    try:
        import dask.distributed
    except ImportError:
        return None
    return dask.distributed


def bake_shots(jobs: Sequence[BakeJob], *, workers: int | None = None, scheduler: str | None = None,
               client=None, serial: bool | None = None, restart: bool = False,
               progress: Callable[[int, int], None] | None = None, chunk_frames: int | None = None,
               frame_delay: float = 0.0, log: Callable[[str], None] | None = None,
               flatten: bool = False) -> list[BakeReport]:
    """Bake several shots; their frames go out together as one set of tasks.

    Parameters
    ----------
    jobs : sequence of BakeJob
    workers : int, optional
        Worker processes of the local Dask cluster (default: the machine's cores).
    scheduler : str, optional
        A Dask scheduler's address (``tcp://host:8786``): run the tasks there.  The
        workers must see the stage (and weights) at the same paths.
    client : dask.distributed.Client, optional
        An existing client (overrides ``scheduler`` and ``workers``).
    serial : bool, optional
        ``True``: in this process, one frame after another.  Default: Dask when it is
        installed, else in-process (``log`` says so).
    restart : bool
        Discard work folders left by bakes with other arguments (by default they are
        refused).
    progress : callable(done, total), optional
        Called as frames finish (and once at the start with the frames already done).
    chunk_frames : int, optional
        Frames per task (default: about four tasks per worker).
    frame_delay : float
        Seconds to sleep after each frame (for tests that interrupt a bake).
    log : callable(str), optional
    flatten : bool
        Write the whole input stage flattened into the output, instead of a sparse layer
        over it (the default: the input as sublayer, only the slid ``points`` and
        ``extent`` as time samples).

    Returns
    -------
    list of BakeReport

    Raises
    ------
    RigError, BakeError, FormatError
    """
    say = log or (lambda s: None)
    t_start = _time.perf_counter()
    plans = [_make_plan(j, restart) for j in jobs]
    outs = [p.output for p in plans]
    if len(set(outs)) != len(outs):
        raise BakeError("two shots write the same --out file")
    for p in plans:
        if p.done:
            say(f"{p.output.name}: resuming, {len(p.done)} of {len(p.frames)} frames already baked")
    tally = _Tally(plans, progress)
    work = [(k, item) for k, p in enumerate(plans) for item in p.pending()]
    dd = None
    if serial is None:
        dd = _dask() if work else None
        serial = dd is None and client is None and scheduler is None
        if serial and work and client is None and scheduler is None:
            say('dask is not installed: baking in this process (pip install "meshslide[dask]" for parallel bakes)')
    elif not serial:
        dd = _dask()
    runner = "in this process"
    t_compute = _time.perf_counter()
    if work and serial:
        for k, p in enumerate(plans):
            _DEFORMERS[p.spec["deformer"]] = p.deformer
            items = p.pending()
            size = chunk_frames or 1
            for c in _chunks(items, max(1, math.ceil(len(items) / size))):
                tally.take(k, compute_frames(p.spec, c, frame_delay))
    elif work:
        if dd is None:
            raise BakeError('a Dask bake needs dask and distributed: pip install "meshslide[dask]"')
        runner, t_compute = _bake_on_dask(dd, plans, tally, len(work), client=client, scheduler=scheduler,
                                          workers=workers, chunk_frames=chunk_frames, frame_delay=frame_delay, say=say)
    t_compute = _time.perf_counter() - t_compute
    for p in plans:
        p.report.compute_seconds = t_compute if work else 0.0
        p.report.write_seconds = _assemble(p, flatten)
        p.report.runner = runner
        p.report.fold_free = p.deformer.rig.fold_free
        p.report.seconds = _time.perf_counter() - t_start
    return [p.report for p in plans]


class _Tally:
    """Stores each finished frame in its shot's work folder and counts it in the reports."""

    def __init__(self, plans: list[_Plan], progress: Callable[[int, int], None] | None):
        self.plans, self.progress = plans, progress
        self.total = sum(len(p.frames) for p in plans)
        self.done = sum(len(p.done) for p in plans)
        if progress:
            progress(self.done, self.total)

    def take(self, k: int, results) -> None:
        p = self.plans[k]
        for index, t, ids, pts, rs, ss, flipped in results:
            p.store(index, t, ids, pts)
            if flipped > p.report.worst_flipped:
                p.report.worst_flipped, p.report.worst_frame = flipped, t
            p.report.computed += 1
            p.report.read_seconds += rs
            p.report.slide_seconds += ss
            self.done += 1
        if self.progress:
            self.progress(self.done, self.total)


def _bake_on_dask(dd, plans: list[_Plan], tally: _Tally, n_frames: int, *, client, scheduler, workers, chunk_frames,
                  frame_delay, say) -> tuple[str, float]:
    """Send the pending frames out as tasks on a Dask cluster (the client's, the scheduler's
    or a local one started here and closed after); returns (where it ran, when the tasks
    started)."""
    own_cluster = own_client = None
    try:
        if client is None:
            if scheduler is not None:
                try:
                    client = own_client = dd.Client(scheduler, timeout="30s")
                except OSError as exc:
                    raise BakeError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
                runner = f"on the Dask scheduler at {scheduler}"
            else:
                n = workers or os.cpu_count() or 1
                # The cluster's own log lines (a worker killed on shutdown, a task cancelled by
                # Ctrl+C) are not the bake's to print: the command says in one line what happened.
                own_cluster = dd.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                              dashboard_address=":0", env={"NUMBA_NUM_THREADS": "1"},
                                              silence_logs=logging.CRITICAL)
                client = own_client = dd.Client(own_cluster)
                runner = f"on a local Dask cluster of {n} worker{'s' if n != 1 else ''}"
        else:
            runner = "on a Dask client's cluster"
        n_workers = max(1, len(client.scheduler_info().get("workers", {})) or (workers or 1))
        futures = {}
        t_compute = _time.perf_counter()
        for k, p in enumerate(plans):
            items = p.pending()
            n_chunks = math.ceil(len(items) / chunk_frames) if chunk_frames else 4 * n_workers
            for c in _chunks(items, n_chunks):
                fut = client.submit(compute_frames, p.spec, c, frame_delay, pure=False)
                futures[fut] = k
        say(f"{len(futures)} tasks for {n_frames} frames {runner}")
        for fut in dd.as_completed(list(futures)):
            try:
                results = fut.result()
            except MeshslideError:
                raise
            except Exception as exc:  # noqa: BLE001 - a worker's failure, told in one line
                raise BakeError(f"a task failed on the Dask cluster ({type(exc).__name__}: {exc}); the frames "
                                "finished so far are kept, so the same command continues the bake") from None
            tally.take(futures[fut], results)
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    return runner, t_compute


def bake(rig, input, output, *, frames: Sequence[float] | str | None = None, **options) -> BakeReport:
    """Bake one shot: the rig on ``input``'s animation, written to ``output``.

    Parameters
    ----------
    rig : Rig or path to a rig file
    input : path or None
        The animated stage (``None``: the rig's ``stage``).
    output : path
        The USD layer to write (``.usd``/``.usdc`` binary, ``.usda`` text).
    frames : sequence of float, or a string like ``"1:48"``, optional
        Default: the points' time samples.
    **options
        As for :func:`bake_shots`.

    Returns
    -------
    BakeReport
    """
    if isinstance(frames, str):
        frames = parse_frames(frames)
    return bake_shots([BakeJob(rig, input, output, frames)], **options)[0]
