"""The falloff: how much of the handle's displacement each active vertex takes.

A falloff is a decreasing function of ``x = distance / radius`` on ``[0, 1]``, 1 at the
handle and 0 at the rim (the paper's ``fallOff()``, equation 7).  Named ones:

=========== ============================================= ==========================
name        f(x)                                          notes
=========== ============================================= ==========================
cubic       1 - 3x² + 2x³                                 the default (``docs/contract.md``);
                                                          the paper's "decreasing
                                                          cubic", slope 0 at both ends
linear      1 - x                                         a cone
smooth      1 - (6x⁵ - 15x⁴ + 10x³)                       quintic smoothstep, flat to
                                                          second order at both ends
gaussian    (exp(-4x²) - exp(-4)) / (1 - exp(-4))         a bell, shifted to reach 0
constant    1                                             a rigid slide of the region
=========== ============================================= ==========================

Any callable taking a numpy array of ``x`` and returning an array of the same shape is
accepted too.
"""

from __future__ import annotations

import math
from typing import Callable, Union

import numpy as np

from ..errors import SlideError

__all__ = ["FALLOFFS", "evaluate_falloff", "falloff_slope", "Falloff"]

Falloff = Union[str, Callable[[np.ndarray], np.ndarray]]

_E4 = np.exp(-4.0)

FALLOFFS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "cubic": lambda x: 1.0 - 3.0 * x**2 + 2.0 * x**3,
    "linear": lambda x: 1.0 - x,
    "smooth": lambda x: 1.0 - x**3 * (x * (6.0 * x - 15.0) + 10.0),
    "gaussian": lambda x: (np.exp(-4.0 * x**2) - _E4) / (1.0 - _E4),
    "constant": lambda x: np.ones_like(x),
}


def evaluate_falloff(falloff: Falloff, x: np.ndarray) -> np.ndarray:
    """Falloff values at ``x`` (clipped to [0, 1] first).

    Raises
    ------
    SlideError
        An unknown name, or a callable that returns the wrong shape or non-finite values.
    """
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    if isinstance(falloff, str):
        try:
            fn = FALLOFFS[falloff]
        except KeyError:
            raise SlideError(f"unknown falloff {falloff!r}; expected one of {sorted(FALLOFFS)} or a callable") from None
        return fn(x)
    if not callable(falloff):
        raise SlideError(f"falloff must be a name in {sorted(FALLOFFS)} or a callable; got {type(falloff).__name__}")
    try:
        with np.errstate(all="ignore"):
            # A copy: the space keeps it read-only, and the array may be the caller's own.
            f = np.array(falloff(x.copy()), dtype=np.float64)
    except Exception as exc:  # a user's function: report what it raised, where
        raise SlideError(f"the falloff callable raised {type(exc).__name__}: {exc}") from exc
    if f.shape != x.shape:
        f = np.broadcast_to(f, x.shape) if f.ndim == 0 else f
        if f.shape != x.shape:
            raise SlideError(f"the falloff callable must return one value per input; got shape {f.shape} for {x.shape}")
    bad = np.flatnonzero(~np.isfinite(f))
    if bad.size:
        raise SlideError(f"the falloff callable returned non-finite values at x = {x[bad[0]]:.6g}")
    return np.array(f, dtype=np.float64)


# The named falloffs' steepest slopes max |f'(x)| on [0, 1]: the paper's one-jump map
# x -> x + f(|x - P0| / r) d is one-to-one on a plane while |d| · max|f'| / r < 1.
SLOPES = {
    "cubic": 1.5,  # f' = 6x(x - 1), steepest at x = 1/2
    "linear": 1.0,
    "smooth": 1.875,  # f' = -30 x²(1 - x)², at x = 1/2
    "gaussian": 8.0 / math.sqrt(8.0) * math.exp(-0.5) / (1.0 - math.exp(-4.0)),  # at x = 1/sqrt(8)
    "constant": 0.0,
}


def falloff_slope(falloff: Falloff, samples: int = 4097) -> float:
    """The steepest slope ``max |f'(x)|`` of a falloff on ``[0, 1]``: exact for the named
    ones, the largest difference quotient over ``samples`` points for a callable."""
    if isinstance(falloff, str) and falloff in SLOPES:
        return SLOPES[falloff]
    x = np.linspace(0.0, 1.0, samples)
    f = evaluate_falloff(falloff, x)
    return float(np.max(np.abs(np.diff(f))) * (samples - 1))
