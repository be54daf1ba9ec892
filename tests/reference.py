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


# ---------------------------------------------------------------------------
# surfaces without a closed form: the same definition integrated numerically
# ---------------------------------------------------------------------------
#
# A surface is the zero set of F with the mesh's outward normal along grad F.  On it
#   a geodesic              x'' = -(x'^T H x') grad F / |grad F|^2,
#   parallel transport      W'  = -(W^T H x') grad F / |grad F|^2
# (the acceleration, and the change of W, are normal to the surface: W stays tangent
# because d/dt (W . grad F) = W' . grad F + W^T H x' = 0).  Written in 3D, not in a
# parameterisation, there are no coordinate poles (the ellipsoid's, the torus's seam).
# scipy's DOP853 integrates every point's curve at once, with t in [0, 1] and the
# initial velocity the geodesic's whole length and direction; the step control takes
# the RMS over all curves, so the tolerances are set below the 1e-10 the reference is
# validated to (tests/test_reference.py).

_RTOL = 1e-13
_ATOL = 1e-15


class ImplicitSurface:
    """A smooth surface ``F(x) = 0`` with its gradient and Hessian, vectorised over rows.

    Subclasses give ``F``, ``grad`` and ``hess``; :meth:`project` is the closest point
    (Newton on the Lagrange system, or a closed form), :meth:`normal` the outward unit
    normal.
    """

    def F(self, X):  # (n, 3) -> (n,)
        raise NotImplementedError

    def grad(self, X):  # (n, 3) -> (n, 3)
        raise NotImplementedError

    def hess(self, X):  # (n, 3) -> (n, 3, 3)
        raise NotImplementedError

    def normal(self, X):
        g = self.grad(np.asarray(X, float).reshape(-1, 3))
        return g / np.linalg.norm(g, axis=1, keepdims=True)

    def project(self, X):
        """The closest point of the surface to each row of ``X`` (Newton on
        ``y - x + λ ∇F(y) = 0``, ``F(y) = 0`` from the gradient step's start)."""
        X = np.asarray(X, float).reshape(-1, 3)
        y = X.copy()
        for _ in range(3):  # onto the surface along the gradient first
            g = self.grad(y)
            y = y - (self.F(y) / np.einsum("ij,ij->i", g, g))[:, None] * g
        g = self.grad(y)
        lam = np.einsum("ij,ij->i", X - y, g) / np.einsum("ij,ij->i", g, g)
        eye = np.eye(3)
        for _ in range(30):
            g = self.grad(y)
            H = self.hess(y)
            r = np.concatenate([y - X + lam[:, None] * g, self.F(y)[:, None]], axis=1)
            J = np.zeros((len(y), 4, 4))
            J[:, :3, :3] = eye + lam[:, None, None] * H
            J[:, :3, 3] = g
            J[:, 3, :3] = g
            step = np.linalg.solve(J, -r[..., None])[..., 0]
            y = y + step[:, :3]
            lam = lam + step[:, 3]
            if np.max(np.abs(step[:, :3])) < 1e-15 * max(1.0, float(np.max(np.abs(y)))):
                break
        return y

    # -- curves --------------------------------------------------------------

    def _accel(self, X, U):
        """``-(U^T H X') ∇F / |∇F|²`` for rows X (n,3), the velocity V (n,3) and
        the carried vectors U (n, k, 3): (n, 1 + k, 3), the geodesic's first."""
        g = self.grad(X)
        H = self.hess(X)
        Hv = np.einsum("nij,nj->ni", H, U[:, 0])
        c = -np.einsum("nki,ni->nk", U, Hv) / np.einsum("ij,ij->i", g, g)[:, None]
        return c[:, :, None] * g[:, None, :]

    def walk(self, X, V, W=None):
        """Follow the geodesics from ``X`` (n, 3) with initial velocity ``V`` (n, 3) for a
        unit of time, carrying the vectors ``W`` (n, k, 3) by parallel transport.

        Returns ``(end points (n, 3), end velocities (n, 3), carried (n, k, 3))``.
        """
        from scipy.integrate import solve_ivp

        X = np.asarray(X, float).reshape(-1, 3)
        V = np.asarray(V, float).reshape(-1, 3)
        n = len(X)
        W = np.zeros((n, 0, 3)) if W is None else np.asarray(W, float).reshape(n, -1, 3)
        k = W.shape[1]

        def rhs(_t, y):
            s = y.reshape(n, 2 + k, 3)
            out = np.empty_like(s)
            out[:, 0] = s[:, 1]
            out[:, 1:] = self._accel(s[:, 0], s[:, 1:])
            return out.ravel()

        y0 = np.concatenate([X[:, None], V[:, None], W], axis=1).ravel()
        sol = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", rtol=_RTOL, atol=_ATOL)
        if not sol.success:
            raise RuntimeError(f"geodesic integration failed: {sol.message}")
        s = sol.y[:, -1].reshape(n, 2 + k, 3)
        return s[:, 0], s[:, 1], s[:, 2:]

    def exp(self, X, V):
        """``exp_X(V)`` for rows (V tangent at X)."""
        return self.walk(X, V)[0]

    def tangent_frame(self, X0):
        """An orthonormal tangent pair ``(e1, e2)`` at the point ``X0`` with ``e1 × e2 = n``."""
        n = self.normal(X0)[0]
        a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = a - (a @ n) * n
        e1 /= np.linalg.norm(e1)
        return e1, np.cross(n, e1)

    def log(self, X0, Q, guess=None, tol=1e-13, max_iter=40):
        """The initial velocities at ``X0`` of the geodesics that reach each row of ``Q``
        in unit time: shooting, Gauss-Newton on the two tangent coordinates, the
        Jacobian by finite differences (each iteration integrates three curves a point).

        ``guess`` (n, 3) defaults to ``Q - X0`` in ``X0``'s tangent plane, which is the
        shortest geodesic's direction to first order; over regions small beside the
        curvature radii (those of the accuracy cases) the iteration stays on the
        shortest geodesic.  Raises if a point does not converge.
        """
        X0 = np.asarray(X0, float).reshape(3)
        Q = np.asarray(Q, float).reshape(-1, 3)
        n = len(Q)
        e1, e2 = self.tangent_frame(X0)
        E = np.stack([e1, e2])
        D = Q - X0 if guess is None else np.asarray(guess, float).reshape(-1, 3)
        c = D @ E.T  # (n, 2) coordinates in (e1, e2)
        scale = np.maximum(np.linalg.norm(Q - X0, axis=1), 1e-300)
        todo = np.flatnonzero(scale > 1e-14)
        c[scale <= 1e-14] = 0.0
        for _ in range(max_iter):
            if todo.size == 0:
                break
            m = todo.size
            h = 1e-7 * scale[todo]
            C = np.concatenate([c[todo], c[todo] + h[:, None] * [1.0, 0.0], c[todo] + h[:, None] * [0.0, 1.0]])
            ends = self.exp(np.broadcast_to(X0, (3 * m, 3)), C @ E)
            x, x1, x2 = ends[:m], ends[m:2 * m], ends[2 * m:]
            r = x - Q[todo]
            J = np.stack([(x1 - x) / h[:, None], (x2 - x) / h[:, None]], axis=2)  # (m, 3, 2)
            JtJ = np.einsum("mia,mib->mab", J, J)
            step = -np.linalg.solve(JtJ, np.einsum("mia,mi->ma", J, r)[..., None])[..., 0]
            # Damped where the step is large beside the distance (far from the root).
            big = np.linalg.norm(step, axis=1) / scale[todo]
            step *= np.minimum(1.0, 0.25 / np.maximum(big, 1e-300))[:, None]
            c[todo] += step
            done = np.linalg.norm(r, axis=1) < tol * np.maximum(scale[todo], 1.0)
            todo = todo[~done]
        if todo.size:
            raise RuntimeError(f"log map did not converge at {todo.size} points, first {todo[:5].tolist()}")
        return c @ E

    def transport(self, P0, P, d):
        """``d`` (its normal part at ``P0`` dropped) carried by parallel transport along
        the shortest geodesic from ``P0`` to each row of ``P``: (A, 3)."""
        P = self.project(P)
        P0 = self.project(P0)[0]
        n0 = self.normal(P0)[0]
        d = np.asarray(d, float).reshape(3)
        dt = d - (d @ n0) * n0
        V = self.log(P0, P)
        return self.walk(np.broadcast_to(P0, P.shape), V, np.broadcast_to(dt, P.shape)[:, None])[2][:, 0]

    def reference(self, P, f, d, P0, carried=None):
        """The contract's continuous reference: each row of ``P`` (put on the surface) goes
        to ``exp_P(f T(d))``, ``T`` parallel transport along the shortest geodesic from
        ``P0`` (:meth:`transport`; pass it as ``carried`` if it is known)."""
        P = self.project(P)
        Td = self.transport(P0, P, d) if carried is None else carried
        f = np.broadcast_to(np.asarray(f, float), (len(P),))
        return self.exp(P, f[:, None] * Td)


class ImplicitSphere(ImplicitSurface):
    """``|x|² = R²``: its numbers are checked against :func:`sphere_reference`."""

    def __init__(self, radius=1.0):
        self.R = float(radius)

    def F(self, X):
        return np.einsum("ij,ij->i", X, X) - self.R ** 2

    def grad(self, X):
        return 2.0 * X

    def hess(self, X):
        return np.broadcast_to(2.0 * np.eye(3), (len(X), 3, 3))

    def project(self, X):
        X = np.asarray(X, float).reshape(-1, 3)
        return self.R * X / np.linalg.norm(X, axis=1, keepdims=True)


class ImplicitCylinder(ImplicitSurface):
    """``x² + y² = R²``: checked against :func:`cylinder_reference`."""

    def __init__(self, radius=1.0):
        self.R = float(radius)

    def F(self, X):
        return X[:, 0] ** 2 + X[:, 1] ** 2 - self.R ** 2

    def grad(self, X):
        g = 2.0 * X.copy()
        g[:, 2] = 0.0
        return g

    def hess(self, X):
        return np.broadcast_to(np.diag([2.0, 2.0, 0.0]), (len(X), 3, 3))

    def project(self, X):
        X = np.asarray(X, float).reshape(-1, 3).copy()
        rho = np.hypot(X[:, 0], X[:, 1])
        X[:, :2] *= (self.R / rho)[:, None]
        return X


class Torus(ImplicitSurface):
    """The torus about z with ring radius ``R`` and tube radius ``r``:
    ``(sqrt(x² + y²) - R)² + z² = r²``.  Gaussian curvature
    ``cos v / (r (R + r cos v))`` at tube angle ``v``: positive on the outer equator
    (v = 0), negative on the inner (v = π), zero on the top circle (v = π/2)."""

    def __init__(self, R=1.0, r=0.4):
        self.R, self.r = float(R), float(r)

    def F(self, X):
        rho = np.hypot(X[:, 0], X[:, 1])
        return (rho - self.R) ** 2 + X[:, 2] ** 2 - self.r ** 2

    def grad(self, X):
        rho = np.hypot(X[:, 0], X[:, 1])
        q = (rho - self.R) / rho
        return 2.0 * np.stack([q * X[:, 0], q * X[:, 1], X[:, 2]], axis=1)

    def hess(self, X):
        x, y = X[:, 0], X[:, 1]
        rho = np.hypot(x, y)
        q = rho - self.R
        H = np.zeros((len(X), 3, 3))
        H[:, 0, 0] = 2.0 * (x * x / rho ** 2 + q * y * y / rho ** 3)
        H[:, 1, 1] = 2.0 * (y * y / rho ** 2 + q * x * x / rho ** 3)
        H[:, 0, 1] = H[:, 1, 0] = 2.0 * x * y * (1.0 / rho ** 2 - q / rho ** 3)
        H[:, 2, 2] = 2.0
        return H

    def project(self, X):
        X = np.asarray(X, float).reshape(-1, 3)
        rho = np.hypot(X[:, 0], X[:, 1])
        c = np.stack([X[:, 0] / rho * self.R, X[:, 1] / rho * self.R, np.zeros(len(X))], axis=1)
        v = X - c
        return c + self.r * v / np.linalg.norm(v, axis=1, keepdims=True)

    def point(self, u, v):
        """The point at ring angle ``u`` and tube angle ``v``."""
        w = self.R + self.r * np.cos(v)
        return np.array([w * np.cos(u), w * np.sin(u), self.r * np.sin(v)])


class Ellipsoid(ImplicitSurface):
    """``(x/a)² + (y/b)² + (z/c)² = 1``."""

    def __init__(self, a=1.0, b=0.7, c=0.5):
        self.axes = np.array([a, b, c], float)

    def F(self, X):
        return np.sum((X / self.axes) ** 2, axis=1) - 1.0

    def grad(self, X):
        return 2.0 * X / self.axes ** 2

    def hess(self, X):
        return np.broadcast_to(np.diag(2.0 / self.axes ** 2), (len(X), 3, 3))


class Saddle(ImplicitSurface):
    """The height field ``z = k (x² - y²)``, normal up: ``F = z - k (x² - y²)``."""

    def __init__(self, k=0.3):
        self.k = float(k)

    def F(self, X):
        return X[:, 2] - self.k * (X[:, 0] ** 2 - X[:, 1] ** 2)

    def grad(self, X):
        return np.stack([-2.0 * self.k * X[:, 0], 2.0 * self.k * X[:, 1], np.ones(len(X))], axis=1)

    def hess(self, X):
        return np.broadcast_to(np.diag([-2.0 * self.k, 2.0 * self.k, 0.0]), (len(X), 3, 3))
