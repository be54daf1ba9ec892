"""The exceptions meshslide raises.

Every error that bad input can cause derives from :class:`MeshslideError`, which
derives from :class:`ValueError`, so ``except ValueError`` catches them all.  Each
message says what was expected, what was received, and where (the first offending
face, edge or vertex ids and how many there are in all).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MeshslideError", "MeshError", "SlideError", "FormatError", "first_ids"]


class MeshslideError(ValueError):
    """Base class of every error meshslide raises on bad input."""


class MeshError(MeshslideError):
    """The mesh is malformed: bad shapes, indices, coordinates or topology."""


class SlideError(MeshslideError):
    """The slide's arguments are wrong: handle, radius, falloff, weights, displacement."""


class FormatError(MeshslideError):
    """A file cannot be read or written: unknown format, malformed or truncated content."""


def first_ids(ids, limit: int = 5) -> str:
    """Format the first few ids of a problem and how many there are, e.g. ``'3, 7 (2 in all)'``."""
    ids = np.asarray(ids).ravel()
    shown = ", ".join(str(int(i)) for i in ids[:limit])
    more = "" if ids.size <= limit else ", ..."
    return f"{shown}{more} ({ids.size} in all)"
