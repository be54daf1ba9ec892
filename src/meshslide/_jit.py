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

import numba  # noqa: E402

__all__ = ["kernel", "prange"]

prange = numba.prange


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
