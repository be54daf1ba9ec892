"""Universal Scene Description (``.usd``, ``.usda``, ``.usdc``) through usd-core (``pxr``).

``pxr`` is imported only when a USD file is read or written; without it a
:class:`FormatError` says ``pip install "meshslide[usd]"``.

What is read
------------
The first ``UsdGeom.Mesh`` prim in the stage (or the one at ``prim_path``), at the
default time (or ``time``): ``points`` (float64 positions, in the prim's own space),
``faceVertexCounts``, ``faceVertexIndices`` and the ``st`` primvar (indexed or not):
``faceVarying`` gives ``corner_data["uv"]`` (C, 2), ``vertex`` / ``varying`` give
``vertex_data["uv"]`` (V, 2).  ``meta["usd_prim_path"]`` records the prim, and
``meta["up_axis"]`` / ``meta["meters_per_unit"]`` the stage metadata where authored,
and ``meta["header"]`` the root layer's comment.

Orientation: meshslide's faces are counter-clockwise (right-handed).  A prim whose
``orientation`` is ``leftHanded`` has each face's winding reversed on reading (corner 0
stays first, the others are taken in reverse order, and face-varying uvs move with
their corners), so the normals point the same way as in any USD viewer.

What is written
---------------
A stage with one ``Mesh`` prim at ``meta["usd_prim_path"]`` (default ``/mesh``; its
ancestors become ``Xform`` prims, the top one the default prim): ``points``,
``faceVertexCounts``, ``faceVertexIndices``, ``extent``, ``subdivisionScheme = "none"``
(the faces are the surface, not a subdivision cage), right-handed orientation, and
``primvars:st`` when the mesh has uvs; ``meta["header"]`` (a licence notice read from
an OBJ, say) becomes the root layer's comment.

Notes
-----
USD's ``points`` and ``texCoord2f`` are 32-bit floats, so a round trip rounds
float64 positions and uvs to the nearest float32; values that already are float32
come back bit for bit.
"""

from __future__ import annotations

import os
import re
from types import SimpleNamespace

import numpy as np

from ..errors import FormatError
from ..mesh import Mesh
from ._common import as_path, build_mesh, header_lines
from .atomic import atomic_path
from .registry import Format

__all__ = ["read_usd", "write_usd", "pxr_modules"]


def pxr_modules() -> SimpleNamespace:
    """The ``pxr`` modules used here, imported on first use."""
    try:
        from pxr import Sdf, Tf, Usd, UsdGeom, Vt
    except ImportError:
        raise FormatError('reading and writing USD files needs usd-core: pip install "meshslide[usd]"') from None
    return SimpleNamespace(Sdf=Sdf, Tf=Tf, Usd=Usd, UsdGeom=UsdGeom, Vt=Vt)


def _usd_message(exc: Exception) -> str:
    """The first human part of a ``Tf.ErrorException`` message."""
    text = str(exc)
    found = re.findall(r" : '(.*?)'\s*$", text, flags=re.M)
    msg = found[0] if found else " ".join(text.split())
    return msg or type(exc).__name__


def _reversed_corners(offsets: np.ndarray) -> np.ndarray:
    """The corner permutation that reverses each face's winding, keeping corner 0 first."""
    sizes = np.diff(offsets)
    start = np.repeat(offsets[:-1], sizes)
    j = np.arange(offsets[-1]) - start
    n = np.repeat(sizes, sizes)
    return start + (n - j) % n


def read_usd(path, *, prim_path: str | None = None, time: float | None = None) -> Mesh:
    """Read a mesh prim from a USD file.

    Parameters
    ----------
    path : str or os.PathLike
        ``.usd``, ``.usda`` or ``.usdc``.
    prim_path : str, optional
        The ``Mesh`` prim to read, e.g. ``"/World/body"``; by default the first one in
        the stage's default traversal.
    time : float, optional
        The time code.  By default the default time; an attribute that has only time
        samples is then read at its earliest sample.

    Returns
    -------
    Mesh
        Left-handed prims come back with their faces rewound counter-clockwise (see
        the module docstring).

    Raises
    ------
    FormatError
        usd-core is missing, the file cannot be opened, there is no such mesh prim,
        or its attributes disagree in length.
    MeshError
        The faces do not make a valid mesh.
    """
    path = as_path(path)
    pxr = pxr_modules()
    stage = _open_stage(pxr, path)
    prim = _mesh_prim(pxr, stage, path, prim_path)
    Usd, UsdGeom = pxr.Usd, pxr.UsdGeom
    mesh = UsdGeom.Mesh(prim)
    where = f"{path}, prim {prim.GetPath()}"
    tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(float(time))

    def get(attr):
        if not attr:
            return None
        value = attr.Get(tc)
        if value is None and time is None and attr.GetNumTimeSamples() > 0:
            value = attr.Get(Usd.TimeCode.EarliestTime())
        return value

    points = get(mesh.GetPointsAttr())
    if points is None:
        raise FormatError(f"{where}: the mesh has no points")
    vertices = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    counts = get(mesh.GetFaceVertexCountsAttr())
    indices = get(mesh.GetFaceVertexIndicesAttr())
    counts = np.zeros(0, np.int64) if counts is None else np.asarray(counts, dtype=np.int64).ravel()
    indices = np.zeros(0, np.int64) if indices is None else np.asarray(indices, dtype=np.int64).ravel()
    if np.any(counts < 0) or counts.sum() != indices.size:
        raise FormatError(
            f"{where}: faceVertexCounts add up to {int(counts.sum())} corners but faceVertexIndices has {indices.size}"
        )
    offsets = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    perm = _reversed_corners(offsets) if left else None
    if perm is not None:
        indices = indices[perm]
    corner_data, vertex_data = _st_primvar(pxr, mesh, where, tc, time, perm, indices.size, vertices.shape[0])
    return build_mesh(str(where), vertices, counts, indices, corner_data=corner_data, vertex_data=vertex_data,
                      meta=_stage_meta(pxr, stage, prim))


def _open_stage(pxr, path: str):
    """The stage of the file at ``path``, read afresh from disk."""
    Usd, Sdf, Tf = pxr.Usd, pxr.Sdf, pxr.Tf
    if not os.path.exists(path):
        raise FormatError(f"cannot read {path!r}: no such file")
    if os.path.isdir(path):
        raise FormatError(f"cannot read {path!r}: it is a directory")
    try:
        layer = Sdf.Layer.Find(path)
        if layer is not None:  # the registry may hold a stale copy of a file we replaced
            layer.Reload(force=True)
        stage = Usd.Stage.Open(path)
    except Tf.ErrorException as exc:
        raise FormatError(f"{path}: cannot open as USD: {_usd_message(exc)}") from None
    if stage is None:
        raise FormatError(f"{path}: cannot open as USD")
    return stage


def _mesh_prim(pxr, stage, path: str, prim_path: str | None):
    """The ``Mesh`` prim at ``prim_path``, or the stage's first one."""
    UsdGeom, Sdf, Tf = pxr.UsdGeom, pxr.Sdf, pxr.Tf
    if prim_path is None:
        prim = next((p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)), None)
        if prim is None:
            raise FormatError(f"{path}: the stage has no Mesh prim")
        return prim
    try:
        sdf_path = Sdf.Path(str(prim_path))
    except Tf.ErrorException:
        sdf_path = Sdf.Path()
    if sdf_path.isEmpty or not sdf_path.IsAbsolutePath() or not sdf_path.IsPrimPath():
        raise FormatError(f"{path}: prim_path must be an absolute prim path like '/World/mesh'; got {prim_path!r}")
    prim = stage.GetPrimAtPath(sdf_path)
    if not prim or not prim.IsValid():
        raise FormatError(f"{path}: no prim at {prim_path!r}")
    if not prim.IsA(UsdGeom.Mesh):
        raise FormatError(f"{path}: the prim at {prim_path!r} is a {prim.GetTypeName() or 'typeless prim'}, not a Mesh")
    return prim


def _st_primvar(pxr, mesh, where: str, tc, time, perm, n_corners: int, n_points: int) -> tuple[dict, dict]:
    """(corner_data, vertex_data): the ``st`` primvar as ``"uv"`` by its interpolation, its
    face-varying values moved with their corners by ``perm`` (a rewound left-handed prim)."""
    Usd, UsdGeom = pxr.Usd, pxr.UsdGeom
    corner_data, vertex_data = {}, {}
    primvar = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    if not (primvar and primvar.HasValue()):
        return corner_data, vertex_data
    value = primvar.ComputeFlattened(tc)
    if value is None and time is None and primvar.GetAttr().GetNumTimeSamples() > 0:
        value = primvar.ComputeFlattened(Usd.TimeCode.EarliestTime())
    if value is None:
        return corner_data, vertex_data
    uv = np.asarray(value, dtype=np.float64)
    uv = uv.reshape(uv.shape[0], -1)[:, :2] if uv.size else np.zeros((0, 2))
    interp = primvar.GetInterpolation()
    if interp == UsdGeom.Tokens.faceVarying:
        if uv.shape[0] != n_corners:
            raise FormatError(f"{where}: the faceVarying 'st' primvar has {uv.shape[0]} values for {n_corners} face corners")
        corner_data["uv"] = uv[perm] if perm is not None else uv
    elif interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        if uv.shape[0] != n_points:
            raise FormatError(f"{where}: the {interp} 'st' primvar has {uv.shape[0]} values for {n_points} points")
        vertex_data["uv"] = uv
    return corner_data, vertex_data


def _stage_meta(pxr, stage, prim) -> dict:
    """``meta``: the prim's path, the stage's up axis and units where authored, the root layer's comment."""
    UsdGeom = pxr.UsdGeom
    meta = {"usd_prim_path": str(prim.GetPath())}
    if stage.HasAuthoredMetadata("upAxis"):
        meta["up_axis"] = str(UsdGeom.GetStageUpAxis(stage))
    if stage.HasAuthoredMetadata("metersPerUnit"):
        meta["meters_per_unit"] = float(UsdGeom.GetStageMetersPerUnit(stage))
    comment = stage.GetRootLayer().comment
    if comment:
        meta["header"] = comment
    return meta


def write_usd(path, mesh: Mesh, *, ascii: bool | None = None) -> None:
    """Write ``mesh`` as a USD stage with one ``Mesh`` prim, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        ``.usda`` is written as text, ``.usdc`` as binary crate, ``.usd`` as crate
        unless ``ascii=True``.
    mesh : Mesh
    ascii : bool, optional
        Text for a ``.usd`` file.  ``.usdc`` cannot be text, nor ``.usda`` binary.

    Raises
    ------
    FormatError
        usd-core is missing, ``meta["usd_prim_path"]`` is not a prim path, the option
        contradicts the suffix, or the file cannot be written (no file is left behind
        and an existing one is untouched).
    """
    path = as_path(path)
    pxr = pxr_modules()
    Usd, UsdGeom, Sdf, Vt, Tf = pxr.Usd, pxr.UsdGeom, pxr.Sdf, pxr.Vt, pxr.Tf
    suffix = os.path.splitext(path)[1].lower()
    args = {}
    if suffix == ".usdc" and ascii:
        raise FormatError(f"{path}: a .usdc file is binary; write .usda (or .usd with ascii=True) for text")
    if suffix == ".usda" and ascii is False:
        raise FormatError(f"{path}: a .usda file is text; write .usdc (or .usd) for binary")
    if suffix == ".usd":
        args["format"] = "usda" if ascii else "usdc"

    prim_path = str(mesh.meta.get("usd_prim_path", "/mesh"))
    try:
        sdf_path = Sdf.Path(prim_path)
    except Tf.ErrorException:
        sdf_path = Sdf.Path()
    if sdf_path.isEmpty or not sdf_path.IsAbsolutePath() or not sdf_path.IsPrimPath() or sdf_path == Sdf.Path.absoluteRootPath:
        raise FormatError(f"meta['usd_prim_path'] must be an absolute prim path like '/mesh'; got {prim_path!r}")

    stage = Usd.Stage.CreateInMemory()
    lines = header_lines(mesh.meta.get("header"))
    if lines:
        stage.GetRootLayer().comment = "\n".join(lines)
    if "up_axis" in mesh.meta:
        axis = str(mesh.meta["up_axis"]).upper()
        if axis not in ("Y", "Z"):
            raise FormatError(f"meta['up_axis'] must be 'Y' or 'Z'; got {mesh.meta['up_axis']!r}")
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if axis == "Y" else UsdGeom.Tokens.z)
    if "meters_per_unit" in mesh.meta:
        UsdGeom.SetStageMetersPerUnit(stage, float(mesh.meta["meters_per_unit"]))
    for prefix in sdf_path.GetPrefixes()[:-1]:
        UsdGeom.Xform.Define(stage, prefix)
    usd_mesh = UsdGeom.Mesh.Define(stage, sdf_path)
    stage.SetDefaultPrim(stage.GetPrimAtPath(sdf_path.GetPrefixes()[0]))

    P = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
    usd_mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(P))
    usd_mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.face_sizes, dtype=np.int32)))
    usd_mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.face_vertices, dtype=np.int32)))
    usd_mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    usd_mesh.GetOrientationAttr().Set(UsdGeom.Tokens.rightHanded)
    if P.shape[0]:
        extent = np.stack([P.min(axis=0), P.max(axis=0)])
    else:
        extent = np.zeros((2, 3), np.float32)
    usd_mesh.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(extent, dtype=np.float32)))
    uv, interp = None, None
    if "uv" in mesh.corner_data and np.ndim(mesh.corner_data["uv"]) == 2:
        uv, interp = mesh.corner_data["uv"], UsdGeom.Tokens.faceVarying
    elif "uv" in mesh.vertex_data and np.ndim(mesh.vertex_data["uv"]) == 2:
        uv, interp = mesh.vertex_data["uv"], UsdGeom.Tokens.vertex
    if uv is not None:
        primvar = UsdGeom.PrimvarsAPI(usd_mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, interp)
        primvar.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(np.asarray(uv)[:, :2], dtype=np.float32)))

    with atomic_path(path) as tmp:
        try:
            ok = stage.GetRootLayer().Export(tmp, args=args)
        except Tf.ErrorException as exc:
            raise FormatError(f"cannot write {path!r} as USD: {_usd_message(exc)}") from None
        if not ok:
            raise FormatError(f"cannot write {path!r} as USD")


FORMAT = Format("usd", (".usd", ".usda", ".usdc"), read_usd, write_usd, read_options=("prim_path", "time"),
                write_options=("ascii",), binary=True, title="USD")
