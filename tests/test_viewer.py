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
from meshslide.viewer.footprint import level_segments, region_distance
from meshslide.viewer.pattern import face_classes
from meshslide.viewer.scene import Layout, MeshView
from meshslide.viewer.session import AMOUNT_CAP, drag_amount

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
    assert (time.perf_counter() - t0) / 5 < 0.5  # generous, against a cast that walks faces one by one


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
    s = BrushSession(m, radius=0.5, fold_free=False)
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


def test_the_fold_free_brush_turns_no_face_over_where_the_paper_s_map_folds():
    """A drag to 3 r in 30 frames on a plane grid: the flow (the default) leaves no face
    turned over, the paper's map folds many; both stay on the surface, the release
    commits the last frame exactly, and a cancel leaves the committed mesh."""
    m = grid(30)
    r = 0.4
    out = {}
    for fold_free in (True, False):
        s = BrushSession(m, radius=r, fold_free=fold_free)
        assert s.fold_free is fold_free
        s.press([0.0, 0.0, 1.0], [0, 0, -1])
        h = s.space.handle
        for k in range(1, 31):
            upd = s.drag([0.1 * k * r, 0.0, 0.0])
        res = upd.result
        assert np.allclose(m.evaluate(res.face, res.face_coords), upd.positions[res.active], atol=1e-12)
        out[fold_free] = res.quality()["flipped_faces"].size
        P = upd.positions.copy()
        assert s.release() and np.array_equal(s.mesh.vertices, P)
        assert np.array_equal(m.evaluate(s.strokes.face, s.strokes.face_coords), s.mesh.vertices)
        if fold_free:
            # The handle travels along the drag, most of the way: the flow's guard holds it
            # back where the grid's faces ahead of it would turn over (0.8 of 3 r here; one
            # flow of the whole drag: 0.74).
            moved = P[h] - m.vertices[h]
            assert 0.6 * 3 * r < moved[0] <= 3 * r + 1e-12 and abs(moved[1]) < 1e-9
            s.press([0.3, 0.3, 1.0], [0, 0, -1])
            s.drag([0.2, 0.1, 0.0])
            s.cancel()
            assert np.array_equal(s.mesh.vertices, P)
    assert out[True] == 0 and out[False] > 5, out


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
    P = m.vertices
    strengths = []
    for d in ([0.05, 0.0, 0.0], [0.3, 0.0, 0.0], [5.0, 0.0, 0.0], [50.0, 0.0, 0.0]):  # far beyond the radius too
        upd = s.drag(d)
        res = upd.result
        before = np.linalg.norm(P[res.active] - P[h], axis=1)
        after = np.linalg.norm(upd.positions[res.active] - P[h], axis=1)
        moved = np.abs(after - before) > 1e-9
        assert moved.any()
        assert np.all(after[moved] < before[moved]) if mode == "gather" else np.all(after[moved] > before[moved])
        strengths.append(np.abs(after - before).max())
    # Stronger with the drag up to one brush radius, then capped: the same slide.
    assert strengths[0] < strengths[1] < strengths[2] and strengths[2] == strengths[3]


def test_a_fold_free_gather_drag_turns_no_face_over_where_the_papers_does():
    """On the ICT head, by the eye's rim, a gather drag of the strongest amount folds faces
    with the paper's map; fold-free (the brush's default) none turns over, the stroke
    commits onto the original surface and undo restores exactly."""
    m = ms.load(DATA / "generic_neutral_mesh.obj")
    h = int(np.argmin(np.linalg.norm(m.vertices - [2.965, 2.487, 9.850], axis=1)))
    r = 8 * m.mean_edge_length
    folds = {}
    for fold_free in (False, True):
        s = BrushSession(m, radius=r, mode="gather", fold_free=fold_free)
        s.press_vertex(h)
        upd = s.drag([2 * r, 0.0, 0.0])  # capped at AMOUNT_CAP
        folds[fold_free] = upd.result.quality()["flipped_faces"].size
        assert s.release()
        assert np.array_equal(m.evaluate(s.strokes.face, s.strokes.face_coords), s.mesh.vertices)
        assert s.undo() and np.array_equal(s.mesh.vertices, m.vertices)
    assert folds[False] > 0 and folds[True] == 0


def test_a_drag_is_a_gather_amount_below_one_a_fraction_of_the_radius():
    n = np.array([0.0, 0.0, 1.0])
    assert drag_amount([0.2, 0.0, 7.0], n, 0.8) == pytest.approx(0.25)  # the normal part is dropped
    assert drag_amount([0.0, -0.4, 0.0], n, 0.8) == pytest.approx(0.5)
    assert drag_amount([80.0, 0.0, 0.0], n, 0.8) == AMOUNT_CAP < 1.0
    with pytest.raises(ValueError, match="finite"):
        drag_amount([np.nan, 0.0, 0.0], n, 0.8)


def test_the_region_is_the_ball_or_over_the_surface():
    """On a folded strip (two sheets 0.1 apart) the ball takes in the other sheet; the
    surface region does not."""
    V, F = plane_grid(30, 12, size=3.0)
    V = np.array(V, dtype=np.float64)
    x = V[:, 0]
    V = np.where((x > 0)[:, None], np.stack([-x + 0.001, V[:, 1], np.full_like(x, 0.1)], axis=1),
                 np.stack([x, V[:, 1], np.zeros_like(x)], axis=1))
    m = ms.Mesh(V, F)
    h = int(np.argmin(np.linalg.norm(m.vertices - [-0.75, 0.0, 0.0], axis=1)))
    counts = {}
    for region in ("ball", "surface"):
        s = BrushSession(m, radius=0.4, region=region)
        s.press_vertex(h)
        assert s.space.region == region
        counts[region] = (m.vertices[s.space.active, 2] > 0.05).sum()
    assert counts["ball"] > 0 and counts["surface"] == 0
    s = BrushSession(m)
    with pytest.raises(ValueError, match="unknown region 'disc'"):
        s.set_region("disc")


def test_apply_refuses_an_unknown_mode_and_an_engine_without_radial():
    class Space:  # an engine without displace_radial
        def displace(self, d):
            return "slid"

    assert _apply(Space(), [0, 0, 0], "slide") == "slid"
    with pytest.raises(ModeUnavailable):
        _apply(Space(), [1, 0, 0], "gather", 0.5)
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
    s = BrushSession(m, radius=0.5, fold_free=False)  # the paper's slide: a frame is a function of d alone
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
        exact = BrushSession(m, radius=0.5, fold_free=False)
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
    s = BrushSession(m, radius=0.6, fold_free=False)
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


def test_a_press_moves_the_triangles_with_an_active_corner_into_a_patch_sized_by_the_brush():
    m = sphere(24)
    lay = Layout(m, face_classes(m), chunk_faces=100_000)  # one chunk: it would be sent whole
    tris = lay.triangles
    sizes = []
    for r in (0.2, 0.4):
        active = np.flatnonzero(np.linalg.norm(m.vertices - [0, 0, 1], axis=1) < r)
        patch = lay.patch(active)
        hot = np.isin(tris, active).any(axis=1)
        # The kept faces and the patch hold every triangle once; the patch exactly the hot ones.
        kept = np.concatenate([lay.parts[i].vertices[f.astype(np.int64)] for i, f in patch.kept]
                              + [p.vertices[p.faces.astype(np.int64)] for i, p in enumerate(lay.parts)
                                 if i not in dict(patch.kept)])
        moving = np.concatenate([v[f.astype(np.int64)] for _, v, f in patch.colours])
        key = lambda t: np.sort(np.sort(t, 1), 0)  # noqa: E731
        assert np.array_equal(key(moving), key(tris[hot]))
        assert np.array_equal(key(np.concatenate([kept, moving])), key(tris))
        wv, wf = patch.wire
        edges = np.sort(wv[wf[:, :2].astype(np.int64)], 1)
        assert np.isin(edges, active).any(axis=1).all()
        sizes.append((active.size, patch.n_positions))
    (a1, n1), (a2, n2) = sizes
    assert a2 > 3 * a1 and 0.7 < (n2 / a2) / (n1 / a1) < 1.3  # the frame's size follows the brush
    assert n2 < 0.5 * sum(p.vertices.size for p in lay.parts)


class _Node:
    """A scene node as MeshView uses it: what was last sent, kept."""

    def __init__(self, vertices, faces, **_):
        self.vertices, self.faces, self.visible, self.removed = vertices, faces, True, False

    def remove(self):
        self.removed = True


class _Scene:
    def __init__(self):
        self.nodes = []

    def add_mesh_simple(self, name, vertices, faces, **kw):
        self.nodes.append(_Node(vertices, faces, **kw))
        return self.nodes[-1]


def test_the_patch_travels_with_the_region_and_the_release_restores_every_chunk_it_left():
    m = sphere(24)
    P0 = m.vertices
    lay = Layout(m, face_classes(m), chunk_faces=400)
    view = MeshView(_Scene(), lay, P0, m.vertex_normals, lift=0.0)
    first = np.flatnonzero(np.linalg.norm(P0 - [0, 0, 1], axis=1) < 0.4)
    view.begin(first, P0, m.vertex_normals)
    # A drag moves the first region, then the patch travels to a second one far from it:
    # the chunks the first patch took from are drawn whole again at the moved positions.
    P1 = P0.copy()
    P1[first] *= 1.01
    second = np.flatnonzero(np.linalg.norm(P0 - [1, 0, 0], axis=1) < 0.4)
    sent = view.move(second, P1, m.vertex_normals)
    assert sent > 0 and view.covers(second) and not view.covers(first)
    taken = {i for i, _ in view.patch.kept}
    left = [i for i, p in enumerate(lay.parts) if np.isin(first, p.vertices).any() and i not in taken]
    assert left
    for i in left:
        assert np.array_equal(view.mesh_handles[i].faces, lay.parts[i].faces)
    for i, p in enumerate(lay.parts):  # what a chunk draws is where the vertices are
        assert np.array_equal(view.mesh_handles[i].vertices, P1[p.vertices].astype(np.float32))
    # Esc or the release: every chunk either patch took from shows the positions given.
    view.end(P0, m.vertex_normals)
    assert view.patch is None
    for part, h in zip(lay.parts, view.mesh_handles):
        assert np.array_equal(h.vertices, P0[part.vertices].astype(np.float32))
        assert np.array_equal(h.faces, part.faces)


def test_the_footprint_is_the_region_rim_on_the_surface():
    m = sphere(24)
    P = m.vertices
    tris, _ = fan_triangles(m.face_offsets, m.face_vertices)
    h = int(np.argmax(P[:, 2]))
    r = 0.5
    for region in ("ball", "surface"):
        dist = region_distance(m, P, h, r, region)
        pts, nrm = level_segments(P, m.vertex_normals, tris, dist - r)
        assert pts.shape[0] > 30 and np.allclose(np.linalg.norm(nrm, axis=2), 1.0)
        q = pts.reshape(-1, 3)
        # On the mesh (a chord of the unit sphere: within the faces' sag of it) ...
        assert np.all(np.linalg.norm(q, axis=1) < 1.0 + 1e-9)
        assert np.all(np.linalg.norm(q, axis=1) > 0.99)
        # ... and at the region's distance from the handle, in 3D or over the sphere.
        d3 = np.linalg.norm(q - P[h], axis=1)
        along = 2 * np.arcsin(np.clip(d3 / 2, 0, 1))
        got = d3 if region == "ball" else along
        assert np.abs(got - r).max() < 0.05 * r, region
    # Beyond the mesh's reach, nothing is drawn.
    assert level_segments(P, m.vertex_normals, tris, np.linalg.norm(P - P[h], axis=1) - 5.0)[0].shape == (0, 2, 3)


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


def test_presses_wait_for_the_kernels_and_the_page_says_so():
    pytest.importorskip("viser", reason="the brush needs viser: pip install 'meshslide[viewer]'")
    from meshslide.viewer import serve

    class Compiling:  # a warm-up still under way
        done = ready = False
        error = None
        message = "compiling kernels 3/12: charts"

        def wait(self, timeout=None):
            time.sleep(min(timeout or 0.0, 0.05))
            return False

    app = serve(grid(10), port=_free_port(), smoothing=0.0)
    try:
        assert app.warm.wait(900)
        app.warm = Compiling()
        assert app.worker.submit(app._do_press, np.array([0.0, 0.0, 2.0]), np.zeros(3)).result(30) is None
        assert not app.session.pressed and app.message.startswith("compiling kernels 3/12")
        app.warm = ms.warm_up()  # done: presses go through
        assert app.worker.submit(app._do_press, np.array([0.0, 0.0, 2.0]), np.zeros(3)).result(60) is not None
        assert app.session.pressed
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
            # Software WebGL on two cores shared with other work: a screenshot can take
            # longer than Playwright's default 30 s.
            self.page.set_default_timeout(180000)
            self.page.goto(self.app.url)
            self.page.wait_for_selector("canvas", timeout=30000)
            self.app.warm.wait(900)  # the page refuses presses while the kernels compile
        except BaseException:
            self.close()
            raise

    def canvas_box(self):
        """The 3D view's canvas: the largest on the page (viser may add small ones)."""
        return self.page.evaluate("""() => {
            let best = null;
            for (const c of document.querySelectorAll('canvas')) {
                const r = c.getBoundingClientRect();
                if (!best || r.width * r.height > best.width * best.height)
                    best = {x: r.x, y: r.y, width: r.width, height: r.height};
            }
            return best; }""")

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
    # Every test starts on a page that is connected and has drawn the mesh.
    _wait(lambda: len(page.app.server.get_clients()) == 1, 30)
    _wait(lambda: _teal(page.pixels()).mean() > 0.01, 60, 0.5)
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


def _centre(bp):
    b = bp.canvas_box()
    return b["x"] + b["width"] / 2, b["y"] + b["height"] / 2


def _choose(page, label, option):
    """Pick ``option`` in the page's dropdown ``label``, as a user does."""
    page.get_by_role("combobox", name=label, exact=True).click(timeout=90000)
    page.get_by_role("option", name=option, exact=True).click(timeout=90000)


def _set_fold_free(app, page, on: bool):
    """Tick or untick the page's Fold-free box, as a user does."""
    box = page.get_by_label("Fold-free", exact=True)
    if box.is_checked() != on:
        box.click(timeout=90000)
    assert _wait(lambda: app.session.fold_free is on, 15)


def _drag(page, x, y, dx, dy, moves=10, hold=None):
    """Press at (x, y), move by (dx, dy) in ``moves`` moves, call ``hold`` while still pressed, release."""
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, moves + 1):
        page.mouse.move(x + dx * k / moves, y + dy * k / moves, steps=2)
        time.sleep(0.05)
    if hold is not None:
        hold()
    page.mouse.up()


def _notes(page, text):
    return page.evaluate("""(text) => [...document.querySelectorAll('.mantine-Notification-root')]
        .filter(el => el.textContent.includes(text)).length""", text)


@pytest.mark.parametrize("mode", ["gather", "spread"])
def test_a_gather_and_a_spread_drag_of_200_px_move_vertices_without_an_error(browser_page, mode):
    app, page = browser_page.app, browser_page.page
    s = app.session
    _choose(page, "Mode", mode)
    assert _wait(lambda: s.mode == mode, 15)
    try:
        n_undo = len(s.strokes._undo)
        P0 = s.mesh.vertices.copy()
        cx, cy = _centre(browser_page)
        _drag(page, cx, cy, 200, 0)
        assert _wait(lambda: len(s.strokes._undo) == n_undo + 1, 40), f"the {mode} committed nothing ({app.message})"
        app.wait_idle()
        res = app.last_update.result
        h = int(res.active[np.argmax(res.falloff)])
        P = s.mesh.vertices
        before = np.linalg.norm(P0[res.active] - P0[h], axis=1)
        after = np.linalg.norm(P[res.active] - P[h], axis=1)
        moved = np.abs(after - before) > 1e-9
        assert moved.sum() > 10
        # Toward the handle (away from it), over a curved surface and measured in 3D.
        closer = (after[moved] < before[moved]).mean()
        assert closer > 0.9 if mode == "gather" else closer < 0.1
        assert app.errors == {} and "Error" not in page.inner_text("body")
    finally:
        _choose(page, "Mode", "slide")


def test_a_repeated_error_shows_once(browser_page):
    app, page = browser_page.app, browser_page.page
    s = app.session

    def broken(d):  # every frame of the drag fails the same way
        raise ms.MeshslideError("the engine refused this drag")

    s.drag = broken
    seen = []
    try:
        cx, cy = _centre(browser_page)

        def more():  # still pressed: more failing frames, and the page counts its notifications
            for k in range(6):
                assert _wait(lambda: app.errors.get("the engine refused this drag", 0) >= 2 + k, 30)
                seen.append(_notes(page, "the engine refused this drag"))
                page.mouse.move(cx + 5 * k, cy - 130 - 10 * k)

        _drag(page, cx, cy, 0, -120, moves=12, hold=more)
        app.wait_idle()
        assert app.errors["the engine refused this drag"] >= 7
        assert _wait(lambda: _notes(page, "the engine refused this drag (×") == 1, 10)  # its count went up
        seen.append(_notes(page, "the engine refused this drag"))
        assert max(seen) == 1 and seen[-1] == 1, seen
        assert "the engine refused this drag (×" in page.inner_text("body")
    finally:
        del s.drag
    assert not s.pressed


def test_esc_cancels_the_drag_and_restores_exactly(browser_page):
    app, page = browser_page.app, browser_page.page
    s = app.session
    P0 = s.mesh.vertices.copy()
    n_undo = len(s.strokes._undo)
    cx, cy = _centre(browser_page)

    def esc():
        assert _wait(lambda: app.last_update is not None and s.pressed
                     and not np.array_equal(app.last_update.positions, P0), 30), "the drag moved nothing"
        page.keyboard.press("Escape")
        assert _wait(lambda: not s.pressed, 20), "Esc did not cancel the drag"
        page.mouse.move(cx + 150, cy - 150, steps=3)  # moves after Esc change nothing

    _drag(page, cx, cy, 40, -80, moves=6, hold=esc)
    app.wait_idle()
    time.sleep(0.5)
    app.wait_idle()
    assert np.array_equal(s.mesh.vertices, P0) and len(s.strokes._undo) == n_undo
    # The page's nodes hold the committed positions again, every triangle in its chunk.
    view = app.view
    assert view.patch is None
    for part, h in zip(view.layout.parts, view.mesh_handles):
        assert np.array_equal(h.vertices, P0[part.vertices].astype(np.float32))
        assert np.array_equal(h.faces, part.faces)
    assert "cancelled" in app.message


def test_the_region_selector_sets_how_the_brush_measures(browser_page):
    from meshslide.core.region import support_region

    app, page = browser_page.app, browser_page.page
    s = app.session
    _set_fold_free(app, page, False)  # the paper's map moves the region's vertices alone
    try:
        for region in ("surface", "ball"):
            _choose(page, "Region", region)
            assert _wait(lambda: s.region == region, 15)
            n_undo = len(s.strokes._undo)
            cx, cy = _centre(browser_page)
            _drag(page, cx, cy, 20, -40, moves=4)
            assert _wait(lambda: len(s.strokes._undo) == n_undo + 1, 40), app.message
            app.wait_idle()
            res = app.last_update.result
            h = int(res.active[np.argmax(res.falloff)])
            before = s.strokes._undo[-1][0]
            want, _ = support_region(s.original.with_positions(before), h, s.space_radius, "cubic", None, region)
            assert np.array_equal(res.active, want)
    finally:
        _choose(page, "Region", "ball")
        _set_fold_free(app, page, True)


def test_bytes_per_update_follow_the_active_vertices(browser_page):
    """The page's websocket carries about twelve bytes per vertex of the brush's patch
    per update: twice the active vertices, twice the bytes (Spot is one chunk of 2.9k
    vertices; sent whole, every update would cost the same ~70 kB)."""
    app, page = browser_page.app, browser_page.page
    s = app.session
    received = []
    listening = {"on": False}

    def on_frame(payload):
        if listening["on"]:
            received.append(len(payload))

    # The websocket opened before this test: reload so that the listener sees it.
    page.on("websocket", lambda sock: sock.on("framereceived", on_frame))
    page.reload()
    page.wait_for_selector("canvas", timeout=30000)
    assert _wait(lambda: len(app.server.get_clients()) == 1, 30)
    time.sleep(3.0)
    r0 = s.radius
    rows = []
    _set_fold_free(app, page, False)  # the paper's map: the active vertices are the region's
    try:
        for r in (0.5 * r0, 1.0 * r0):
            app.worker.submit(lambda ss, r=r: ss.set_radius(r)).result(10)
            cx, cy = _centre(browser_page)
            n_undo = len(s.strokes._undo)
            received.clear()
            held = {}

            def hold():
                # Frames of the drag while the pointer is held and moves (the press's own
                # messages, the faces sent once, are behind us).
                time.sleep(1.0)
                held["f0"] = app.worker.stats.frames
                listening["on"] = True
                for k in range(8):
                    page.mouse.move(cx + 10 + 4 * k, cy - 30 - 4 * k)
                    time.sleep(0.3)
                listening["on"] = False
                held["frames"] = app.worker.stats.frames - held["f0"]

            _drag(page, cx, cy, 10, -30, moves=3, hold=hold)
            assert _wait(lambda: len(s.strokes._undo) == n_undo + 1, 40), app.message
            app.wait_idle()
            active = app.last_update.result.active.size
            rows.append((active, app.last_bytes, sum(received), held["frames"]))
    finally:
        app.worker.submit(lambda ss: ss.set_radius(r0)).result(10)
        _set_fold_free(app, page, True)
    print("bytes per update (active, server bytes, websocket bytes held, frames held):", rows)
    (a1, b1, w1, f1), (a2, b2, w2, f2) = rows
    assert a2 > 2.5 * a1
    # The server's count: positions of the patch only, about proportional to the active vertices.
    assert 0.6 < (b2 / a2) / (b1 / a1) < 1.4 and b2 < 60 * a2
    # What the browser received, per update (the frames sent while the pointer was held).
    assert f1 >= 2 and f2 >= 2 and w1 > 0 and w2 > 0, rows
    assert 0.5 < (w2 / f2 / a2) / (w1 / f1 / a1) < 2.0, rows


def test_the_fold_free_toggle_and_the_folds_in_the_stats_line(browser_page):
    """A drag of about two brush radii: fold-free (the page's default) leaves no fold;
    the paper's map, ticked off in the page, folds, and the stats line says how many."""
    app, page = browser_page.app, browser_page.page
    s = app.session
    while s.can_undo:  # from Spot as loaded: the earlier tests' strokes (gathers among them) may fold
        app.worker.submit(app._do_history, "undo").result(60)
    assert page.get_by_label("Fold-free", exact=True).is_checked() and s.fold_free
    cx, cy = _centre(browser_page)
    folds = {}
    try:
        for on in (True, False):
            _set_fold_free(app, page, on)
            n_undo = len(s.strokes._undo)
            _drag(page, cx, cy, 0, -130, moves=8)
            assert _wait(lambda: len(s.strokes._undo) == n_undo + 1, 60), app.message
            app.wait_idle()
            folds[on] = app.last_update.result.quality()["flipped_faces"].size
            assert _wait(lambda: f"{folds[on]} folded faces" in page.inner_text("body"), 20), page.inner_text("body")
            page.get_by_role("button", name="Undo").click()
            assert _wait(lambda: len(s.strokes._undo) == n_undo, 20)
    finally:
        _set_fold_free(app, page, True)
    assert folds[True] == 0 and folds[False] > 0, folds


def test_the_bracket_keys_resize_the_brush(browser_page):
    app, page = browser_page.app, browser_page.page
    r0 = app.session.radius
    # The page's hotkeys skip keys typed into a form field (a box ticked last keeps the focus).
    page.evaluate("() => document.activeElement && document.activeElement.blur()")
    page.keyboard.press("]")
    assert _wait(lambda: app.session.radius > r0 * 1.1, 15), "] did not grow the brush"
    page.keyboard.press("[")
    assert _wait(lambda: abs(app.session.radius - r0) < 1e-3 * r0, 15), "[ did not shrink the brush"


# --------------------------------------------------------------------------- the README's picture


def screenshot(path, mesh_path=None):
    """Serve the ICT face, slide the skin above the nose up by about the brush radius with
    a scripted drag (fold-free, the page's default: the paper's map folds this drag), and
    save a picture."""
    exe = shutil.which("chromium")
    if exe is None:
        raise SystemExit("no chromium (apt-get install chromium)")
    from meshslide.data import ict_face

    mesh = ms.load(mesh_path) if mesh_path else ict_face()
    P = mesh.vertices
    lo, hi = P.min(axis=0), P.max(axis=0)
    look = np.array([(lo[0] + hi[0]) / 2 + 0.08 * (hi[0] - lo[0]), lo[1] + 0.80 * (hi[1] - lo[1]), hi[2]])
    camera = (look + [0.0, 0.0, 0.42 * (hi[1] - lo[1])], look)
    # The Save box shows where a user's save would go, not this checkout's folder.
    p = _Page(mesh, exe, size=(1280, 760), smoothing=0.0, max_rate=4.0, radius=3.2, camera=camera,
              save_path="~/face_slid.obj")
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
        res = app.last_update.result
        print(f"wrote {path}: {app.message}; {res.quality()['flipped_faces'].size} flipped faces, "
              f"handle moved {np.linalg.norm(res.positions[app.selected] - mesh.vertices[app.selected]):.2f} "
              f"(radius {app.session.radius:g})")
    finally:
        p.close()


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "screenshot":
        screenshot(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
    else:
        raise SystemExit("usage: python tests/test_viewer.py screenshot OUT.png [MESH]")
