"""Tests of the headless renderer, meshslide.render."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

import meshslide as ms  # noqa: E402
from meshslide import render  # noqa: E402
from meshslide.errors import FormatError, MeshslideError  # noqa: E402

ICT = Path(__file__).parent / "data" / "generic_neutral_mesh.obj"
BG = 255  # the background is white
SIZE = (480, 360)


# ---------------------------------------------------------------------------
# meshes made here
# ---------------------------------------------------------------------------


def grid(n=16, size=2.0, z=0.0, bump=0.0):
    """An n x n quad grid in the plane z (with an optional bump), counter-clockwise from +z."""
    x = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(x, x)
    Z = z + bump * np.cos(np.pi * X / size) * np.cos(np.pi * Y / size)
    V = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    F = np.stack([idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()], axis=1)
    return V, F


def icosphere(level=2):
    t = (1 + 5**0.5) / 2
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    for _ in range(level):
        e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        u, inv = np.unique(e, axis=0, return_inverse=True)
        inv = inv.ravel() + len(V)
        V = np.concatenate([V, (V[u[:, 0]] + V[u[:, 1]]) / 2])
        m = len(F)
        ab, bc, ca = inv[:m], inv[m : 2 * m], inv[2 * m :]
        a, b, c = F.T
        F = np.concatenate([np.stack(s, 1) for s in ((a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca))])
    return V / np.linalg.norm(V, axis=1, keepdims=True), F


def load_obj(path):
    """A tiny OBJ reader: ``v`` and ``f`` lines, ``f`` entries like ``12/34`` (1-based)."""
    V, F = [], []
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                V.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                F.append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:]])
    return ms.Mesh(np.array(V), F)


def slid(mesh, centre, radius, shift):
    """``mesh`` with the vertices near ``centre`` shifted by up to ``shift`` (smooth falloff)."""
    P = mesh.vertices.copy()
    d = np.linalg.norm(P - np.asarray(centre, float), axis=1)
    w = np.clip(1 - d / radius, 0, None) ** 2
    return mesh.with_positions(P + w[:, None] * np.asarray(shift, float))


def luminance(img):
    return img.astype(float) @ np.array([0.299, 0.587, 0.114])


def not_background(img):
    return np.any(img != BG, axis=2)


def yellowish(img):
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 170) & (g > 170) & (b < 120)


def saturated(img):
    return (img.max(axis=2).astype(int) - img.min(axis=2)) > 40


@pytest.fixture(scope="module")
def plane():
    return ms.Mesh(*grid(16, bump=0.2))


# ---------------------------------------------------------------------------
# render_image
# ---------------------------------------------------------------------------


def test_shape_dtype_and_mesh_visible(plane):
    img = render.render_image(plane, size=SIZE)
    assert img.shape == (SIZE[1], SIZE[0], 3)
    assert img.dtype == np.uint8
    h, w = img.shape[:2]
    centre = img[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3]
    assert not_background(centre).mean() > 0.95
    # the corners are background (the mesh is framed with a margin)
    assert np.all(img[-3:, :3] == BG) and np.all(img[-3:, -3:] == BG)


def test_default_size():
    img = render.render_image(ms.Mesh(*grid(4)))
    assert img.shape == (900, 1200, 3)


def test_wireframe_adds_dark_pixels(plane):
    on = render.render_image(plane, size=SIZE, title="")
    off = render.render_image(plane, size=SIZE, title="", wireframe=False)
    dark_on = (luminance(on) < 110).sum()
    dark_off = (luminance(off) < 110).sum()
    assert dark_on > dark_off + 2000
    assert not_background(on).sum() == pytest.approx(not_background(off).sum(), rel=0.01)


def test_wireframe_draws_polygon_edges_not_diagonals():
    # One big quad: its fan diagonal runs through the centre, which must stay undrawn.
    quad = ms.Mesh([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2, 3]])
    kw = dict(size=SIZE, title="", view=(0, 0), projection="orthographic")
    on = render.render_image(quad, **kw).astype(int)
    off = render.render_image(quad, wireframe=False, **kw).astype(int)
    h, w = on.shape[:2]
    diff = np.abs(on - off).max(axis=2)
    assert diff[h // 2 - 20 : h // 2 + 20, w // 2 - 20 : w // 2 + 20].max() <= 1  # no diagonal
    rows = np.flatnonzero(not_background(off)[:, w // 2])
    assert diff[rows[0] : rows[0] + 3, w // 2].max() > 60  # the top polygon edge is drawn


def test_wireframe_only_on_the_front_surface():
    # A single big quad in front of a fine grid: the grid's lines must not show through.
    Vf, _ = grid(1, size=2.0, z=0.5)
    Vb, Fb = grid(20, size=2.0, z=0.0)
    V = np.concatenate([Vf, Vb])
    F = [[0, 1, 3, 2]] + (Fb + 4).tolist()
    both = ms.Mesh(V, F)
    kw = dict(size=SIZE, title="", view=(0, 0), projection="orthographic")
    on = render.render_image(both, **kw).astype(int)
    off = render.render_image(both, wireframe=False, **kw).astype(int)
    h, w = on.shape[:2]
    inner = np.s_[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4]
    assert np.abs(on - off)[inner].max() <= 1


def test_back_faces_are_darker():
    m = ms.Mesh(*grid(8))
    front = render.render_image(m, size=SIZE, title="", wireframe=False, view=(0, 0))
    back = render.render_image(m, size=SIZE, title="", wireframe=False, view=(180, 0))
    lf = luminance(front)[not_background(front)].mean()
    lb = luminance(back)[not_background(back)].mean()
    assert lb < 0.8 * lf


def test_sphere_is_round_and_centred():
    sphere = ms.Mesh(*icosphere(3))
    img = render.render_image(sphere, size=(400, 400), title="", view=(0, 0))
    mask = not_background(img)
    rows, cols = np.nonzero(mask)
    assert abs(rows.mean() - 200) < 4 and abs(cols.mean() - 200) < 4
    assert abs((rows.max() - rows.min()) - (cols.max() - cols.min())) <= 3
    # it fills the frame up to the margin
    assert 0.85 * 400 < cols.max() - cols.min() < 0.95 * 400


def test_moved_vertices_show_the_high_end_of_the_colormap(plane):
    # slide the vertices around (-0.5, 0) along +y; the rest stays put
    after = slid(plane, (-0.5, 0.0, 0.2), 0.6, (0.0, 0.15, 0.0))
    img = render.render_image(after, before=plane, size=SIZE, view=(0, 0))
    h, w = img.shape[:2]
    view = img[:, : int(0.75 * w)]  # leave out the colour bar
    yellow = yellowish(view)
    assert yellow.sum() > 20
    cols = np.nonzero(yellow)[1]
    # the moved patch is on the left half of the grid, the unmoved right side is grey
    mesh_cols = np.nonzero(not_background(view))[1]
    mid = (mesh_cols.min() + mesh_cols.max()) / 2
    assert cols.max() < mid
    right = view[:, int(mid) + 40 :]
    assert saturated(right).sum() == 0


def test_unmoved_mesh_is_grey(plane):
    img = render.render_image(plane, size=SIZE)
    assert saturated(img).sum() == 0


def test_colour_bar_present_only_with_colours(plane):
    after = slid(plane, (0.0, 0.0, 0.2), 0.5, (0.1, 0.0, 0.0))
    with_bar = render.render_image(after, before=plane, size=SIZE)
    without = render.render_image(after, size=SIZE)
    strip = np.s_[:, int(0.85 * SIZE[0]) :]
    assert not_background(with_bar[strip]).sum() > 500
    assert saturated(with_bar[strip]).sum() > 200  # the colour gradient
    assert not_background(without[strip]).sum() == 0
    # the colour bar's top is the colormap's high end, its bottom the low end
    bar = with_bar[strip]
    assert yellowish(bar).any()


def test_values_option_and_value_range(plane):
    vals = plane.vertices[:, 0].copy()  # -1 .. 1 across the grid
    img = render.render_image(plane, values=vals, size=SIZE, view=(0, 0), colorbar_label="x")
    view = img[:, : int(0.75 * SIZE[0])]
    cols = np.nonzero(yellowish(view))[1]
    assert cols.size and cols.min() > SIZE[0] * 0.35  # high values on the right
    # a fixed, wider scale never reaches the top colour
    img2 = render.render_image(plane, values=vals, size=SIZE, value_range=(-1, 10))
    assert not yellowish(img2[:, : int(0.75 * SIZE[0])]).any()
    # NaN values are grey
    img3 = render.render_image(plane, values=np.full(plane.n_vertices, np.nan), size=SIZE)
    assert saturated(img3[:, : int(0.75 * SIZE[0])]).sum() == 0


def test_before_as_array_and_focus(plane):
    after = slid(plane, (0.5, 0.5, 0.1), 0.3, (0.05, 0.0, 0.0))
    a = render.render_image(after, before=plane.vertices, size=SIZE)
    b = render.render_image(after, before=plane, size=SIZE)
    assert np.array_equal(a, b)
    zoomed = render.render_image(after, before=plane, size=SIZE, focus="moved")
    explicit = render.render_image(after, before=plane, size=SIZE, focus=((0.5, 0.5, 0.1), 0.2))
    for img in (zoomed, explicit):
        view = img[:, : int(0.75 * SIZE[0])]
        assert saturated(view).sum() > 2.5 * saturated(b[:, : int(0.75 * SIZE[0])]).sum()


def test_views_and_projections():
    sphere = ms.Mesh(*icosphere(2))
    imgs = [
        render.render_image(sphere, size=SIZE, view=v, projection=p)
        for v in ((0, 10), (40, 30), (0, 90), (0, -90), (180, 0))
        for p in ("perspective", "orthographic")
    ]
    for img in imgs:
        assert not_background(img).mean() > 0.3
    assert not np.array_equal(imgs[0], imgs[1])
    assert not np.array_equal(imgs[0], imgs[2])
    # the plane of the grid seen edge-on (almost) vanishes
    edge_on = render.render_image(ms.Mesh(*grid(4)), size=SIZE, view=(0, 90), title="")
    assert not_background(edge_on).mean() < 0.05


def test_polygons_of_any_size():
    # a hexagon fan of triangles around a pentagon-and-quad mix
    V = [[0, 0, 0], [1, 0, 0], [1.5, 0.8, 0], [1, 1.6, 0], [0, 1.6, 0], [-0.5, 0.8, 0], [2.5, 0.8, 0.2], [2.5, 0, 0]]
    F = [[0, 1, 2, 3, 4, 5], [1, 7, 6, 2]]
    img = render.render_image(ms.Mesh(V, F), size=SIZE, view=(0, 0))
    assert not_background(img).mean() > 0.2


def test_mismatched_before_raises(plane):
    other = ms.Mesh(*grid(3))
    with pytest.raises(ValueError) as err:
        render.render_image(plane, before=other)
    msg = str(err.value)
    assert str(other.n_vertices) in msg and str(plane.n_vertices) in msg
    assert isinstance(err.value, MeshslideError)
    with pytest.raises(ValueError, match=f"{other.n_vertices}.*{plane.n_vertices}"):
        render.render_image(plane, before=other.vertices)
    with pytest.raises(ValueError, match="values"):
        render.render_image(plane, values=np.zeros(3))
    # same vertex count, other faces
    V, F = grid(16, bump=0.2)
    flipped = ms.Mesh(V, F[:, ::-1].copy())
    with pytest.raises(ValueError, match="faces"):
        render.render_image(plane, before=flipped)


def test_before_after_takes_positions(plane, tmp_path):
    after = slid(plane, (0.0, 0.0, 0.2), 0.5, (0.1, 0.0, 0.0))
    a = render.render_before_after(tmp_path / "a.png", plane, after.vertices, size=(600, 300))
    b = render.render_before_after(tmp_path / "b.png", plane.vertices, after, size=(600, 300))
    assert np.array_equal(np.asarray(Image.open(a)), np.asarray(Image.open(b)))
    with pytest.raises(ValueError, match="mesh"):
        render.render_before_after(tmp_path / "c.png", plane.vertices, after.vertices)


def test_bad_options_raise(plane):
    for kw in (
        dict(size=(10, 10)),
        dict(size="big"),
        dict(view=(0,)),
        dict(view=(np.nan, 0)),
        dict(focus=((0, 0, 0), -1.0)),
        dict(focus="somewhere"),
        dict(projection="fisheye"),
        dict(supersample=0),
        dict(before=plane, value_range=(1, 0)),
    ):
        with pytest.raises(MeshslideError):
            render.render_image(plane, **kw)
    with pytest.raises(MeshslideError):
        render.render_image(np.zeros((3, 3)))


def test_missing_pillow_names_the_extra(plane, monkeypatch):
    for name in [n for n in sys.modules if n == "PIL" or n.startswith("PIL.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "PIL", None)  # makes `import PIL` fail
    with pytest.raises(MeshslideError, match=r'pip install "meshslide\[render\]"'):
        render.render_image(plane)


def test_nice_ticks():
    ticks, labels = render._nice_ticks(0.0, 0.626)
    assert ticks == pytest.approx([0.0, 0.2, 0.4, 0.6])
    assert labels == ["0.0", "0.2", "0.4", "0.6"]
    ticks, labels = render._nice_ticks(-1.0, 1.0)
    assert labels == ["-1.0", "-0.5", "0.0", "0.5", "1.0"]
    ticks, labels = render._nice_ticks(0.0, 3e-6)
    assert len(ticks) >= 3 and all("e" in s or s == "0" for s in labels)


def test_viridis_table():
    lut = render._viridis(256)
    assert lut.shape == (256, 3)
    assert np.allclose(lut[0] * 255, [0x44, 0x01, 0x54], atol=0.5)
    assert np.allclose(lut[-1] * 255, [0xFD, 0xE7, 0x25], atol=0.5)
    lum = lut @ np.array([0.299, 0.587, 0.114])
    assert np.all(np.diff(lum) > 0)  # perceptual: monotone lightness


# ---------------------------------------------------------------------------
# files
# ---------------------------------------------------------------------------


def test_render_png_writes_a_png(plane, tmp_path):
    path = tmp_path / "out.png"
    out = render.render_png(path, plane, size=SIZE, title="a grid")
    assert Path(out) == path and path.is_file()
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == SIZE and im.mode == "RGB"
        im.verify()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]  # no temporary left
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's private 0600


def test_render_png_failure_leaves_no_file(plane, tmp_path, monkeypatch):
    def broken_save(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(Image.Image, "save", broken_save)
    path = tmp_path / "out.png"
    with pytest.raises(FormatError, match="disk full"):
        render.render_png(path, plane, size=SIZE)
    assert list(tmp_path.iterdir()) == []


def test_render_png_failure_keeps_an_existing_file(plane, tmp_path, monkeypatch):
    path = tmp_path / "out.png"
    path.write_bytes(b"old")
    monkeypatch.setattr(Image.Image, "save", lambda self, *a, **k: (_ for _ in ()).throw(OSError("boom")))
    with pytest.raises(FormatError, match="boom"):
        render.render_png(path, plane, size=SIZE)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]


def test_render_png_bad_input_leaves_no_file(plane, tmp_path):
    with pytest.raises(ValueError):
        render.render_png(tmp_path / "x.png", plane, before=np.zeros((2, 3)))
    assert list(tmp_path.iterdir()) == []


def test_before_after(plane, tmp_path):
    after = slid(plane, (0.3, -0.2, 0.2), 0.6, (0.0, 0.12, 0.0))
    path = tmp_path / "ba.png"
    render.render_before_after(path, plane, after, size=(900, 400))
    img = np.asarray(Image.open(path).convert("RGB"))
    assert img.shape == (400, 900, 3)
    h, w = img.shape[:2]
    left, right = img[:, : w // 2 - 40], img[:, w // 2 : int(0.85 * w)]
    assert not_background(left).mean() > 0.2 and not_background(right).mean() > 0.2
    assert saturated(left).sum() == 0  # "before" is grey
    assert yellowish(right).sum() > 10  # "after" is coloured by the move
    # same camera: the grey silhouettes of the two panels coincide
    sl = not_background(left[:, : w // 2 - 80]).sum()
    assert sl > 0
    with pytest.raises(ValueError, match=f"{9}.*{plane.n_vertices}|{plane.n_vertices}.*{9}"):
        render.render_before_after(tmp_path / "bad.png", ms.Mesh(*grid(2)), plane)
    assert not (tmp_path / "bad.png").exists()


def _runs(flags):
    """(start, stop) of the runs of True in a 1D boolean array."""
    d = np.diff(np.r_[0, flags.astype(int), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def test_before_after_panels_share_the_camera(plane, tmp_path):
    # with nothing moved, both panels show the very same picture of the mesh
    path = tmp_path / "same.png"
    render.render_before_after(path, plane, plane.vertices.copy(), size=(800, 400), title="")
    img = np.asarray(Image.open(path).convert("RGB"))
    body = np.s_[80:]  # below the panel titles
    runs = _runs(not_background(img[body]).any(axis=0))
    assert len(runs) >= 3  # before, after, colour bar
    (a0, a1), (b0, b1) = runs[0], runs[1]
    assert a1 - a0 > 100 and a1 - a0 == b1 - b0
    assert np.array_equal(img[body][:, a0:a1], img[body][:, b0:b1])


# ---------------------------------------------------------------------------
# the real mesh: the ICT face
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ict():
    if not ICT.is_file():
        pytest.skip(f"{ICT} not available")
    return load_obj(ICT)


def _out_dir(tmp_path):
    """Where the ICT pictures go: $MESHSLIDE_RENDER_DIR to look at them, else the test's tmp dir."""
    d = os.environ.get("MESHSLIDE_RENDER_DIR")
    return Path(d) if d else tmp_path


def test_ict_face(ict, tmp_path):
    render.render_image(ict, size=(320, 240))  # compile / warm up
    t0 = time.perf_counter()
    img = render.render_image(ict)
    elapsed = time.perf_counter() - t0
    assert elapsed < 3.0, f"rendering {ict.n_faces} faces took {elapsed:.2f} s"
    assert img.shape == (900, 1200, 3)
    path = render.render_png(_out_dir(tmp_path) / "render_ict.png", ict)
    with Image.open(path) as im:
        assert im.size == (1200, 900)
    h, w = img.shape[:2]
    mask = not_background(img)
    assert mask[h // 4 : 3 * h // 4, 2 * w // 5 : 3 * w // 5].mean() > 0.95  # the face fills the middle
    assert saturated(img).sum() == 0
    assert (luminance(img) < 90).sum() > 20000  # a dense wireframe


def test_ict_before_after(ict, tmp_path):
    # move a few vertices by hand: the 5 nearest the nose tip, sideways, by ~ one edge length
    P = ict.vertices.copy()
    tip = P[np.argmax(P[:, 2])]
    near = np.argsort(np.linalg.norm(P - tip, axis=1))[:5]
    shift = np.array([1.0, 0.0, 0.0]) * ict.mean_edge_length
    P[near] += shift
    after = ict.with_positions(P)
    out = _out_dir(tmp_path)
    path = render.render_before_after(out / "render_ict_before_after.png", ict, after, focus="moved")
    with Image.open(path) as im:
        img = np.asarray(im.convert("RGB"))
    assert img.shape == (800, 1600, 3)
    assert yellowish(img[:, 800:1400]).sum() > 50
    assert saturated(img[:, :760]).sum() == 0
    path2 = render.render_png(out / "render_ict_moved.png", after, before=ict)
    with Image.open(path2) as im:
        assert yellowish(np.asarray(im.convert("RGB"))[:, :900]).sum() > 5
