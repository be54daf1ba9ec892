"""The animation deformer (meshslide.deform): rigs, the two modes, sliders adding up,
frame independence, resumable atomic bakes, and Dask bakes equal to serial ones.

The shot is the sample (meshslide.deform.sample) cut to 8 frames, so the file runs in
well under a minute; the 48-frame sample is the examples' and the benchmark's.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pxr = pytest.importorskip("pxr")
from pxr import Gf, Usd, UsdGeom, Vt  # noqa: E402

import meshslide as ms  # noqa: E402
from meshslide.deform import (  # noqa: E402
    BakeError, Deformer, RigError, bake, load_rig, make_sample, parse_frames, parse_rig,
)
from meshslide.deform import baker as bake_module  # noqa: E402
from meshslide.cli import main as bake_main  # noqa: E402
from meshslide.deform.sample import SAMPLE_HANDLES, SAMPLE_RIG  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
N_FRAMES = 8


def sha(path) -> str:
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shot")
    stage, rig = make_sample(folder, N_FRAMES)
    return stage, rig


@pytest.fixture(scope="module")
def deformer(shot):
    return Deformer(load_rig(shot[1]))


@pytest.fixture(scope="module")
def serial_bake(shot, tmp_path_factory):
    """An uninterrupted in-process bake of the shot: the reference file."""
    out = tmp_path_factory.mktemp("ref") / "slid.usdc"
    report = bake(shot[1], shot[0], out, serial=True)
    return out, report


def rig_dict():
    return {
        "mesh": "/World/face",
        "slider": [{"name": "a", "handle": 4234, "weights": {"primvar": "slideWeightsL"},
                    "start": "/World/head/brow_l_start", "end": "/World/head/brow_l_end"}],
    }


# --------------------------------------------------------------------------- the rig file


def test_the_shipped_rig_is_the_samples():
    text = (ROOT / "examples" / "brow_slide.toml").read_text()
    assert text == SAMPLE_RIG.format(stage="sample/face_anim.usdc", mid=24, last=48)
    rig = load_rig(ROOT / "examples" / "brow_slide.toml")
    assert {s.name: s.handle for s in rig.sliders} == SAMPLE_HANDLES
    assert rig.stage == str(ROOT / "examples" / "sample" / "face_anim.usdc")
    assert rig.sliders[0].start.prim == "/World/head/brow_l_start"
    assert rig.sliders[1].end.keys.shape == (3, 4)


def test_toml_and_json_rigs_are_the_same(shot, tmp_path):
    toml_rig = load_rig(shot[1])
    data = toml_rig.to_json()
    path = tmp_path / "rig.json"
    path.write_text(json.dumps(data))
    assert load_rig(path).to_json() == data


def _set(d, dotted, value):
    keys = dotted.replace("[", ".").replace("]", "").split(".")
    for k in keys[:-1]:
        d = d[int(k)] if k.isdigit() else d[k]
    last = keys[-1]
    if value is KeyError:
        del d[int(last) if last.isdigit() else last]
    elif last.isdigit():
        d[int(last)] = value
    else:
        d[last] = value


@pytest.mark.parametrize("where, value, field", [
    ("hadle", 3, "hadle"),
    ("version", 2, "version"),
    ("mode", "sometimes", "mode"),
    ("rest", 3.0, "rest"),
    ("mesh", "World/face", "mesh"),
    ("space", {"chart": "flat"}, "space.chart"),
    ("space", {"colour": 1}, "space.colour"),
    ("fold_free", "yes", "fold_free"),
    ("fold_free", 1, "fold_free"),
    ("slider", [], "slider"),
    ("slider", KeyError, "slider"),
    ("slider[0].handle", KeyError, "slider[0].handle"),
    ("slider[0].handle", -1, "slider[0].handle"),
    ("slider[0].handle", 4.5, "slider[0].handle"),
    ("slider[0].handle", True, "slider[0].handle"),
    ("slider[0].name", "", "slider[0].name"),
    ("slider[0].weights", "slideWeightsL", "slider[0].weights"),
    ("slider[0].weights", {"primvar": ""}, "slider[0].weights.primvar"),
    ("slider[0].weights", KeyError, "slider[0].weights"),
    ("slider[0].radius", 4.5, "slider[0].radius"),
    ("slider[0].falloff", "cubic", "slider[0].falloff"),
    ("slider[0].start", 5, "slider[0].start"),
    ("slider[0].start", KeyError, "slider[0].start"),
    ("slider[0].start", [0, 1], "slider[0].start"),
    ("slider[0].start", [0, "up", 1], "slider[0].start[1]"),
    ("slider[0].end", {"keys": [[1, 0, 0, 0], [1, 0, 1, 0]]}, "slider[0].end.keys[1]"),
    ("slider[0].end", {"keys": [[1, 0, 0]]}, "slider[0].end.keys[0]"),
    ("slider[0].end", {"keys": []}, "slider[0].end.keys"),
    ("slider[0].end", {"frames": []}, "slider[0].end.frames"),
    ("slider[0].end", "relative/path", "slider[0].end"),
    ("slider[0].speed", 2, "slider[0].speed"),
])
def test_rig_errors_name_the_field(where, value, field):
    data = rig_dict()
    _set(data, where, value)
    with pytest.raises(RigError) as err:
        parse_rig(data, "r.toml")
    assert err.value.field == field
    assert str(err.value).startswith(f"r.toml: {field}: ")
    assert isinstance(err.value, ValueError)


def test_rig_errors_more():
    data = rig_dict()
    data["slider"] = [data["slider"][0], dict(data["slider"][0])]
    with pytest.raises(RigError, match=r"slider\[1\].name: 'a' is already the name of slider\[0\]"):
        parse_rig(data)
    data = rig_dict()
    s = data["slider"][0]
    del s["weights"]
    s["radius"], s["falloff"] = 4.5, "wobbly"
    with pytest.raises(RigError, match=r"slider\[0\].falloff: unknown falloff 'wobbly'; expected one of"):
        parse_rig(data)
    s["radius"] = -1
    with pytest.raises(RigError, match=r"slider\[0\].radius: expected a number > 0"):
        parse_rig(data)


def test_rig_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('mode = "rest"\n[[slider]\n')
    with pytest.raises(RigError, match="bad.toml: not valid TOML"):
        load_rig(bad)
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(RigError, match="bad.json: not valid JSON"):
        load_rig(tmp_path / "bad.json")
    (tmp_path / "r.yaml").write_text("")
    with pytest.raises(RigError, match="is .toml or .json"):
        load_rig(tmp_path / "r.yaml")
    with pytest.raises(RigError, match="no such rig file"):
        load_rig(tmp_path / "none.toml")


@pytest.mark.parametrize("where, value, field, words", [
    ("slider[0].handle", 99999, "slider[0].handle", "out of range"),
    ("slider[0].weights", {"primvar": "paint"}, "slider[0].weights.primvar", "has no primvar 'paint'"),
    ("slider[0].weights", {"primvar": "st"}, "slider[0].weights.primvar", "one float per vertex"),
    ("slider[0].weights", {"file": "w.npy"}, "slider[0].weights.file", "10 weights for a mesh of 9409"),
    ("slider[0].weights", {"file": "none.npy"}, "slider[0].weights.file", "no such weights file"),
    ("slider[0].end", "/World/head/nothing", "slider[0].end", "no prim at '/World/head/nothing'"),
    ("mesh", "/World/head", "mesh", "not a Mesh"),
])
def test_rig_errors_against_the_stage(shot, tmp_path, where, value, field, words):
    np.save(tmp_path / "w.npy", np.zeros(10))
    data = rig_dict()
    _set(data, where, value)
    rig = parse_rig(data, tmp_path / "r.toml")
    with pytest.raises(RigError) as err:
        Deformer(rig, str(shot[0]))
    assert err.value.field == field
    assert words in str(err.value)
    assert str(err.value).startswith(f"{tmp_path / 'r.toml'}: {field}: ")


def test_weights_from_a_file_equal_the_primvar(shot, deformer, tmp_path):
    w = deformer.animation.primvar("slideWeightsL")
    np.save(tmp_path / "brow.npy", w)
    np.savetxt(tmp_path / "brow.txt", w, fmt="%.17g")
    data = rig_dict()
    for name in ("brow.npy", "brow.txt"):
        data["slider"][0]["weights"] = {"file": name}
        d = Deformer(parse_rig(data, tmp_path / "r.toml"), str(shot[0]))
        assert np.array_equal(d.handles[0].weights, w)
    w[5] = 1.5
    np.save(tmp_path / "brow.npy", w)
    data["slider"][0]["weights"] = {"file": "brow.npy"}
    with pytest.raises(RigError, match=r"slider\[0\].weights: weights must be finite and in \[0, 1\]; vertices 5 \(1 in all\)"):
        Deformer(parse_rig(data, tmp_path / "r.toml"), str(shot[0]))


# --------------------------------------------------------------------------- the deformer


def _locator_in_mesh_space(stage, prim, t):
    M = np.array(UsdGeom.Xformable(stage.GetPrimAtPath(prim)).ComputeLocalToWorldTransform(Usd.TimeCode(t)))
    return M[3, :3]  # the sample's mesh prim has no transform of its own


def test_displacements_are_end_minus_start(shot, deformer):
    stage = Usd.Stage.Open(str(shot[0]))
    rig = deformer.rig
    keys = rig.sliders[1].end.keys
    for t in (1.0, 3.0, 4.5, 8.0):
        D = deformer.displacements(t)
        want = _locator_in_mesh_space(stage, "/World/head/brow_l_end", t) - \
            _locator_in_mesh_space(stage, "/World/head/brow_l_start", t)
        assert np.allclose(D[0], want, atol=1e-12)
        assert np.allclose(D[1], [np.interp(t, keys[:, 0], keys[:, j]) for j in (1, 2, 3)])
    assert np.allclose(deformer.displacements(0.0)[1], keys[0, 1:])  # held before the first key
    assert np.allclose(deformer.displacements(99.0)[1], keys[-1, 1:])  # and after the last


def test_per_frame_mode_is_the_slide_on_that_frame(shot, deformer):
    stage = Usd.Stage.Open(str(shot[0]))
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/World/face")).GetPointsAttr()
    mesh = deformer.mesh
    for t in (2.0, 5.0):
        fr = deformer.frame(t)
        posed = mesh.with_positions(np.asarray(points.Get(t), dtype=np.float64))
        # Several sliders: one space with both handles; their fields add in each vertex's chart.
        space = ms.DeformationSpace.from_handles(posed, list(deformer.handles))
        res = space.displace(fr.displacements)
        assert np.array_equal(fr.positions, res.positions)
        moved = np.linalg.norm(fr.positions - posed.vertices, axis=1)
        assert moved.max() > 0.1
        # Each slider alone moves less of the face than both together.
        alone = [ms.DeformationSpace(posed, h.vertex, weights=h.weights).displace(d)
                 for h, d in zip(deformer.handles, fr.displacements)]
        assert all(a.active.size < res.active.size for a in alone)
        assert set(np.concatenate([a.active for a in alone])) == set(res.active)
        # Vertices only one slider touches go where that slider alone takes them... to first order: the
        # other's field is zero there, so both agree exactly.
        only0 = np.setdiff1d(alone[0].active, alone[1].active)
        i = np.searchsorted(res.active, only0)
        j = np.searchsorted(alone[0].active, only0)
        assert np.allclose(res.positions[only0], alone[0].positions[only0], atol=1e-9)
        assert np.array_equal(res.face[i], alone[0].face[j])
        # The points that are written keep the others bit for bit.
        P32 = fr.points32()
        keep = np.setdiff1d(np.arange(mesh.n_vertices), fr.active)
        assert np.array_equal(P32[keep], np.asarray(points.Get(t), dtype=np.float32)[keep])


def test_a_fold_free_rig_slides_each_frame_by_the_flow_and_the_log_names_the_worst_frame(shot, tmp_path, capsys):
    text = shot[1].read_text().replace('mode = "per-frame"', 'mode = "per-frame"\nfold_free = true')
    assert "fold_free = true" in text
    rig_path = shot[1].parent / "fold_free.toml"  # beside the sample rig: its paths are relative to it
    rig_path.write_text(text)
    rig = load_rig(rig_path)
    assert rig.fold_free and rig.to_json()["fold_free"] is True
    assert "fold_free" not in load_rig(shot[1]).to_json()  # the rigs without it hash as before
    deformer = Deformer(rig)
    stage = Usd.Stage.Open(str(shot[0]))
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/World/face")).GetPointsAttr()
    t = 6.0
    fr = deformer.frame(t)
    posed = deformer.mesh.with_positions(np.asarray(points.Get(t), dtype=np.float64))
    space = ms.DeformationSpace.from_handles(posed, list(deformer.handles))
    want = space.displace(fr.displacements, fold_free=True)
    assert np.array_equal(fr.positions, want.positions)
    assert fr.slide.held is not None and fr.slide.quality()["flipped_faces"].size == 0
    out = tmp_path / "ff.usda"
    assert bake_main(["bake", str(rig_path), "--out", str(out), "--frames", "5:6", "--serial"]) == 0
    log = capsys.readouterr().out
    assert "folds: no face turned over on any frame baked now" in log
    # The paper's rig on the same frames: the log names its worst frame, or says there was none.
    report = bake(shot[1], shot[0], tmp_path / "paper.usda", frames=[5.0, 6.0], serial=True)
    worst = max((Deformer(load_rig(shot[1])).frame(x).slide.quality()["flipped_faces"].size, x) for x in (5.0, 6.0))
    assert report.worst_flipped == worst[0] and (report.worst_frame == worst[1] if worst[0] else report.worst_frame is None)
    assert bake_main(["bake", str(shot[1]), "--out", str(tmp_path / "paper2.usda"), "--frames", "5:6", "--serial"]) == 0
    log = capsys.readouterr().out
    line = (f"folds: the worst frame, {worst[1]:g}, has {worst[0]} faces turned over; set fold_free = true in the rig"
            if worst[0] else "folds: no face turned over on any frame baked now")
    assert line in log, log


def test_rest_mode_applies_the_rest_slide_to_each_frame(shot):
    rig_data = load_rig(shot[1]).to_json()
    rig_data["mode"] = "rest"
    rest = Deformer(parse_rig(rig_data), str(shot[0]))
    per_frame = Deformer(load_rig(shot[1]), str(shot[0]))
    space = rest.rest_space()
    assert np.array_equal(space.mesh.vertices, rest.animation.points(None))  # the default value: the neutral face
    for t in (3.0, 6.0):
        fr = rest.frame(t)
        posed = rest.mesh.with_positions(rest.animation.points(t))
        res = fr.slide
        assert res.mesh is space.mesh
        assert np.array_equal(fr.positions, res.apply_to(posed))
        assert np.array_equal(fr.positions[res.active], posed.evaluate(res.face, res.face_coords))
        # Round the brows the sample's base motion is a rigid nod, so the displacement carried to the
        # rest pose in the handle's basis slides the same skin as the per-frame deformer does.
        other = per_frame.frame(t)
        d = np.linalg.norm(fr.positions - other.positions, axis=1).max()
        moved = np.linalg.norm(other.positions - posed.vertices, axis=1).max()
        assert d < 2e-3 * moved, (d, moved)


def test_rest_at_a_time_code(shot):
    data = load_rig(shot[1]).to_json()
    data["mode"], data["rest"] = "rest", 1.0
    d = Deformer(parse_rig(data), str(shot[0]))
    assert np.array_equal(d.rest_space().mesh.vertices, d.animation.points(1.0))


def test_frames_are_independent(shot, deformer):
    fresh = Deformer(load_rig(shot[1]), str(shot[0]))
    order = [7.0, 2.0, 5.0]
    got = {t: fresh.frame(t).points32() for t in order}
    for t in sorted(order):
        assert np.array_equal(got[t], deformer.frame(t).points32())


def test_locators_follow_the_mesh_prims_transform(tmp_path):
    """Locators are read in world space and brought into the mesh's own space."""
    path = tmp_path / "grid.usda"
    stage = Usd.Stage.CreateNew(str(path))
    n = 12
    x, y = np.meshgrid(np.arange(n, dtype=np.float32), np.arange(n, dtype=np.float32), indexing="xy")
    P = np.stack([x.ravel(), y.ravel(), np.zeros(n * n, np.float32)], axis=1)
    quads = [[j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i] for j in range(n - 1) for i in range(n - 1)]
    UsdGeom.Xform.Define(stage, "/W")
    m = UsdGeom.Mesh.Define(stage, "/W/grid")
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(P))
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(P), 1.0)
    m.GetFaceVertexCountsAttr().Set(Vt.IntArray([4] * len(quads)))
    m.GetFaceVertexIndicesAttr().Set(Vt.IntArray([int(v) for q in quads for v in q]))
    api = UsdGeom.XformCommonAPI(m)
    api.SetTranslate(Gf.Vec3d(100, 0, 0))
    api.SetScale(Gf.Vec3f(2, 2, 2))
    for name, at in (("a", (110, 10, 0)), ("b", (112, 13, 0))):
        UsdGeom.XformCommonAPI(UsdGeom.Xform.Define(stage, f"/W/{name}")).SetTranslate(Gf.Vec3d(*at))
    stage.Save()
    data = {"slider": [{"handle": 5 * n + 5, "radius": 3.0, "start": "/W/a", "end": "/W/b"}]}
    d = Deformer(parse_rig(data), str(path))
    assert np.allclose(d.displacements(1.0), [[1.0, 1.5, 0.0]])
    fr = d.frame(1.0)
    assert np.allclose(fr.positions[5 * n + 5], P[5 * n + 5] + [1.0, 1.5, 0.0])  # a flat grid: a planar move


# --------------------------------------------------------------------------- the bake


def test_parse_frames():
    assert parse_frames("1:4") == [1.0, 2.0, 3.0, 4.0]
    assert parse_frames("1:9:4,2, 3") == [1.0, 2.0, 3.0, 5.0, 9.0]
    assert parse_frames("1.5") == [1.5]
    for bad in ("a:b", "4:1", "1:5:0", "", "1:2:3:4", "nan"):
        with pytest.raises(BakeError, match="--frames"):
            parse_frames(bad)


def test_the_bake_writes_time_sampled_points(shot, deformer, serial_bake):
    out, report = serial_bake
    assert report.computed == N_FRAMES and report.resumed == 0 and report.frames == [float(t) for t in range(1, 9)]
    assert not pathlib.Path(str(out) + ".partial").exists()
    src = Usd.Stage.Open(str(shot[0]))
    dst = Usd.Stage.Open(str(out))
    a, b = UsdGeom.Mesh(src.GetPrimAtPath("/World/face")), UsdGeom.Mesh(dst.GetPrimAtPath("/World/face"))
    assert b.GetPointsAttr().GetTimeSamples() == a.GetPointsAttr().GetTimeSamples()
    for t in (1.0, 4.0, 8.0):
        assert np.array_equal(np.asarray(b.GetPointsAttr().Get(t)), deformer.frame(t).points32())
        ext = np.asarray(b.GetExtentAttr().Get(t))
        P = np.asarray(b.GetPointsAttr().Get(t))
        assert np.array_equal(ext, np.stack([P.min(0), P.max(0)]))
    # Same topology, other attributes kept.
    for attr in ("faceVertexCounts", "faceVertexIndices", "primvars:st", "primvars:slideWeightsL", "orientation"):
        assert a.GetPrim().GetAttribute(attr).Get() == b.GetPrim().GetAttribute(attr).Get(), attr
    assert np.array_equal(np.asarray(b.GetPointsAttr().Get(Usd.TimeCode.Default())),
                          np.asarray(a.GetPointsAttr().Get(Usd.TimeCode.Default())))
    assert dst.GetPrimAtPath("/World/head/brow_l_end")
    assert dst.GetEndTimeCode() == N_FRAMES and UsdGeom.GetStageUpAxis(dst) == UsdGeom.Tokens.y
    assert "Baked by meshslide" in dst.GetRootLayer().documentation
    assert str(shot[0].parent) not in out.read_bytes().decode("latin-1")  # no absolute paths in the file


def test_a_subset_of_frames_keeps_the_others(shot, serial_bake, tmp_path):
    out = tmp_path / "part.usda"
    bake(shot[1], shot[0], out, frames="3:4", serial=True)
    stages = [Usd.Stage.Open(str(p)) for p in (serial_bake[0], shot[0], out)]  # kept open while their prims are used
    ref, src, got = (UsdGeom.Mesh(s.GetPrimAtPath("/World/face")).GetPointsAttr() for s in stages)
    for t in range(1, N_FRAMES + 1):
        want = ref if t in (3, 4) else src
        assert np.array_equal(np.asarray(got.Get(t)), np.asarray(want.Get(t))), t


def test_the_input_is_never_modified(shot, tmp_path):
    before = sha(shot[0])
    assert bake_main(["bake", str(shot[1]), "--in", str(shot[0]), "--out", str(shot[0]), "--serial"]) == 2
    bake(shot[1], shot[0], tmp_path / "x.usdc", frames=[2.0], serial=True)
    assert sha(shot[0]) == before


def _partial(out) -> pathlib.Path:
    return pathlib.Path(str(out) + ".partial")


def test_a_killed_bake_resumes_to_the_same_file(shot, serial_bake, tmp_path):
    out = tmp_path / "slid.usdc"
    cmd = [sys.executable, "-m", "meshslide.deform", "bake", str(shot[1]), "--in", str(shot[0]), "--out", str(out),
           "--serial"]
    proc = subprocess.Popen(cmd + ["--frame-delay", "0.5"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while len(list(_partial(out).glob("frame-*.npz"))) < 3:
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.monotonic() < deadline, "the bake did not start"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    done = len(list(_partial(out).glob("frame-*.npz")))
    assert 3 <= done < N_FRAMES and not out.exists()
    # A re-run with the same arguments continues where the killed one stopped ...
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert f"resuming, {done} of {N_FRAMES} frames already baked" in run.stdout
    assert f"({N_FRAMES - done} baked now, {done} from the interrupted run)" in run.stdout
    # ... and ends with the same bytes as the uninterrupted bake.
    assert out.read_bytes() == serial_bake[0].read_bytes()
    assert not _partial(out).exists()


def test_other_arguments_are_refused_until_restart(shot, serial_bake, tmp_path):
    out = tmp_path / "slid.usdc"

    def stop_after_two(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bake(shot[1], shot[0], out, serial=True, progress=stop_after_two)
    assert len(list(_partial(out).glob("frame-*.npz"))) == 2 and not out.exists()
    with pytest.raises(BakeError, match=r"other arguments \(changed: the frames\).*--restart"):
        bake(shot[1], shot[0], out, frames="1:4", serial=True)
    assert bake_main(["bake", str(shot[1]), "--in", str(shot[0]), "--out", str(out), "--frames", "1:4", "--serial"]) == 2
    # A damaged frame file is redone, not trusted.
    (_partial(out) / "frame-000001.npz").write_bytes(b"garbage")
    report = bake(shot[1], shot[0], out, serial=True)
    assert report.resumed == 1 and report.computed == N_FRAMES - 1
    assert out.read_bytes() == serial_bake[0].read_bytes()
    with pytest.raises(KeyboardInterrupt):
        bake(shot[1], shot[0], out, serial=True, progress=stop_after_two)
    report = bake(shot[1], shot[0], out, frames="1:4", serial=True, restart=True)
    assert report.resumed == 0 and report.computed == 4


def test_the_command_line(shot, tmp_path, capsys):
    out = tmp_path / "cli.usda"
    assert bake_main(["bake", str(shot[1]), "--out", str(out), "--frames", "2:3", "--serial"]) == 0  # --in from the rig
    text = capsys.readouterr().out
    assert "baked 2/2 frames" in text and "per frame: read" in text
    assert out.read_text().startswith("#usda 1.0")
    for argv, words in (
        (["--frames", "x"], "--frames: 'x' is not a frame range"),
        (["--workers", "0"], "argument --workers: must be a whole number from 1 to"),
        (["--serial", "--workers", "2"], "--serial runs in this process"),
        (["--out", str(tmp_path / "b.obj")], "the output is a USD layer"),
        (["--out", str(tmp_path / "no" / "b.usd")], "no such folder"),
    ):
        args = ["bake", str(shot[1]), "--in", str(shot[0])] + (argv if "--out" in argv else argv + ["--out", str(out)])
        assert bake_main(args) == 2
        err = capsys.readouterr().err
        assert err.startswith("meshslide: error: ") and words in err and err.count("\n") == 1, err
    bad = tmp_path / "bad.toml"
    bad.write_text(shot[1].read_text().replace("handle = 4234", "handle = 94234"))
    assert bake_main(["bake", str(bad), "--in", str(shot[0]), "--out", str(out), "--serial"]) == 2
    assert "bad.toml: slider[0].handle: 94234 is out of range" in capsys.readouterr().err


def test_without_dask_the_bake_runs_in_process(shot, serial_bake, tmp_path, monkeypatch):
    monkeypatch.setattr(bake_module, "_dask", lambda: None)
    said = []
    out = tmp_path / "slid.usdc"
    report = bake(shot[1], shot[0], out, log=said.append)
    assert report.runner == "in this process" and any("dask is not installed" in s for s in said)
    assert out.read_bytes() == serial_bake[0].read_bytes()
    with pytest.raises(BakeError, match="needs dask"):
        bake(shot[1], shot[0], tmp_path / "other.usdc", serial=False)


def test_a_dask_bake_is_the_serial_bake(shot, serial_bake, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  env={"NUMBA_NUM_THREADS": "1"}) as cluster:
        # Through a scheduler address, as on a farm ...
        out = tmp_path / "farm.usdc"
        report = bake(shot[1], shot[0], out, scheduler=cluster.scheduler_address, chunk_frames=2)
        assert report.runner.startswith("on the Dask scheduler at tcp://")
        assert report.computed == N_FRAMES
        assert out.read_bytes() == serial_bake[0].read_bytes()
        # ... and two shots at once on one client, as tasks of one set.
        with distributed.Client(cluster) as client:
            outs = [tmp_path / "s1.usdc", tmp_path / "s2.usda"]
            jobs = [bake_module.BakeJob(shot[1], shot[0], outs[0]), bake_module.BakeJob(shot[1], shot[0], outs[1], [2.0, 3.0])]
            reports = bake_module.bake_shots(jobs, client=client)
            assert [r.computed for r in reports] == [N_FRAMES, 2]
            assert outs[0].read_bytes() == serial_bake[0].read_bytes()
            ref = tmp_path / "s2_ref.usda"
            bake(shot[1], shot[0], ref, frames=[2.0, 3.0], serial=True)
            assert outs[1].read_bytes() == ref.read_bytes()


# --------------------------------------------------------------------------- the examples and the package


def test_importing_the_deformer_pulls_in_no_extra():
    code = ("import sys, meshslide.deform; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('pxr', 'dask', 'distributed', 'rich')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_the_examples_run(shot, serial_bake, tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "make_sample.py"), "--folder", str(tmp_path),
                          "--frames", "3"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert Usd.Stage.Open(str(tmp_path / "face_anim.usdc")).GetEndTimeCode() == 3
    pytest.importorskip("PIL")
    png = tmp_path / "bake.png"
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "render_bake.py"), "--anim", str(shot[0]),
                          "--baked", str(serial_bake[0]), "--out", str(png), "--frame", "6"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- what the bake writes


def test_the_bake_is_a_sparse_layer_over_the_input(shot, serial_bake, tmp_path):
    from pxr import Sdf

    out = serial_bake[0]
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == [os.path.relpath(shot[0], out.parent)]
    specs = []
    layer.Traverse(layer.pseudoRoot.path, lambda p: specs.append(p))
    props = sorted(str(p) for p in specs if p.IsPropertyPath())
    assert props == ["/World/face.extent", "/World/face.points"]
    assert all(layer.GetPrimAtPath(p).specifier == Sdf.SpecifierOver for p in specs if p.IsPrimPath())
    src = Usd.Stage.Open(str(shot[0]))
    for key in ("startTimeCode", "endTimeCode", "timeCodesPerSecond", "upAxis"):
        assert layer.pseudoRoot.GetInfo(key) == src.GetRootLayer().pseudoRoot.GetInfo(key), key
    flat = tmp_path / "flat.usdc"
    assert bake_main(["bake", str(shot[1]), "--in", str(shot[0]), "--out", str(flat), "--serial", "--flatten",
                      "-q"]) == 0
    flat_layer = Sdf.Layer.FindOrOpen(str(flat))
    assert list(flat_layer.subLayerPaths) == [] and flat_layer.GetPrimAtPath("/World/head/brow_l_end")
    assert out.stat().st_size < flat.stat().st_size
    # Composed, the two are the same animation.
    stages = [Usd.Stage.Open(str(p)) for p in (out, flat)]  # kept open while their prims are used
    a, b = (UsdGeom.Mesh(s.GetPrimAtPath("/World/face")) for s in stages)
    for t in range(1, N_FRAMES + 1):
        assert np.array_equal(np.asarray(a.GetPointsAttr().Get(t)), np.asarray(b.GetPointsAttr().Get(t))), t
        assert np.array_equal(np.asarray(a.GetExtentAttr().Get(t)), np.asarray(b.GetExtentAttr().Get(t))), t


def test_the_readme_bake_runs_as_pasted(tmp_path):
    """The README's animation block, run in a copy of examples/ (it writes examples/sample/)."""
    import re
    import shutil

    block = re.search(r"```bash\n(pip install \"\.\[usd,cli\]\".*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    lines = [l.split("#")[0].strip() for l in block.splitlines() if l.strip() and not l.startswith("pip ")]
    assert lines == ["python examples/make_sample.py",
                     "meshslide bake examples/brow_slide.toml --out examples/sample/face_slid.usdc"]
    (tmp_path / "examples").mkdir()
    for name in ("make_sample.py", "brow_slide.toml"):
        shutil.copy(ROOT / "examples" / name, tmp_path / "examples" / name)
    meshslide = str(pathlib.Path(sys.executable).with_name("meshslide"))
    for line in lines:
        argv = line.split()
        argv = ([sys.executable] + argv[1:] if argv[0] == "python" else [meshslide] + argv[1:])
        if argv[-1].endswith("make_sample.py"):
            argv += ["--frames", "4"]  # the README's 48, shortened for the test
        run = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, (line, run.stderr)
    assert sorted(p.name for p in (tmp_path / "examples" / "sample").iterdir()) == ["face_anim.usdc", "face_slid.usdc"]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_bake_killed_at_random_moments_ends_with_only_its_output(sig, shot, tmp_path):
    import random

    folder = tmp_path / "shot"
    folder.mkdir()
    stage = folder / "anim.usdc"
    stage.write_bytes(pathlib.Path(shot[0]).read_bytes())
    out = folder / "slid.usdc"
    cmd = [sys.executable, "-m", "meshslide.deform", "bake", str(shot[1]), "--in", str(stage), "--out", str(out),
           "--serial", "-q"]
    before = sha(stage)
    rng = random.Random(int(sig))
    t0 = time.monotonic()
    ref = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    whole = time.monotonic() - t0
    assert ref.returncode == 0, ref.stderr
    want = out.read_bytes()
    out.unlink()
    for _ in range(3):
        proc = subprocess.Popen(cmd + ["--frame-delay", "0.05"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        time.sleep(rng.uniform(0.3, whole + 0.4))
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        if proc.returncode == 143:
            assert err.count("\n") == 1 and "the same command continues the bake" in err, err
            assert not [n for n in os.listdir(folder) if n.startswith(".slid.usdc.")]  # its own are removed
        assert sha(stage) == before
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert sorted(os.listdir(folder)) == ["anim.usdc", "slid.usdc"]
    assert out.read_bytes() == want and sha(stage) == before


def test_a_dask_bake_terminated_says_one_line(shot, tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "slid.usdc"
    cmd = [sys.executable, "-m", "meshslide.deform", "bake", str(shot[1]), "--in", str(shot[0]), "--out", str(out),
           "--workers", "1", "--frame-delay", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:  # the tasks are out on the cluster
            if "tasks for" in line:
                break
        time.sleep(1.5)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143
    assert err == "meshslide: terminated (the frames baked so far are kept: the same command continues the bake)\n"
    assert not out.exists() and not [n for n in os.listdir(tmp_path) if n.startswith(".slid.usdc.")]
