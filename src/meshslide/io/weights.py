"""Reading a painted weight map from a file: ``.npy``, or text with one number a vertex.

The command line's ``--weights`` and a rig's ``weights.file`` both read through
:func:`read_weights`, so a file that one accepts the other accepts too.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import FormatError

__all__ = ["read_weights"]


def read_weights(path, n_vertices: int) -> np.ndarray:
    """(V,) float64 weights from a ``.npy`` array or a text file of one number per vertex
    (``.csv``: separated by commas, any other suffix: by white space).

    The values are not checked here (see :func:`meshslide.core.checks.check_weights`).

    Raises
    ------
    FormatError
        No such file, unreadable content, values that are not numbers, or a count that is
        not the mesh's vertex count (each message starts with the path).
    """
    p = Path(path)
    if not p.exists():
        raise FormatError(f"{path}: no such weights file")
    suffix = p.suffix.lower()
    try:
        with warnings.catch_warnings():  # an empty file is an error below, not a warning too
            warnings.simplefilter("ignore")
            if suffix == ".npy":
                w = np.load(p, allow_pickle=False)
            else:
                w = np.loadtxt(p, dtype=np.float64, ndmin=1, delimiter="," if suffix == ".csv" else None)
    except (ValueError, OSError, EOFError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: cannot read weights ({exc}); expected a .npy array or a text file of one number "
                          "per vertex") from None
    try:
        w = np.asarray(w, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise FormatError(f"{path}: the weights are not numbers (dtype {w.dtype})") from None
    if w.size != n_vertices:
        raise FormatError(f"{path}: {w.size} weights for a mesh of {n_vertices} vertices")
    return w
