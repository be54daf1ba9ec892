"""Headless pictures of a mesh: shaded surface, wireframe, moved-distance colours.

A small software renderer for before/after pictures (the command line's
``meshslide render`` and ``meshslide demo``, the README figures).  It needs no
display and no OpenGL: two numba kernels do the work on arrays.

1. :func:`_rasterize` fills a z-buffer with the nearest fan triangle of every
   (supersampled) pixel and its screen-space barycentric coordinates.  Polygons
   are fan-triangulated for this only; the triangles are watertight (shared edges
   are tested with bit-identical edge functions).
2. :func:`_shade` shades every visible pixel once (deferred shading): Lambert +
   ambient + a faint highlight from the interpolated vertex normals under one
   directional light that comes from just above and left of the camera;
   back faces are lit two-sided and drawn darker.  Colours come from a per-vertex
   scalar looked up per pixel in a viridis table, unmoved vertices stay grey.
   The wireframe is drawn here too: a pixel is darkened by its screen distance to
   the nearest *polygon* edge of its triangle (fan diagonals are flagged and
   skipped).  Lines are thus part of the visible surface: they show on the front
   surface only, never fight with the depth buffer and need no depth offset, and
   the distance ramp anti-aliases them.  The supersampled pixels are averaged
   into the output as they are shaded.

Text (titles, the colour bar's numbers) and PNG files need Pillow, imported
lazily; without it the functions raise :class:`~meshslide.errors.MeshslideError`.

Perspective views drop the triangles that reach behind the camera's near plane;
that only happens with a ``focus`` smaller than the mesh.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._jit import kernel
from .errors import MeshError, MeshslideError
from .triangulate import fan_edge_flags, fan_triangles

__all__ = ["render_image", "render_png", "render_before_after"]

# ---------------------------------------------------------------------------
# look
# ---------------------------------------------------------------------------

_BACKGROUND = np.array([1.0, 1.0, 1.0])
_NEUTRAL = np.array([0.76, 0.76, 0.745])  # unmoved vertices, the "before" panel
_TEXT = (35, 35, 35)
_FOV_DEG = 30.0  # full vertical-ish field of view of the perspective camera
_DEFAULT_VIEW = (0.0, 10.0)  # azimuth, elevation in degrees: from +z, a little above
_AMBIENT = 0.30
_DIFFUSE = 0.70
_SPECULAR = 0.10
_SHININESS = 40.0
_BACK_DIM = 0.62  # back faces are this much darker
_WIRE_WIDTH = 1.0  # output pixels
_WIRE_DARKEN = 0.72  # a full-coverage wire pixel keeps 1 - 0.72 of the surface colour
_WIRE_LIGHTEN = 0.45  # on dark surfaces lines are lightened instead, by this much
_WIRE_FLIP = (0.14, 0.30)  # surface luminance from light lines (below) to dark lines (above)
_WIRE_FADE = 6.0  # edges shorter than this many output pixels get fainter lines
_MARGIN = 0.05  # fraction of the view kept free on each side
_MAX_SUPERSAMPLED = 80_000_000  # supersampled pixels at most (~20 bytes each); big pictures supersample less

# viridis (van der Walt & Smith, CC0) at 10 evenly spaced stops; linear
# interpolation between them is within a few 1/255 of the full table.
_VIRIDIS_STOPS = (
    "440154", "482878", "3e4a89", "31688e", "26828e",
    "1f9e89", "35b779", "6dcd59", "b4de2c", "fde725",
)


def _viridis(n: int = 256) -> np.ndarray:
    """(n, 3) float64 viridis lookup table, low to high, channels in [0, 1]."""
    stops = np.array([[int(h[i : i + 2], 16) for i in (0, 2, 4)] for h in _VIRIDIS_STOPS], float) / 255.0
    x = np.linspace(0.0, 1.0, len(stops))
    t = np.linspace(0.0, 1.0, n)
    return np.ascontiguousarray(np.stack([np.interp(t, x, stops[:, k]) for k in range(3)], axis=1))


_LUT = _viridis()


# ---------------------------------------------------------------------------
# kernels
# ---------------------------------------------------------------------------


class Raster(NamedTuple):
    """The supersampled buffers :func:`_rasterize` fills and :func:`_shade` reads, (H, W) each."""

    zbuf: np.ndarray  # float64 depth key, -inf where empty
    tri_id: np.ndarray  # int32 triangle, -1 where none
    bary0: np.ndarray  # float32 screen barycentric coordinate of the triangle's first corner
    bary1: np.ndarray  # float32 ... and of its second


class ScreenPoints(NamedTuple):
    """The vertices on screen: pixel coordinates and 1/depth (ones for orthographic)."""

    sx: np.ndarray
    sy: np.ndarray
    persp_w: np.ndarray


class Shading(NamedTuple):
    """What is shaded: the fan triangles, their wire flags, and per-vertex normals and values."""

    tris: np.ndarray
    tri_flags: np.ndarray
    normals: np.ndarray
    tval: np.ndarray
    tmask: np.ndarray


class Look(NamedTuple):
    """How it is shaded: colours, light and the wireframe's width and fade (see :func:`_shade`)."""

    lut: np.ndarray
    neutral: np.ndarray
    light: np.ndarray
    halfway: np.ndarray
    background: np.ndarray
    wire_half: float
    wire_fade: float


@kernel(parallel=False)
def _rasterize(sx, sy, key, tris, tri_ok, raster):
    """Z-buffer the triangles: keep, per pixel, the one with the largest ``key``.

    ``sx, sy`` are pixel coordinates (pixel ``(x, y)`` has its centre at
    ``(x + 0.5, y + 0.5)``), ``key`` is a per-vertex depth key, linear in screen
    space, larger = nearer.  ``tri_id`` gets the triangle (-1: none), ``bary0``
    and ``bary1`` the screen barycentric coordinates of its first two corners (the
    buffers of ``raster``, a :class:`Raster`).
    """
    zbuf, tri_id, bary0, bary1 = raster
    H, W = zbuf.shape
    for t in range(tris.shape[0]):
        if not tri_ok[t]:
            continue
        a = tris[t, 0]
        b = tris[t, 1]
        c = tris[t, 2]
        ax = sx[a]
        ay = sy[a]
        bx = sx[b]
        by = sy[b]
        cx = sx[c]
        cy = sy[c]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if not (area != 0.0) or not math.isfinite(area):
            continue
        x0 = max(int(math.floor(min(ax, min(bx, cx)) - 0.5)), 0)
        x1 = min(int(math.ceil(max(ax, max(bx, cx)) - 0.5)), W - 1)
        y0 = max(int(math.floor(min(ay, min(by, cy)) - 0.5)), 0)
        y1 = min(int(math.ceil(max(ay, max(by, cy)) - 0.5)), H - 1)
        if x0 > x1 or y0 > y1:
            continue
        inv = 1.0 / area
        ka = key[a]
        kb = key[b]
        kc = key[c]
        positive = area > 0.0
        for y in range(y0, y1 + 1):
            py = y + 0.5
            for x in range(x0, x1 + 1):
                px = x + 0.5
                e0 = (bx - px) * (cy - py) - (by - py) * (cx - px)
                e1 = (cx - px) * (ay - py) - (cy - py) * (ax - px)
                e2 = (ax - px) * (by - py) - (ay - py) * (bx - px)
                if positive:
                    if e0 < 0.0 or e1 < 0.0 or e2 < 0.0:
                        continue
                elif e0 > 0.0 or e1 > 0.0 or e2 > 0.0:
                    continue
                l0 = e0 * inv
                l1 = e1 * inv
                z = l0 * ka + l1 * kb + (1.0 - l0 - l1) * kc
                if z > zbuf[y, x]:
                    zbuf[y, x] = z
                    tri_id[y, x] = t
                    bary0[y, x] = l0
                    bary1[y, x] = l1


@kernel(nrt=False)
def _lighting(nx, ny, nz, back, light, halfway):
    """(shade, specular) of a pixel with the interpolated normal ``n``: Lambert + ambient
    under ``light``, a highlight from ``halfway`` on front faces, back faces dimmed."""
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nn > 0.0:
        lam = (nx * light[0] + ny * light[1] + nz * light[2]) / nn
        hl = (nx * halfway[0] + ny * halfway[1] + nz * halfway[2]) / nn
    else:
        lam = 0.5
        hl = 0.0
    if lam < 0.0:
        lam = 0.0
    spec = 0.0
    if hl > 0.0 and not back:
        spec = _SPECULAR * hl**_SHININESS
    shade = _AMBIENT + _DIFFUSE * lam
    if back:
        shade *= _BACK_DIM
    return shade, spec


@kernel(nrt=False)
def _wire_cover(flags, lam, corners, area, wire):
    """How much of a pixel the nearest polygon edge of its triangle covers, in [0, 1]:
    ``lam`` is the pixel's barycentric coordinates ``(l0, l1, l2)``, ``corners`` the
    triangle's corners on screen ``(ax, ay, bx, by, cx, cy)``, ``wire`` the line's
    ``(half width, fade length, supersampling step)``."""
    l0, l1, l2 = lam
    ax, ay, bx, by, cx, cy = corners
    wire_half, wire_fade, ss = wire
    cover = 0.0
    aa = abs(area)
    for k in range(3):
        if (flags >> k) & 1 == 0:
            continue
        if k == 0:
            lk = l0
            ex = cx - bx
            ey = cy - by
        elif k == 1:
            lk = l1
            ex = ax - cx
            ey = ay - cy
        else:
            lk = l2
            ex = bx - ax
            ey = by - ay
        length = math.sqrt(ex * ex + ey * ey)
        if length <= 0.0:
            continue
        d = lk * aa / length
        cv = wire_half + 0.5 - d
        if cv <= 0.0:
            continue
        if cv > 1.0:
            cv = 1.0
        if length < wire_fade:  # dense wire: fainter, down to 15 %
            cv *= max(0.15, (length - ss) / (wire_fade - ss))
        if cv > cover:
            cover = cv
    return cover


@kernel(nrt=False)
def _wire_blend(r, g, bl, cover):
    """The colour under a wire line covering ``cover`` of the pixel: dark lines on light
    surfaces, light lines on dark ones (viridis' low end), blended smoothly in between so
    no line switches abruptly."""
    lum = 0.299 * r + 0.587 * g + 0.114 * bl
    u = min(max((lum - _WIRE_FLIP[0]) / (_WIRE_FLIP[1] - _WIRE_FLIP[0]), 0.0), 1.0)
    keep = 1.0 - _WIRE_DARKEN * cover
    lift = _WIRE_LIGHTEN * cover
    r = u * r * keep + (1.0 - u) * (r + (1.0 - r) * lift)
    g = u * g * keep + (1.0 - u) * (g + (1.0 - g) * lift)
    bl = u * bl * keep + (1.0 - u) * (bl + (1.0 - bl) * lift)
    return r, g, bl


@kernel(parallel=False)
def _shade(raster, screen, shading, look, ss, out):
    """Shade the visible pixels and average each ``ss`` x ``ss`` block into ``out``.

    ``tri_flags`` bit k says the triangle's edge opposite corner k is a polygon
    edge (drawn as wire); ``wire_half`` is the line's half width in supersampled
    pixels (0: no wireframe), ``wire_fade`` the edge length in supersampled pixels
    below which lines get fainter.  ``persp_w`` is 1/depth for perspective-correct
    interpolation (ones for orthographic).  ``tval`` in [0, 1] is looked up in
    ``lut``; ``tmask`` in [0, 1] blends from ``neutral`` to that colour.  ``raster``:
    a :class:`Raster`; ``screen``: :class:`ScreenPoints`; ``shading``: :class:`Shading`;
    ``look``: :class:`Look`.
    """
    _, tri_id, bary0, bary1 = raster
    sx, sy, persp_w = screen
    tris, tri_flags, normals, tval, tmask = shading
    lut, neutral, light, halfway, background, wire_half, wire_fade = look
    H, W = tri_id.shape
    nl = lut.shape[0]
    weight = 1.0 / (ss * ss)
    for y in range(H):
        oy = y // ss
        for x in range(W):
            ox = x // ss
            t = tri_id[y, x]
            if t < 0:
                for k in range(3):
                    out[oy, ox, k] += background[k] * weight
                continue
            a = tris[t, 0]
            b = tris[t, 1]
            c = tris[t, 2]
            l0 = np.float64(bary0[y, x])
            l1 = np.float64(bary1[y, x])
            l2 = 1.0 - l0 - l1
            # perspective-correct weights for the attributes
            q0 = l0 * persp_w[a]
            q1 = l1 * persp_w[b]
            q2 = l2 * persp_w[c]
            s = q0 + q1 + q2
            if s != 0.0:
                q0 /= s
                q1 /= s
                q2 /= s
            nx = q0 * normals[a, 0] + q1 * normals[b, 0] + q2 * normals[c, 0]
            ny = q0 * normals[a, 1] + q1 * normals[b, 1] + q2 * normals[c, 1]
            nz = q0 * normals[a, 2] + q1 * normals[b, 2] + q2 * normals[c, 2]
            ax = sx[a]
            ay = sy[a]
            bx = sx[b]
            by = sy[b]
            cx = sx[c]
            cy = sy[c]
            area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            back = area > 0.0  # screen y points down: front faces wind clockwise
            if back:
                nx = -nx
                ny = -ny
                nz = -nz
            shade, spec = _lighting(nx, ny, nz, back, light, halfway)
            # colour: per-pixel colormap lookup of the interpolated value
            m = q0 * tmask[a] + q1 * tmask[b] + q2 * tmask[c]
            v = q0 * tval[a] + q1 * tval[b] + q2 * tval[c]
            v = min(max(v, 0.0), 1.0) * (nl - 1)
            i0 = min(int(v), nl - 2)
            f = v - i0
            # wireframe: screen distance to the nearest polygon edge of this triangle
            cover = 0.0
            if wire_half > 0.0:
                cover = _wire_cover(tri_flags[t], (l0, l1, l2), (ax, ay, bx, by, cx, cy), area, (wire_half, wire_fade, ss))
            r = (neutral[0] * (1.0 - m) + ((1.0 - f) * lut[i0, 0] + f * lut[i0 + 1, 0]) * m) * shade + spec
            g = (neutral[1] * (1.0 - m) + ((1.0 - f) * lut[i0, 1] + f * lut[i0 + 1, 1]) * m) * shade + spec
            bl = (neutral[2] * (1.0 - m) + ((1.0 - f) * lut[i0, 2] + f * lut[i0 + 1, 2]) * m) * shade + spec
            if cover > 0.0:
                r, g, bl = _wire_blend(r, g, bl, cover)
            out[oy, ox, 0] += min(r, 1.0) * weight
            out[oy, ox, 1] += min(g, 1.0) * weight
            out[oy, ox, 2] += min(bl, 1.0) * weight


# ---------------------------------------------------------------------------
# geometry preparation
# ---------------------------------------------------------------------------


def _mesh_arrays(mesh, what="mesh"):
    try:
        P = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        fo = np.ascontiguousarray(mesh.face_offsets, dtype=np.int64)
        fv = np.ascontiguousarray(mesh.face_vertices, dtype=np.int64)
    except AttributeError as exc:
        raise MeshError(
            f"{what} must be a mesh with .vertices, .face_offsets and .face_vertices; got {type(mesh).__name__}"
        ) from exc
    if P.ndim != 2 or P.shape[1] != 3:
        raise MeshError(f"{what} vertices must have shape (V, 3); got {P.shape}")
    if fo.ndim != 1 or fo.size < 1 or fv.ndim != 1 or fo[-1] != fv.size:
        raise MeshError(f"{what} faces are not valid CSR arrays (face_offsets {fo.shape}, face_vertices {fv.shape})")
    if fv.size and (fv.min() < 0 or fv.max() >= P.shape[0]):
        raise MeshError(f"{what} face indices must lie in [0, {P.shape[0]})")
    return P, fo, fv


def _vertex_normals(P, tris):
    """Area-weighted vertex normals from the fan triangles (zero where undefined)."""
    if tris.shape[0] == 0:
        return np.zeros_like(P)
    cr = np.cross(P[tris[:, 1]] - P[tris[:, 0]], P[tris[:, 2]] - P[tris[:, 0]])
    idx = tris.ravel()
    n = np.stack(
        [np.bincount(idx, weights=np.repeat(cr[:, k], 3), minlength=P.shape[0]) for k in range(3)], axis=1
    )
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.ascontiguousarray(np.where(length > 0, n / np.where(length > 0, length, 1.0), 0.0))


def _positions(obj, what):
    """(V, 3) float64 positions from a mesh or an array."""
    arr = getattr(obj, "vertices", obj)
    try:
        P = np.asarray(arr, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{what} must be a mesh or a (V, 3) array of positions: {exc}") from exc
    if P.ndim != 2 or P.shape[1] != 3:
        raise MeshError(f"{what} positions must have shape (V, 3); got {P.shape}")
    return P


def _same_topology(a, b, what):
    fa = getattr(a, "face_offsets", None)
    fb = getattr(b, "face_offsets", None)
    if fa is None or fb is None:
        return
    if not (np.array_equal(fa, fb) and np.array_equal(a.face_vertices, b.face_vertices)):
        raise MeshError(f"{what} must have the same faces as the mesh (the same topology); its faces differ")


def _moved_distance(mesh_P, before, what="before"):
    B = _positions(before, what)
    if B.shape[0] != mesh_P.shape[0]:
        raise MeshError(
            f"{what} has {B.shape[0]} vertices but the mesh has {mesh_P.shape[0]}; "
            "they must be the same mesh at two positions"
        )
    return np.linalg.norm(mesh_P - B, axis=1)


# ---------------------------------------------------------------------------
# camera
# ---------------------------------------------------------------------------


class _Camera:
    """A look-at camera plus the 2D fit of its image plane into a pixel rectangle."""

    def __init__(self, target, radius, view, perspective):
        az, el = (math.radians(float(a)) for a in view)
        to_eye = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
        self.right = np.array([math.cos(az), 0.0, -math.sin(az)])
        self.fwd = -to_eye
        self.up = np.cross(self.right, self.fwd)
        self.perspective = perspective
        self.tan_half = math.tan(math.radians(_FOV_DEG) / 2)
        self.target = np.asarray(target, float)
        self.distance = radius / math.sin(math.radians(_FOV_DEG) / 2) if perspective else 0.0
        self.eye = self.target + to_eye * self.distance
        self.near = 0.02 * self.distance
        # light: a headlight from just above-left of the camera; Blinn halfway vector
        light = to_eye + 0.45 * self.up - 0.30 * self.right
        self.light = light / np.linalg.norm(light)
        h = self.light + to_eye
        self.halfway = h / np.linalg.norm(h)
        self.scale = 1.0
        self.centre = (0.0, 0.0)

    def image_plane(self, P):
        """Image-plane coordinates (X, Y), the camera depth z and which points are usable."""
        d = P - self.eye
        x = d @ self.right
        y = d @ self.up
        z = d @ self.fwd
        if not self.perspective:
            return x, y, z, np.ones(P.shape[0], bool)
        ok = z > self.near
        zs = np.where(ok, z, 1.0)
        return np.where(ok, x / zs, 0.0), np.where(ok, y / zs, 0.0), z, ok

    def fit(self, extents, width, height):
        """Scale and centre the image-plane box ``(x0, x1, y0, y1)`` into ``width`` x ``height`` pixels."""
        x0, x1, y0, y1 = extents
        bw = max(x1 - x0, 1e-12)
        bh = max(y1 - y0, 1e-12)
        self.scale = min(width * (1 - 2 * _MARGIN) / bw, height * (1 - 2 * _MARGIN) / bh)
        self.centre = ((x0 + x1) / 2, (y0 + y1) / 2)
        self.width, self.height = width, height

    def project(self, P, ss=1):
        """Pixel coordinates (columns, rows, y down) in a ``ss``-times supersampled view, the depth
        key (larger = nearer, linear in screen space), the perspective weight and usability."""
        X, Y, z, ok = self.image_plane(P)
        sx = ((X - self.centre[0]) * self.scale + self.width / 2) * ss
        sy = (-(Y - self.centre[1]) * self.scale + self.height / 2) * ss
        if self.perspective:
            w = np.where(ok, 1.0 / np.where(ok, z, 1.0), 0.0)
            key = np.where(ok, w, -np.inf)
        else:
            w = np.ones_like(z)
            key = -z
        return sx, sy, key, w, ok


def _parse_view(view):
    if view is None:
        return _DEFAULT_VIEW
    try:
        az, el = (float(v) for v in view)
    except (TypeError, ValueError) as exc:
        raise MeshslideError(f"view must be (azimuth, elevation) in degrees; got {view!r}") from exc
    if not (math.isfinite(az) and math.isfinite(el)):
        raise MeshslideError(f"view angles must be finite; got {view!r}")
    return az, el


def _parse_focus(focus, P, moved):
    """``(centre, radius)`` from the ``focus`` option, or None for the bounding box."""
    if focus is None:
        return None
    if isinstance(focus, str):
        if focus != "moved":
            raise MeshslideError(f"focus must be (centre, radius) or 'moved'; got {focus!r}")
        if moved is None or not np.any(moved):
            return None
        Q = P[moved]
        lo, hi = Q.min(0), Q.max(0)
        diag = float(np.linalg.norm(P.max(0) - P.min(0))) if P.size else 1.0
        return (lo + hi) / 2, max(0.75 * float(np.linalg.norm(hi - lo)), 0.05 * diag, 1e-12)
    try:
        centre, radius = focus
        centre = np.asarray(centre, dtype=np.float64).reshape(3)
        radius = float(radius)
    except (TypeError, ValueError) as exc:
        raise MeshslideError(f"focus must be (centre (3,), radius) or 'moved'; got {focus!r}") from exc
    if not (np.all(np.isfinite(centre)) and math.isfinite(radius) and radius > 0):
        raise MeshslideError(f"focus needs a finite centre and a positive radius; got {focus!r}")
    return centre, radius


def _make_camera(P, focus, view, projection, width, height):
    if projection not in ("perspective", "orthographic"):
        raise MeshslideError(f"projection must be 'perspective' or 'orthographic'; got {projection!r}")
    perspective = projection == "perspective"
    if focus is not None:
        centre, radius = focus
        cam = _Camera(centre, radius, view, perspective)
        e = cam.tan_half if perspective else radius
        cam.fit((-e, e, -e, e), width, height)
        return cam
    if P.shape[0] == 0:
        cam = _Camera(np.zeros(3), 1.0, view, perspective)
        cam.fit((-1, 1, -1, 1), width, height)
        return cam
    lo, hi = P.min(0), P.max(0)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    if radius <= 0:
        radius = max(float(np.abs(lo).max()), 1.0) * 1e-3
    cam = _Camera((lo + hi) / 2, radius * 1.02, view, perspective)
    X, Y, _, ok = cam.image_plane(P)
    cam.fit((X[ok].min(), X[ok].max(), Y[ok].min(), Y[ok].max()), width, height)
    return cam


# ---------------------------------------------------------------------------
# one view
# ---------------------------------------------------------------------------


class _Scene:
    """A mesh ready to draw: positions, fan triangles, normals, colour inputs."""

    def __init__(self, P, tris, flags, tval=None, tmask=None):
        self.P = P
        self.tris = tris
        self.flags = flags
        self.normals = _vertex_normals(P, tris)
        n = P.shape[0]
        self.tval = np.zeros(n) if tval is None else np.ascontiguousarray(tval, dtype=np.float64)
        self.tmask = np.zeros(n) if tmask is None else np.ascontiguousarray(tmask, dtype=np.float64)


def _render_view(scene, cam, width, height, ss, wireframe):
    """(height, width, 3) float64 in [0, 1]: the scene through the camera, supersampled ``ss`` times."""
    Ws, Hs = width * ss, height * ss
    out = np.zeros((height, width, 3))
    zbuf = np.full((Hs, Ws), -np.inf)
    tri_id = np.full((Hs, Ws), -1, dtype=np.int32)
    bary0 = np.zeros((Hs, Ws), dtype=np.float32)
    bary1 = np.zeros((Hs, Ws), dtype=np.float32)
    sx, sy, key, w, ok = cam.project(scene.P, ss)
    sx = np.ascontiguousarray(np.where(ok, sx, 0.0))
    sy = np.ascontiguousarray(np.where(ok, sy, 0.0))
    tris = scene.tris
    tri_ok = ok[tris].all(axis=1) if tris.shape[0] else np.zeros(0, bool)
    raster = Raster(zbuf, tri_id, bary0, bary1)
    _rasterize(sx, sy, np.ascontiguousarray(key), tris, tri_ok, raster)
    wire_half = 0.5 * _WIRE_WIDTH * ss if wireframe else 0.0
    _shade(raster, ScreenPoints(sx, sy, np.ascontiguousarray(w)),
           Shading(tris, scene.flags, scene.normals, scene.tval, scene.tmask),
           Look(_LUT, _NEUTRAL, cam.light, cam.halfway, _BACKGROUND, float(wire_half), float(_WIRE_FADE * ss)),
           int(ss), out)
    return out


# ---------------------------------------------------------------------------
# text, colour bar, composition (Pillow)
# ---------------------------------------------------------------------------


def _pil():
    """Pillow's Image, ImageDraw and ImageFont, or a MeshslideError saying how to get them."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError as exc:
        raise MeshslideError(
            'rendering pictures needs Pillow, which is not installed: pip install "meshslide[render]"'
        ) from exc
    return Image, ImageDraw, ImageFont


def _font(ImageFont, size):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed-size bitmap font
        return ImageFont.load_default()


def _text_size(font, text):
    l, t, r, b = font.getbbox(text)
    return r - l, b - t, l, t


def _draw_text(draw, font, xy, text, align="left", valign="top"):
    """Draw ``text`` with its ink box aligned at ``xy`` (no reliance on font anchors)."""
    w, h, l, t = _text_size(font, text)
    x, y = xy
    if align == "center":
        x -= w / 2
    elif align == "right":
        x -= w
    if valign == "middle":
        y -= h / 2
    elif valign == "bottom":
        y -= h
    draw.text((round(x - l), round(y - t)), text, font=font, fill=_TEXT)


def _nice_ticks(lo, hi, target=5):
    """Round tick values (1, 2, 2.5, 5 x 10^k steps) inside ``[lo, hi]`` and their labels."""
    span = hi - lo
    if not span > 0:
        return [lo], [_fmt(lo, abs(lo) or 1.0)]
    raw = span / max(target - 1, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = mag * 10
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * mag >= raw * 0.999:
            step = m * mag
            break
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    v = first
    while v <= hi + step * 1e-9:
        ticks.append(0.0 if abs(v) < step * 1e-9 else v)
        v = first + len(ticks) * step
    return ticks, [_fmt(v, step) for v in ticks]


def _fmt(v, step):
    big = max(abs(v), step)
    if big >= 1e5 or step < 1e-4:
        return f"{v:.3g}"
    decimals = max(0, -int(math.floor(math.log10(step) + 1e-9)))
    if abs(round(step * 10**decimals) - step * 10**decimals) > 1e-6:  # a step like 0.25
        decimals += 1
    return f"{v:.{decimals}f}"


class _Layout:
    """Where things go in a ``width`` x ``height`` picture (output pixels)."""

    def __init__(self, ImageFont, width, height, n_panels, title, panel_titles, colorbar):
        self.width, self.height = width, height
        unit = min(width / 1.333, height)
        self.pad = max(4, round(0.016 * unit))
        self.title_font = _font(ImageFont, max(10, round(0.028 * unit)))
        self.tick_font = _font(ImageFont, max(9, round(0.020 * unit)))
        self.title = title
        self.title_h = round(self.title_font.size * 1.9) if title and hasattr(self.title_font, "size") else 0
        if title and not self.title_h:
            self.title_h = _text_size(self.title_font, title)[1] + 2 * self.pad
        self.panel_titles = panel_titles
        self.panel_title_h = round(_text_size(self.title_font, "before")[1] * 2.2) if panel_titles else 0
        self.colorbar = colorbar
        self.cb_w = 0
        if colorbar is not None:
            lo, hi, label = colorbar
            self.ticks, self.tick_labels = _nice_ticks(lo, hi)
            self.bar_w = max(8, round(0.022 * unit))
            self.tick_label_w = max(_text_size(self.tick_font, s)[0] for s in self.tick_labels)
            need = self.pad + self.bar_w + 11 + self.tick_label_w + 2 * self.pad
            need_label = (_text_size(self.tick_font, label)[0] if label else 0) + 2 * self.pad
            self.cb_w = int(max(need, need_label))
        self.view_top = self.title_h + self.panel_title_h
        self.gap = 2 * self.pad if n_panels > 1 else 0  # white space between panels
        self.panel_w = (width - self.cb_w - self.gap * (n_panels - 1)) // n_panels
        self.view_h = height - self.view_top
        if self.panel_w < 16 or self.view_h < 16:
            raise MeshslideError(f"size {width}x{height} leaves no room for the picture; make it larger")
        self.n_panels = n_panels


def _compose(layout, views, lo=None, hi=None):
    """Paste the rendered views, draw the colour bar and the text; (H, W, 3) uint8."""
    Image, ImageDraw, _ = _pil()
    L = layout
    canvas = np.empty((L.height, L.width, 3))
    canvas[:] = _BACKGROUND
    for i, v in enumerate(views):
        x0 = i * (L.panel_w + L.gap)
        canvas[L.view_top : L.view_top + L.view_h, x0 : x0 + L.panel_w] = v
    bar = None
    if L.colorbar is not None:
        label = L.colorbar[2]
        label_h = _text_size(L.tick_font, "Ag")[1]
        top = L.view_top + max(round(0.12 * L.view_h), 3 * label_h)
        bottom = L.height - max(round(0.12 * L.view_h), 2 * label_h)
        x0 = L.width - L.cb_w + (L.cb_w - (L.bar_w + 11 + L.tick_label_w)) // 2
        x1 = x0 + L.bar_w
        if bottom - top >= 8:
            t = np.linspace(1.0, 0.0, bottom - top)
            rgb = np.stack([np.interp(t, np.linspace(0, 1, _LUT.shape[0]), _LUT[:, k]) for k in range(3)], axis=1)
            canvas[top:bottom, x0:x1] = rgb[:, None, :]
            bar = (x0, x1, top, bottom, label)
    img = Image.fromarray(np.clip(np.rint(canvas * 255), 0, 255).astype(np.uint8), "RGB")
    draw = ImageDraw.Draw(img)
    if L.title:
        _draw_text(draw, L.title_font, (L.width / 2, L.title_h / 2), L.title, "center", "middle")
    if L.panel_titles:
        for i, name in enumerate(L.panel_titles):
            cx = i * (L.panel_w + L.gap) + L.panel_w / 2
            _draw_text(draw, L.title_font, (cx, L.title_h + L.panel_title_h / 2), name, "center", "middle")
    if bar is not None:
        x0, x1, top, bottom, label = bar
        draw.rectangle([x0 - 1, top - 1, x1, bottom], outline=(90, 90, 90))
        span = hi - lo
        for v, s in zip(L.ticks, L.tick_labels):
            frac = (v - lo) / span if span > 0 else 0.5
            y = bottom - 1 - frac * (bottom - 1 - top)
            draw.line([x1, round(y), x1 + 5, round(y)], fill=(90, 90, 90), width=1)
            _draw_text(draw, L.tick_font, (x1 + 10, y), s, "left", "middle")
        if label:
            half = _text_size(L.tick_font, label)[0] / 2
            cx = min(max((x0 + x1) / 2, L.width - L.cb_w + L.pad + half), L.width - L.pad - half)
            _draw_text(draw, L.tick_font, (cx, top - 0.8 * label_h), label, "center", "bottom")
    return np.asarray(img, dtype=np.uint8).copy()


# ---------------------------------------------------------------------------
# options shared by the public functions
# ---------------------------------------------------------------------------


def _parse_size(size):
    try:
        w, h = (int(s) for s in size)
    except (TypeError, ValueError) as exc:
        raise MeshslideError(f"size must be (width, height) in pixels; got {size!r}") from exc
    if w < 32 or h < 32 or w > 16384 or h > 16384:
        raise MeshslideError(f"size must be between 32 and 16384 pixels each way; got {w}x{h}")
    return w, h


class _Colours:
    """Per-vertex colour inputs of a picture.

    ``tval`` (V,) is the value mapped to [0, 1] on the scale ``lo .. hi``; ``tmask``
    (V,) is 1 where a vertex gets the colormap and 0 where it stays grey; ``vals``
    the raw values; ``moved`` (V,) bool the vertices that moved (or None);
    ``kind`` is "moved" (distances from ``before``) or "values".
    """

    def __init__(self, tval, tmask, lo, hi, vals, moved, kind):
        self.tval, self.tmask, self.lo, self.hi = tval, tmask, lo, hi
        self.vals, self.moved, self.kind = vals, moved, kind


def _colour_inputs(P, before, values, value_range, what="before"):
    """The :class:`_Colours` of a picture, or None when nothing is to be coloured."""
    V = P.shape[0]
    moved = None
    if before is not None:
        dist = _moved_distance(P, before, what)
        scale = float(np.linalg.norm(P.max(0) - P.min(0))) if V else 1.0
        # exact zeros and round-off are "unmoved"
        moved = dist > 1e-12 * max(scale, 1e-300)
    if values is not None:
        vals = np.asarray(values, dtype=np.float64)
        if vals.shape != (V,):
            raise MeshError(f"values must have one number per vertex, shape ({V},); got shape {vals.shape}")
        coloured = np.isfinite(vals)
        kind = "values"
    elif before is not None:
        vals = dist
        coloured = moved
        kind = "moved"
    else:
        return None
    if value_range is not None:
        try:
            lo, hi = (float(v) for v in value_range)
        except (TypeError, ValueError) as exc:
            raise MeshslideError(f"value_range must be (low, high); got {value_range!r}") from exc
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise MeshslideError(f"value_range must be finite with high > low; got {value_range!r}")
    elif kind == "moved":
        lo, hi = 0.0, (float(vals.max()) if V else 0.0)
    else:
        lo = float(vals[coloured].min()) if coloured.any() else 0.0
        hi = float(vals[coloured].max()) if coloured.any() else 1.0
    if not hi > lo:
        hi = lo + (abs(lo) if lo != 0 else 1.0)
    tval = np.where(coloured, (np.where(coloured, vals, lo) - lo) / (hi - lo), 0.0)
    return _Colours(tval, coloured.astype(np.float64), lo, hi, vals, moved, kind)


def _auto_title(P, n_faces, colours):
    V = P.shape[0]
    if colours is None:
        return f"{V:,} vertices, {n_faces:,} faces"
    if colours.kind == "moved":
        n = int(colours.moved.sum())
        largest = float(colours.vals.max()) if n else 0.0
        return f"{n:,} of {V:,} vertices moved, largest move {largest:.3g}"
    return f"{V:,} vertices, values from {colours.lo:.4g} to {colours.hi:.4g}"


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------


def render_image(
    mesh,
    *,
    before=None,
    values=None,
    focus=None,
    view=None,
    size=(1200, 900),
    title=None,
    wireframe=True,
    colorbar_label="moved distance",
    projection="perspective",
    value_range=None,
    supersample=2,
) -> np.ndarray:
    """Render a mesh, shaded, with its wireframe and per-vertex colours, to an RGB array.

    Parameters
    ----------
    mesh : Mesh
        Anything with ``.vertices`` (V, 3), ``.face_offsets`` (F + 1,) and
        ``.face_vertices`` (C,), for example a :class:`meshslide.Mesh`.
    before : Mesh or (V, 3) array_like, optional
        The same mesh before it moved.  Vertices are coloured by how far they
        moved, ``|mesh.vertices - before|``, on a viridis scale from 0 to the largest
        move; vertices that did not move stay grey.
    values : (V,) array_like of float, optional
        Any per-vertex scalar to colour by instead (NaN: grey); the scale runs from
        its smallest to its largest finite value.
    focus : (centre, radius) or "moved", optional
        Frame the ball of ``radius`` around ``centre`` (3,) instead of the whole
        mesh; ``"moved"`` frames the vertices that moved (needs ``before``).
    view : (azimuth, elevation), optional
        Viewing direction in degrees.  ``(0, 0)`` looks along -z from +z with +y up;
        the azimuth turns the camera about +y toward +x, the elevation raises it
        toward +y.  Default ``(0, 10)``.
    size : (width, height)
        Picture size in pixels, default 1200 x 900.
    title : str, optional
        The line at the top.  None: a summary (vertex counts, moved vertices and the
        largest move); "": no title line.
    wireframe : bool
        Draw the polygon edges (not the triangulation's diagonals) over the shading.
    colorbar_label : str
        The colour bar's caption (the colour bar is drawn only with ``before`` or
        ``values``).
    projection : {"perspective", "orthographic"}
        Perspective has a 30 degree field of view.
    value_range : (low, high), optional
        Fix the colour scale (to compare several pictures); values outside are clamped.
    supersample : int
        Pixels per output pixel along each axis (1 to 4), averaged for smooth edges;
        lowered for very large pictures so the buffers stay under ~1.6 GB.

    Returns
    -------
    (height, width, 3) uint8 ndarray

    Raises
    ------
    MeshError
        ``before`` or ``values`` does not match the mesh (the message gives both
        vertex counts), or ``mesh`` is not a mesh.
    MeshslideError
        A bad option, or Pillow (needed for the text) is not installed.
    """
    _pil()  # fail early, before any work, when Pillow is missing
    P, fo, fv = _mesh_arrays(mesh)
    colour = _colour_inputs(P, before, values, value_range)  # checks the vertex counts
    if before is not None:
        _same_topology(mesh, before, "before")
    moved = colour.moved if colour is not None else None
    return _render_panels(
        [(P, fo, fv, colour)],
        panel_titles=None,
        frame_points=P,
        focus=_parse_focus(focus, P, moved),
        colour=colour,
        view=_parse_view(view),
        size=_parse_size(size),
        title=_auto_title(P, fo.size - 1, colour) if title is None else str(title),
        wireframe=bool(wireframe),
        colorbar_label=colorbar_label,
        projection=projection,
        supersample=supersample,
    )


def _render_panels(panels, *, panel_titles, frame_points, focus, colour, view, size, title, wireframe,
                   colorbar_label, projection, supersample):
    _, _, ImageFont = _pil()
    ss = int(supersample)
    if ss != supersample or not 1 <= ss <= 4:
        raise MeshslideError(f"supersample must be an integer from 1 to 4; got {supersample!r}")
    width, height = size
    while ss > 1 and width * height * ss * ss > _MAX_SUPERSAMPLED:  # bound the buffers' memory
        ss -= 1
    cb = None
    lo = hi = None
    if colour is not None:
        lo, hi = colour.lo, colour.hi
        cb = (lo, hi, "" if colorbar_label is None else str(colorbar_label))
    layout = _Layout(ImageFont, width, height, len(panels), title, panel_titles, cb)
    cam = _make_camera(frame_points, focus, view, projection, layout.panel_w, layout.view_h)
    views = []
    for P, fo, fv, col in panels:
        tris, _ = fan_triangles(fo, fv)
        flags = fan_edge_flags(fo)
        if col is None:
            scene = _Scene(P, tris, flags)
        else:
            scene = _Scene(P, tris, flags, col.tval, col.tmask)
        views.append(_render_view(scene, cam, layout.panel_w, layout.view_h, ss, wireframe))
    return _compose(layout, views, lo, hi)


# The picture formats, by suffix: what Pillow is told to write.
PICTURE_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG"}


def picture_format(path) -> str:
    """The Pillow format the suffix of ``path`` names (``.png``, ``.jpg``, ``.jpeg``).

    Raises
    ------
    MeshslideError
        Any other suffix: a picture is written in the format its name says, or not at all.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in PICTURE_FORMATS:
        got = f"suffix {suffix!r}" if suffix else "no suffix"
        raise MeshslideError(f"{os.fspath(path)}: a picture is written as PNG (.png) or JPEG (.jpg, .jpeg); got {got}")
    return PICTURE_FORMATS[suffix]


def _write_picture_atomic(path, array):
    """Write an (H, W, 3) uint8 array in the format its suffix names, atomically
    (:mod:`meshslide.io.atomic`: whole or not at all, nothing left behind)."""
    from .io.atomic import atomic_write

    fmt = picture_format(path)
    Image, _, _ = _pil()
    path = Path(path)
    options = {"optimize": False} if fmt == "PNG" else {"quality": 95}
    with atomic_write(path) as fh:
        Image.fromarray(array, "RGB").save(fh, format=fmt, **options)
    return path


def render_png(path, mesh, **options) -> Path:
    """Render ``mesh`` like :func:`render_image` and write the picture to a PNG or JPEG file.

    The file is written atomically: to a temporary file in the same folder, then
    renamed over ``path``; on any error no file (and no partial file) is left.

    Parameters
    ----------
    path : str or os.PathLike
        Where to write the picture: ``.png``, or ``.jpg``/``.jpeg`` for JPEG (any other
        suffix is refused).
    mesh : Mesh
    **options
        The keyword options of :func:`render_image`.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    picture_format(path)  # a wrong suffix is refused before the render
    return _write_picture_atomic(path, render_image(mesh, **options))


def render_before_after(
    path,
    before,
    after,
    *,
    focus=None,
    view=None,
    size=(1600, 800),
    title=None,
    wireframe=True,
    colorbar_label="moved distance",
    projection="perspective",
    value_range=None,
    supersample=2,
) -> Path:
    """Write a two-panel PNG: ``before`` in grey, ``after`` coloured by how far each vertex moved.

    Both panels share one camera (framing both meshes, or ``focus``), so the
    wireframe shows the vertices sliding from one panel to the other.  The panels
    are titled "before" and "after"; the colour bar is on the right.

    Parameters
    ----------
    path : str or os.PathLike
        Where to write the picture (``.png``, ``.jpg``, ``.jpeg``; atomically, as :func:`render_png`).
    before, after : Mesh, or one of them a (V, 3) array of positions
        The same mesh at two positions; an array takes the other's faces.
    focus, view, title, wireframe, colorbar_label, projection, value_range, supersample
        As in :func:`render_image`; ``focus="moved"`` frames the moved vertices.
    size : (width, height)
        Size of the whole picture, default 1600 x 800.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    MeshError
        The two do not have the same vertex count (both counts are named) or faces.
    """
    picture_format(path)
    _pil()
    if hasattr(after, "face_offsets"):
        Pa, fo, fv = _mesh_arrays(after, "after")
        Pb = _mesh_arrays(before, "before")[0] if hasattr(before, "face_offsets") else _positions(before, "before")
    elif hasattr(before, "face_offsets"):
        Pb, fo, fv = _mesh_arrays(before, "before")
        Pa = _positions(after, "after")
    else:
        raise MeshError("render_before_after needs at least one of before and after to be a mesh (with faces)")
    if Pb.shape[0] != Pa.shape[0]:
        raise MeshError(
            f"before has {Pb.shape[0]} vertices but after has {Pa.shape[0]}; they must be the same mesh"
        )
    _same_topology(after, before, "before")
    colour = _colour_inputs(Pa, Pb, None, value_range)
    both = np.concatenate([Pb, Pa])
    arr = _render_panels(
        [(Pb, fo, fv, None), (Pa, fo, fv, colour)],
        panel_titles=("before", "after"),
        frame_points=both,
        focus=_parse_focus(focus, Pa, colour.moved),
        colour=colour,
        view=_parse_view(view),
        size=_parse_size(size),
        title=_auto_title(Pa, fo.size - 1, colour) if title is None else str(title),
        wireframe=bool(wireframe),
        colorbar_label=colorbar_label,
        projection=projection,
        supersample=supersample,
    )
    return _write_picture_atomic(path, arr)
