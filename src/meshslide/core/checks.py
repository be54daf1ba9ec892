"""The checks of a handle and of a painted weight map, and the handle's tangent basis.

One home for what both the engine (:class:`~meshslide.core.space.DeformationSpace`) and
the animation deformer (:mod:`meshslide.deform`) need to agree on bit for bit: the
deformer re-expresses every frame's displacement in the basis the engine builds.
"""

from __future__ import annotations

import numpy as np

from ..errors import SlideError, first_ids
from .geometry import tangent_basis

__all__ = ["check_handle", "check_radius", "check_weights", "handle_basis"]


def check_handle(mesh, handle, *, name: str = "handle") -> int:
    """The handle as a vertex id, checked: an integer in range on a vertex with faces.

    Parameters
    ----------
    mesh : Mesh
    handle : int
    name : str
        What the messages call the handle (empty: the value alone, for a caller that
        names the field itself).

    Raises
    ------
    SlideError
        Not an integer, out of range, or a vertex no face uses.
    """
    integral = isinstance(handle, (int, np.integer)) or (isinstance(handle, (float, np.floating)) and float(handle).is_integer())
    what = f"{name} " if name else ""
    if isinstance(handle, (bool, np.bool_)) or not integral:
        raise SlideError(f"{name or 'a handle'} must be a vertex index (an integer); got {handle!r}")
    h = int(handle)
    if not 0 <= h < mesh.n_vertices:
        raise SlideError(f"{what}{h} is out of range: the mesh has {mesh.n_vertices} vertices (0 to {mesh.n_vertices - 1})")
    t = mesh.topology
    if t.vertex_offsets[h + 1] == t.vertex_offsets[h]:
        raise SlideError(f"{what}{h} is an unreferenced vertex: no face uses it, so it has no surface to slide on")
    return h


def check_radius(radius, weights=None, *, names: tuple[str, str] = ("a radius", "per-vertex weights")) -> float | None:
    """The region's radius as a float, checked; ``None`` when weights are given (they set
    the region themselves, and the radius is not used).

    Parameters
    ----------
    radius : float or None
    weights : array or None
        Anything but ``None`` stands for given weights.
    names : (str, str)
        What the message calls the radius and the weights (``("--radius", "--weights")``
        on the command line).

    Raises
    ------
    SlideError
        Neither is given, or the radius is not a finite number > 0.
    """
    if weights is not None:
        return None
    if radius is None:
        raise SlideError(f"give {names[0]} (or {names[1]}, which set the region themselves)")
    try:
        r = float(radius)
    except (TypeError, ValueError):
        raise SlideError(f"radius must be a number > 0; got {radius!r}") from None
    if not np.isfinite(r) or r <= 0:
        raise SlideError(f"radius must be a finite number > 0; got {radius!r}")
    return r


def check_weights(weights, n_vertices: int) -> np.ndarray:
    """A painted weight map as (V,) float64, checked: one finite value in [0, 1] a vertex.

    Raises
    ------
    SlideError
        Not numbers, the wrong shape, or a value that is not finite or outside [0, 1].
    """
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError):
        raise SlideError(f"weights must be an array of numbers, one per vertex; got {weights!r:.60}") from None
    if w.shape != (n_vertices,):
        raise SlideError(f"weights must have one value per vertex, shape ({n_vertices},); got {w.shape}")
    bad = np.flatnonzero(~np.isfinite(w) | (w < 0) | (w > 1))
    if bad.size:
        raise SlideError(f"weights must be finite and in [0, 1]; vertices {first_ids(bad)} are not (first: {w[bad[0]]!r})")
    return w


def handle_basis(P: np.ndarray, normal: np.ndarray, topology, v: int) -> tuple[np.ndarray, np.ndarray]:
    """(a1, a2): the region basis at the handle ``v`` (§3.2), each (3,) float64.

    ``a1`` is the handle's first ring edge projected into the tangent plane of
    ``normal`` (the unit vertex normal at ``v`` on the points ``P``), ``a2 = normal x a1``.
    """
    h0 = topology.vertex_corners[topology.vertex_offsets[v]]
    return tangent_basis(normal, P[topology.face_vertices[topology.next_corner[h0]]] - P[v])
