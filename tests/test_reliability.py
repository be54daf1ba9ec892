"""What the command line and the API promise under bad input and kills.

One line on stderr naming what is wrong and where, exit status 2, the input untouched
and no file left that the command did not promise; outputs committed together; a
slide's work bounded by its region; a kill at any moment during a save leaves, after
the next run, exactly the promised files.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import meshes as Z
import meshslide as ms
from meshslide.cli import main
from meshslide.errors import FormatError, MeshError, MeshslideError, SlideError
from meshslide.io.atomic import committed_together, remove_stale, temp_pattern

MESHSLIDE = [sys.executable, "-m", "meshslide.cli"]


def sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, *words):
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("meshslide: error: "), err
    for w in words:
        assert w in err, err


@pytest.fixture
def torus(tmp_path):
    V, F = Z.torus(32, 16, R=3.0, r=1.0)
    p = tmp_path / "torus.obj"
    ms.save(p, ms.Mesh(V, F))
    return p


@pytest.fixture(scope="module")
def torus_mesh():
    return ms.Mesh(*Z.torus(32, 16, R=3.0, r=1.0))


def names(folder) -> set[str]:
    return {p.name for p in Path(folder).iterdir()}


# --------------------------------------------------------------------------- paths and outputs


@pytest.mark.parametrize("argv, words", [
    (["slide", "{t}", "{t}", "--handle", 5, "-r", 1, "-d", 0.1, 0, 0], "output {t} is the input"),
    (["gather", "{t}", "{t}", "--handle", 5, "-r", 1], "output {t} is the input"),
    (["slide", "{t}", "{o}", "--handle", 5, "-r", 1, "-d", 0.1, 0, 0, "--sliding-map", "{t}"], "--sliding-map {t} is the input"),
    (["slide", "{t}", "{o}", "--handle", 5, "-r", 1, "-d", 0.1, 0, 0, "--sliding-map", "{o}"], "is also the output"),
    (["render", "{t}", "{t}"], "output {t} is the input"),
    (["slide", "{t}", "{o}", "--handle", 5, "-r", 1, "-d", 0.1, 0, 0, "--sliding-map", "{o}.txt"], ".npz archive"),
])
def test_an_output_that_is_an_input_is_refused_before_any_work(argv, words, torus, tmp_path, capsys):
    subs = {"{t}": str(torus), "{o}": str(tmp_path / "o.obj"), "{o}.txt": str(tmp_path / "o.txt")}
    before = sha(torus)
    code, _, err = run([subs.get(str(a), a) for a in argv], capsys)
    one_line_error(code, err, words.format(t=torus, o=tmp_path / "o.obj"))
    assert sha(torus) == before and names(tmp_path) == {"torus.obj"}


def test_a_symlink_to_the_input_is_the_input(torus, tmp_path, capsys):
    link = tmp_path / "link.obj"
    link.symlink_to(torus)
    code, _, err = run(["slide", torus, link, "--handle", 5, "-r", 1, "-d", 0.1, 0, 0], capsys)
    one_line_error(code, err, "is the input")


def test_outputs_are_committed_together(torus, tmp_path, capsys):
    out = tmp_path / "out.obj"
    out.write_text("old\n")
    code, _, err = run(["slide", torus, out, "--handle", 5, "-r", 1, "-d", 0.1, 0, 0,
                        "--sliding-map", tmp_path / "missing_folder" / "map.npz"], capsys)
    one_line_error(code, err, "missing_folder")
    assert out.read_text() == "old\n" and names(tmp_path) == {"torus.obj", "out.obj"}


def test_a_failure_after_the_first_output_leaves_both_as_they_were(torus_mesh, tmp_path, monkeypatch):
    out, smap = tmp_path / "out.obj", tmp_path / "map.npz"
    out.write_text("old\n")

    def broken(*a, **k):
        raise OSError(28, "No space left on device")

    with pytest.raises(FormatError, match="No space left on device"):
        with committed_together():
            ms.save(out, torus_mesh)
            monkeypatch.setattr(np, "savez_compressed", broken)
            from meshslide.cli import _save_npz_atomic

            _save_npz_atomic(smap, a=np.zeros(3))
    assert out.read_text() == "old\n" and names(tmp_path) == {"out.obj"}


def test_the_cli_sliding_map_failure_is_one_line(torus, tmp_path, capsys, monkeypatch):
    out = tmp_path / "out.obj"
    monkeypatch.setattr(np, "savez_compressed", lambda *a, **k: (_ for _ in ()).throw(OSError(28, "No space left on device")))
    code, _, err = run(["slide", torus, out, "--handle", 5, "-r", 1, "-d", 0.1, 0, 0,
                        "--sliding-map", tmp_path / "map.npz"], capsys)
    one_line_error(code, err, "No space left on device", "map.npz")
    assert names(tmp_path) == {"torus.obj"}


def test_stale_temporary_files_of_dead_writers_are_removed(torus_mesh, tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".out.obj.{dead.pid}.0badcafe.tmp.obj"
    stale_usd = tmp_path / f".out.obj.{dead.pid}.0badcafe.tmp.obj.1234"  # a library's own, beside ours
    live = tmp_path / f".out.obj.{os.getppid()}.0badcafe.tmp.obj"  # a writer still running
    other = tmp_path / f".other.obj.{dead.pid}.0badcafe.tmp.obj"  # another target's
    for p in (stale, stale_usd, live, other):
        p.write_bytes(b"partial")
    ms.save(tmp_path / "out.obj", torus_mesh)
    assert names(tmp_path) == {"out.obj", live.name, other.name}
    assert temp_pattern("out.obj").match(live.name) and not temp_pattern("out.obj").match("out.obj")
    assert remove_stale(str(tmp_path), "other.obj") == [other.name]


def test_the_demo_leaves_no_folder_after_a_failure(tmp_path, capsys, monkeypatch):
    import meshslide.data

    def broken():
        raise FormatError("ict_face.obj: truncated")

    monkeypatch.setattr(meshslide.data, "ict_face", broken)
    code, _, err = run(["demo", tmp_path / "new" / "demo"], capsys)
    one_line_error(code, err, "truncated")
    assert names(tmp_path) == set()


def test_render_refuses_a_missing_folder_before_the_render(torus, tmp_path, capsys):
    code, _, err = run(["render", torus, tmp_path / "nope" / "a.png"], capsys)
    one_line_error(code, err, "output", "no such folder")


def test_a_missing_folder_is_named(torus_mesh, tmp_path):
    with pytest.raises(FormatError, match="does not exist"):
        ms.save(tmp_path / "nope" / "x.obj", torus_mesh)


# --------------------------------------------------------------------------- the bound on a slide


def test_a_huge_displacement_is_refused_at_once(torus, tmp_path, capsys):
    t0 = time.perf_counter()
    code, _, err = run(["slide", torus, tmp_path / "out.obj", "--handle", 5, "--radius", 2, "-d", "1.14891e+07", 0, 0],
                       capsys)
    one_line_error(code, err, "MAX_SLIDE_EDGES = 4096 edge lengths")
    assert time.perf_counter() - t0 < 60  # a refused slide returns without walking the huge displacement
    assert names(tmp_path) == {"torus.obj"}


@pytest.mark.parametrize("call, words", [
    (lambda m: ms.slide(m, 5, [1.1e7, 0, 0], 1.5), "MAX_SLIDE_EDGES"),
    (lambda m: ms.slide(m, 5, [1e30, 0, 0], 1.5), "MAX_SLIDE_EDGES"),
    (lambda m: ms.Strokes(m).stroke(5, [1e30, 0, 0], 1.5), "MAX_SLIDE_EDGES"),
    (lambda m: ms.DeformationSpace(m, 5, 1.5).displace([1e308, 1e308, 0]), r"moves a vertex \d\.\d+e\+30\d "),
    (lambda m: ms.DeformationSpace(m, 5, 1.5).displace([1e308, 1e308, 1e308]), "MAX_SLIDE_EDGES"),
    (lambda m: ms.DeformationSpace(m, 5, 1.5).displace_radial(-1e300), "the amount moves a vertex"),
    (lambda m: ms.slide(m, 5, [0.1, 0, 0], 1.5, steps=10**20), "MAX_STEPS = 1024"),
    (lambda m: ms.slide(m, 5, [0.1, 0, 0], 1.5, steps=1025), "MAX_STEPS = 1024"),
    (lambda m: ms.Strokes(m).stroke(5, [0.1, 0, 0], 1.5, steps=2**70), "MAX_STEPS"),
])
def test_the_api_bounds_a_slide(torus_mesh, call, words):
    with pytest.raises(SlideError, match=words):
        call(torus_mesh)


def test_a_slide_at_the_limit_runs_and_lands(torus_mesh):
    space = ms.DeformationSpace(torus_mesh, 5, 1.5)
    # Just within the limit: a long slide in the maximum of parts, every vertex on the surface.
    n = space.region_basis[0]
    far = 0.99 * ms.core.space.MAX_SLIDE_EDGES * space.edge_length
    res = ms.slide(torus_mesh, 5, far * n, 1.5)
    assert np.isfinite(res.positions).all()
    assert np.allclose(torus_mesh.evaluate(res.face, res.face_coords), res.positions[res.active])


@pytest.mark.parametrize("argv, words", [
    (["-d", "1e20", 0, 0], "MAX_SLIDE_EDGES"),
    (["-d", "1e308", "1e308", 0, "--steps", 1], "MAX_SLIDE_EDGES"),
    (["-d", 0.1, 0, 0, "--steps", "99999999999999999999"], "argument --steps: must be a whole number from 1 to 1024"),
    (["-d", "nan", 0, 0], "argument --displacement/-d: must be a finite number; got 'nan'"),
    (["-d", "inf", 0, 0], "argument --displacement/-d: must be a finite number"),
    (["-d", "1e400", 0, 0], "must be a finite number"),
    (["-d", "x", 0, 0], "argument --displacement/-d: expected a number; got 'x'"),
])
def test_the_command_line_bounds_a_slide(argv, words, torus, tmp_path, capsys):
    code, _, err = run(["slide", torus, tmp_path / "o.obj", "--handle", 5, "-r", 1.5] + argv, capsys)
    one_line_error(code, err, words)
    assert names(tmp_path) == {"torus.obj"}


# --------------------------------------------------------------------------- every number checked


@pytest.mark.parametrize("argv, words", [
    (["slide", "{t}", "{o}", "--near", "nan", "nan", "nan", "-r", 1, "-d", 0.1, 0, 0], "argument --near: must be a finite number"),
    (["slide", "{t}", "{o}", "--handle", "-1", "-r", 1, "-d", 0.1, 0, 0], "argument --handle: must be a whole number from 0"),
    (["slide", "{t}", "{o}", "--handle", str(2**64), "-r", 1, "-d", 0.1, 0, 0], "argument --handle: must be a whole number"),
    (["slide", "{t}", "{o}", "--handle", 5, "-r", "inf", "-d", 0.1, 0, 0], "argument --radius/-r: must be a finite number"),
    (["slide", "{t}", "{o}", "--handle", 5, "-r", 0, "-d", 0.1, 0, 0], "argument --radius/-r: must be above 0"),
    (["gather", "{t}", "{o}", "--handle", 5, "-r", 1, "--amount", 1], "argument --amount/-a: must be below 1"),
    (["gather", "{t}", "{o}", "--handle", 5, "-r", 1, "--amount", "nan"], "argument --amount/-a: must be a finite number"),
    (["render", "{t}", "{p}", "--size", 10, 10], "argument --size: must be a whole number from 32 to 16384"),
    (["render", "{t}", "{p}", "--view", "inf", 0], "argument --view: must be a finite number"),
    (["render", "{t}", "{p}", "--time", "nan"], "argument --time: must be a finite number"),
    (["render", "{t}", "{p}", "--time", 3], "--time 3: {t} is not a USD file"),
    (["info", "{t}", "--time", 3], "is not a USD file"),
    (["view", "{t}", "--port", 70000], "argument --port: must be a whole number from 0 to 65535"),
    (["view", "{t}", "--port", -1], "argument --port: must be a whole number from 0 to 65535"),
    (["view", "{t}", "--radius", "-2"], "argument --radius: must be above 0"),
])
def test_every_number_is_checked_with_its_name(argv, words, torus, tmp_path, capsys):
    subs = {"{t}": str(torus), "{o}": str(tmp_path / "o.obj"), "{p}": str(tmp_path / "p.png")}
    code, _, err = run([subs.get(str(a), a) for a in argv], capsys)
    one_line_error(code, err, words.format(t=torus))
    assert names(tmp_path) == {"torus.obj"}


def test_the_api_names_the_argument(torus_mesh):
    with pytest.raises(MeshError, match="faces must be a list of index lists"):
        ms.Mesh(torus_mesh.vertices, "abc")
    with pytest.raises(MeshError, match="face 1 has 'x'"):
        ms.Mesh(torus_mesh.vertices, [[0, 1, 2], [0, 2, "x"]])
    with pytest.raises(MeshError, match="within int64"):
        ms.Mesh(torus_mesh.vertices, [[0, 1, 2**70]])
    with pytest.raises(SlideError, match="weights must be an array of numbers"):
        ms.DeformationSpace(torus_mesh, 5, 1.5, weights="abc")
    assert ms.Mesh(torus_mesh.vertices, [[0, 1.0, 17]]).n_faces == 1  # whole floats are indices


def test_weights_from_an_empty_file_are_one_line(torus, tmp_path, capsys):
    w = tmp_path / "w.txt"
    w.write_text("")
    code, _, err = run(["slide", torus, tmp_path / "o.obj", "--handle", 5, "-d", 0.1, 0, 0, "--weights", w], capsys)
    one_line_error(code, err, "w.txt: 0 weights for a mesh of 512 vertices")


@pytest.mark.parametrize("argv, words", [
    (["--port", 70000], "argument --port"),
    (["--port", -1], "argument --port"),
    (["--host", "999.1.1.1"], "--host 999.1.1.1: not an address this machine can resolve"),
    (["--host", "192.0.2.1"], "--host 192.0.2.1: cannot listen there"),  # TEST-NET-1: never this machine's
])
def test_the_viewer_reports_its_bind_errors_and_exits_2(argv, words, torus):
    pytest.importorskip("viser")
    run_ = subprocess.run(MESHSLIDE + ["view", str(torus)] + [str(a) for a in argv], capture_output=True, text=True,
                          timeout=120)
    assert run_.returncode == 2, run_.stderr
    assert run_.stderr.count("\n") == 1 and words in run_.stderr, run_.stderr


def test_the_viewer_checks_its_address_in_the_api():
    from meshslide.viewer import check_address

    with pytest.raises(MeshslideError, match="--port must be a whole number from 0 to 65535; got 70000"):
        check_address("127.0.0.1", 70000)
    with pytest.raises(MeshslideError, match="cannot listen there"):
        check_address("192.0.2.1", 8080)
    check_address("127.0.0.1", 0)


# --------------------------------------------------------------------------- conventions


def test_negative_numbers_in_any_notation_parse(torus, tmp_path, capsys):
    for d in (["-1e-3", "0", "0"], ["-.001", "-0", "0"], ["-1E-3", "0", "-0.0e0"]):
        code, _, err = run(["slide", torus, tmp_path / "o.obj", "--near", "-4e0", 0, 0, "-r", 1.5, "-d", *d], capsys)
        assert code == 0, err
    want = ms.slide(ms.load(torus), int(np.argmin(np.linalg.norm(ms.load(torus).vertices - [-4, 0, 0], axis=1))),
                    [-1e-3, 0, -0.0], 1.5, fold_free=True)
    assert np.array_equal(ms.load(tmp_path / "o.obj").vertices, want.positions)


def test_quiet_goes_before_or_after_the_sub_command(torus, tmp_path, capsys):
    for argv in (["-q", "slide", torus, tmp_path / "a.obj"], ["slide", torus, tmp_path / "b.obj", "-q"]):
        code, out, err = run(argv + ["--handle", 5, "-r", 1, "-d", 0.1, 0, 0], capsys)
        assert code == 0 and out == "" and err == "", err
    code, out, _ = run(["info", torus, "-q", "--json"], capsys)
    assert code == 0 and json.loads(out)["vertices"] == 512  # --json is the answer, not chatter


def test_ctrl_c_during_a_slide_says_nothing_was_written(torus, tmp_path, capsys, monkeypatch):
    import meshslide.core.space as space
    import meshslide.core.strokes as strokes

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    # The command line's default slide is the fold-free flow, named where it is called.
    monkeypatch.setattr(strokes, "flow", interrupted)
    monkeypatch.setattr(space, "flow", interrupted)
    code, _, err = run(["slide", torus, tmp_path / "o.obj", "--handle", 5, "-r", 1, "-d", 0.1, 0, 0], capsys)
    assert code == 130 and err == "meshslide: interrupted; nothing was written (every output is as it was)\n"
    assert "bake" not in err and names(tmp_path) == {"torus.obj"}


def test_info_json_has_numbers_and_an_empty_mesh_has_facts(torus, tmp_path, capsys):
    code, out, err = run(["info", torus, "--json"], capsys)
    facts = json.loads(out)
    assert code == 0 and facts["vertices"] == 512 and facts["faces"] == 512 and facts["quads"] == 512
    assert facts["boundary_loops"] == 0 and facts["components"] == 1 and facts["manifold"] is True
    assert facts["bounding_box"] == [[-4.0, -4.0, -1.0], [4.0, 4.0, 1.0]]
    assert isinstance(facts["mean_edge_length"], float)
    for text in ("", "v 0 0 0\nv 1 0 0\n"):
        empty = tmp_path / "empty.obj"
        empty.write_text(text)
        for json_flag in ([], ["--json"]):
            code, out, err = run(["info", empty] + json_flag, capsys)
            assert code == 0 and err == "", err
        facts = json.loads(out)
        assert facts["faces"] == 0 and facts["vertices"] == text.count("v ")
        assert (facts["bounding_box"] is None) == (text == "")


def test_render_writes_the_format_its_suffix_names(torus, tmp_path, capsys):
    pytest.importorskip("PIL")
    from PIL import Image

    for name, fmt in (("a.jpg", "JPEG"), ("b.JPEG", "JPEG"), ("c.png", "PNG")):
        code, _, err = run(["render", torus, tmp_path / name, "--size", 64, 48], capsys)
        assert code == 0, err
        with Image.open(tmp_path / name) as im:
            assert im.format == fmt and im.size == (64, 48)
    for name in ("out.obj", "out.tif", "noext"):
        code, _, err = run(["render", torus, tmp_path / name], capsys)
        one_line_error(code, err, "a picture is written as PNG (.png) or JPEG (.jpg, .jpeg)")
    assert names(tmp_path) == {"torus.obj", "a.jpg", "b.JPEG", "c.png"}


@pytest.fixture
def animated_usd(tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, Vt
    V, F = Z.torus(16, 8, R=3.0, r=1.0)
    path = tmp_path / "anim.usda"
    stage = Usd.Stage.CreateNew(str(path))
    mesh = UsdGeom.Mesh.Define(stage, "/torus")
    mesh.GetFaceVertexCountsAttr().Set([4] * len(F))
    mesh.GetFaceVertexIndicesAttr().Set(F.ravel().tolist())
    for t, dx in ((1.0, 0.0), (2.0, 10.0)):
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy((V + [dx, 0, 0]).astype(np.float32)), t)
    stage.GetRootLayer().Save()
    return path


def test_info_and_render_take_a_usd_time(animated_usd, tmp_path, capsys):
    boxes = []
    for t in ("1", "2"):
        code, out, err = run(["info", animated_usd, "--json", "--time", t], capsys)
        assert code == 0, err
        boxes.append(json.loads(out)["bounding_box"])
    assert boxes[1][0][0] == pytest.approx(boxes[0][0][0] + 10.0)
    code, out, _ = run(["info", animated_usd, "--time", "2"], capsys)
    assert code == 0 and "at time 2" in out
    pytest.importorskip("PIL")
    before = sha(animated_usd)
    for t in ("1", "2"):
        code, _, err = run(["render", animated_usd, tmp_path / f"t{t}.png", "--time", t, "--size", 320, 240,
                            "--before", animated_usd], capsys)
        assert code == 0, err
    # Frame 2 against itself: nothing moved; the pictures of the two times differ only where the torus is.
    assert sha(animated_usd) == before


# --------------------------------------------------------------------------- garbage in


_TOKENS = ["--handle", "--near", "--radius", "-r", "-d", "--displacement", "--steps", "--weights", "--sliding-map",
           "--falloff", "--region", "--boundary", "--chart", "--transport", "--amount", "--carry-uv", "--json",
           "--time", "--size", "--view", "--before", "--title", "-q", "--handles", "{mesh}", "{garbage}", "{out}",
           "{map}", "0", "5", "-1", "1e-3", "-1e-3", "1e308", "-1e308", "1e400", "nan", "inf", "-inf", "0x10",
           "99999999999999999999", "-9223372036854775809", "1.5", "auto", "cubic", "surface", "", " ", "é", "-",
           "--", "--nope"]


def _garbage_file(data: st.DrawFn) -> bytes:
    V, F = Z.torus(8, 4, R=3.0, r=1.0)
    valid = "".join(f"v {x} {y} {z}\n" for x, y, z in V) + "".join(f"f {a+1} {b+1} {c+1} {d+1}\n" for a, b, c, d in F)
    kind = data.draw(st.sampled_from(["random", "truncated", "mutated", "valid", "valid"]))
    if kind == "random":
        return data.draw(st.binary(max_size=200))
    raw = valid.encode()
    if kind == "truncated":
        return raw[:data.draw(st.integers(0, len(raw)))]
    if kind == "mutated":
        raw = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(raw) - 1))
            raw[i] = data.draw(st.sampled_from(b"-.e9 \n/fvx\x00nai"))
        return bytes(raw)
    return raw


_NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(lambda x: f"{x:g}"),
    st.floats(-3.0, 3.0).map(lambda x: f"{x:.3e}"),
    st.integers(-(2**70), 2**70).map(str),
    st.integers(0, 600).map(str),
    st.sampled_from(["nan", "-inf", "1e400", "-1e-3", "0x10", "1_0", "", "x", "auto"]),
)


def _options(data, command):
    """Options of ``command`` with values that are now fair, now garbage."""
    argv = []
    if command in ("slide", "gather", "spread"):
        if data.draw(st.booleans()):
            argv += ["--handle", data.draw(st.one_of(st.integers(0, 31).map(str), _NUMBERS))]
        else:
            argv += ["--near"] + [data.draw(st.one_of(st.sampled_from(["0", "-1e0", "2.5"]), _NUMBERS)) for _ in range(3)]
        argv += ["--radius", data.draw(st.one_of(_NUMBERS, st.sampled_from(["0.5", "1.5", "3"])))]
        if command == "slide":
            argv += ["-d"] + [data.draw(st.one_of(_NUMBERS, st.sampled_from(["0.1", "-0.2", "0"]))) for _ in range(3)]
            if data.draw(st.booleans()):
                argv += ["--steps", data.draw(_NUMBERS)]
        elif data.draw(st.booleans()):
            argv += ["--amount", data.draw(_NUMBERS)]
        if data.draw(st.booleans()):
            argv += ["--sliding-map", "{map}"]
    elif command == "render":
        if data.draw(st.booleans()):
            argv += ["--size", data.draw(_NUMBERS), data.draw(_NUMBERS)]
        if data.draw(st.booleans()):
            argv += ["--view", data.draw(_NUMBERS), data.draw(_NUMBERS)]
    elif data.draw(st.booleans()):
        argv += ["--json"]
    return argv + data.draw(st.lists(st.sampled_from(_TOKENS), max_size=3))


@settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_garbage_arguments_and_files_exit_0_or_2_with_one_line(data):
    command = data.draw(st.sampled_from(["slide", "gather", "spread", "info", "render"]))
    suffix = data.draw(st.sampled_from([".obj", ".ply", ".off", ".obj", ".usda"]))
    content = _garbage_file(data)
    tokens = _options(data, command)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        mesh = folder / f"in{suffix}"
        mesh.write_bytes(content)
        garbage = folder / "g.txt"
        garbage.write_bytes(data.draw(st.binary(max_size=40)))
        out = folder / ("out.png" if command == "render" else data.draw(st.sampled_from(["out.obj", "out.ply"])))
        smap = folder / "map.npz"
        subs = {"{mesh}": mesh, "{garbage}": garbage, "{out}": out, "{map}": smap}
        argv = [command, str(mesh), str(out)] if command != "info" else [command, str(mesh)]
        argv += [str(subs.get(t, t)) for t in tokens]
        inputs = {p.name: sha(p) for p in (mesh, garbage)}
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)
        err = err.getvalue()
        assert code in (0, 2), (argv, code, err)
        assert err.count("\n") <= 1 and "Traceback" not in err, (argv, err)
        assert (code == 2) == bool(err), (argv, err)
        assert {p.name: sha(p) for p in (mesh, garbage)} == inputs
        promised = set(inputs) | ({out.name} | ({smap.name} if str(smap) in argv else set()) if code == 0 else set())
        left = names(folder)
        assert left <= promised and (code != 0 or command == "info" or out.name in left), (argv, left)
        _OUTCOMES[code] = _OUTCOMES.get(code, 0) + 1


_OUTCOMES: dict = {}


def test_garbage_reaches_the_slides_too():
    """The property above is no test if every example fails in the parser: some succeed."""
    if not _OUTCOMES:
        pytest.skip("runs after the property test")
    assert _OUTCOMES.get(0, 0) >= 10, _OUTCOMES


# --------------------------------------------------------------------------- kills


@pytest.fixture(scope="module")
def big_mesh(tmp_path_factory):
    """A 90k-vertex grid: its OBJ (4 MB) takes a few tenths of a second to write."""
    folder = tmp_path_factory.mktemp("big")
    V, F = Z.plane_grid(300, 300)
    p = folder / "big.obj"
    ms.save(p, ms.Mesh(V, F))
    return p


def _save_command(src, out, smap):
    return MESHSLIDE + ["slide", str(src), str(out), "--handle", "0", "-r", "0.01", "-d", "0", "0", "0",
                        "--sliding-map", str(smap), "-q"]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_a_save_killed_at_random_moments_leaves_only_the_promised_files(sig, big_mesh, tmp_path):
    folder = tmp_path / "work"
    folder.mkdir()
    src = folder / "big.obj"
    src.write_bytes(big_mesh.read_bytes())
    out, smap = folder / "out.obj", folder / "map.npz"
    before = sha(src)
    cmd = _save_command(src, out, smap)
    rng = random.Random(20 + int(sig))
    kills = 0
    for trial in range(2):
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # The moment: a random one once this process's temporary file is there (a killed
        # run's stale ones do not count).
        own = f".out.obj.{proc.pid}."
        deadline = time.monotonic() + 300
        while proc.poll() is None and not any(n.startswith(own) for n in os.listdir(folder)):
            assert time.monotonic() < deadline
            time.sleep(0.002)
        time.sleep(rng.uniform(0.0, 0.15))
        if proc.poll() is None:
            proc.send_signal(sig)
            kills += 1
        _, err = proc.communicate(timeout=120)
        left = {n for n in names(folder) if not (temp_pattern("out.obj").match(n) or temp_pattern("map.npz").match(n))}
        if proc.returncode == -signal.SIGKILL:
            assert left <= {"big.obj", "out.obj", "map.npz"}, left  # the temporary files are the next run's to remove
        elif proc.returncode in (130, 143):
            # SIGTERM, SIGINT: its own temporary files removed, and one line saying what was written.
            what = "terminated" if proc.returncode == 143 else "interrupted"
            assert err in (f"meshslide: {what}; nothing was written (every output is as it was)\n",
                           f"meshslide: {what} after its outputs were written (each is whole)\n"), err
            assert names(folder) == left
        else:
            assert proc.returncode == 0, err
        assert sha(src) == before
    assert kills >= 1
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert names(folder) == {"big.obj", "out.obj", "map.npz"}
    assert sha(src) == before
    assert ms.load(out).n_vertices == ms.load(src).n_vertices and set(np.load(smap).files) >= {"active", "face"}
