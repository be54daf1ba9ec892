"""The base animation: a USD stage with a time-sampled ``Mesh`` and the rig's locators.

:class:`Animation` reads, at any time code: the mesh's ``points`` (in the prim's own
space), the world-space origin of an ``Xformable`` prim brought into the mesh's space
(through the inverse of the mesh prim's own local-to-world transform at that time),
a per-vertex primvar (a weight map), and the times there are to bake.  ``pxr`` is
imported when an :class:`Animation` is made; without it a :class:`FormatError` says
``pip install "meshslide[usd]"``.
"""

from __future__ import annotations

import hashlib
import os

import numpy as np

from ..errors import FormatError
from ..io.usd import pxr_modules, read_usd
from .rig import RigError

__all__ = ["Animation", "file_digest"]


def file_digest(path, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            block = f.read(chunk)
            if not block:
                break
            h.update(block)
    return h.hexdigest()


class Animation:
    """A USD stage holding a ``Mesh`` prim whose points may be time-sampled.

    Parameters
    ----------
    path : str or os.PathLike
        The stage (``.usd``, ``.usda``, ``.usdc``).
    mesh : str, optional
        The ``Mesh`` prim path; by default the stage's first ``Mesh``.

    Attributes
    ----------
    mesh : Mesh
        The topology (and the points at the default time, or the earliest sample).
    prim_path : str
    """

    def __init__(self, path, mesh: str | None = None):
        pxr = pxr_modules()
        self._Usd, self._UsdGeom = pxr.Usd, pxr.UsdGeom
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            raise FormatError(f"{self.path}: no such USD file")
        try:
            self.mesh = read_usd(self.path, prim_path=mesh)
        except FormatError as exc:
            if mesh is not None and "prim" in str(exc):
                raise RigError("mesh", str(exc)) from None
            raise
        self.prim_path = self.mesh.meta["usd_prim_path"]
        self.stage = pxr.Usd.Stage.Open(self.path)
        self._prim = self.stage.GetPrimAtPath(self.prim_path)
        self._usd_mesh = pxr.UsdGeom.Mesh(self._prim)
        self._points = self._usd_mesh.GetPointsAttr()
        self._xformable = pxr.UsdGeom.Xformable(self._prim)
        self.n_vertices = self.mesh.n_vertices

    # ------------------------------------------------------------------ time
    def _tc(self, time):
        return self._Usd.TimeCode.Default() if time is None else self._Usd.TimeCode(float(time))

    def times(self) -> list[float]:
        """The time codes to bake by default: the points' time samples, else the
        stage's start to end time codes (whole frames), else none."""
        samples = [float(t) for t in self._points.GetTimeSamples()]
        if samples:
            return samples
        s = self.stage
        if s.HasAuthoredTimeCodeRange():
            a, b = s.GetStartTimeCode(), s.GetEndTimeCode()
            return [float(t) for t in np.arange(np.ceil(a), np.floor(b) + 1)]
        return []

    # ------------------------------------------------------------------ data
    def points32(self, time) -> np.ndarray:
        """(V, 3) float32: the mesh's points at ``time`` as stored (``None``: the default value)."""
        value = self._points.Get(self._tc(time))
        if value is None and time is None and self._points.GetNumTimeSamples():
            value = self._points.Get(self._Usd.TimeCode.EarliestTime())
        if value is None:
            raise FormatError(f"{self.path}, prim {self.prim_path}: no points at time {time if time is not None else 'default'}")
        P = np.array(value, dtype=np.float32).reshape(-1, 3)
        if P.shape[0] != self.n_vertices:
            raise FormatError(f"{self.path}, prim {self.prim_path}: {P.shape[0]} points at time {time} for a mesh of "
                              f"{self.n_vertices} vertices; the topology must not change over the animation")
        return P

    def points(self, time) -> np.ndarray:
        """(V, 3) float64: the mesh's points at ``time``."""
        return self.points32(time).astype(np.float64)

    def has_default_points(self) -> bool:
        """Whether ``points`` has an authored default value (a rest pose beside the samples)."""
        return self._points.Get(self._Usd.TimeCode.Default()) is not None

    def to_mesh_space(self, time) -> np.ndarray:
        """(4, 4): world to the mesh prim's own space at ``time`` (row vectors, USD's convention)."""
        m = self._xformable.ComputeLocalToWorldTransform(self._tc(time))
        return np.linalg.inv(np.array(m, dtype=np.float64))

    def locator(self, prim_path: str, time, field: str = "locator") -> np.ndarray:
        """(3,): the world-space origin of ``prim_path`` at ``time``, in the mesh's space."""
        prim = self.stage.GetPrimAtPath(prim_path)
        if not prim or not prim.IsValid():
            raise RigError(field, f"no prim at {prim_path!r} in {self.path}")
        xf = self._UsdGeom.Xformable(prim)
        if not xf:
            raise RigError(field, f"the prim at {prim_path!r} is a {prim.GetTypeName() or 'typeless prim'}, not an Xformable "
                                  "(make the locator an Xform)")
        world = np.array(xf.ComputeLocalToWorldTransform(self._tc(time)), dtype=np.float64)[3, :3]
        inv = self.to_mesh_space(time)
        return np.append(world, 1.0) @ inv[:, :3]

    def primvar(self, name: str, field: str = "weights.primvar") -> np.ndarray:
        """(V,) float64: a per-vertex float primvar of the mesh (at the default time or its earliest sample)."""
        pv = self._UsdGeom.PrimvarsAPI(self._usd_mesh).GetPrimvar(name)
        if not pv or not pv.HasValue():
            have = sorted(p.GetPrimvarName() for p in self._UsdGeom.PrimvarsAPI(self._usd_mesh).GetPrimvarsWithValues())
            raise RigError(field, f"the mesh {self.prim_path} has no primvar {name!r}"
                                  f" (it has: {', '.join(have) or 'none'})")
        value = pv.ComputeFlattened(self._Usd.TimeCode.Default())
        if value is None:
            value = pv.ComputeFlattened(self._Usd.TimeCode.EarliestTime())
        try:
            w = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise RigError(field, f"primvar {name!r} is not numeric ({pv.GetTypeName()})") from None
        interp = pv.GetInterpolation()
        if interp not in (self._UsdGeom.Tokens.vertex, self._UsdGeom.Tokens.varying) or w.ndim != 1 or w.size != self.n_vertices:
            raise RigError(field, f"primvar {name!r} must be one float per vertex (vertex interpolation, {self.n_vertices} "
                                  f"values); it is {interp} with {w.size} values of type {pv.GetTypeName()}")
        return w

    def layer_files(self) -> list[str]:
        """The files the stage is composed of (its root layer, sublayers, references), sorted."""
        out = set()
        for layer in self.stage.GetUsedLayers():
            if not layer.anonymous and layer.realPath:
                out.add(os.path.realpath(layer.realPath))
        return sorted(out)
