"""Geometric primitives the kernels share: small vector algebra, the minimal rotation
between two normals, intrinsic coordinates in a projected face, and one walk along a
normal curve (§3.1 of the paper).

Everything here is a numba kernel on scalars and small arrays, so that the chart
builder (``charts``), the region-basis transport (``transport``) and the displacement
(``displace``) compile it into their own loops.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel


@kernel(nrt=False)
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def cross3(a, b):
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


@kernel(nrt=False)
def norm3(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@kernel
def min_rotate(v, n1, n2):
    """Rotate ``v`` by the smallest rotation that takes unit ``n1`` to unit ``n2``.

    ``R v = v + 2 (n1·v) n2 - ((n1+n2)·v) / (1 + n1·n2) (n1+n2)``: Rodrigues' formula
    written without the axis, so it is exact for parallel normals and needs no trig.
    Opposite normals have no smallest rotation; ``v`` is then returned unchanged.
    Arrays in and out: :func:`turn` on their rows, to the same bits.
    """
    return np.array(min_rotate_t((v[0], v[1], v[2]), (n1[0], n1[1], n1[2]), (n2[0], n2[1], n2[2])))


@kernel(nrt=False)
def tangent_basis_t(n, e):
    """An orthonormal basis ``(b1, b2)`` of the plane normal to ``n``: ``b1`` along ``e``
    projected (Gram-Schmidt, as the paper's note to equation 3 suggests), ``b2 = n × b1``
    (3-tuples in and out)."""
    d = n[0] * e[0] + n[1] * e[1] + n[2] * e[2]
    b1 = (e[0] - d * n[0], e[1] - d * n[1], e[2] - d * n[2])
    L = norm3(b1)
    if L < 1e-300:
        # e along n: take the axis least aligned with n.
        k = 0
        if abs(n[1]) < abs(n[k]):
            k = 1
        if abs(n[2]) < abs(n[k]):
            k = 2
        a = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
        d = n[0] * a[0] + n[1] * a[1] + n[2] * a[2]
        b1 = (a[0] - d * n[0], a[1] - d * n[1], a[2] - d * n[2])
        L = norm3(b1)
    b1 = (b1[0] / L, b1[1] / L, b1[2] / L)
    return b1, tcross(n, b1)


@kernel
def tangent_basis(n, e):
    """:func:`tangent_basis_t` on and into arrays."""
    b1, b2 = tangent_basis_t((n[0], n[1], n[2]), (e[0], e[1], e[2]))
    return np.array(b1), np.array(b2)


# Tuple forms of the vector algebra for the walks: numba keeps 3-tuples in registers,
# where every small numpy array is a heap allocation.


@kernel(nrt=False)
def row(A, i):
    return (A[i, 0], A[i, 1], A[i, 2])


@kernel(nrt=False)
def tsub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel(nrt=False)
def tadd(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel(nrt=False)
def tscale(k, a):
    return (k * a[0], k * a[1], k * a[2])


@kernel(nrt=False)
def tcross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel(nrt=False)
def tlerp(a, b, t):
    return ((1.0 - t) * a[0] + t * b[0], (1.0 - t) * a[1] + t * b[1], (1.0 - t) * a[2] + t * b[2])


@kernel(nrt=False)
def tunit(a):
    L = norm3(a)
    if L > 0.0:
        return (a[0] / L, a[1] / L, a[2] / L)
    return a


@kernel(nrt=False)
def _turn1(v, n1, n2, s, c):
    a = 2.0 * (n1[0] * v[0] + n1[1] * v[1] + n1[2] * v[2])
    b = (s[0] * v[0] + s[1] * v[1] + s[2] * v[2]) / (1.0 + c)
    return (v[0] + a * n2[0] - b * s[0], v[1] + a * n2[1] - b * s[1], v[2] + a * n2[2] - b * s[2])


@kernel(nrt=False)
def turn(f0, f1, k, n1, n2):
    """The first ``k`` (0, 1 or 2) of the vectors ``f0``, ``f1`` turned by the minimal
    rotation taking ``n1`` to ``n2`` (tuples; see :func:`min_rotate`): the one home of
    the minimal rotation, which every transport and walk carries its frames by."""
    c = dot3(n1, n2)
    if k == 0 or c <= -1.0 + 1e-12:
        return f0, f1
    s = (n1[0] + n2[0], n1[1] + n2[1], n1[2] + n2[2])
    f0 = _turn1(f0, n1, n2, s, c)
    if k > 1:
        f1 = _turn1(f1, n1, n2, s, c)
    return f0, f1


@kernel(nrt=False)
def min_rotate_t(v, n1, n2):
    """:func:`min_rotate` on a tuple, to the same bits: :func:`turn` of the one vector."""
    return turn(v, v, 1, n1, n2)[0]




@kernel(nrt=False)
def cross2(ax, ay, bx, by):
    return ax * by - ay * bx


