"""The one place that sets numba's compilation flags.

Every kernel in meshslide is decorated with :func:`kernel`: ``cache=True`` (the
compiled code is stored beside the sources, so a fresh process pays the compile
once per install), ``nogil=True`` (a viewer or a bake can run kernels on threads),
and no ``fastmath`` (results must be reproducible bit for bit, and must not depend
on the thread count).  Kernels never set their own flags.
"""

from __future__ import annotations

import os

# numba's OpenMP threads wait for work between parallel kernels.  libgomp's default
# spins about 300k times before sleeping; with OMP_WAIT_POLICY=PASSIVE they sleep at
# once.  Both are wrong here: on a machine with other busy processes (a DCC app beside
# the brush, a farm node, CI) long spinning steals the cores the work needs (a 15k-vertex
# displace on 2 shared cores: 42-50 ms spinning, 23-27 ms passive), while sleeping at
# once makes every parallel kernel pay a wake-up (measured 120-160 us a launch, ten
# launches a stroke: 1.6 ms of a 4 ms stroke on 500 vertices).  A short spin keeps
# back-to-back kernels of one stroke warm (4-5 us a launch) and sleeps within tens of
# microseconds after.  The user's own settings win; they only take effect if set before
# OpenMP starts, which is the first parallel kernel.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = os.environ.get("MESHSLIDE_SPINCOUNT", "30000")

from contextlib import contextmanager  # noqa: E402

import numba  # noqa: E402

__all__ = ["kernel", "prange", "get_num_threads", "threads_for", "PARALLEL_MIN_WORK"]

prange = numba.prange
# The threads the calling thread's parallel kernels run on, read in Python and handed to
# kernels that size their chunks by it (called inside a kernel it would stop the
# kernel from being cached).
get_num_threads = numba.get_num_threads

# Below this many active vertices a slide's parallel kernels run on the calling thread
# alone.  Waking the pool's threads for a kernel costs what a kernel on a few thousand
# vertices costs, and on a shared virtual machine far more: a prange launch measured
# 5-7 us back to back on one day and 0.6-2.6 ms on another (the idle vCPU has to be
# scheduled again), when a 500-vertex stroke of ten kernels is 2-10 ms in all.  Measured
# on the 221k-vertex sphere (NUMBA_NUM_THREADS=2 against 1, medians, one session):
# 500 active 24 ms two threads / 9.9 ms one; 4.4k active 79 / 64 ms; 20k active 368 /
# 425 ms; 77k active 1.42 / 2.03 s.
PARALLEL_MIN_WORK = 8192


@contextmanager
def threads_for(work: int):
    """The kernels run inside on one thread when ``work`` (active vertices) is below
    ``PARALLEL_MIN_WORK``, else on numba's configured threads.  Results do not depend on
    the thread count (every parallel loop writes rows of its own); the setting is numba's
    per calling thread, so threads of a viewer or a bake do not affect each other."""
    n = numba.get_num_threads()
    if work >= PARALLEL_MIN_WORK or n == 1:
        yield
        return
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(n)


def kernel(fn=None, *, parallel: bool = False, nrt: bool = True):
    """Compile ``fn`` with meshslide's flags; ``parallel=True`` enables ``prange``.

    ``nrt=False`` is for the helpers the walking kernels call in their inner loops: they
    read and write the arrays they are handed but never allocate or keep one, so they
    need no reference counting.  With numba's runtime on, every call of a function
    taking arrays increfs and decrefs each of them with a locked (atomic) instruction on
    entry and exit, and a normal-curve step calls helpers handed ten arrays: half of a
    walk's time was spent in ``NRT_incref``/``NRT_decref`` (perf), and the walk ran 4.7
    times faster without them (8.3 -> 1.8 us over eight edges on a quad sphere).  A
    helper compiled this way that tried to allocate would fail to compile, not misbehave.
    """

    def wrap(f):
        return numba.njit(cache=True, nogil=True, parallel=parallel, fastmath=False, error_model="numpy",
                          _nrt=nrt)(f)

    return wrap if fn is None else wrap(fn)
