"""The one place that sets numba's compilation flags.

Every kernel in meshslide is decorated with :func:`kernel`: ``cache=True`` (the
compiled code is stored beside the sources, so a fresh process pays the compile
once per install), ``nogil=True`` (a viewer or a bake can run kernels on threads),
and no ``fastmath`` (results must be reproducible bit for bit, and must not depend
on the thread count).  Kernels never set their own flags.
"""

from __future__ import annotations

import os

# numba's OpenMP threads spin while they wait for work by default.  On a machine with
# other busy processes (a DCC app beside the brush, a farm node, CI) the spinning
# threads steal the cores the work needs: a 15k-vertex displace on 2 shared cores took
# 42-50 ms spinning and 23-27 ms with passive waiting (one thread alone: 27 ms).  The
# user's own setting wins; it only takes effect if set before OpenMP starts, which is
# the first parallel kernel.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402

__all__ = ["kernel", "prange"]

prange = numba.prange


def kernel(fn=None, *, parallel: bool = False):
    """Compile ``fn`` with meshslide's flags; ``parallel=True`` enables ``prange``."""

    def wrap(f):
        return numba.njit(cache=True, nogil=True, parallel=parallel, fastmath=False, error_model="numpy")(f)

    return wrap if fn is None else wrap(fn)
