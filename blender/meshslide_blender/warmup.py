"""Compiling meshslide's kernels off Blender's main thread.

numba compiles the kernels on their first call (about a minute the first time, then
read from its cache in a second or two).  Enabling the add-on starts that in a
background thread (:func:`start`); the panel shows its progress, and a stroke started
before it has finished waits for it with a status instead of freezing Blender.
"""

import threading

import meshslide as ms

_job = None


class _Job:
    """The compile, run in a thread: ``ready``, ``error``, ``progress`` (0..1), ``message``, ``wait()``.

    Used where the library has no ``meshslide.warm_up`` of its own."""

    def __init__(self):
        self.ready = False
        self.error = None
        self.progress = 0.0
        self.message = "compiling..."
        self._done = threading.Event()
        threading.Thread(target=self._run, name="meshslide-warm-up", daemon=True).start()

    def _run(self):
        from . import _mesh_io
        try:
            _mesh_io.warm_up(self._step)
            self.ready, self.progress, self.message = True, 1.0, "ready"
        except BaseException as exc:                   # shown in the panel and the stroke's report
            self.error = exc
            self.message = f"compiling failed: {exc}"
        finally:
            self._done.set()

    def _step(self, fraction, what):
        self.progress, self.message = fraction, f"compiling... ({what})"

    def wait(self, timeout=None) -> bool:
        self._done.wait(timeout)
        return self.ready


def start():
    """Start the compile (once; again after a failure)."""
    global _job
    if _job is None or _job.error is not None:
        make = getattr(ms, "warm_up", None)
        _job = make(background=True) if make is not None else _Job()
    return _job


def job():
    return _job if _job is not None else start()


def ready() -> bool:
    return _job is not None and bool(_job.ready)


def status() -> str:
    """One line for the panel and the status bar."""
    j = job()
    if j.ready:
        return "kernels ready"
    if j.error is not None:
        return f"meshslide: {j.message}"
    return f"compiling... {100 * float(j.progress or 0.0):.0f} %"
