"""``meshslide bake``: the command line of the deformer.

``meshslide.cli`` hooks it in with :func:`add_bake_command`, so this module never
imports the command line (``python -m meshslide.deform bake ...`` runs ``meshslide bake``).
"""

from __future__ import annotations

import argparse
import time

__all__ = ["add_bake_command", "cmd_bake"]

_HELP = "bake a sliding rig over an animated USD stage into a USD layer"
_EPILOG = """\
Frames go out as tasks on Dask (a local cluster of --workers processes, or --scheduler
ADDRESS); without dask the bake runs in this process.  An interrupted bake, run again
with the same arguments, continues where it stopped (its work folder is OUT.partial/);
the finished file is the same as an uninterrupted bake's.  See docs/deformer.md."""


# The most worker processes, and frames per task, a bake takes (more is a typo, and a
# number past int64 would reach Dask and numpy as an overflow).
_MAX_COUNT = 1 << 20


def _count(name):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number; got {text!r}") from None
        if not 1 <= n <= _MAX_COUNT:
            raise argparse.ArgumentTypeError(f"must be a whole number from 1 to {_MAX_COUNT:,}; got {text}")
        return n

    parse.__name__ = name
    return parse


def _delay(text: str) -> float:
    import math

    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
    if not (math.isfinite(x) and 0.0 <= x <= 3600.0):
        raise argparse.ArgumentTypeError(f"must be seconds from 0 to 3600; got {text}")
    return x


def add_bake_command(subparsers) -> argparse.ArgumentParser:
    """Add ``bake`` to an argparse subparsers object; the parser runs :func:`cmd_bake` (``args.run``)."""
    s = subparsers.add_parser("bake", help=_HELP, description=_HELP + ".", epilog=_EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("rig", help="the rig file (.toml or .json; docs/deformer.md has the fields)")
    s.add_argument("--in", dest="inputs", action="append", metavar="ANIM.usd",
                   help="the animated stage (default: the rig's 'stage'); repeat with --out for several shots")
    s.add_argument("--out", dest="outputs", action="append", required=True, metavar="SLID.usd",
                   help="the USD layer to write (.usd/.usdc binary, .usda text)")
    s.add_argument("--frames", metavar="A:B", help="inclusive range A:B, A:B:STEP, or a comma list (default: the "
                                                   "points' time samples)")
    s.add_argument("--workers", type=_count("--workers"), metavar="N",
                   help="worker processes of the local Dask cluster (default: cores)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS (tcp://host:8786)")
    s.add_argument("--serial", action="store_true", help="bake in this process, without Dask")
    s.add_argument("--chunk", type=_count("--chunk"), metavar="FRAMES",
                   help="frames per task (default: about 4 tasks per worker)")
    s.add_argument("--flatten", action="store_true",
                   help="write the whole input stage flattened into the output (default: a sparse layer over the "
                        "input, holding only the slid points and extent)")
    s.add_argument("--restart", action="store_true", help="discard an interrupted bake made with other arguments")
    s.add_argument("--frame-delay", type=_delay, default=0.0, help=argparse.SUPPRESS)  # tests: make a bake slow to kill
    s.set_defaults(run=cmd_bake)
    return s


class _Progress:
    """A rich progress bar on a terminal; otherwise a line at every tenth of the frames."""

    def __init__(self, out):
        self.out = out
        self.quiet = getattr(out, "quiet", False)
        console = getattr(out, "console", None)
        self.bar = None
        self.task = None
        self.last = -1
        if not self.quiet and console is not None and getattr(console, "is_terminal", False):
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("baking"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                                console=console, transient=True)

    def __call__(self, done, total):
        if self.quiet:
            return
        if self.bar is not None:
            if self.task is None:
                self.bar.start()
                self.task = self.bar.add_task("bake", total=total)
            self.bar.update(self.task, completed=done)
            return
        step = max(1, total // 10)
        if done == total or done // step != self.last // step:
            self.out.print(f"baked {done}/{total} frames")
        self.last = done

    def close(self):
        if self.bar is not None and self.task is not None:
            self.bar.stop()


def cmd_bake(args, out) -> int:
    """Run ``meshslide bake``; ``out`` is the command line's console (``print``, ``quiet``, ``console``)."""
    from .baker import BakeError, BakeJob, bake_shots, parse_frames

    inputs = args.inputs or [None]
    outputs = args.outputs
    if len(inputs) == 1 and len(outputs) > 1:
        inputs = inputs * len(outputs)
    if len(inputs) != len(outputs):
        raise BakeError(f"give one --out per --in; got {len(inputs)} --in and {len(outputs)} --out")
    if args.serial and (args.scheduler or args.workers):
        raise BakeError("--serial runs in this process; it does not go with --scheduler or --workers")
    frames = parse_frames(args.frames) if args.frames else None
    jobs = [BakeJob(args.rig, i, o, frames) for i, o in zip(inputs, outputs)]
    progress = _Progress(out)
    t0 = time.perf_counter()
    try:
        reports = bake_shots(jobs, workers=args.workers, scheduler=args.scheduler,
                             serial=True if args.serial else None, restart=args.restart, progress=progress,
                             chunk_frames=args.chunk, frame_delay=args.frame_delay, log=out.print,
                             flatten=args.flatten)
    finally:
        progress.close()
    seconds = time.perf_counter() - t0
    for r in reports:
        n = max(r.computed, 1)
        out.print(f"wrote {r.output}: {len(r.frames)} frames ({r.computed} baked now"
                  + (f", {r.resumed} from the interrupted run" if r.resumed else "") + f") {r.runner}, {seconds:.2f} s")
        if r.computed:
            out.print(f"  per frame: read {1e3 * r.read_seconds / n:.2f} ms, slide {1e3 * r.slide_seconds / n:.2f} ms; "
                      f"writing the layer {1e3 * r.write_seconds:.0f} ms in all")
            out.print(f"  folds: the worst frame, {r.worst_frame:g}, has {r.worst_flipped} faces turned over"
                      + ("" if r.fold_free else "; set fold_free = true in the rig to slide without folding")
                      if r.worst_flipped else "  folds: no face turned over on any frame baked now")
    return 0
