"""Fast marching on a polygon mesh: the update of a vertex's distance across a triangle
whose other two corners are settled (the virtual-source construction), which the surface
region's front (:func:`meshslide.core.region.surface_distances`) and the upwind transport's
front (:mod:`meshslide.core.transport`) both take."""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from .geometry import dot3, norm3, row, tsub


@kernel(nrt=False)
def characteristic(P, p, q1, q2, d1, d2):
    """Fast-marching update of ``p`` from the triangle (q1, q2, p) with known distances.

    Unfolds the triangle with q1 at the origin and q2 on the x axis, places the virtual
    source S at distances d1, d2 on the far side of q1q2, and returns ``(|p - S|, λ)``
    where the characteristic S -> p crosses q1q2 at ``(1-λ) q1 + λ q2``; ``(inf, 0)`` when
    it misses the edge (then the edge updates apply).
    """
    # Rows as tuples: ``P[q2] - P[q1]`` made two small arrays a call, most of the time
    # of the surface region's front.
    e = tsub(row(P, q2), row(P, q1))
    L = norm3(e)
    w = tsub(row(P, p), row(P, q1))
    if L == 0.0:
        return np.inf, 0.0
    px = dot3(w, e) / L
    py2 = dot3(w, w) - px * px
    if py2 <= 0.0:
        return np.inf, 0.0
    py = np.sqrt(py2)
    sx = (d1 * d1 - d2 * d2 + L * L) / (2.0 * L)
    sy2 = d1 * d1 - sx * sx
    if sy2 < 0.0:
        return np.inf, 0.0
    sy = -np.sqrt(sy2)
    xc = sx + (px - sx) * (-sy) / (py - sy)
    lam = xc / L
    if lam < 0.0 or lam > 1.0:
        return np.inf, 0.0
    return np.sqrt((px - sx) ** 2 + (py - sy) ** 2), lam
