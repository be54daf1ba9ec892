"""The continuous reference of docs/contract.md ("Measuring correctness") and its error metric.

On a smooth surface the sliding sends an active point ``P`` to
``exp_P(f(|P - P0|/r) * T(d))``, with ``T`` the parallel transport along the
shortest geodesic from the handle ``P0`` to ``P``. This module gives the
closed forms on the plane z = 0, the cylinder of radius ``R`` about z and the
sphere of radius ``R`` about the origin, the contract's tangential error, the
default cubic falloff and the active region.

Pure numpy; it does not import meshslide. Typical use::

    reg = region(V, handle, r)
    ref = sphere_reference(V[reg.ids], reg.f, d, V[handle], R)
    dp = reg.f * np.linalg.norm(tangent_part(d, V[handle] / R))
    err = tangential_error(result[reg.ids], ref, dp,
                           lambda X: project_to_sphere(X, R))
    stats = error_stats(err[reg.mask])
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "cubic",
    "Region",
    "region",
    "tangent_part",
    "plane_reference",
    "cylinder_frame",
    "cylinder_reference",
    "sphere_transport",
    "sphere_exp",
    "sphere_reference",
    "tangential_error",
    "error_stats",
]


# ---------------------------------------------------------------------------
# falloff and region
# ---------------------------------------------------------------------------

def cubic(x):
    """The contract's default falloff ``f(x) = 1 - 3x^2 + 2x^3``.

    Parameters
    ----------
    x : (...) array_like
        Normalised distance ``|P - P0| / r``.

    Returns
    -------
    (...) float64 array
        ``1 - 3x^2 + 2x^3`` for ``x`` in ``[0, 1]``, 0 for ``x >= 1`` (and 1
        for ``x <= 0``).
    """
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return 1.0 - 3.0 * x * x + 2.0 * x * x * x


class Region(NamedTuple):
    """The active set of a handle and radius (unpacks as ``ids, f, mask``).

    Attributes
    ----------
    ids : (A,) int64 array
        Active vertex ids, ``|P - P0| < r``, ascending.
    f : (A,) float64 array
        Falloff value of each active vertex.
    mask : (A,) bool array
        ``f > 0.1``: the vertices the contract's error statistics are taken over.
    dist : (A,) float64 array
        ``|P - P0|`` of each active vertex.
    """

    ids: np.ndarray
    f: np.ndarray
    mask: np.ndarray
    dist: np.ndarray


def region(P_all, handle, radius, falloff=cubic, threshold=0.1):
    """Active vertices, their falloff, and the error-statistics mask.

    Parameters
    ----------
    P_all : (n, 3) array_like
        All vertex positions.
    handle : int or (3,) array_like
        The handle vertex's index into ``P_all``, or the handle point ``P0``.
    radius : float
        Region radius ``r > 0`` (Euclidean, in 3D).
    falloff : callable, optional
        Function of ``x = |P - P0| / r``; defaults to :func:`cubic`.
    threshold : float, optional
        The mask keeps ``f > threshold``; the contract uses 0.1.

    Returns
    -------
    Region
        ``(ids, f, mask, dist)``; see :class:`Region`.
    """
    P_all = np.asarray(P_all, dtype=np.float64)
    if not radius > 0:
        raise ValueError(f"region: radius must be > 0, got {radius!r}")
    if np.ndim(handle) == 0:
        P0 = P_all[int(handle)]
    else:
        P0 = np.asarray(handle, dtype=np.float64).reshape(3)
    dist_all = np.linalg.norm(P_all - P0, axis=1)
    ids = np.flatnonzero(dist_all < radius).astype(np.int64)
    dist = dist_all[ids]
    f = np.asarray(falloff(dist / radius), dtype=np.float64)
    return Region(ids, f, f > threshold, dist)


def tangent_part(d, normal):
    """The part of ``d`` orthogonal to ``normal``.

    Parameters
    ----------
    d : (..., 3) array_like
    normal : (..., 3) array_like
        Need not be unit length (it is normalised).

    Returns
    -------
    (..., 3) float64 array
        ``d - (d.n) n`` with ``n = normal / |normal|``.
    """
    d = np.asarray(d, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return d - np.sum(d * n, axis=-1, keepdims=True) * n


def _col(f, n):
    """Falloff as an ``(n, 1)`` column (scalars broadcast)."""
    f = np.asarray(f, dtype=np.float64)
    return np.broadcast_to(f.reshape(-1, 1) if f.ndim else f, (n, 1))


# ---------------------------------------------------------------------------
# plane
# ---------------------------------------------------------------------------

def plane_reference(P, f, d):
    """Reference on the plane z = 0 (normal +z): ``P + f * d_tangent``.

    Parameters
    ----------
    P : (A, 3) array_like
        Active points.
    f : (A,) array_like or float
        Their falloff values.
    d : (3,) array_like
        Handle displacement; its z part is dropped.

    Returns
    -------
    (A, 3) float64 array
    """
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    dt = np.asarray(d, dtype=np.float64).reshape(3).copy()
    dt[2] = 0.0
    return P + _col(f, len(P)) * dt


# ---------------------------------------------------------------------------
# cylinder
# ---------------------------------------------------------------------------

def cylinder_frame(P0):
    """Tangent frame of the cylinder about z at ``P0``.

    Parameters
    ----------
    P0 : (3,) array_like
        Not on the z axis.

    Returns
    -------
    e_phi : (3,) float64 array
        Counter-clockwise unit tangent ``(-sin phi0, cos phi0, 0)``.
    e_z : (3,) float64 array
        ``(0, 0, 1)``.
    """
    P0 = np.asarray(P0, dtype=np.float64).reshape(3)
    phi0 = np.arctan2(P0[1], P0[0])
    if P0[0] == 0 and P0[1] == 0:
        raise ValueError("cylinder_frame: the handle lies on the cylinder's axis")
    return np.array([-np.sin(phi0), np.cos(phi0), 0.0]), np.array([0.0, 0.0, 1.0])


def cylinder_reference(P, f, d, P0, radius):
    """Reference on the cylinder of ``radius`` about z.

    With ``alpha = d . e_phi(P0)`` and ``beta = d . e_z`` (the radial part of
    ``d`` is dropped), each point at ``(phi, z)`` goes to
    ``phi' = phi + f*alpha/R``, ``z' = z + f*beta``: parallel transport on the
    cylinder keeps ``(alpha, beta)`` in the local ``(e_phi, e_z)`` frame and the
    geodesics are helices. Implemented as a rotation about z by
    ``f*alpha/R`` plus a z shift, so each point keeps its own distance from the
    axis (which is ``R`` for points on the cylinder).

    Parameters
    ----------
    P : (A, 3) array_like
        Active points (on the cylinder).
    f : (A,) array_like or float
        Their falloff values.
    d : (3,) array_like
        Handle displacement.
    P0 : (3,) array_like
        Handle position (only its angle ``phi0`` is used).
    radius : float
        Cylinder radius ``R``.

    Returns
    -------
    (A, 3) float64 array
    """
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(d, dtype=np.float64).reshape(3)
    e_phi, e_z = cylinder_frame(P0)
    alpha, beta = float(d @ e_phi), float(d @ e_z)
    fc = _col(f, len(P))[:, 0]
    ang = fc * alpha / radius
    c, s = np.cos(ang), np.sin(ang)
    out = np.empty_like(P)
    out[:, 0] = c * P[:, 0] - s * P[:, 1]
    out[:, 1] = s * P[:, 0] + c * P[:, 1]
    out[:, 2] = P[:, 2] + fc * beta
    return out


# ---------------------------------------------------------------------------
# sphere
# ---------------------------------------------------------------------------

def sphere_transport(d, P0, P, on_antipode="raise"):
    """Parallel transport of a tangent vector along great circles from ``P0``.

    Rotates ``d`` (its normal part at ``P0`` dropped first) about the axis
    ``P0 x P`` by the angle between ``P0`` and ``P``; that rotation carries
    ``P0`` to ``P`` and is the transport along the great circle. For
    ``P == P0`` it is the identity. Uses Rodrigues' formula in the form
    ``R v = c v + w x v + w (w.v) / (1 + c)`` with ``w = n0 x u``,
    ``c = n0 . u`` (unit ``n0``, ``u``), which is smooth at ``P == P0``.

    Parameters
    ----------
    d : (3,) array_like
        Displacement at the handle.
    P0 : (3,) array_like
        Handle position (any nonzero multiple works; only its direction is used).
    P : (A, 3) array_like
        Target points (only their directions are used).
    on_antipode : {"raise", "nan"}
        What to do for a ``P`` (numerically) antipodal to ``P0``, where the
        shortest geodesic is not unique: raise ``ValueError`` or give NaN rows.

    Returns
    -------
    (A, 3) float64 array
        Tangent at each ``P`` (orthogonal to ``P``), with length ``|d_tangent|``.
    """
    d = np.asarray(d, dtype=np.float64).reshape(3)
    P0 = np.asarray(P0, dtype=np.float64).reshape(3)
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    n0 = P0 / np.linalg.norm(P0)
    u = P / np.linalg.norm(P, axis=1, keepdims=True)
    dt = d - (d @ n0) * n0
    c = u @ n0
    w = np.cross(n0, u)
    anti = c <= -1.0 + 1e-12
    if np.any(anti):
        if on_antipode == "raise":
            bad = np.flatnonzero(anti)
            raise ValueError(
                f"sphere_transport: point(s) {bad[:5].tolist()} are antipodal to the handle; "
                "the shortest geodesic is not unique")
        if on_antipode != "nan":
            raise ValueError(f"sphere_transport: on_antipode must be 'raise' or 'nan', got {on_antipode!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        Tv = c[:, None] * dt + np.cross(w, dt) + w * ((w @ dt) / (1.0 + c))[:, None]
    Tv[anti] = np.nan
    return Tv


def sphere_exp(P, v, radius):
    """Exponential map of the sphere of ``radius`` about the origin.

    Parameters
    ----------
    P : (A, 3) array_like
        Base points (on the sphere; they are projected onto it first).
    v : (A, 3) array_like
        Tangent vectors at ``P``.
    radius : float

    Returns
    -------
    (A, 3) float64 array
        ``cos(|v|/R) P + R sin(|v|/R) v/|v|``, and ``P`` where ``|v| = 0``.
    """
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    P = radius * P / np.linalg.norm(P, axis=1, keepdims=True)
    L = np.linalg.norm(v, axis=1)
    # R sin(L/R) / L == sinc(L/(pi R)) with numpy's normalised sinc; 1 at L = 0
    return np.cos(L / radius)[:, None] * P + np.sinc(L / (np.pi * radius))[:, None] * v


def sphere_reference(P, f, d, P0, radius, on_antipode="raise"):
    """Reference on the sphere of ``radius`` about the origin.

    Drops ``d``'s normal part at ``P0``, transports it to each ``P`` along the
    great circle (:func:`sphere_transport`), scales it by ``f`` and walks the
    geodesic: ``exp_P(f T(d))`` (:func:`sphere_exp`).

    Parameters
    ----------
    P : (A, 3) array_like
        Active points (on the sphere; they are projected onto it).
    f : (A,) array_like or float
        Their falloff values.
    d : (3,) array_like
        Handle displacement.
    P0 : (3,) array_like
        Handle position.
    radius : float
        Sphere radius ``R``.
    on_antipode : {"raise", "nan"}
        Passed to :func:`sphere_transport`.

    Returns
    -------
    (A, 3) float64 array
    """
    P = np.asarray(P, dtype=np.float64).reshape(-1, 3)
    v = _col(f, len(P)) * sphere_transport(d, P0, P, on_antipode=on_antipode)
    out = sphere_exp(P, np.nan_to_num(v), radius)
    out[~np.isfinite(v).all(axis=1)] = np.nan
    return out


# ---------------------------------------------------------------------------
# error metric
# ---------------------------------------------------------------------------

def tangential_error(result_points, reference_points, dp_norm, project):
    """The contract's tangential error per point.

    Both point sets are first put back on the smooth surface with
    ``project`` (so the mesh's own chord error does not count).

    Parameters
    ----------
    result_points : (A, 3) array_like
        The mesh result for the active vertices.
    reference_points : (A, 3) array_like
        The continuous reference for the same vertices.
    dp_norm : (A,) array_like or float
        ``|d_p| = f * |d_tangent|``, the length of each vertex's own
        displacement.
    project : callable
        ``X (k, 3) -> (k, 3)``: closest point on the smooth surface, e.g.
        ``lambda X: meshes.project_to_sphere(X, R)``.

    Returns
    -------
    (A,) float64 array
        ``|project(result) - project(reference)| / dp_norm``; NaN where
        ``dp_norm == 0``.
    """
    a = np.asarray(project(np.asarray(result_points, dtype=np.float64)), dtype=np.float64)
    b = np.asarray(project(np.asarray(reference_points, dtype=np.float64)), dtype=np.float64)
    dist = np.linalg.norm(a - b, axis=-1)
    dp = np.broadcast_to(np.asarray(dp_norm, dtype=np.float64), dist.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(dp > 0, dist / np.where(dp > 0, dp, 1.0), np.nan)


def error_stats(err):
    """Summary of a tangential-error array.

    Parameters
    ----------
    err : (A,) array_like
        Per-point errors, usually already restricted to the contract's mask
        (``Region.mask``). NaNs propagate (they are not silently dropped).

    Returns
    -------
    dict
        ``mean``, ``max``, ``median``, ``rms`` (floats; NaN for an empty
        array) and ``n`` (the number of points).
    """
    err = np.asarray(err, dtype=np.float64).ravel()
    if err.size == 0:
        nan = float("nan")
        return dict(mean=nan, max=nan, median=nan, rms=nan, n=0)
    return dict(mean=float(np.mean(err)), max=float(np.max(err)),
                median=float(np.median(err)), rms=float(np.sqrt(np.mean(err * err))),
                n=int(err.size))
