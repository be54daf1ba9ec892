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

__all__ = ["FALLOFFS", "SLOPES", "register_falloff", "check_falloff", "evaluate_falloff", "falloff_slope", "Falloff"]

Falloff = Union[str, Callable[[np.ndarray], np.ndarray]]

#: The named falloffs: name -> f(x) on a numpy array (the table above).
FALLOFFS: dict[str, Callable[[np.ndarray], np.ndarray]] = {}

#: Each named falloff's steepest slope max |f'(x)| on [0, 1]: the paper's one-jump map
#: x -> x + f(|x - P0| / r) d is one-to-one on a plane while |d| · max|f'| / r < 1.
SLOPES: dict[str, float] = {}


def register_falloff(name: str, f: Callable[[np.ndarray], np.ndarray], slope: float | None = None) -> None:
    """Add a named falloff: every part that takes a falloff name (``slide``, the command
    line, a rig, the brush) takes it from here.

    Parameters
    ----------
    name : str
    f : callable
        ``f(x)`` on a numpy array of ``x`` in [0, 1], 1 at 0 and 0 at 1.
    slope : float, optional
        ``max |f'(x)|`` on [0, 1], exact; without it, :func:`falloff_slope` measures it.
    """
    if not isinstance(name, str) or not name:
        raise SlideError(f"a falloff name must be a non-empty string; got {name!r}")
    if not callable(f):
        raise SlideError(f"falloff {name!r} must be a callable; got {type(f).__name__}")
    FALLOFFS[name] = f
    SLOPES.pop(name, None)
    if slope is not None:
        SLOPES[name] = float(slope)


_E4 = np.exp(-4.0)

register_falloff("cubic", lambda x: 1.0 - 3.0 * x**2 + 2.0 * x**3, 1.5)  # f' = 6x(x - 1), steepest at x = 1/2
register_falloff("linear", lambda x: 1.0 - x, 1.0)
register_falloff("smooth", lambda x: 1.0 - x**3 * (x * (6.0 * x - 15.0) + 10.0), 1.875)  # f' = -30 x²(1 - x)², at 1/2
register_falloff("gaussian", lambda x: (np.exp(-4.0 * x**2) - _E4) / (1.0 - _E4),
                 8.0 / math.sqrt(8.0) * math.exp(-0.5) / (1.0 - math.exp(-4.0)))  # at x = 1/sqrt(8)
register_falloff("constant", lambda x: np.ones_like(x), 0.0)


def check_falloff(falloff: Falloff, *, callable_ok: bool = True) -> Falloff:
    """``falloff`` itself when it is a registered name (or, with ``callable_ok``, a callable).

    Raises
    ------
    SlideError
        An unknown name, or neither a name nor (where one is accepted) a callable.
    """
    also = " or a callable" if callable_ok else ""
    if isinstance(falloff, str):
        if falloff not in FALLOFFS:
            raise SlideError(f"unknown falloff {falloff!r}; expected one of {sorted(FALLOFFS)}{also}")
    elif not (callable_ok and callable(falloff)):
        raise SlideError(f"falloff must be a name in {sorted(FALLOFFS)}{also}; got {type(falloff).__name__}")
    return falloff


def evaluate_falloff(falloff: Falloff, x: np.ndarray) -> np.ndarray:
    """Falloff values at ``x`` (clipped to [0, 1] first).

    Raises
    ------
    SlideError
        An unknown name, or a callable that returns the wrong shape or non-finite values.
    """
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    if isinstance(check_falloff(falloff), str):
        return FALLOFFS[falloff](x)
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


def falloff_slope(falloff: Falloff, samples: int = 4097) -> float:
    """The steepest slope ``max |f'(x)|`` of a falloff on ``[0, 1]``: exact for the named
    ones, the largest difference quotient over ``samples`` points for a callable."""
    if isinstance(falloff, str) and falloff in SLOPES:
        return SLOPES[falloff]
    x = np.linspace(0.0, 1.0, samples)
    f = evaluate_falloff(falloff, x)
    return float(np.max(np.abs(np.diff(f))) * (samples - 1))
