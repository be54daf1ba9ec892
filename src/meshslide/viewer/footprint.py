"""The brush's footprint drawn on the surface: the rim of its region, as the mesh curves.

A flat ring in the handle's tangent plane sinks under curved skin and floats over
hollows; the rim here is the level line ``dist(x) = r`` of the distance the region
itself is measured with (3D for the ball, over the surface for ``region="surface"``),
cut out of every triangle it crosses, so it lies on the mesh and shows the region
exactly: with the ball, a rim round the other lip when the brush reaches it.

Marching the level line over triangles is a few lines of numpy (no library the project
uses draws iso-lines on a triangle mesh; viser draws the segments).
"""

from __future__ import annotations

import numpy as np

__all__ = ["level_segments", "region_distance"]


def level_segments(vertices: np.ndarray, normals: np.ndarray, triangles: np.ndarray, values: np.ndarray):
    """The zero level line of per-vertex ``values`` over triangles, linear in each triangle.

    Parameters
    ----------
    vertices : (V, 3) float
    normals : (V, 3) float
        Interpolated along the segments (to lift them off the surface).
    triangles : (T, 3) int
    values : (V,) float
        A vertex is outside where its value is >= 0.

    Returns
    -------
    points : (k, 2, 3) float64
        One segment per triangle the line crosses, its ends on the triangle's edges.
    seg_normals : (k, 2, 3) float64
        The normals at those ends.
    """
    s = np.asarray(values, dtype=np.float64)[triangles]
    out = s >= 0
    a_side, b_side = out, out[:, [1, 2, 0]]
    crossed = a_side != b_side
    rows = np.flatnonzero(crossed.any(axis=1))  # a triangle's line crosses none or two of its edges
    if rows.size == 0:
        return np.zeros((0, 2, 3)), np.zeros((0, 2, 3))
    r, e = np.nonzero(crossed[rows])
    tri = triangles[rows[r]]
    a, b = tri[np.arange(e.size), e], tri[np.arange(e.size), (e + 1) % 3]
    sa, sb = s[rows[r], e], s[rows[r], (e + 1) % 3]
    t = (sa / (sa - sb))[:, None]
    p = (1.0 - t) * vertices[a] + t * vertices[b]
    n = (1.0 - t) * normals[a] + t * normals[b]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return p.reshape(-1, 2, 3), n.reshape(-1, 2, 3)


def region_distance(mesh, positions: np.ndarray, handle: int, radius: float, region: str) -> np.ndarray:
    """Each vertex's distance from the handle as the region measures it, (V,).

    ``"ball"``: in 3D.  ``"surface"``: over the surface by the region's own front
    (:func:`~meshslide.core.region.surface_distances`), run to 1.5 radii; vertices it does
    not reach read 1.5 radii, beyond the rim.
    """
    P = np.asarray(positions, dtype=np.float64)
    if region == "ball":
        return np.linalg.norm(P - P[handle], axis=1)
    from ..core.region import surface_distances

    t = mesh.topology
    reach = 1.5 * float(radius)
    ids, dist = surface_distances(P, t.arrays, int(handle), reach)
    out = np.full(P.shape[0], reach)
    out[ids] = dist
    return out
