"""The paper, one concept per module: region and falloff, charts (§3.1), transport
(§3.2), displace (§3.3), and the deformation space that ties them together."""

from .falloff import FALLOFFS, evaluate_falloff
from .space import STATUS_BOUNDARY, STATUS_OK, STATUS_STALLED, DeformationSpace, Handle, SlideResult
from .strokes import Strokes, slide

__all__ = ["DeformationSpace", "Handle", "SlideResult", "slide", "Strokes", "FALLOFFS", "evaluate_falloff",
           "STATUS_OK", "STATUS_BOUNDARY", "STATUS_STALLED"]
