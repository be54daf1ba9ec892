"""One worker thread owns the brush; the page's callbacks only post to its mailbox.

viser runs callbacks on a thread pool (or on its event loop), so two drags, or a drag
and an undo, could otherwise reach the engine at once.  Here every call that touches
the :class:`~meshslide.viewer.session.BrushSession` runs on one thread, in the order it
was posted, with one exception that makes dragging responsive: drags go to a one-slot
mailbox where the latest drag replaces any not yet started (latest wins).  A drag
posted before a command runs before it; one posted after runs after it.

Between two pointer events (viser's client sends at most 20 a second) the worker eases
the displacement shown toward the latest one, one real ``displace`` per frame at up to
``max_rate`` frames a second: every frame on the page is an exact slide of the mesh,
the release commits exactly the last displacement asked for, and the page updates as
often as the engine allows rather than as often as the pointer reports.

A call that raises reports the error (``on_error``) and the worker goes on: a failed
slide never stops the server.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from concurrent.futures import Future
from typing import Callable

import numpy as np

from .session import BrushSession, DragUpdate

__all__ = ["Worker", "FrameStats"]


class FrameStats:
    """Server-side figures of the drag frames: engine and send time, frames per second."""

    def __init__(self, window: float = 1.0):
        self.window = window
        self._times: deque[float] = deque()
        self.frames = 0
        self.engine_seconds = 0.0
        self.send_seconds = 0.0
        self.engine_total = 0.0
        self.send_total = 0.0
        self.active = 0

    def add(self, engine: float, send: float, active: int) -> None:
        now = time.perf_counter()
        self._times.append(now)
        while self._times and now - self._times[0] > self.window:
            self._times.popleft()
        self.frames += 1
        self.engine_seconds, self.send_seconds, self.active = engine, send, active
        self.engine_total += engine
        self.send_total += send

    @property
    def rate(self) -> float:
        """Frames in the last ``window`` seconds, per second (0 when idle)."""
        if len(self._times) < 2 or time.perf_counter() - self._times[-1] > self.window:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0

    def mean_ms(self) -> tuple[float, float]:
        n = max(self.frames, 1)
        return 1e3 * self.engine_total / n, 1e3 * self.send_total / n


class Worker:
    """The brush's one engine thread (see the module notes).

    Parameters
    ----------
    session : BrushSession
    on_frame : callable(DragUpdate) -> None
        Called on the worker thread after every drag frame (sends it to the page).
    on_error : callable(str) -> None
        Called on the worker thread with a one-line message when a call fails.
    smoothing : float
        Time constant in seconds of the easing between pointer events; 0 applies each
        drag as it comes.
    max_rate : float
        At most this many frames a second (0: no limit); drags posted in between
        replace each other, so a slow page is sent fewer, later frames.
    """

    def __init__(self, session: BrushSession, *, on_frame: Callable[[DragUpdate], None] | None = None,
                 on_error: Callable[[str], None] | None = None, smoothing: float = 0.03, max_rate: float = 60.0):
        self.session = session
        self.on_frame = on_frame or (lambda upd: None)
        self.on_error = on_error or (lambda msg: None)
        self.smoothing = float(smoothing)
        self.max_rate = float(max_rate)
        self.stats = FrameStats()
        self._cv = threading.Condition()
        self._seq = itertools.count()
        self._queue: deque = deque()
        self._target: np.ndarray | None = None
        self._target_seq = -1
        self._shown = np.zeros(3)
        self._space = None
        self._last_frame = 0.0
        self._rested = True
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name="meshslide-brush", daemon=True)
        self.last_error: str | None = None

    # ------------------------------------------------------------------ posting (any thread)
    def start(self) -> "Worker":
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        with self._cv:
            self._stopping = True
            self._cv.notify_all()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def submit(self, fn: Callable, *args) -> Future:
        """Run ``fn(session, *args)`` on the worker, after everything posted before it."""
        fut: Future = Future()
        with self._cv:
            self._queue.append((next(self._seq), fn, args, fut))
            self._cv.notify()
        return fut

    def drag(self, d) -> None:
        """Post a drag (handle displacement); replaces a drag not yet started."""
        d = np.array(d, dtype=np.float64).reshape(-1)
        with self._cv:
            self._target = d
            self._target_seq = next(self._seq)
            self._cv.notify()

    def release(self, d=None) -> Future:
        """Post the mouse-up: the final drag ``d`` (if given), exactly, then the commit."""
        final = None if d is None else np.array(d, dtype=np.float64).reshape(-1)

        def _release(session: BrushSession):
            if final is not None and session.pressed:
                self._frame(final)
            return session.release()

        return self.submit(_release)

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until everything posted so far has run (for tests and scripts)."""
        return self.submit(lambda s: None).exception(timeout) is None

    # ------------------------------------------------------------------ the thread
    def _next_job(self):
        """Under the lock: the next job, or None after waiting (then ask again)."""
        head = self._queue[0][0] if self._queue else math.inf
        if self._target is not None and self._target_seq < head:
            if self.session.space is None:
                self._target = None  # a drag with no press to belong to
                return "again"
            if self.session.space is not self._space:
                self._space, self._shown = self.session.space, np.zeros(3)
            target = self._target
            now = time.perf_counter()
            if not self._queue and self.max_rate > 0:
                wait = self._last_frame + 1.0 / self.max_rate - now
                if wait > 0:  # at most max_rate frames a second; drags meanwhile replace each other
                    self._cv.wait(wait)
                    return "again"
            if self.smoothing > 0 and not self._queue:
                # The time a frame takes; after a rest, one frame's worth (not the rest).
                frame = 1.0 / (self.max_rate or 60.0)
                dt = frame if self._rested else min(now - self._last_frame, 0.25)
                self._rested = False
                alpha = 1.0 - math.exp(-dt / self.smoothing)
                step = self._shown + alpha * (target - self._shown)
                left = float(np.linalg.norm(target - step))
                if left <= 0.02 * float(np.linalg.norm(target - self._shown)) or left == 0.0:
                    step = target
            else:
                step = target
            if step is target:
                self._target = None
            return ("frame", step)
        if self._queue:
            return self._queue.popleft()
        self._rested = True
        self._cv.wait()
        return "again"

    def _run(self) -> None:
        while True:
            with self._cv:
                if self._stopping:
                    return
                job = self._next_job()
            if job == "again":
                continue
            if job[0] == "frame":
                self._frame(job[1])
                continue
            _, fn, args, fut = job
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(self.session, *args))
            except Exception as exc:  # noqa: BLE001 - reported on the page; the server goes on
                fut.set_exception(exc)
                self._report(exc)

    def _frame(self, d: np.ndarray) -> None:
        """One drag frame: the engine call, then the send; errors reported, never raised."""
        self._last_frame = time.perf_counter()
        try:
            upd = self.session.drag(d)
            self._shown = np.array(d, dtype=np.float64)
            t0 = time.perf_counter()
            self.on_frame(upd)
            self.stats.add(upd.seconds, time.perf_counter() - t0, int(upd.result.active.size))
        except Exception as exc:  # noqa: BLE001
            self._report(exc)

    def _report(self, exc: BaseException) -> None:
        msg = str(exc) if isinstance(exc, ValueError) else f"{type(exc).__name__}: {exc}"
        self.last_error = msg
        try:
            self.on_error(msg)
        except Exception:  # noqa: BLE001 - the error display itself must not kill the worker
            pass
