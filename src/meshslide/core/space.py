"""The deformation space (§3): build once on mouse-down, displace on every drag.

:class:`DeformationSpace` holds everything that depends on the surface and the region
but not on the displacement: the active vertices and their falloff, each active
vertex's chart (§3.1, :mod:`~meshslide.core.charts`) and its representation of the
region basis (§3.2, :mod:`~meshslide.core.transport`).  :meth:`DeformationSpace.displace`
is then only §3.3 (:mod:`~meshslide.core.displace`): cheap, and each call independent
of the ones before.  :func:`slide` is the one-off of both.

Several handles (:class:`Handle`, ``DeformationSpace.from_handles``) share one set of
charts: each carries its own region basis and falloff, and their displacement fields
add in each vertex's chart before the sum is located, so overlapping regions compose
into one slide rather than one slide after another.
"""

from __future__ import annotations

import math
import threading
from functools import cached_property
from typing import Sequence

import numpy as np

from .._jit import threads_for
from ..errors import SlideError, first_ids
from ..mesh import Mesh
from ..mesh.connectivity import PerRegion
from ..mesh.normals import local_normals, rows_without_normal
from .charts import CHARTS, ChartStore, build_ring_charts, grown_charts, in_chart, ring_layout, toward
from .displace import STATUS_BOUNDARY, STATUS_OK, STATUS_STALLED, LocateRules, locate_targets, vertex_displacements
from .falloff import Falloff
from .checks import check_handle, handle_basis
from .region import REGIONS, support_region
from .transports import DEFAULT_TRANSPORT, TRANSPORTS, carry_region_basis
from .flow import flow
from .flow_step import home_state
from .guard import radial
from .limits import MAX_SLIDE_EDGES, MAX_STEPS, MAX_WALK_FACES
from .result import Handle, SlideResult

__all__ = ["DeformationSpace", "Handle", "SlideResult", "STATUS_OK", "STATUS_BOUNDARY", "STATUS_STALLED",
           "BOUNDARY_MODES", "MAX_SLIDE_EDGES", "MAX_STEPS"]

BOUNDARY_MODES = ("stop", "slide")
# Vertices beyond its 1-ring that a chart keeps from one drag to the next (a drag of a
# few edge lengths grows a chart by a handful; 16 keep 400 bytes a vertex).
GROWN_KEPT = 16
# The charts' layouts (which vertices each 1-ring chart holds, where) depend on the
# connectivity and the region only: the last few are kept per topology, so that a frame
# of the deformer, or a stroke over the same region, builds only the charts'
# coordinates, the smaller part of the work.
_ring_layout = PerRegion(lambda t, active: ring_layout(t.arrays, active))



def _normals_near(mesh: Mesh, handles, active, owner=None):
    """The vertex and face normals a space reads: the mesh's own when it has computed them
    for the whole surface already, else only those round the region (the rest are
    computed on the spot by the kernels that walk there, to the same bits), so that
    building a space costs what its region costs, not what the mesh does.  A wider
    ball gains nothing where curves fail and costs where they arrive
    (docs/algorithm.md, measurements behind the kernels).
    """
    if "vertex_normals" in mesh.__dict__:  # a cached_property already evaluated
        return mesh.vertex_normals, mesh.face_normals
    seeds = np.concatenate([active, np.asarray(handles, dtype=np.int64)])
    return local_normals(mesh.vertices, mesh.topology, seeds, owner=owner)


def check_displacements(displacement, n_handles: int) -> np.ndarray:
    try:
        d = np.asarray(displacement, dtype=np.float64)
    except (TypeError, ValueError):
        raise SlideError(f"displacement must be a 3-vector of numbers; got {displacement!r}") from None
    if n_handles == 1 and d.shape == (3,):
        d = d[None]
    if d.shape != (n_handles, 3):
        want = "a 3-vector, shape (3,)" if n_handles == 1 else f"one 3-vector per handle, shape ({n_handles}, 3)"
        raise SlideError(f"displacement must be {want}; got shape {d.shape}")
    # On the Python floats: numpy's checks cost more than the few numbers they test.
    if not all(math.isfinite(x) for row in d.tolist() for x in row):
        raise SlideError(f"displacement must be finite; got {d.tolist()}")
    return d


def check_steps(steps) -> int | None:
    """A slide's part count: ``None`` for ``"auto"``, else a whole number from 1 to MAX_STEPS."""
    if isinstance(steps, str) and steps == "auto":
        return None
    if isinstance(steps, (bool, np.bool_)) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise SlideError(f"steps must be a whole number >= 1 or 'auto'; got {steps!r}")
    if steps > MAX_STEPS:
        raise SlideError(f"steps must be at most MAX_STEPS = {MAX_STEPS} (the bound on a slide's work); got {steps!r}")
    return int(steps)


def _check_amounts(amount, n_handles: int) -> np.ndarray:
    try:
        a = np.asarray(amount, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise SlideError(f"amount must be a number; got {amount!r}") from None
    if a.size == 1:
        a = np.repeat(a, n_handles)
    if a.size != n_handles or not np.all(np.isfinite(a)):
        raise SlideError(f"amount must be a finite number (or one per handle, {n_handles}); got {amount!r}")
    return a


class DeformationSpace:
    """The deformation space of a handle: charts and carried basis, built once.

    Parameters
    ----------
    mesh : Mesh
    handle : int
        The handle vertex ``P0``.
    radius : float, optional
        The region radius ``r``: active vertices are closer than ``r`` to the handle (in
        3D, or over the surface with ``region="surface"``).  May be omitted when
        ``weights`` are given.
    falloff : str or callable
        ``"cubic"`` (default), ``"linear"``, ``"smooth"``, ``"gaussian"``, ``"constant"``,
        or a vectorised callable of ``x = distance / r``.
    weights : (V,) array_like, optional
        A painted weight map in ``[0, 1]``: replaces the falloff; active = weight > 0.
    chart : {"geodesic", "paper"}
        How chart coordinates are computed from normal curves (see
        :mod:`meshslide.core.charts`).
    transport : {"geodesic", "fan", "normal-curve", "upwind", "paper"}
        How the region basis reaches each active vertex: parallel transport along a fan
        of geodesics from the handle (default, :mod:`meshslide.core.geodesic_fan`), or
        along normal sections, a fast-marching front, the paper's breadth-first rings
        (see :mod:`meshslide.core.transport`).
    region : {"ball", "surface"}
        The paper's ball in 3D (default), or distance over the surface.
    boundary : {"stop", "slide"}
        What a vertex does when its slide reaches an open boundary: stop on it, or go on
        along it with what is left of its displacement.  Boundary vertices always stay
        on their boundary.

    Raises
    ------
    SlideError
        A bad handle, radius, falloff, weights or option, or an active vertex with no
        normal (all its faces degenerate).

    Notes
    -----
    Building the space is the paper's mouse-down: §3.1 (charts of the 1-rings, grown
    later on demand) and §3.2 (region basis).  :meth:`displace` is the drag, §3.3.
    """

    def __init__(self, mesh: Mesh, handle, radius=None, falloff: Falloff = "cubic", weights=None, *,
                 chart: str = "geodesic", transport: str = DEFAULT_TRANSPORT, region: str = "ball",
                 boundary: str = "stop"):
        self._build(mesh, [Handle(handle, radius, falloff, weights)], chart, transport, region, boundary)

    @classmethod
    def from_handles(cls, mesh: Mesh, handles: Sequence[Handle], **options) -> "DeformationSpace":
        """A space for several handles at once; :meth:`displace` then takes one vector each.

        Parameters
        ----------
        handles : sequence of Handle (or of (vertex, radius[, falloff[, weights]]) tuples)
        **options
            ``chart``, ``transport``, ``region``, ``boundary`` as for the constructor.
        """
        hs = []
        for k, h in enumerate(handles):
            if isinstance(h, Handle):
                hs.append(h)
            elif isinstance(h, (tuple, list)) and 1 <= len(h) <= 4:
                hs.append(Handle(*h))
            else:
                raise SlideError(f"handle {k} must be a meshslide.Handle or a (vertex, radius, falloff, weights) tuple; got {h!r}")
        if not hs:
            raise SlideError("from_handles needs at least one handle")
        self = cls.__new__(cls)
        self._build(mesh, hs, options.pop("chart", "geodesic"), options.pop("transport", DEFAULT_TRANSPORT),
                    options.pop("region", "ball"), options.pop("boundary", "stop"))
        if options:
            raise SlideError(f"unknown options {sorted(options)}; expected chart, transport, region, boundary")
        return self

    def _build(self, mesh, handles, chart, transport, region, boundary):
        if not isinstance(mesh, Mesh):
            raise SlideError(f"mesh must be a meshslide.Mesh; got {type(mesh).__name__}")
        if chart not in CHARTS:
            raise SlideError(f"unknown chart {chart!r}; expected one of {sorted(CHARTS)}")
        if transport not in TRANSPORTS:
            raise SlideError(f"unknown transport {transport!r}; expected one of {sorted(TRANSPORTS)}")
        if region not in REGIONS:
            raise SlideError(f"unknown region {region!r}; expected one of {list(REGIONS)}")
        if boundary not in BOUNDARY_MODES:
            raise SlideError(f"unknown boundary mode {boundary!r}; expected one of {list(BOUNDARY_MODES)}")
        self.mesh = mesh
        self.chart, self.transport, self.region, self.boundary = chart, transport, region, boundary
        regions = []
        for h in handles:
            v = check_handle(mesh, h.vertex)
            active, f = support_region(mesh, v, h.radius, h.falloff, h.weights, region)
            regions.append((v, active, f))
        self.handles = tuple(r[0] for r in regions)
        # The handles as given (vertex made an index): a fold-free displace builds a
        # space for every step of its flow from them.
        self._handle_specs = tuple(Handle(r[0], h.radius, h.falloff, h.weights) for r, h in zip(regions, handles))
        self._options = dict(chart=chart, transport=transport, region=region, boundary=boundary)
        # A region's ids come sorted and distinct; several are merged (np.unique would
        # sort one region's ids again for nothing).
        self.active = (regions[0][1].astype(np.int64, copy=False) if len(regions) == 1
                       else np.unique(np.concatenate([r[1] for r in regions])).astype(np.int64))
        with threads_for(self.active.size):
            self._build_space(mesh, regions, chart, transport)

    def _build_space(self, mesh, regions, chart, transport):
        """Normals, charts (§3.1) and the carried region bases (§3.2) of the active vertices."""
        P = mesh.vertices
        t = mesh.topology
        N, FN = _normals_near(mesh, self.handles, self.active, owner=self)
        self._N, self._FN = N, FN
        zero = rows_without_normal(N, self.active)
        no_normal = rows_without_normal(N, np.asarray(self.handles, dtype=np.int64))
        if zero.size or no_normal.size:
            bad = zero if zero.size else no_normal
            raise SlideError(f"vertices {first_ids(bad)} have no normal (all their faces are degenerate); cannot slide them")
        A, H = self.active.size, len(regions)
        self._mode = CHARTS[chart]
        self._max_face = t.max_face_size
        self.chart_offsets, self.chart_vertex, self._ring_offsets, self._ring_slots = _ring_layout(t, self.active)
        self.basis, self.chart_uv, self.chart_ok = build_ring_charts(
            P, N, FN, t.arrays, self.active, self._mode, self.chart_offsets, self.chart_vertex)
        self._charts = self._chart_store()
        self.region_bases = np.zeros((H, 2, 3))
        carried = []
        for k, (v, act, f) in enumerate(regions):
            a1, a2 = handle_basis(P, N[v], t, v)
            self.region_bases[k] = (a1, a2)
            carried.append((act, f) + carry_region_basis(mesh, N, v, a1, a2, act, transport))
        if H == 1:
            # One region is the active set itself: its arrays are taken as they are, with
            # no zeroed (1, A, ...) arrays and scattered copies.
            _, f, frames, settled = carried[0]
            self.falloffs = np.ascontiguousarray(f, dtype=np.float64)[None]
            self.frame_sets = np.ascontiguousarray(frames, dtype=np.float64)[None]
            self._settled = np.ascontiguousarray(settled, dtype=bool)[None]
        else:
            self.falloffs = np.zeros((H, A))
            self.frame_sets = np.zeros((H, A, 2, 3))
            self._settled = np.zeros((H, A), bool)
            for k, (act, f, frames, settled) in enumerate(carried):
                idx = np.searchsorted(self.active, act)
                self.falloffs[k, idx] = f
                self.frame_sets[k, idx] = frames
                self._settled[k, idx] = settled
        # Each handle's carried basis in each vertex's chart coordinates: (H, A, 2, 2).
        self._frames2d = in_chart(self.frame_sets, self.basis)
        self._radial = None
        # What the charts grew beyond the 1-ring (normal curves walked by a drag), kept
        # for the next drag: up to GROWN_KEPT vertices a chart.  Only the first
        # ``count[i]`` entries of row i are ever read, so the rest is left unwritten
        # (filling it would write GROWN_KEPT rows a vertex every stroke).
        self._grown = grown_charts(A, GROWN_KEPT)
        self._grow_lock = threading.Lock()  # displace from several threads at once: one at a time
        for a in (self.active, self.falloffs, self.frame_sets, self.region_bases):
            a.setflags(write=False)
        self._falloff = self.falloffs[0] if H == 1 else self.falloffs.sum(axis=0)
        self._falloff.setflags(write=False)
        self._falloff_max = [float(f.max(initial=0.0)) for f in self.falloffs]

    def __getstate__(self):
        # A space travels (to a Dask worker, into a cache) without its lock; the charts
        # it grew travel with it.
        state = self.__dict__.copy()
        del state["_grow_lock"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._grow_lock = threading.Lock()
        if "_charts" in state:
            self._charts = self._chart_store()  # unpickled arrays are writable: read-only again

    def _chart_store(self) -> ChartStore:
        """The charts as the locate reads them, every array read-only (one specialization)."""
        for a in (self.chart_offsets, self.chart_vertex, self.chart_uv, self._ring_offsets, self._ring_slots,
                  self.basis):
            a.setflags(write=False)
        return ChartStore(self.chart_offsets, self.chart_vertex, self.chart_uv, self._ring_offsets,
                          self._ring_slots, self.basis)

    # ------------------------------------------------------------------ single-handle views
    @property
    def handle(self) -> int:
        """The (first) handle vertex."""
        return self.handles[0]

    @property
    def falloff(self) -> np.ndarray:
        """(A,): the falloff of each active vertex (the sum over the handles)."""
        return self._falloff

    @property
    def frames(self) -> np.ndarray:
        """(A, 2, 3): the (first) handle's region basis carried to each active vertex, ``{a1', a2'}``."""
        return self.frame_sets[0]

    @property
    def region_basis(self) -> np.ndarray:
        """(2, 3): the (first) handle's tangent basis ``{a1, a2}``."""
        return self.region_bases[0]

    @property
    def frames_settled(self) -> np.ndarray:
        """(A,) bool: where the (first) handle's basis came from the fallback settle, not a normal curve."""
        return self._settled[0]

    @property
    def normals(self) -> np.ndarray:
        """(V, 3): the vertex normals the space computed round its region (zero rows elsewhere)."""
        return self._N

    @property
    def n_active(self) -> int:
        return int(self.active.size)

    # ------------------------------------------------------------------ the bound on a slide
    @cached_property
    def edge_length(self) -> float:
        """The region's edge length: the mean radius of the active vertices' 1-ring charts."""
        ring = np.hypot(self.chart_uv[:, 0], self.chart_uv[:, 1])
        ring = ring[ring > 0]
        return float(ring.mean()) if ring.size else float(self.mesh.mean_edge_length)

    def reach(self, displacement) -> float:
        """The longest move ``displacement`` asks of an active vertex: the tangential part of
        each handle's displacement times its largest falloff, summed over the handles."""
        d = check_displacements(displacement, len(self.handles))
        longest = 0.0
        for k, dk in enumerate(d.tolist()):  # Python floats: a drag's few handles
            (a1, a2) = self.region_bases[k].tolist()
            s = dk[0] * a1[0] + dk[1] * a1[1] + dk[2] * a1[2]
            t = dk[0] * a2[0] + dk[1] * a2[1] + dk[2] * a2[2]
            longest += math.hypot(s, t) * self._falloff_max[k]
        return longest

    def check_reach(self, longest: float, what: str = "displacement") -> None:
        """Refuse a move of ``longest`` beyond ``MAX_SLIDE_EDGES`` edge lengths of the region.

        Raises
        ------
        SlideError
            Naming the move, the region's edge length and the limit.
        """
        edge = self.edge_length
        limit = MAX_SLIDE_EDGES * edge
        if math.isfinite(longest) and (longest <= limit or edge <= 0.0):
            return
        ratio = longest / edge if math.isfinite(longest) and edge > 0.0 else math.inf
        far = (f"{longest:.4g}" + (f" ({ratio:.4g} edge lengths of the region)" if math.isfinite(ratio) else "")
               if math.isfinite(longest) else "infinitely far")
        raise SlideError(f"the {what} moves a vertex {far}; a slide moves a vertex at most MAX_SLIDE_EDGES = "
                         f"{MAX_SLIDE_EDGES:g} edge lengths ({limit:.4g} here): make it shorter or the region larger")

    # ------------------------------------------------------------------ §3.3
    def displace(self, displacement, *, fold_free: bool = False, steps=None) -> SlideResult:
        """Slide the region by the handle displacement ``d`` (§3.3).

        Parameters
        ----------
        displacement : (3,) array_like, or (H, 3) with several handles
            Each handle's displacement; only its part in the handle's tangent plane counts.
        fold_free : bool
            False (default): the paper's slide, one jump through each vertex's chart.
            True: the flow of the same construction (:mod:`~meshslide.core.flow`), which
            turns no face over at any ``|d|``; this space is its first step, and each
            further step builds a space on where the last one left the vertices.  The
            result's ``active`` is every vertex a step moved (the region travels with
            the handle), ``held`` the vertices the guard held back.
        steps : int, optional
            With ``fold_free``: the least number of sub-steps (the count is automatic).

        Returns
        -------
        SlideResult

        Raises
        ------
        SlideError
            A displacement that is not a finite 3-vector (one per handle), or that moves a
            vertex farther than ``MAX_SLIDE_EDGES`` edge lengths of the region.
        """
        d = check_displacements(displacement, len(self.handles))
        self.check_reach(self.reach(d))
        if fold_free:
            k = None if steps is None else check_steps(steps)
            return flow(self.mesh, home_state(self.mesh), self._handle_specs, d, self._options, k, first=self)[0]
        if steps not in (None, 1):
            raise SlideError("DeformationSpace.displace is one part; steps is for fold_free=True (or use meshslide.slide)")
        return self._locate(*self._targets(d))

    def _targets(self, d):
        """Equations 5-7: (A, 2) targets in the charts and (A, 3) displacements ``d_p``."""
        return vertex_displacements(d, self.region_bases, self.falloffs, self._frames2d, self.frame_sets)

    def displace_radial(self, amount, *, fold_free: bool = False) -> SlideResult:
        """Gather (``amount`` > 0) or spread (``amount`` < 0) the vertices round the handle.

        Each active vertex slides toward the handle (or away from it) along the
        direction to the handle in its own chart, by ``amount × falloff`` of its
        distance to the handle over the surface — the paper's §1 use: more resolution
        near the handle, or less, with the shape kept.  Like a sculpting tool's pinch,
        the move is a fraction of the distance, so the handle stays put and nothing
        passes it: on a plane a ring at distance ``ρ`` goes to ``ρ (1 - amount f(ρ/r))``,
        which keeps its order for ``-1.45 < amount < 1`` with the cubic falloff.  A real
        mesh can still fold: each vertex's direction to the handle is its own chart's,
        and where neighbours' directions or distances differ at the scale of a thin face
        the face turns over (see ``docs/beyond.md``).  ``fold_free=True`` traces the same
        steps on the surface and guards them (:func:`meshslide.core.guard.radial`): no
        face turns over, and the vertices held back are in ``held``.

        Parameters
        ----------
        amount : float, or (H,) with several handles
            A fraction in ``(-inf, 1)``: 0.5 halves the distance of the vertices next to
            the handle.
        fold_free : bool
            Guard the steps so that no face turns over (default: the paper's map).
        """
        if fold_free:
            return radial(self.mesh, home_state(self.mesh), self, amount)[0]
        return self._locate(*self._radial_targets(amount))

    def _radial_targets(self, amount):
        """The gather's (A, 2) targets in the charts and (A, 3) displacements ``d_p``."""
        a = _check_amounts(amount, len(self.handles))
        if np.any(a >= 1.0):
            raise SlideError(f"a gather amount must be below 1 (1 would collapse the vertices onto the handle); got {amount!r}")
        if self._radial is None:
            self._radial = self._radial_directions()
        unit2d, dist, unit3d = self._radial
        step = self.falloffs * a[:, None] * dist
        self.check_reach(float(np.abs(step).sum(axis=0).max(initial=0.0)), "amount")
        targets = (step[:, :, None] * unit2d).sum(axis=0)
        dp = (step[:, :, None] * unit3d).sum(axis=0)
        return targets, dp

    def _radial_directions(self):
        """Unit direction to each handle in each active vertex's chart, (H, A, 2), the
        distance along it (H, A), and the same direction in 3D (H, A, 3)."""
        m = self.mesh
        t = m.topology
        # A normal curve a vertex and handle, one parallel loop a handle (the cost an item
        # threads_for weighs (docs/algorithm.md, measurements behind the kernels)).
        with threads_for(self.active.size * len(self.handles), 2e-6, len(self.handles)):
            out = [toward(m.vertices, self._N, t.arrays, self.active, self.basis, h, self._mode) for h in self.handles]
        return tuple(np.stack([o[k] for o in out]) for k in range(3))

    def _locate(self, targets, dp, rows=None) -> SlideResult:
        """The slide to ``targets`` (A, 2); with ``rows`` (local ids), of those vertices only:
        the others' targets are taken as none, which the locate answers at once with the
        vertex's own place (a vertex's place depends on its own target and chart alone)."""
        m = self.mesh
        tp = m.topology
        n = self.active.size
        if rows is not None:
            rows = np.asarray(rows, dtype=np.int64)
            some = np.zeros_like(targets)
            some[rows] = targets[rows]
            targets, n = some, rows.size
        # A drag: the locate and the evaluation in one parallel loop (the cost a vertex
        # threads_for weighs (docs/algorithm.md, measurements behind the kernels)).
        with self._grow_lock, threads_for(n, 3e-7, 1) as n_threads:
            face, coords, status, walked, moved = self._locate_kernel(m, tp, targets, n_threads)
        return SlideResult(moved, self.active, face, coords, self.falloff, dp, status, walked, m)

    def _locate_kernel(self, m, tp, targets, n_threads):
        return locate_targets(
            m.vertices, self._N, self._FN, tp.arrays, self._max_face, self.active, self._charts,
            np.ascontiguousarray(targets), LocateRules(self._mode, MAX_WALK_FACES, self.boundary == "slide"),
            self._grown, n_threads)
