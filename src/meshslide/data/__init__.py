"""Meshes that ship with meshslide (see ``README.md`` in this folder for sources and licences)."""

from __future__ import annotations

from importlib.resources import as_file, files

__all__ = ["ict_face", "path"]


def path(name: str = "ict_face.obj"):
    """A context manager giving the bundled file ``name`` as a filesystem path."""
    return as_file(files(__name__) / name)


def ict_face():
    """The face of the ICT Face Model: 9,409 vertices, 9,230 quads, with UVs (MIT licence)."""
    from ..io import load

    with path("ict_face.obj") as p:
        return load(p)
