"""The PC2 point cache: what Blender's Mesh Cache modifier reads natively.

A ``.pc2`` file is a 32-byte little-endian header — ``b"POINTCACHE2\\0"``, version 1
(int32), the point count (int32), the start frame and the sample rate (float32), the
sample count (int32) — then every sample's points as float32 ``x, y, z``.  The format
is a dozen lines of numpy, so it is written here rather than through a library.
"""

import os
import tempfile

import numpy as np

MAGIC = b"POINTCACHE2\0"
HEADER = np.dtype([("magic", "S12"), ("version", "<i4"), ("points", "<i4"), ("start", "<f4"), ("rate", "<f4"),
                   ("samples", "<i4")])


class PointCacheError(ValueError):
    """A point cache that cannot be read or written; the message names the file."""


def write_pc2(path, frames, start: float, rate: float = 1.0) -> None:
    """Write ``frames`` ((S, V, 3), one sample a frame) to ``path``, whole or not at all."""
    F = np.ascontiguousarray(frames, dtype="<f4")
    if F.ndim != 3 or F.shape[2] != 3 or F.shape[0] < 1:
        raise PointCacheError(f"{path}: expected (samples, points, 3) positions; got shape {F.shape}")
    head = np.array([(MAGIC, 1, F.shape[1], start, rate, F.shape[0])], dtype=HEADER)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".part", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(head.tobytes())
            f.write(F.tobytes())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_pc2(path):
    """``(frames (S, V, 3) float32, start, rate)`` of a ``.pc2`` file."""
    try:
        raw = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        raise PointCacheError(f"{path}: cannot read ({exc.strerror})") from None
    if raw.size < HEADER.itemsize:
        raise PointCacheError(f"{path}: {raw.size} bytes, shorter than the 32-byte PC2 header")
    head = raw[:HEADER.itemsize].view(HEADER)[0]
    if head["magic"] != MAGIC.rstrip(b"\0") or head["version"] != 1:
        raise PointCacheError(f"{path}: not a PC2 file (magic {bytes(head['magic'])!r}, version {head['version']})")
    n, s = int(head["points"]), int(head["samples"])
    body = raw[HEADER.itemsize:]
    if body.size != n * s * 12:
        raise PointCacheError(f"{path}: {body.size} bytes of points; the header says {s} samples of {n} points "
                              f"({n * s * 12} bytes)")
    return body.view("<f4").reshape(s, n, 3), float(head["start"]), float(head["rate"])
