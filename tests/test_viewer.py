"""The brush (``meshslide.viewer``): its logic as plain calls, then the page in a real browser.

The first part needs neither viser nor a browser: picking, the session's press /
drag / release / undo / redo / save, the serialising worker, the pattern and the
chunked layout.  The second part serves the page with viser and drives Debian's
Chromium through Playwright (``executable_path=shutil.which("chromium")``; no browser
is ever downloaded): the page loads, the mesh is drawn, a scripted click and drag move
the vertices on the server and they stay on the surface, undo restores them exactly,
and a failure shows a message on the page while the server goes on.  Those tests skip,
saying why, where viser, Playwright or Chromium is missing.

``python tests/test_viewer.py screenshot docs/images/brush.png`` writes the README's
picture of the tool in use.
"""

from __future__ import annotations

import shutil
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import meshslide as ms
from meshes import plane_grid, quad_sphere
from meshslide.viewer import BrushSession, ModeUnavailable, Worker, _apply, cast_ray, fan_triangles, mode_available
from meshslide.viewer.pattern import face_classes
from meshslide.viewer.scene import Layout

DATA = Path(__file__).parent / "data"


def grid(n=20, kind="quad"):
    V, F = plane_grid(n, n, size=2.0, kind=kind)
    return ms.Mesh(V, F)


def sphere(n=12):
    V, F = quad_sphere(n)
    return ms.Mesh(V, F)


# --------------------------------------------------------------------------- picking


def test_fan_triangles_cover_mixed_faces():
    mesh = ms.Mesh(np.random.default_rng(0).random((7, 3)), [[0, 1, 2], [0, 2, 3, 4], [0, 4, 5, 6, 1]])
    tris, tf = fan_triangles(mesh.face_offsets, mesh.face_vertices)
    assert tris.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5], [0, 5, 6], [0, 6, 1]]
    assert tf.tolist() == [0, 1, 1, 2, 2, 2]


def test_cast_ray_hits_the_nearest_triangle_from_either_side_and_misses_cleanly():
    s = sphere()
    tris, _ = fan_triangles(s.face_offsets, s.face_vertices)
    hit = cast_ray(s.vertices, tris, [0.1, 0.2, 5.0], [0, 0, -1])
    assert hit is not None
    k, dist, u, v = hit
    a, b, c = s.vertices[tris[k]]
    p = (1 - u - v) * a + u * b + v * c
    assert p[2] > 0.9 and np.allclose(p[:2], [0.1, 0.2]) and np.isclose(dist, 5.0 - p[2])
    inside = cast_ray(s.vertices, tris, [0, 0, 0], [0, 0, 1])  # a back face, from inside
    assert inside is not None and 0.95 < inside[1] <= 1.0
    assert cast_ray(s.vertices, tris, [3, 3, 5], [0, 0, -1]) is None  # beside it
    assert cast_ray(s.vertices, tris, [0, 0, 5], [0, 0, 1]) is None  # pointing away
    with pytest.raises(ValueError, match="non-zero direction"):
        cast_ray(s.vertices, tris, [0, 0, 5], [0, 0, 0])


def test_picking_takes_the_vertex_nearest_the_hit_and_is_fast_on_50k_faces():
    m = grid(160)  # 25,600 quads = 51,200 triangles
    s = BrushSession(m)
    P = m.vertices
    target = P[int(np.argmin(np.linalg.norm(P - [0.31, -0.42, 0], axis=1)))]
    pick = s.cast(target + [0.004, -0.003, 1.0], [0, 0, -1])
    assert np.allclose(pick.point, target + [0.004, -0.003, 0])
    assert np.array_equal(P[pick.vertex], target)
    t0 = time.perf_counter()
    for _ in range(5):
        s.cast([0.2, 0.1, 1.0], [0.05, 0.0, -1.0])
    assert (time.perf_counter() - t0) / 5 < 0.5  # generous: a click must feel instant (~20 ms here)


# --------------------------------------------------------------------------- the session


def test_a_long_brush_session_never_leaves_the_original_sphere():
    """Ten strokes over the same spot: every committed vertex stays where its sliding map
    to the original mesh says (ms.Strokes), instead of sinking stroke by stroke."""
    m = sphere(12)
    s = BrushSession(m, radius=0.6)
    for k in range(10):
        angle = 0.7 * k
        assert s.press([0.0, 0.0, 3.0], [0, 0, -1]) is not None
        s.drag([0.12 * np.cos(angle), 0.12 * np.sin(angle), 0.0])
        assert s.release()
    P = s.mesh.vertices
    assert np.array_equal(m.evaluate(s.strokes.face, s.strokes.face_coords), P)
    assert np.abs(P - m.vertices).max() > 0.05
    # Within the original faces' own distance from the unit sphere, not below it.
    assert (np.linalg.norm(P, axis=1) - 1).min() >= (np.linalg.norm(m.evaluate(
        np.arange(m.n_faces), np.full((m.n_faces, 2), 0.5)), axis=1) - 1).min() - 1e-12


def test_press_drag_release_undo_redo_are_exact():
    m = grid(24)
    s = BrushSession(m, radius=0.5)
    P0 = m.vertices.copy()
    pick = s.press([0.05, 0.0, 2.0], [0, 0, -1])
    assert pick is not None and s.pressed and s.space.n_active > 10
    space = s.space
    a = s.drag([0.05, 0.0, 0.0])
    b = s.drag([0.10, 0.02, 0.3])  # the normal part is dropped
    assert s.space is space  # drags never rebuild the space
    assert not np.array_equal(a.positions, b.positions)
    # On the surface: the sliding map reproduces the positions on the input mesh.
    res = b.result
    assert np.allclose(m.evaluate(res.face, res.face_coords), b.positions[res.active])
    assert np.allclose(b.positions[:, 2], 0.0)
    inactive = np.setdiff1d(np.arange(m.n_vertices), res.active)
    assert np.array_equal(b.positions[inactive], P0[inactive])
    assert s.release() and not s.pressed and s.can_undo and not s.can_redo
    slid = s.mesh.vertices.copy()
    # The commit takes the preview back onto the original surface (ms.Strokes): on the
    # flat grid that changes it by rounding only, and the sliding map is to the original.
    assert np.abs(slid - b.positions).max() <= 1e-12
    assert np.array_equal(m.evaluate(s.strokes.face, s.strokes.face_coords), slid)
    # A second stroke on the slid mesh, then undo twice and redo twice: exact arrays.
    s.press([-0.2, 0.1, 2.0], [0, 0, -1])
    s.drag([0.0, 0.07, 0.0])
    s.release()
    twice = s.mesh.vertices.copy()
    assert s.undo() and np.array_equal(s.mesh.vertices, slid)
    assert s.undo() and np.array_equal(s.mesh.vertices, P0)
    assert not s.undo()
    assert s.redo() and np.array_equal(s.mesh.vertices, slid)
    assert s.redo() and np.array_equal(s.mesh.vertices, twice)
    assert not s.redo()
    # A new commit clears redo.
    s.undo()
    s.press([0.3, 0.3, 2.0], [0, 0, -1])
    s.drag([0.03, 0, 0])
    s.release()
    assert not s.can_redo


def test_release_without_a_move_commits_nothing_and_cancel_drops_the_preview():
    m = grid(12)
    s = BrushSession(m, radius=0.4)
    s.press([0, 0, 1], [0, 0, -1])
    assert not s.release() and not s.can_undo
    s.press([0, 0, 1], [0, 0, -1])
    s.drag([0.05, 0, 0])
    s.cancel()
    assert not s.pressed and np.array_equal(s.mesh.vertices, m.vertices)
    assert s.press([5, 5, 1], [0, 0, -1]) is None and not s.pressed  # a miss changes nothing


def test_the_session_refuses_bad_settings_and_a_drag_before_press():
    m = grid(8)
    with pytest.raises(ValueError, match="radius"):
        BrushSession(m, radius=-1)
    with pytest.raises(ValueError, match="unknown falloff"):
        BrushSession(m, falloff="wobbly")
    s = BrushSession(m)
    with pytest.raises(ValueError, match="unknown brush mode"):
        s.set_mode("twist")
    with pytest.raises(ValueError, match="drag before press"):
        s.drag([0.1, 0, 0])
    with pytest.raises(ValueError, match="radius"):
        s.set_radius(float("nan"))


@pytest.mark.parametrize("mode", ["gather", "spread"])
def test_gather_and_spread_go_through_the_engine_or_say_they_are_unavailable(mode):
    m = grid(24)
    s = BrushSession(m, radius=0.6, mode=mode)
    s.press([0.0, 0.0, 1.0], [0, 0, -1])
    h = s.space.handle
    if not mode_available(mode):
        with pytest.raises(ModeUnavailable, match="displace_radial"):
            s.drag([0.05, 0, 0])
        return
    upd = s.drag([0.05, 0.0, 0.0])
    res = upd.result
    P = m.vertices
    before = np.linalg.norm(P[res.active] - P[h], axis=1)
    after = np.linalg.norm(upd.positions[res.active] - P[h], axis=1)
    moved = np.abs(after - before) > 1e-9
    assert moved.any()
    assert np.all(after[moved] < before[moved]) if mode == "gather" else np.all(after[moved] > before[moved])


def test_apply_refuses_an_unknown_mode_and_an_engine_without_radial():
    class Space:  # an engine without displace_radial
        def displace(self, d):
            return "slid"

    assert _apply(Space(), [0, 0, 0], "slide") == "slid"
    with pytest.raises(ModeUnavailable):
        _apply(Space(), [1, 0, 0], "gather")
    with pytest.raises(ValueError, match="unknown brush mode"):
        _apply(Space(), [1, 0, 0], "twist")


def test_save_writes_the_committed_mesh(tmp_path):
    m = grid(10)
    s = BrushSession(m, radius=0.5)
    s.press([0, 0, 1], [0, 0, -1])
    s.drag([0.04, 0.01, 0])
    s.release()
    out = s.save(tmp_path / "slid.obj")
    back = ms.load(out)
    assert np.allclose(back.vertices, s.mesh.vertices) and back.n_faces == m.n_faces


# --------------------------------------------------------------------------- the worker


def test_worker_serialises_latest_drag_wins_and_commits_the_final_drag():
    m = grid(24)
    s = BrushSession(m, radius=0.5)
    frames = []
    w = Worker(s, on_frame=frames.append, smoothing=0.0, max_rate=0).start()
    try:
        w.submit(lambda ss: ss.press([0, 0, 1], [0, 0, -1]))
        # Many threads posting drags at once: only the latest of those not yet begun runs.
        def post(k):
            for j in range(50):
                w.drag([0.001 * j, 0.0005 * k, 0])

        ts = [threading.Thread(target=post, args=(k,)) for k in range(4)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        final = np.array([0.06, 0.02, 0.0])
        assert w.release(final).result(30) is True
        assert len(frames) < 200  # drags were coalesced
        exact = BrushSession(m, radius=0.5)
        exact.press([0, 0, 1], [0, 0, -1])
        assert np.array_equal(s.mesh.vertices, exact.drag(final).positions)
        # Drags with no press behind them are dropped, not run.
        n = len(frames)
        w.drag([0.1, 0, 0])
        assert w.wait_idle() and len(frames) == n
    finally:
        w.stop()


def test_worker_eases_toward_the_latest_drag_with_exact_frames():
    m = grid(16)
    s = BrushSession(m, radius=0.6)
    frames = []
    w = Worker(s, on_frame=frames.append, smoothing=0.02, max_rate=200).start()
    try:
        w.submit(lambda ss: ss.press([0, 0, 1], [0, 0, -1]))
        w.drag([0.08, 0.0, 0.0])
        time.sleep(0.4)
        w.wait_idle()
        assert len(frames) >= 3  # several real frames between two pointer events
        h = s.space.handle
        xs = [f.positions[h, 0] for f in frames]
        assert np.all(np.diff(xs) >= -1e-12) and np.isclose(xs[-1], m.vertices[h, 0] + 0.08)
    finally:
        w.stop()


def test_a_failed_slide_is_reported_and_the_worker_goes_on():
    m = grid(12)
    s = BrushSession(m, radius=0.4)
    errors = []
    w = Worker(s, on_error=errors.append, smoothing=0.0, max_rate=0).start()
    try:
        w.submit(lambda ss: ss.press([0, 0, 1], [0, 0, -1]))
        w.drag([np.nan, 0, 0])
        w.wait_idle()
        assert errors and "finite" in errors[-1]
        fut = w.submit(lambda ss: 1 / 0)
        assert isinstance(fut.exception(10), ZeroDivisionError) and "ZeroDivisionError" in errors[-1]
        assert w.release([0.03, 0, 0]).result(10) is True  # still working
    finally:
        w.stop()


# --------------------------------------------------------------------------- pattern and layout


def test_pattern_uses_uvs_when_present_and_positions_otherwise():
    from meshslide.data import ict_face

    face = ict_face()
    c = face_classes(face)
    assert c.shape == (face.n_faces,) and set(np.unique(c)) == {0, 1}
    assert 0.3 < c.mean() < 0.7
    g = face_classes(grid(30))
    assert set(np.unique(g)) == {0, 1}


def test_layout_draws_every_triangle_and_edge_once_and_finds_the_touched_chunks():
    m = sphere(16)
    lay = Layout(m, face_classes(m), chunk_faces=200)
    assert len(lay.chunks) > 4
    tris, _ = fan_triangles(m.face_offsets, m.face_vertices)
    drawn = np.concatenate([p.vertices[p.faces.astype(np.int64)] for p in lay.parts])
    assert drawn.shape == tris.shape and np.array_equal(np.sort(np.sort(drawn, 1), 0), np.sort(np.sort(tris, 1), 0))
    edges = np.concatenate([w.vertices[w.faces[:, :2].astype(np.int64)] for w in lay.wires])
    keys = np.sort(edges, 1)
    assert np.unique(keys, axis=0).shape[0] == keys.shape[0] == m.n_corners // 2
    active = np.flatnonzero(m.vertices[:, 2] > 0.95)
    parts, wires = lay.touched(active)
    held = np.zeros(m.n_vertices, bool)
    for i in parts:
        held[lay.parts[i].vertices] = True
    assert held[active].all() and len(parts) < len(lay.parts)


# --------------------------------------------------------------------------- the page (viser)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_the_server_listens_on_loopback_and_reports_failures_on_the_page(tmp_path):
    pytest.importorskip("viser", reason="the brush needs viser: pip install 'meshslide[viewer]'")
    from meshslide.viewer import serve

    app = serve(grid(10), port=_free_port(), smoothing=0.0)
    try:
        assert app.host == "127.0.0.1" and app.url.startswith("http://127.0.0.1:")
        with socket.create_connection(("127.0.0.1", app.port), timeout=5):
            pass
        fut = app.worker.submit(app._do_save, str(tmp_path / "no" / "such" / "dir" / "x.obj"))
        assert fut.exception(10) is not None
        assert app.message.startswith("**Error:**")
        assert app.worker.submit(app._do_save, str(tmp_path / "ok.obj")).result(10).exists()  # still serving
    finally:
        app.stop()


CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _browser_or_skip():
    pytest.importorskip("viser", reason="the brush needs viser: pip install 'meshslide[viewer]'")
    pytest.importorskip("playwright.sync_api", reason="the browser tests need the playwright package (pip)")
    exe = shutil.which("chromium")
    if exe is None:
        pytest.skip("no Chromium: the browser tests use Debian's (apt-get install chromium); none is downloaded")
    return exe


def _wait(cond, timeout=30.0, step=0.05):
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if cond():
            return True
        time.sleep(step)
    return cond()


class _Page:
    """A served brush and a Chromium page on it."""

    def __init__(self, mesh, exe, *, size=(960, 600), **options):
        from playwright.sync_api import sync_playwright

        from meshslide.viewer import serve

        self.app = serve(mesh, port=_free_port(), **options)
        self._pw = sync_playwright().start()
        self._profile = tempfile.TemporaryDirectory()
        try:
            self.context = self._pw.chromium.launch_persistent_context(
                self._profile.name, executable_path=exe, headless=True, args=CHROMIUM_ARGS,
                viewport={"width": size[0], "height": size[1]})
            self.page = self.context.new_page()
            self.page.goto(self.app.url)
            self.page.wait_for_selector("canvas", timeout=30000)
        except BaseException:
            self.close()
            raise

    def canvas_box(self):
        return self.page.locator("canvas").first.bounding_box()

    def pixels(self) -> np.ndarray:
        import io

        from PIL import Image

        b = self.canvas_box()
        png = self.page.screenshot(clip=b)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)

    def close(self):
        for step in (lambda: self.context.close(), self._pw.stop, self.app.stop, self._profile.cleanup):
            try:
                step()
            except Exception:  # noqa: BLE001 - best effort teardown
                pass


@pytest.fixture(scope="module")
def browser_page():
    exe = _browser_or_skip()
    pytest.importorskip("PIL", reason="the pixel check needs Pillow")
    mesh = ms.load(DATA / "spot_quadrangulated.obj")
    page = _Page(mesh, exe, smoothing=0.0, max_rate=5.0)  # software WebGL: few frames, or the page lags
    yield page
    page.close()


def _teal(px: np.ndarray) -> np.ndarray:
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return (b > r + 25) & (g > r + 15)


def test_the_page_loads_and_draws_the_mesh(browser_page):
    assert _wait(lambda: len(browser_page.app.server.get_clients()) == 1, 20)

    def drawn():
        px = browser_page.pixels()
        return _teal(px).mean() > 0.01 and (px.sum(axis=2) < 600).mean() > 0.05

    assert _wait(drawn, 40, 0.5), "the checkered mesh never appeared on the canvas"
    assert browser_page.page.get_by_text("Brush radius").count() >= 1


def test_a_click_and_a_drag_slide_the_vertices_on_the_server_and_undo_restores_them(browser_page):
    app, page = browser_page.app, browser_page.page
    s = app.session
    P0 = s.mesh.vertices.copy()
    original = s.mesh
    b = browser_page.canvas_box()
    cx, cy = b["x"] + b["width"] / 2, b["y"] + b["height"] / 2
    # Click: the handle under the pointer, cast on the server's geometry.
    page.mouse.click(cx, cy)
    assert _wait(lambda: app.selected is not None, 30), "the click picked no handle"
    # Drag on the mesh: mouse-down builds the space, the moves displace, mouse-up commits.
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 10, cy - 25, steps=3)
    page.mouse.move(cx + 20, cy - 50, steps=3)
    page.mouse.up()
    assert _wait(lambda: s.can_undo, 40), f"the drag committed nothing ({app.message})"
    app.wait_idle()
    slid = s.mesh.vertices.copy()
    moved = np.flatnonzero(np.any(slid != P0, axis=1))
    assert moved.size > 0
    upd = app.last_update
    res = upd.result
    assert np.array_equal(slid, upd.positions)  # the commit is the last frame, exactly
    assert np.isin(moved, res.active).all()
    # They stay on the surface: the sliding map on the mesh as it was reproduces them.
    assert np.allclose(original.evaluate(res.face, res.face_coords), slid[res.active], atol=1e-12)
    assert "active vertices" in page.inner_text("body")  # the per-update figures are shown
    # Undo (the page's button) restores the exact positions; redo brings the slide back.
    page.get_by_role("button", name="Undo").click()
    assert _wait(lambda: np.array_equal(s.mesh.vertices, P0), 20), "undo did not restore the positions"
    page.get_by_role("button", name="Redo").click()
    assert _wait(lambda: np.array_equal(s.mesh.vertices, slid), 20), "redo did not bring the slide back"


def test_the_brush_key_and_a_failure_message_on_the_page(browser_page, tmp_path):
    app, page = browser_page.app, browser_page.page
    r0 = app.session.radius
    page.locator("canvas").first.focus()
    page.keyboard.press("b")
    assert _wait(lambda: app.session.radius > r0 * 1.1, 15), "the B key did not grow the brush"
    box = page.get_by_text("Save to", exact=True).locator("xpath=following::input[1]")
    box.fill(str(tmp_path / "no" / "such" / "folder" / "x.obj"))
    page.keyboard.press("Enter")
    page.get_by_role("button", name="Save").click()
    assert _wait(lambda: "Error" in page.inner_text("body"), 20), "a failed save showed no message"
    box.fill(str(tmp_path / "ok.obj"))
    page.keyboard.press("Enter")
    page.get_by_role("button", name="Save").click()
    assert _wait(lambda: (tmp_path / "ok.obj").exists(), 20), "the server stopped serving after a failure"


# --------------------------------------------------------------------------- the README's picture


def screenshot(path, mesh_path=None):
    """Serve the ICT face, slide the skin above the nose up with a scripted drag, and save a picture."""
    exe = shutil.which("chromium")
    if exe is None:
        raise SystemExit("no chromium (apt-get install chromium)")
    from meshslide.data import ict_face

    mesh = ms.load(mesh_path) if mesh_path else ict_face()
    P = mesh.vertices
    lo, hi = P.min(axis=0), P.max(axis=0)
    look = np.array([(lo[0] + hi[0]) / 2 + 0.08 * (hi[0] - lo[0]), lo[1] + 0.80 * (hi[1] - lo[1]), hi[2]])
    camera = (look + [0.0, 0.0, 0.42 * (hi[1] - lo[1])], look)
    p = _Page(mesh, exe, size=(1280, 760), smoothing=0.0, max_rate=4.0, radius=3.2, camera=camera)
    try:
        app, page = p.app, p.page
        _wait(lambda: _teal(p.pixels()).mean() > 0.05, 60, 1.0)
        page.evaluate("""() => { for (const el of document.querySelectorAll('[class*="Notification-root"]'))
            if (el.textContent.includes('Software WebGL')) el.style.visibility = 'hidden'; }""")
        b = p.canvas_box()
        cx, cy = b["x"] + 0.5 * b["width"], b["y"] + 0.5 * b["height"]
        page.mouse.click(cx, cy)
        _wait(lambda: app.selected is not None, 30)
        page.mouse.move(cx, cy)
        page.mouse.down()
        for k in range(1, 7):
            page.mouse.move(cx + 2 * k, cy - 16 * k, steps=2)
        page.mouse.up()
        _wait(lambda: app.session.can_undo, 60)
        app.wait_idle()
        time.sleep(4.0)
        page.screenshot(path=str(path))
        print(f"wrote {path}: {app.message}")
    finally:
        p.close()


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "screenshot":
        screenshot(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
    else:
        raise SystemExit("usage: python tests/test_viewer.py screenshot OUT.png [MESH]")
