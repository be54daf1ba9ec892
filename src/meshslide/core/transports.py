"""The transports (§3.2) by name: how the region basis reaches each active vertex.

A transport is a function ``transport(mesh, N, handle, a1, a2, active, stretch)`` that
returns the region bases ``{a1', a2'}`` at the active vertices, (A, 2, 3) float64, and
which of them were settled from their neighbours rather than carried, (A,) bool.  ``N``
holds the vertex normals round the region (zero rows elsewhere), ``a1, a2`` (3,) the
handle's tangent basis, ``active`` the sorted active vertex ids, ``stretch`` how many
times the chord a curve from the handle may be long.  Most transports find the first
frame vector ``a1'`` where they can and hand the rest to
:func:`~meshslide.core.transport.complete_frames`.  Adding one is a module with that
function and a line in :data:`TRANSPORTS` (``docs/algorithm.md``, "Adding a transport");
:class:`~meshslide.core.space.DeformationSpace`, the command line and the rig files take
their choices from it.
"""

from __future__ import annotations

from .fan import TRANSPORT_STRETCH
from .geodesic_fan import geodesic_transport
from .transport import fan_transport, normal_curve_transport, paper_transport, upwind_transport

__all__ = ["TRANSPORTS", "DEFAULT_TRANSPORT", "carry_region_basis"]

TRANSPORTS = {
    "geodesic": geodesic_transport,
    "fan": fan_transport,
    "normal-curve": normal_curve_transport,
    "upwind": upwind_transport,
    "paper": paper_transport,
}
DEFAULT_TRANSPORT = "geodesic"


def carry_region_basis(mesh, N, handle, a1, a2, active, transport=DEFAULT_TRANSPORT, *, stretch=None):
    """The region basis ``{a1', a2'}`` at every active vertex ``active`` (sorted, as every
    region is) by the transport named ``transport``, as (A, 2, 3) float64, and which
    vertices were settled (A,) bool."""
    return TRANSPORTS[transport](mesh, N, handle, a1, a2, active, TRANSPORT_STRETCH if stretch is None else stretch)
