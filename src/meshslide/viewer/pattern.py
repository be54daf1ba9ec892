"""A pattern fixed to the mesh, so a slide looks like texture animation (the paper's §1).

The page draws each face in one of a few colours chosen from where the face sat at
load: a checker in its texture coordinates when the mesh has them (``corner_data["uv"]``),
else a 3D checker of its rest-position centroid.  The colour belongs to the face, and a
face's corners are vertices, so when the vertices slide over the surface the checker
slides with them while the shape stays.
"""

from __future__ import annotations

import numpy as np

__all__ = ["face_classes", "PALETTE", "WIRE_COLOUR"]

#: The checker's two colours (RGB, 0-255): a light warm grey and a teal.
PALETTE = ((232, 222, 204), (74, 139, 160))
#: The wireframe's colour.
WIRE_COLOUR = (20, 22, 26)


def _face_means(face_offsets: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Mean of per-corner ``values`` (C, k) over each face's corners."""
    sizes = np.diff(face_offsets)
    sums = np.add.reduceat(values, face_offsets[:-1], axis=0) if values.shape[0] else np.zeros((0, values.shape[1]))
    return sums / np.maximum(sizes, 1)[:, None]


def face_classes(mesh, *, faces_per_cell: float = 3.0) -> np.ndarray:
    """The checker class (0 or 1) of every face, from UVs when present, else rest positions.

    Parameters
    ----------
    mesh : Mesh
    faces_per_cell : float
        The checker's cell side, in faces: cells are about this many faces across.

    Returns
    -------
    (F,) int8
    """
    fo, fv = mesh.face_offsets, mesh.face_vertices
    F = mesh.n_faces
    if F == 0:
        return np.zeros(0, np.int8)
    uv = mesh.corner_data.get("uv")
    if uv is not None and uv.ndim == 2 and uv.shape[1] >= 2 and np.all(np.isfinite(uv)):
        uv = np.asarray(uv[:, :2], dtype=np.float64)
        c = _face_means(fo, uv)
        # The cell side from the faces' mean UV area (shoelace over each polygon).
        nxt = np.arange(fv.size) + 1
        nxt[fo[1:] - 1] = fo[:-1]
        cross = uv[:, 0] * uv[nxt, 1] - uv[nxt, 0] * uv[:, 1]
        area = np.abs(np.add.reduceat(cross, fo[:-1])) / 2
        a = float(np.median(area[area > 0])) if np.any(area > 0) else 0.0
        if a > 0:
            cell = faces_per_cell * np.sqrt(a)
            k = np.floor(c / cell).astype(np.int64)
            return ((k[:, 0] + k[:, 1]) % 2).astype(np.int8)
    P = mesh.vertices
    c = _face_means(fo, P[fv])
    cell = faces_per_cell * (mesh.mean_edge_length or 1.0)
    k = np.floor((c - P.min(axis=0)) / cell).astype(np.int64)
    return (k.sum(axis=1) % 2).astype(np.int8)
