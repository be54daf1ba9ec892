"""The polygon mesh: flat CSR faces, connectivity, normals, validation, evaluation."""

from .connectivity import Topology, TopologyArrays, build_topology
from .mesh import Mesh

__all__ = ["Mesh", "Topology", "TopologyArrays", "build_topology"]
