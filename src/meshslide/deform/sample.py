"""The sample shot: a short animation of the bundled ICT face with a brow-sliding rig.

:func:`make_sample` writes a USD stage, generated from the bundled mesh (so nothing
big is committed), that exercises everything a rig can point at:

* ``/World/face`` — a ``Mesh`` with time-sampled ``points``: a slow head nod (a
  rotation of every point about a pivot in the neck) plus a cheek bulge that swells
  and settles (so frames differ in shape, not only by a rigid motion); the neutral
  face is the points' default value (the rest pose); the ``st`` uvs; and two weight
  maps, ``primvars:slideWeightsL`` and ``primvars:slideWeightsR``, smooth brow-shaped
  envelopes in ``[0, 1]``.
* ``/World/head`` — an ``Xform`` that nods with the face; under it the left brow's
  locators ``brow_l_start`` (fixed on the skin) and ``brow_l_end`` (rising), so the
  displacement follows the head.

The rig that drives it ships as ``examples/brow_slide.toml``: the left brow through
the USD locators, the right brow through keyframes in the rig itself.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..io.usd import pxr_modules

__all__ = ["make_sample", "SAMPLE_HANDLES", "SAMPLE_RIG"]

#: The handle vertices of the sample rig: above the left brow and its mirror image.
SAMPLE_HANDLES = {"brow_left": 4234, "brow_right": 2038}

#: The sample rig (the text of ``examples/brow_slide.toml``, with the stage named by :func:`make_sample`).
SAMPLE_RIG = """\
# The sample rig: slide the brow skin of the ICT face up the forehead (docs/deformer.md).
# Make the stage with `python examples/make_sample.py`, then
#   meshslide bake examples/brow_slide.toml --out examples/sample/face_slid.usdc
version = 1
# The default --in (relative to this file), the Mesh prim, and the mode: "per-frame" is the
# paper's deformer; "rest" slides on the rest pose and follows each frame through the map.
stage = "{stage}"
mesh = "/World/face"
mode = "per-frame"

[[slider]]                     # the left brow: USD locators that nod with the head
name = "brow_left"
handle = 4234
weights = {{ primvar = "slideWeightsL" }}
start = "/World/head/brow_l_start"
end = "/World/head/brow_l_end"

[[slider]]                     # the right brow: keyframes [time, x, y, z] in the mesh's space
name = "brow_right"
handle = 2038
weights = {{ primvar = "slideWeightsR" }}
start = [0.0, 0.0, 0.0]
end = {{ keys = [[1, 0.0, 0.0, 0.0], [{mid}, 0.0, 0.6, -0.1], [{last}, 0.0, 0.9, -0.15]] }}
"""

_LIFT = 1.0  # how far the left end locator rises (cm)
_NOD_DEG = 7.0


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _brow_weights(P, centre, axes):
    """A smooth brow-shaped envelope: the cubic falloff of an ellipsoidal distance, in [0, 1]."""
    x = np.linalg.norm((P - centre) / axes, axis=1)
    x = np.clip(x, 0.0, 1.0)
    return 1.0 - 3.0 * x**2 + 2.0 * x**3


def sample_motion(P, N, n_frames):
    """The sample's base animation, frames 1..n_frames: (n_frames, V, 3) float32, with the
    head transform of each frame (pivot (3,), angles (n_frames,) in degrees about x)."""
    lo, hi = P.min(axis=0), P.max(axis=0)
    pivot = np.array([0.0, lo[1] + 0.1 * (hi[1] - lo[1]), lo[2]])
    u = np.arange(n_frames) / max(n_frames - 1, 1)
    angles = _NOD_DEG * np.sin(2.0 * math.pi * u) * np.sin(math.pi * u)
    cheek = np.array([0.55 * hi[0], lo[1] + 0.42 * (hi[1] - lo[1]), hi[2]])
    front = np.flatnonzero(N[:, 2] > 0.3)
    c = P[front[np.argmin(np.linalg.norm(P[front] - cheek, axis=1))]]
    bump = np.exp(-(np.linalg.norm(P - c, axis=1) / 2.5) ** 2)
    swell = 0.45 * np.sin(math.pi * u) ** 2
    frames = np.empty((n_frames, P.shape[0], 3), np.float32)
    for i in range(n_frames):
        Q = P + (swell[i] * bump)[:, None] * N
        a = math.radians(angles[i])
        R = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        frames[i] = ((Q - pivot) @ R.T + pivot).astype(np.float32)
    return frames, pivot, angles


def make_sample(folder, n_frames: int = 48, *, name: str = "face_anim.usdc", rig_name: str | None = "brow_slide.toml"):
    """Write the sample shot (and its rig) into ``folder``.

    Parameters
    ----------
    folder : str or os.PathLike
        Created if needed.
    n_frames : int
        Frames 1..n_frames, at 24 per second (48: two seconds).
    name : str
        The stage's file name (``.usdc`` binary, ``.usda`` text).
    rig_name : str or None
        Also write the sample rig there, naming the stage; ``None``: do not.

    Returns
    -------
    (stage_path, rig_path or None) : pathlib.Path
    """
    from ..data import ict_face

    if n_frames < 2:
        raise ValueError(f"n_frames must be at least 2; got {n_frames}")
    pxr = pxr_modules()
    from pxr import Gf

    Usd, UsdGeom, Sdf, Vt = pxr.Usd, pxr.UsdGeom, pxr.Sdf, pxr.Vt
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    mesh = ict_face()
    P = mesh.vertices
    N = mesh.vertex_normals
    frames, pivot, angles = sample_motion(P, N, n_frames)

    stage = Usd.Stage.CreateInMemory()
    layer = stage.GetRootLayer()
    layer.comment = ("meshslide sample shot: the face of the ICT Face Model (MIT licence, USC Institute for Creative "
                     "Technologies), nodding, with a brow-sliding rig (examples/brow_slide.toml)")
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(n_frames)
    stage.SetTimeCodesPerSecond(24)
    stage.SetFramesPerSecond(24)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())

    face = UsdGeom.Mesh.Define(stage, "/World/face")
    face.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.face_sizes, np.int32)))
    face.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.face_vertices, np.int32)))
    face.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    face.GetOrientationAttr().Set(UsdGeom.Tokens.rightHanded)
    points = face.GetPointsAttr()
    rest32 = np.ascontiguousarray(P, np.float32)
    points.Set(Vt.Vec3fArray.FromNumpy(rest32))
    extent = face.GetExtentAttr()
    extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([rest32.min(0), rest32.max(0)])))
    for i in range(n_frames):
        t = Usd.TimeCode(i + 1)
        points.Set(Vt.Vec3fArray.FromNumpy(frames[i]), t)
        extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([frames[i].min(0), frames[i].max(0)])), t)
    pv = UsdGeom.PrimvarsAPI(face)
    if "uv" in mesh.corner_data:
        st = pv.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(mesh.corner_data["uv"][:, :2], np.float32)))
    for side, h in (("L", SAMPLE_HANDLES["brow_left"]), ("R", SAMPLE_HANDLES["brow_right"])):
        w = _brow_weights(P, P[h] + np.array([0.0, -0.6, 0.0]), np.array([4.2, 2.6, 3.0]))
        w = np.where(w < 1e-4, 0.0, w)
        pw = pv.CreatePrimvar(f"slideWeights{side}", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
        pw.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(w, np.float32)))

    head = UsdGeom.Xform.Define(stage, "/World/head")
    api = UsdGeom.XformCommonAPI(head)
    api.SetPivot(Gf.Vec3f(*map(float, pivot)))
    for i in range(n_frames):
        api.SetRotate(Gf.Vec3f(float(angles[i]), 0.0, 0.0), UsdGeom.XformCommonAPI.RotationOrderXYZ, Usd.TimeCode(i + 1))
    h = SAMPLE_HANDLES["brow_left"]
    n = N[h]
    up = np.array([0.0, 1.0, 0.0]) - n[1] * n
    up /= np.linalg.norm(up)
    start = UsdGeom.Xform.Define(stage, "/World/head/brow_l_start")
    UsdGeom.XformCommonAPI(start).SetTranslate(Gf.Vec3d(*map(float, P[h])))
    end = UsdGeom.Xform.Define(stage, "/World/head/brow_l_end")
    lift = _LIFT * _smoothstep(1.6 * np.arange(n_frames) / (n_frames - 1))
    for i in range(n_frames):
        UsdGeom.XformCommonAPI(end).SetTranslate(Gf.Vec3d(*map(float, P[h] + lift[i] * up)), Usd.TimeCode(i + 1))

    stage_path = folder / name
    with atomic_path(stage_path) as tmp:
        if not layer.Export(tmp):
            raise OSError(f"cannot write {stage_path}")
    rig_path = None
    if rig_name is not None:
        rig_path = folder / rig_name
        text = SAMPLE_RIG.format(stage=name, mid=(n_frames + 1) // 2, last=n_frames)
        with atomic_path(rig_path) as tmp:
            Path(tmp).write_text(text)
    return stage_path, rig_path
