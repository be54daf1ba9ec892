"""The deformation space (§3): build once on mouse-down, displace on every drag.

:class:`DeformationSpace` holds everything that depends on the surface and the region
but not on the displacement: the active vertices and their falloff, each active
vertex's chart (§3.1, :mod:`~meshslide.core.charts`) and its representation of the
region basis (§3.2, :mod:`~meshslide.core.transport`).  :meth:`DeformationSpace.displace`
is then only §3.3 (:mod:`~meshslide.core.displace`): cheap, and each call independent
of the ones before.  :func:`slide` is the one-off of both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SlideError, first_ids
from ..mesh import Mesh
from ..mesh.evaluate import evaluate_points
from .charts import CHARTS, build_ring_charts
from .displace import STATUS_BOUNDARY, STATUS_OK, STATUS_STALLED, locate_targets
from .falloff import Falloff
from .geometry import tangent_basis
from .region import check_handle, support_region
from .transport import TRANSPORTS, carry_region_basis

__all__ = ["DeformationSpace", "SlideResult", "slide", "STATUS_OK", "STATUS_BOUNDARY", "STATUS_STALLED"]

# Faces a single located point may cross beyond its 1-ring before it stops.
MAX_WALK_FACES = 4096


@dataclass(frozen=True, eq=False)
class SlideResult:
    """The outcome of a slide.

    Attributes
    ----------
    positions : (V, 3) float64
        Every vertex; inactive ones bit-identical to the input.
    active : (A,) int64
        The active vertex ids.
    face : (A,) int64
    face_coords : (A, 2) float64
        The sliding map: where on the input mesh each active vertex now lies
        (``mesh.evaluate(face, face_coords) == positions[active]``).
    falloff : (A,) float64
        The falloff (or weight) of each active vertex.
    displacement : (A, 3) float64
        Each active vertex's own displacement ``d_p`` (equation 7) in 3D, tangent at the vertex.
    status : (A,) int8
        ``STATUS_OK`` (0): landed where its displacement reached; ``STATUS_BOUNDARY`` (1):
        stopped on an open boundary edge; ``STATUS_STALLED`` (2): stopped short after
        the face budget (a fold or a very long slide).
    walked : (A,) int32
        Faces crossed beyond the vertex's 1-ring to reach the landing face.
    """

    positions: np.ndarray
    active: np.ndarray
    face: np.ndarray
    face_coords: np.ndarray
    falloff: np.ndarray
    displacement: np.ndarray
    status: np.ndarray
    walked: np.ndarray


def _check_displacement(displacement) -> np.ndarray:
    try:
        d = np.asarray(displacement, dtype=np.float64)
    except (TypeError, ValueError):
        raise SlideError(f"displacement must be a 3-vector of numbers; got {displacement!r}") from None
    if d.shape != (3,):
        raise SlideError(f"displacement must be a 3-vector, shape (3,); got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise SlideError(f"displacement must be finite; got {d.tolist()}")
    return d


class DeformationSpace:
    """The deformation space of one handle: charts and carried basis, built once.

    Parameters
    ----------
    mesh : Mesh
    handle : int
        The handle vertex ``P0``.
    radius : float, optional
        The region radius ``r`` in 3D: active vertices have ``|P - P0| < r``.  May be
        omitted when ``weights`` are given.
    falloff : str or callable
        ``"cubic"`` (default), ``"linear"``, ``"smooth"``, ``"gaussian"``, ``"constant"``,
        or a vectorised callable of ``x = |P - P0| / r``.
    weights : (V,) array_like, optional
        A painted weight map in ``[0, 1]``: replaces the falloff; active = weight > 0.
    chart : {"geodesic", "paper"}
        How chart coordinates are computed from normal curves (see
        :mod:`meshslide.core.charts`).
    transport : {"normal-curve", "upwind", "paper"}
        How the region basis reaches each active vertex (see
        :mod:`meshslide.core.transport`).

    Raises
    ------
    SlideError
        A bad handle, radius, falloff, weights or option, or an active vertex with no
        normal (all its faces degenerate).
    MeshError
        ``mesh`` is not a :class:`Mesh`.

    Notes
    -----
    Building the space is the paper's mouse-down: §3.1 (charts of the 1-rings, grown
    later on demand) and §3.2 (region basis).  :meth:`displace` is the drag, §3.3.
    """

    def __init__(self, mesh: Mesh, handle, radius=None, falloff: Falloff = "cubic", weights=None, *,
                 chart: str = "geodesic", transport: str = "normal-curve"):
        if not isinstance(mesh, Mesh):
            raise SlideError(f"mesh must be a meshslide.Mesh; got {type(mesh).__name__}")
        if chart not in CHARTS:
            raise SlideError(f"unknown chart {chart!r}; expected one of {sorted(CHARTS)}")
        if transport not in TRANSPORTS:
            raise SlideError(f"unknown transport {transport!r}; expected one of {sorted(TRANSPORTS)}")
        self.mesh = mesh
        self.handle = check_handle(mesh, handle)
        self.chart = chart
        self.transport = transport
        self.active, self.falloff = support_region(mesh, self.handle, radius, falloff, weights)
        self.radius = None if weights is not None or radius is None else float(radius)
        self.active.setflags(write=False)
        self.falloff.setflags(write=False)
        N = mesh.vertex_normals
        t = mesh.topology
        zero = self.active[np.linalg.norm(N[self.active], axis=1) == 0]
        if zero.size or not np.any(N[self.handle]):
            bad = zero if zero.size else np.array([self.handle])
            raise SlideError(f"vertices {first_ids(bad)} have no normal (all their faces are degenerate); cannot slide them")
        P = mesh.vertices
        h0 = t.vertex_corners[t.vertex_offsets[self.handle]]
        a1, a2 = tangent_basis(N[self.handle], P[t.face_vertices[t.next_corner[h0]]] - P[self.handle])
        #: The region basis ``{a1, a2}``: the handle's tangent basis.
        self.region_basis = np.stack([a1, a2])
        self._mode = CHARTS[chart]
        self._max_face = int(t.face_sizes.max()) if t.n_faces else 3
        self.basis, self.chart_offsets, self.chart_vertex, self.chart_uv, self.chart_ok = build_ring_charts(
            P, N, t.face_offsets, t.face_vertices, t.corner_face, t.next_corner, t.prev_corner, t.twin,
            t.vertex_offsets, t.vertex_corners, self.active, self._mode)
        #: (A, 2, 3): the region basis carried to each active vertex, ``{a1', a2'}``.
        self.frames, self.frames_settled = carry_region_basis(mesh, N, self.handle, a1, a2, self.active,
                                                              TRANSPORTS[transport])
        # The carried basis in each vertex's chart coordinates: (A, 2, 2).
        self._frames2d = np.einsum("akx,abx->akb", self.frames, self.basis)

    @property
    def n_active(self) -> int:
        return int(self.active.size)

    def displace(self, displacement) -> SlideResult:
        """Slide the region by the handle displacement ``d`` (§3.3).

        Parameters
        ----------
        displacement : (3,) array_like
            The handle's displacement; only its part in the handle's tangent plane counts.

        Returns
        -------
        SlideResult
        """
        d = _check_displacement(displacement)
        s = float(d @ self.region_basis[0])  # equation 5
        t_ = float(d @ self.region_basis[1])  # equation 6
        f = self.falloff
        # Equation 7, in chart coordinates and in 3D.
        targets = f[:, None] * (s * self._frames2d[:, 0] + t_ * self._frames2d[:, 1])
        dp = f[:, None] * (s * self.frames[:, 0] + t_ * self.frames[:, 1])
        m = self.mesh
        tp = m.topology
        face, coords, status, walked = locate_targets(
            m.vertices, m.vertex_normals, tp.face_offsets, tp.face_vertices, tp.corner_face, tp.next_corner,
            tp.prev_corner, tp.twin, tp.vertex_offsets, tp.vertex_corners, self._max_face, self.active,
            self.basis, self.chart_offsets, self.chart_vertex, self.chart_uv, np.ascontiguousarray(targets),
            self._mode, MAX_WALK_FACES)
        positions = m.vertices.copy()
        positions[self.active] = evaluate_points(m.vertices, tp.face_offsets, tp.face_vertices, face, coords)
        return SlideResult(positions, self.active, face, coords, f, dp, status, walked)


def slide(mesh: Mesh, handle, displacement, radius=None, falloff: Falloff = "cubic", weights=None, **options) -> SlideResult:
    """Slide the vertices around ``handle`` over the surface by ``displacement``.

    The one-off form of ``DeformationSpace(mesh, handle, radius, falloff, weights,
    **options).displace(displacement)``; see :class:`DeformationSpace` for the parameters.
    """
    return DeformationSpace(mesh, handle, radius, falloff, weights, **options).displace(displacement)
