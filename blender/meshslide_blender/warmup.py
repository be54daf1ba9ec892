"""Compiling meshslide's kernels off Blender's main thread.

numba compiles the kernels on their first call (minutes the first time, then read
from its cache in seconds).  Enabling the add-on starts :func:`meshslide.warm_up` in a
background thread (:func:`start`); the panel shows its progress, and a stroke started
before it has ended waits for it with a status instead of freezing Blender.  If it
fails, the kernels compile on first use, as without it, and the panel says why.
"""

import meshslide as ms

_job = None


def start():
    """Start the compile (once; again after a failure)."""
    global _job
    if _job is None or _job.error is not None:
        _job = ms.warm_up(background=True)
    return _job


def job():
    return _job if _job is not None else start()


def ready() -> bool:
    return _job is not None and bool(_job.ready)


def done() -> bool:
    """Ended, ready or failed: a stroke goes ahead."""
    j = job()
    return bool(j.ready) or j.error is not None


def status() -> str:
    """One line for the panel and the status bar."""
    j = job()
    if j.ready:
        return "kernels ready"
    if j.error is not None:
        return f"{j.message} (the kernels compile on first use)"
    return f"compiling... {100 * float(j.progress):.0f} % ({j.message})"
