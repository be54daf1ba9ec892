"""The support region SR (§3): the active vertices and their falloff values."""

from __future__ import annotations

import numpy as np

from ..errors import SlideError, first_ids
from .falloff import Falloff, evaluate_falloff

__all__ = ["check_handle", "support_region"]


def check_handle(mesh, handle) -> int:
    """The handle as a vertex id, checked: an integer in range on a vertex with faces."""
    integral = isinstance(handle, (int, np.integer)) or (isinstance(handle, (float, np.floating)) and float(handle).is_integer())
    if isinstance(handle, (bool, np.bool_)) or not integral:
        raise SlideError(f"handle must be a vertex index (an integer); got {handle!r}")
    h = int(handle)
    if not 0 <= h < mesh.n_vertices:
        raise SlideError(f"handle {h} is out of range: the mesh has {mesh.n_vertices} vertices (0 to {mesh.n_vertices - 1})")
    t = mesh.topology
    if t.vertex_offsets[h + 1] == t.vertex_offsets[h]:
        raise SlideError(f"handle {h} is an unreferenced vertex: no face uses it, so it has no surface to slide on")
    return h


def support_region(mesh, handle: int, radius, falloff: Falloff, weights):
    """Active vertex ids (A,) and their falloff values (A,).

    The active set is every vertex with ``|P - P0| < radius`` (the paper's "region
    radius in 3D"), the falloff taken of ``|P - P0| / radius``; given ``weights`` (the
    paper's painted envelope) replace the falloff and the active set is every vertex
    whose weight is > 0.  Unreferenced vertices are never active.
    """
    V = mesh.n_vertices
    t = mesh.topology
    referenced = np.diff(t.vertex_offsets) > 0
    if weights is not None:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (V,):
            raise SlideError(f"weights must have one value per vertex, shape ({V},); got {w.shape}")
        bad = np.flatnonzero(~np.isfinite(w) | (w < 0) | (w > 1))
        if bad.size:
            raise SlideError(f"weights must be finite and in [0, 1]; vertices {first_ids(bad)} are not (first: {w[bad[0]]!r})")
        active = np.flatnonzero((w > 0) & referenced)
        return active.astype(np.int64), w[active]
    if radius is None:
        raise SlideError("give a radius (or per-vertex weights, which set the region themselves)")
    try:
        r = float(radius)
    except (TypeError, ValueError):
        raise SlideError(f"radius must be a number > 0; got {radius!r}") from None
    if not np.isfinite(r) or r <= 0:
        raise SlideError(f"radius must be a finite number > 0; got {radius!r}")
    P = mesh.vertices
    dist = np.linalg.norm(P - P[handle], axis=1)
    active = np.flatnonzero((dist < r) & referenced).astype(np.int64)
    f = evaluate_falloff(falloff, dist[active] / r)
    return active, f
