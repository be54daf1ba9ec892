"""meshslide: slide the vertices of a polygon mesh over its own surface.

An implementation of D. Pinskiy, "Sliding Deformation: Shape Preserving Per-Vertex
Displacement" (Eurographics 2010).  The public names are those of ``docs/contract.md``;
importing this package pulls in no optional extra.
"""

from .errors import FormatError, MeshError, MeshslideError, SlideError
from .io import load, save
from .mesh import Mesh
from .warmup import WarmUp, warm_up
from .core import FALLOFFS, STATUS_BOUNDARY, STATUS_OK, STATUS_STALLED, DeformationSpace, Handle, SlideResult, Strokes, slide

__all__ = ["Mesh", "load", "save", "DeformationSpace", "Handle", "SlideResult", "Strokes", "slide", "FALLOFFS", "STATUS_OK", "STATUS_BOUNDARY", "STATUS_STALLED", "MeshslideError", "MeshError", "SlideError", "FormatError", "warm_up", "WarmUp"]
__version__ = "0.1.0"
