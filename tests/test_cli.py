"""The ``meshslide`` command, end to end, in-process and as a real subprocess."""

import json
import shutil
import re
import subprocess
import sys

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
from meshslide.cli import main


@pytest.fixture
def grid(tmp_path):
    V, F = Z.plane_grid(20, 20)
    p = tmp_path / "grid.obj"
    ms.save(p, ms.Mesh(V, F))
    return p


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_info(grid, capsys):
    code, out, err = run(["info", grid, "--json"], capsys)
    assert code == 0 and err == ""
    facts = json.loads(out)
    assert facts["vertices"] == 441 and facts["boundary_loops"] == 1 and facts["boundary_edges"] == 80
    code, out, _ = run(["info", grid], capsys)
    assert "quads" in out


def test_slide_with_near_and_sliding_map(grid, tmp_path, capsys):
    out_mesh = tmp_path / "out.ply"
    smap = tmp_path / "map.npz"
    code, out, err = run(["slide", grid, out_mesh, "--near", 0.01, 0.0, 0.0, "-d", 0.05, 0.02, 0.3,
                          "--radius", 0.3, "--sliding-map", smap, "--falloff", "smooth"], capsys)
    assert code == 0, err
    res = ms.load(out_mesh)
    src = ms.load(grid)
    m = np.load(smap)
    assert np.allclose(src.evaluate(m["face"], m["face_coords"]), res.vertices[m["active"]])
    h = int(np.argmin(np.linalg.norm(src.vertices - [0.01, 0, 0], axis=1)))
    want = ms.slide(src, h, [0.05, 0.02, 0.3], radius=0.3, falloff="smooth", fold_free=True)  # the default
    assert np.array_equal(res.vertices, want.positions)


def test_slide_in_steps(grid, tmp_path, capsys):
    out_mesh = tmp_path / "out.obj"
    code, out, err = run(["slide", grid, out_mesh, "--handle", 220, "-d", 0.1, 0.05, 0, "--radius", 0.4,
                          "--steps", 4, "--paper"], capsys)
    assert code == 0, err
    src = ms.load(grid)
    want = ms.slide(src, 220, [0.1, 0.05, 0], radius=0.4, steps=4)
    assert np.allclose(ms.load(out_mesh).vertices, want.positions, atol=1e-9)  # OBJ keeps 10+ digits
    assert not np.allclose(want.positions, src.vertices)


def test_slide_with_weights(grid, tmp_path, capsys):
    w = np.zeros(441)
    w[200:240] = 0.5
    np.save(tmp_path / "w.npy", w)
    np.savetxt(tmp_path / "w.txt", w)
    for f in ("w.npy", "w.txt"):
        code, _, err = run(["slide", grid, tmp_path / f"out_{f}.obj", "--handle", 220, "-d", 0.02, 0, 0,
                            "--weights", tmp_path / f], capsys)
        assert code == 0, err
    a = ms.load(tmp_path / "out_w.npy.obj").vertices
    assert np.array_equal(a, ms.load(tmp_path / "out_w.txt.obj").vertices)
    moved = np.flatnonzero(np.any(a != ms.load(grid).vertices, axis=1))
    assert set(moved) <= set(range(200, 240)) and moved.size > 10


@pytest.mark.parametrize(
    "argv, words",
    [
        (["slide", "{grid}", "{out}", "--handle", "9999", "-d", "0.1", "0", "0", "--radius", "0.3"], "handle 9999 is out of range"),
        (["slide", "{grid}", "{out}", "--handle", "3", "-d", "0.1", "0", "0"], "give --radius"),
        (["slide", "{grid}", "{out}", "--handle", "3", "-d", "0.1", "0", "0", "--radius", "-1"], "argument --radius/-r: must be above 0"),
        (["slide", "{grid}", "{out}", "--handle", "3", "-d", "0.1", "0", "--radius", "1"], "expected 3 arguments"),
        (["slide", "{grid}", "{out}", "--handle", "3", "-d", "0.1", "0", "0", "--radius", "1", "--falloff", "x"], "invalid choice"),
        (["slide", "{grid}", "{out}", "--handle", "3", "-d", "0", "0", "0", "--radius", "1", "--weights", "{grid}"], "cannot read weights"),
        (["slide", "{missing}", "{out}", "--handle", "3", "-d", "0.1", "0", "0", "--radius", "1"], "no such file"),
        (["slide", "{bad}", "{out}", "--handle", "3", "-d", "0.1", "0", "0", "--radius", "1"], "non-manifold edge"),
        (["slide", "{grid}", "{outbad}", "--handle", "3", "-d", "0.1", "0", "0", "--radius", "1"], "unknown mesh format"),
        (["slide", "{grid}", "{out}", "--handle", "3", "-d", "0.1", "0", "0", "--radius", "1", "--steps", "0"], "argument --steps: must be a whole number from 1 to 1024"),
        (["info"], "the following arguments are required"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_output(argv, words, grid, tmp_path, capsys):
    bad = tmp_path / "bad.obj"
    V, F = Z.nonmanifold_edge()
    bad.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V) + "".join(f"f {a+1} {b+1} {c+1}\n" for a, b, c in F))
    subs = {"{grid}": grid, "{out}": tmp_path / "o.obj", "{missing}": tmp_path / "nope.obj", "{bad}": bad,
            "{outbad}": tmp_path / "o.xyz"}
    argv = [str(subs.get(a, a)) for a in argv]
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run(argv, capsys)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("meshslide: error: ") and words in err, err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_render(grid, tmp_path, capsys):
    src = ms.load(grid)
    res = ms.slide(src, 220, [0.05, 0, 0], radius=0.3)
    moved = tmp_path / "moved.obj"
    ms.save(moved, src.with_positions(res.positions))
    code, _, err = run(["render", moved, tmp_path / "a.png", "--before", grid, "--side-by-side", "--size", 400, 200], capsys)
    assert code == 0, err
    from PIL import Image

    assert Image.open(tmp_path / "a.png").size == (400, 200)


def test_demo_as_a_real_command(tmp_path):
    exe = shutil.which("meshslide") or None
    cmd = [exe, "demo", str(tmp_path / "demo")] if exe else [sys.executable, "-m", "meshslide.cli", "demo", str(tmp_path / "demo")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    for name in ("ict_face_slid.obj", "ict_face.obj", "sliding_map.npz", "before_after.png"):
        assert (tmp_path / "demo" / name).stat().st_size > 0
    a = ms.load(tmp_path / "demo" / "ict_face.obj")
    b = ms.load(tmp_path / "demo" / "ict_face_slid.obj")
    m = np.load(tmp_path / "demo" / "sliding_map.npz")
    assert np.allclose(a.evaluate(m["face"], m["face_coords"]), b.vertices[m["active"]])
    assert m["active"].size > 500
    assert "active vertices" in done.stdout
    # The demo slides fold-free, as the command line does by default: no face turns over.
    assert re.findall(r"flipped faces\W+([\d,]+)", done.stdout) == ["0"], done.stdout


def test_quiet_prints_nothing(grid, tmp_path, capsys):
    code, out, err = run(["-q", "slide", grid, tmp_path / "o.obj", "--handle", 220, "-d", 0.02, 0, 0, "--radius", 0.3], capsys)
    assert code == 0 and out == "" and err == ""


def test_several_handles_from_a_json_file(grid, tmp_path, capsys):
    spec = [{"vertex": 150, "displacement": [0.03, 0, 0], "radius": 0.25},
            {"near": [0.2, 0.2, 0.0], "displacement": [0, -0.02, 0], "radius": 0.2, "falloff": "smooth"}]
    (tmp_path / "h.json").write_text(json.dumps(spec))
    code, _, err = run(["slide", grid, tmp_path / "o.obj", "--handles", tmp_path / "h.json", "--boundary", "slide"], capsys)
    assert code == 0, err
    src = ms.load(grid)
    h2 = int(np.argmin(np.linalg.norm(src.vertices - [0.2, 0.2, 0], axis=1)))
    space = ms.DeformationSpace.from_handles(src, [ms.Handle(150, 0.25), ms.Handle(h2, 0.2, "smooth")], boundary="slide")
    want = space.displace([[0.03, 0, 0], [0, -0.02, 0]], fold_free=True).positions
    assert np.array_equal(ms.load(tmp_path / "o.obj").vertices, want)
    code, _, err = run(["slide", grid, tmp_path / "p.obj", "--handles", tmp_path / "h.json", "--boundary", "slide",
                        "--paper"], capsys)
    assert code == 0, err
    assert np.array_equal(ms.load(tmp_path / "p.obj").vertices, space.displace([[0.03, 0, 0], [0, -0.02, 0]]).positions)


def test_slide_is_fold_free_and_the_papers_slide_says_when_it_folds(tmp_path, capsys):
    """|d| = 2 r on a grid: the paper's map folds (1.5 |d| / r > 1); the command line's
    default, the flow, does not, and its summary says so; --paper gives the paper's map
    and a one-line warning naming the folded faces."""
    V, F = Z.plane_grid(40, 40)
    src = ms.Mesh(V, F)
    p = tmp_path / "g.obj"
    ms.save(p, src)
    h = int(np.argmin(np.linalg.norm(V - [-0.15, 0, 0], axis=1)))
    args = ["slide", p, tmp_path / "o.obj", "--handle", h, "-d", 0.3, 0, 0, "--radius", 0.15]
    code, out, err = run(args, capsys)
    assert code == 0, err
    assert "flipped faces" in out and "held back" in out and "folded" not in out
    row = next(line for line in out.splitlines() if "flipped faces" in line)
    assert row.split()[-2] == "0", row
    want = ms.slide(src, h, [0.3, 0, 0], radius=0.15, fold_free=True)
    assert np.allclose(ms.load(tmp_path / "o.obj").vertices, want.positions, atol=1e-9)
    code, out, err = run(args + ["--paper"], capsys)
    assert code == 0, err
    paper = ms.slide(src, h, [0.3, 0, 0], radius=0.15)
    n = paper.quality()["flipped_faces"].size
    assert n > 0
    assert f"{n} faces folded; drop --paper to slide without folding" in out
    assert np.allclose(ms.load(tmp_path / "o.obj").vertices, paper.positions, atol=1e-9)
    # A slide of the paper's that does not fold says nothing.
    code, out, err = run(["slide", p, tmp_path / "o.obj", "--handle", h, "-d", 0.02, 0, 0, "--radius", 0.15, "--paper"],
                         capsys)
    assert code == 0 and "folded" not in out


@pytest.mark.parametrize("spec, words", [
    ("[]", "non-empty list"),
    ("{", "not valid JSON"),
    ('[{"vertex": 1}]', "handle 0: 'displacement' must be 3 numbers"),
    ('[{"vertex": 1, "displacement": [0, 0, 0]}]', "handle 0: give 'radius' (or 'weights', which set the region themselves)"),
    ('[{"vertex": 1, "displacement": [0, 0, 0], "radius": 1}, {"vertex": "x", "displacement": [0, 0, 0]}]',
     "handle 1: 'vertex' must be an integer"),
    ('[{"vertex": 1, "near": [0, 0, 0], "displacement": [0, 0, 0], "radius": 1}]', "exactly one of 'vertex' or 'near'"),
    ('[{"vertex": 1, "displacement": [0, 0, 0], "radius": 1, "size": 3}]', "unknown field(s) ['size']"),
    ('[{"vertex": 1, "displacement": [0, 0, 0], "radius": 1, "falloff": "quartic"}]', "handle 0: unknown falloff 'quartic'; expected one of"),
])
def test_bad_handles_files_name_the_field(spec, words, grid, tmp_path, capsys):
    (tmp_path / "h.json").write_text(spec)
    code, _, err = run(["slide", grid, tmp_path / "o.obj", "--handles", tmp_path / "h.json"], capsys)
    assert code == 2 and words in err and err.count("\n") == 1, err
    assert not (tmp_path / "o.obj").exists()


def test_gather_spread_and_the_surface_region(grid, tmp_path, capsys):
    src = ms.load(grid)
    for cmd, sign in (("gather", 1), ("spread", -1)):
        code, _, err = run([cmd, grid, tmp_path / f"{cmd}.obj", "--handle", 220, "--radius", 0.3, "--amount", 0.4,
                            "--region", "surface"], capsys)
        assert code == 0, err
        want = ms.DeformationSpace(src, 220, 0.3, region="surface").displace_radial(sign * 0.4).positions
        assert np.array_equal(ms.load(tmp_path / f"{cmd}.obj").vertices, want)
    code, _, err = run(["gather", grid, tmp_path / "x.obj", "--handle", 220, "--radius", 0.3, "--amount", 1.5], capsys)
    assert code == 2 and "below 1" in err


def test_carry_uv_keeps_the_texture_on_the_surface(tmp_path, capsys):
    V, F = Z.plane_grid(20, 20)
    uv = V[np.asarray(F).ravel(), :2] + 0.5  # per-corner UVs, linear in the plane
    src = tmp_path / "tex.obj"
    ms.save(src, ms.Mesh(V, F, corner_data={"uv": uv}))
    code, _, err = run(["slide", src, tmp_path / "o.obj", "--handle", 220, "-d", 0.05, 0.02, 0, "--radius", 0.3,
                        "--carry-uv"], capsys)
    assert code == 0, err
    out = ms.load(tmp_path / "o.obj")
    assert np.allclose(out.corner_data["uv"], out.vertices[out.face_vertices, :2] + 0.5, atol=1e-12)
    code, _, err = run(["slide", src, tmp_path / "p.obj", "--handle", 220, "-d", 0.05, 0.02, 0, "--radius", 0.3], capsys)
    assert np.array_equal(ms.load(tmp_path / "p.obj").corner_data["uv"], ms.load(src).corner_data["uv"])
    plain = tmp_path / "plain.obj"
    ms.save(plain, ms.Mesh(V, F))
    code, _, err = run(["slide", plain, tmp_path / "q.obj", "--handle", 220, "-d", 0.05, 0, 0, "--radius", 0.3,
                        "--carry-uv"], capsys)
    assert code == 2 and "has no UVs" in err and not (tmp_path / "q.obj").exists()


def test_view_refuses_a_bad_file_before_serving(tmp_path, capsys):
    code, _, err = run(["view", tmp_path / "nope.obj"], capsys)
    assert code == 2 and "no such file" in err and err.count("\n") == 1


def test_the_mode_options_offer_the_engines_own_tables_and_defaults(capsys):
    """The command line's choices are read from the engine's tables: a new transport,
    chart, region or boundary mode is offered without editing the parser."""
    from meshslide.core.charts import CHARTS
    from meshslide.core.region import REGIONS
    from meshslide.core.space import BOUNDARY_MODES
    from meshslide.core.transports import DEFAULT_TRANSPORT, TRANSPORTS

    with pytest.raises(SystemExit) as info:
        main(["slide", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert info.value.code == 0
    for option, table in (("--transport", TRANSPORTS), ("--chart", CHARTS), ("--region", REGIONS),
                          ("--boundary", BOUNDARY_MODES)):
        assert f"{option} {{{','.join(table)}}}" in text, option
    assert f"default: {DEFAULT_TRANSPORT}" in text


def _on_a_terminal(argv, env, timeout=600):
    """Run the command line on a pseudo-terminal; returns everything it wrote."""
    import os
    import pty
    import select

    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "meshslide.cli", *argv], stdin=slave, stdout=slave, stderr=slave,
                         env=env, close_fds=True)
    os.close(slave)
    chunks = []
    try:
        while True:
            ready, _, _ = select.select([master], [], [], timeout)
            if not ready:
                p.kill()
                raise AssertionError("the command wrote nothing for too long")
            try:
                data = os.read(master, 65536)
            except OSError:  # the child closed the terminal
                break
            if not data:
                break
            chunks.append(data)
    finally:
        os.close(master)
        p.wait(timeout)
    assert p.returncode == 0, b"".join(chunks).decode(errors="replace")
    return b"".join(chunks).decode(errors="replace")


def test_a_cold_first_run_shows_the_compile_moving_and_the_next_run_does_not(tmp_path):
    import os

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), COLUMNS="120")
    mesh = str(__import__("pathlib").Path(__file__).parent / "data" / "spot_control_mesh.obj")
    first = _on_a_terminal(["info", mesh], env)
    # The spinner redraws at its own rate, so which counts it shows depends on the machine's
    # speed: they rise, and more than one is shown on the way.
    counts = [int(x) for x in __import__("re").findall(r"first run only\): (\d+) compiled", first)]
    assert counts == sorted(counts) and len(set(counts)) >= 2 and counts[-1] > 5, first
    assert f"compiled {counts[-1]} kernels in" in first
    assert str(tmp_path / "cache") in first.replace("\r", "").replace("\n", "")
    second = _on_a_terminal(["info", mesh], env)
    assert "compiling kernels" not in second and "compiled" not in second
    assert "vertices" in second and "188" in second
