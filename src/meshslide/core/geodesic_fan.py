"""The region basis carried along geodesics (§3.2, ``transport="geodesic"``, the default).

The contract carries the region basis from the handle to each active vertex by parallel
transport along the geodesic between them.  The ``"fan"`` and ``"normal-curve"``
transports carry it along *normal sections* (the surface cut by the plane of the
handle's normal and the chord), which are geodesics only where the surface is a plane,
a sphere or a cylinder (there every normal section through the handle is a geodesic,
or the transport along both is the same): elsewhere the two curves part at third order
in their length, the frames carried along them differ by an amount that does not
shrink as the mesh is refined, and the slide converges to something other than the
contract's.

Here the fan's curves are geodesics of the mesh's vertex-normal field.  A curve starts
from the handle like a normal section, in the direction ``w``, and at every edge it
crosses its direction of travel ``T`` is turned, with the carried frame, by the minimal
rotation between the normals interpolated at the last crossing and at this one; the
next face is cut by the plane through the crossing spanned by the new normal and the
new ``T``.  A rotation with its axis in the tangent plane turns ``T`` only towards the
normal, so in the limit the curve's acceleration is normal to the surface (the geodesic
equation) and the frame's change is normal too (the parallel-transport equation).  Each
face is crossed along a normal section of its entry point, which parts from the
geodesic there at third order in the face's size: over a region of ``R`` faces the
curve and its frame are second-order accurate, as the rest of the slide is.  A
midpoint step (each face cut again with the plane of the mean of its entry and exit
normals, the direction turned half way) changes no accuracy figure in its fourth digit
(the ellipsoids, the torus, the sphere at 1.2R) for a second pass round every face:
what is left of the transport's error is the vertex normals' own.

With face normals in place of the interpolated vertex normals the same walk would be
the straightest geodesic of the polyhedral surface (the crossed faces unfolded about
their edges, where transport is exact); that needs planar faces, and a quad mesh's are
not.  With vertex normals it runs on non-planar quads as on triangles.

The vertices read their frames off the fan as ``"fan"`` does (:mod:`.transport`), with
one difference: a geodesic from the handle does not leave in the direction of the
vertices it passes (the chord's direction, which is the normal section's), so each
vertex finds its place in the fan from where the curves *are* at its distance from the
handle, not from the directions they left in.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import kernel, prange
from .geometry import dot3, norm3, row, tsub
from .fan import fan_at, fan_options, frame_between, handle_frame, walked_fan
from ..mesh.normals import vnormal
from .transport import complete_frames

# How many of the fan's curves a vertex's place may lie from the sector its chord's
# direction names (a geodesic and the normal section in the same direction part).  With
# 0, 1, 2, 4, 8, 16 the fan holds 1279, 2067, 2197, 2199, 2199, 2199 of the 2199 vertices
# round the torus's inner equator at 384 x 192 (a region of 23 edge lengths), and 303,
# 608, 779, 897, 947, 948 of the koala's 1000 (the fan of normal sections: 974); a
# vertex whose place is not found walks its own normal curve.
GEODESIC_SEARCH = 8
GEODESIC_REACH = 8


@kernel(nrt=False)
def _angle_at(X, X0, e1, e2):
    d = tsub(X, X0)
    return math.atan2(dot3(d, e2), dot3(d, e1))


@kernel(nrt=False)
def _wrap(a):
    """``a`` (a difference of two angles from atan2, so within ``(-2π, 2π)``) taken
    into ``(-π, π]``."""
    if a > math.pi:
        a -= 2.0 * math.pi
    elif a <= -math.pi:
        a += 2.0 * math.pi
    return a


@kernel(parallel=True)
def _geodesic_frames(P, N, topo, handle, a1, active, plan, curves, checks, search):
    """Each active vertex's frame from the two geodesics of the fan on either side of it.

    At the vertex's distance ``c`` from the handle the fan's curves stand on a closed
    line round the handle; the vertex stands on it too.  Its place is found from the
    directions, seen in the handle's tangent plane, of the curves' points there and of
    the vertex: starting at the sector its own direction names (``sector``), the fan is
    searched up to ``search`` curves either way for the two whose points bracket it, and
    the two frames (each turned into the vertex's tangent plane) are weighted by where
    it lies between those points.  ``ok`` is False where that fails, and where the
    fan's own checks fail (:func:`meshslide.core.transport._fan_frames`).  ``plan``,
    ``curves``, ``checks``: as there.
    """
    sector, chord = plan.sector, plan.chord
    start, count, samples = curves
    A = active.size
    K = count.size
    out = np.zeros((A, 3))
    ok = np.zeros(A, np.bool_)
    t1 = (a1[0], a1[1], a1[2])
    X0, _, e1, e2 = handle_frame(P, N, topo, handle, a1)
    for i in prange(A):
        p = active[i]
        if p == handle:
            out[i, 0], out[i, 1], out[i, 2] = t1
            ok[i] = True
            continue
        c = chord[i]
        Xp = row(P, p)
        theta = _angle_at(Xp, X0, e1, e2)
        n = vnormal(P, N, topo, p)
        k0 = sector[i]
        found0, Y0, G0, L0, cos0 = fan_at(samples, start[k0], count[k0], c, n)
        if not found0:
            continue
        d0 = _wrap(theta - _angle_at(Y0, X0, e1, e2))
        k1 = (k0 + 1) % K
        found1, Y1, G1, L1, cos1 = fan_at(samples, start[k1], count[k1], c, n)
        if not found1:
            continue
        d1 = _wrap(theta - _angle_at(Y1, X0, e1, e2))
        # Bracketed when the vertex is at or past curve k0 and short of curve k1.
        steps = 0
        good = True
        while not (d0 >= 0.0 and d1 < 0.0):
            steps += 1
            if steps > search or K < 3:
                good = False
                break
            if d0 < 0.0:
                k1, found1, Y1, G1, L1, cos1, d1 = k0, found0, Y0, G0, L0, cos0, d0
                k0 = (k0 - 1) % K
                found0, Y0, G0, L0, cos0 = fan_at(samples, start[k0], count[k0], c, n)
                if not found0:
                    good = False
                    break
                d0 = _wrap(theta - _angle_at(Y0, X0, e1, e2))
            else:
                k0, found0, Y0, G0, L0, cos0, d0 = k1, found1, Y1, G1, L1, cos1, d1
                k1 = (k1 + 1) % K
                found1, Y1, G1, L1, cos1 = fan_at(samples, start[k1], count[k1], c, n)
                if not found1:
                    good = False
                    break
                d1 = _wrap(theta - _angle_at(Y1, X0, e1, e2))
        if not good:
            continue
        span = d0 - d1
        a = d0 / span if span > 0.0 else 0.0
        f1, passed = frame_between(checks, c, n, Xp, (Y0, G0, L0, cos0), (Y1, G1, L1, cos1), a)
        if not passed:
            continue
        out[i, 0], out[i, 1], out[i, 2] = f1
        ok[i] = norm3(f1) > 0.0
    return out, ok


def geodesic_frames(mesh, N, handle, a1, active, stretch=None, spacing=None, tolerance=None, min_cos=None,
                    min_frame_cos=None, search=None):
    """The first frame vectors ``a1'`` carried along the fan of geodesics from the handle,
    (A, 3), and where they hold (A,) bool (elsewhere the caller walks or settles them).

    Options left at None take :mod:`~meshslide.core.fan`'s
    (:func:`~meshslide.core.fan.fan_options`) and ``GEODESIC_SEARCH``.  A vertex may lie
    a few curves from the sector its chord names: the curves round a sector reach as far
    as its neighbours' vertices, ``GEODESIC_REACH`` either side (a curve's cost is its
    length)."""
    options = fan_options(stretch, spacing, tolerance, min_cos, min_frame_cos)
    search = GEODESIC_SEARCH if search is None else search
    with walked_fan(mesh, N, handle, a1, active, options, True, GEODESIC_REACH) as (plan, curves, checks):
        return _geodesic_frames(mesh.vertices, N, mesh.topology.arrays, handle, a1, active, plan, curves, checks,
                                search)


def geodesic_transport(mesh, N, handle, a1, a2, active, stretch):
    """Parallel transport along the fan of geodesics from the handle (``"geodesic"``, the
    default); where the fan does not describe a vertex it walks its own normal curve."""
    frames, ok = geodesic_frames(mesh, N, handle, a1, active, stretch)
    return complete_frames(mesh, N, handle, a1, active, frames, ok, stretch)
