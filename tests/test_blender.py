"""The Blender extension (``blender/``), built by ``blender/build.py`` and run headless in bpy.

bpy (the ``bpy`` wheel from the package index) needs Python 3.11 and numpy < 2, so it
lives in its own virtual environment, WITHOUT meshslide installed (the extension's
zip brings it); each test runs a script there:

    python3.11 -m venv tests/.venv-blender
    tests/.venv-blender/bin/pip install "bpy==5.0.*" "numpy<2" numba

The environment is ``$MESHSLIDE_BLENDER_VENV``, else ``tests/.venv-blender``, else
``.venv-blender``; without one (or without bpy in it) these tests are skipped.  The
scripts that test the add-on's parts against the library take both from this
checkout (``src/`` and ``blender/`` on ``sys.path``); the install tests take nothing
from it but the zips.
"""

import importlib.util
import json
import os
import pathlib
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

HERE = pathlib.Path(__file__).parent
ROOT = HERE.parent
ADDON_DIR = ROOT / "blender"
DATA = HERE / "data"
VERSION = "0.1.0"


def _venv_python():
    cands = []
    if os.environ.get("MESHSLIDE_BLENDER_VENV"):
        cands.append(pathlib.Path(os.environ["MESHSLIDE_BLENDER_VENV"]))
    cands += [HERE / ".venv-blender", ROOT / ".venv-blender"]
    for venv in cands:
        py = venv / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
        if py.exists():
            return venv, py
    return None, None


VENV, PY = _venv_python()


def _bpy_ok():
    if PY is None:
        return False, ("no bpy virtual environment (set MESHSLIDE_BLENDER_VENV, or make tests/.venv-blender: "
                       'python3.11 -m venv tests/.venv-blender && tests/.venv-blender/bin/pip install "bpy==5.0.*" '
                       '"numpy<2" numba)')
    r = subprocess.run([str(PY), "-c", "import bpy, numba"], capture_output=True, text=True, timeout=300)
    if r.returncode:
        return False, f"{PY} cannot import bpy and numba: {r.stderr.strip().splitlines()[-1:]}"
    return True, ""


_OK, _WHY = _bpy_ok()
needs_bpy = pytest.mark.skipif(not _OK, reason=_WHY)


def _module(name, path):
    """A module of the add-on that needs no bpy (pure numpy), loaded from its file."""
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


build = _module("meshslide_blender_build", ADDON_DIR / "build.py")

# Shared by every script: an independent check that points lie on a mesh's surface
# (Blender's BVH tree over the faces, quads tessellated along their bilinear patch).
HELPERS = """
import numpy as np

def surface_tree(P, totals, loops, n=8):
    from mathutils.bvhtree import BVHTree
    starts = np.r_[0, np.cumsum(totals)[:-1]]
    verts, polys = [], []
    tri = totals == 3
    for s in starts[tri]:
        k = len(verts)
        verts += [tuple(P[v]) for v in loops[s:s + 3]]
        polys.append((k, k + 1, k + 2))
    u, v = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    u, v = u.ravel()[:, None], v.ravel()[:, None]
    ij = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    cells = np.c_[ij[:-1, :-1].ravel(), ij[1:, :-1].ravel(), ij[1:, 1:].ravel(), ij[:-1, 1:].ravel()]
    for s in starts[totals == 4]:
        c0, c1, c2, c3 = (P[w] for w in loops[s:s + 4])
        X = (1 - u) * (1 - v) * c0 + u * (1 - v) * c1 + u * v * c2 + (1 - u) * v * c3
        k = len(verts)
        verts += [tuple(x) for x in X]
        for a, b, c, d in cells + k:
            polys += [(a, b, c), (a, c, d)]
    if np.any(totals > 4):
        raise ValueError("surface_tree takes triangles and quads")
    return BVHTree.FromPolygons(verts, polys)

def surface_distance(tree, X):
    from mathutils import Vector
    return max((tree.find_nearest(Vector(tuple(x)))[3] for x in X), default=0.0)

def mesh_arrays(me):
    totals = np.empty(len(me.polygons), np.int32); me.polygons.foreach_get("loop_total", totals)
    loops = np.empty(len(me.loops), np.int32); me.loops.foreach_get("vertex_index", loops)
    co = np.empty(len(me.vertices) * 3, np.float32); me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64), totals, loops

def suzanne(levels=1):
    import bpy
    bpy.ops.mesh.primitive_monkey_add()
    o = bpy.context.active_object
    m = o.modifiers.new("subd", "SUBSURF")
    m.levels = levels
    bpy.ops.object.modifier_apply(modifier="subd")
    return o

def edit_with_active(o, h):
    import bpy, bmesh
    bpy.context.view_layer.objects.active = o
    if o.mode != "EDIT":
        bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(o.data)
    bm.verts.ensure_lookup_table()
    for v in bm.verts:
        v.select = False
    bm.verts[h].select = True
    bm.select_history.clear()
    bm.select_history.add(bm.verts[h])
    bmesh.update_edit_mesh(o.data)
    o.update_from_editmode()

def current(o):
    if o.mode == "EDIT":
        o.update_from_editmode()
    co = np.empty(len(o.data.vertices) * 3, np.float32)
    o.data.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)

def f32(P):
    return np.asarray(P, dtype=np.float32).astype(np.float64)

def fake_view(o, scale=0.5):
    # A fake orthographic 3D view (bpy has no window headless) for the modal operator.
    import types
    from mathutils import Matrix
    rv3d = types.SimpleNamespace(is_perspective=False, view_perspective="ORTHO", view_matrix=Matrix.Identity(4),
                                 perspective_matrix=Matrix.Diagonal((scale, scale, -scale, 1.0)))   # as Blender: depth flipped
    region = types.SimpleNamespace(width=800, height=600)
    status, timers = [], []
    wm = types.SimpleNamespace(modal_handler_add=lambda op: None,
                               event_timer_add=lambda step, window=None: timers.append(step) or len(timers),
                               event_timer_remove=lambda t: timers.remove(0.1) if timers else None)
    ctx = types.SimpleNamespace(area=types.SimpleNamespace(type="VIEW_3D"), region=region, region_data=rv3d,
                                active_object=o, workspace=types.SimpleNamespace(status_text_set=status.append),
                                window_manager=wm, window=None)
    return ctx, status, timers

def fake_op(Op, **props):
    # The operator's own methods on a plain object that holds its properties.
    import types
    defaults = dict(radius=0.4, falloff="cubic", mode="SLIDE", fold_free=True, carry_uv=False,
                    displacement=(0.0, 0.0, 0.0), amount=0.0, handle=-1, pick=False)
    defaults.update(props)
    self = types.SimpleNamespace(reports=[], **defaults)
    self.report = lambda kind, msg: self.reports.append(msg)
    for name, f in vars(Op).items():
        if callable(f) and not isinstance(f, type) and name not in defaults:
            setattr(self, name, types.MethodType(f, self))
    return self

def event(kind, x=0, y=0, value="NOTHING"):
    import types
    return types.SimpleNamespace(type=kind, value=value, mouse_region_x=x, mouse_region_y=y)
"""

# The add-on and the library from this checkout.
PRELUDE = f"""
import json, sys
sys.path.insert(0, {str(ROOT / "src")!r})
sys.path.insert(0, {str(ADDON_DIR)!r})
import bpy, bmesh
import numpy as np
import meshslide as ms
import meshslide_blender as addon
from meshslide_blender import _mesh_io as io
addon.register()
assert addon.warmup.job().wait(900), addon.warmup.status()
{HELPERS}
out = {{}}
"""

# Nothing from the checkout: what an artist has.
BARE = f"""
import json, sys
import bpy
{HELPERS}
out = {{}}
"""


def run(script, tmp_path, prelude=PRELUDE, check=True, **env_extra):
    path = tmp_path / "script.py"
    path.write_text(prelude + textwrap.dedent(script) + "\nprint('RESULT ' + json.dumps(out))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=os.environ.get("MESHSLIDE_BLENDER_NUMBA_CACHE", str(VENV / "numba-cache")),
               **env_extra)
    env.pop("PYTHONPATH", None)
    r = subprocess.run([str(PY), str(path)], capture_output=True, text=True, timeout=1500, env=env, cwd=tmp_path)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert r.returncode == 0 and lines, f"bpy script failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    out = json.loads(lines[-1][7:])
    return (out, r.stdout + r.stderr) if not check else out


def fresh_user(tmp_path):
    """Environment variables for a fresh Blender user folder (no add-on, no extension)."""
    return dict(HOME=str(tmp_path / "home"), BLENDER_USER_RESOURCES=str(tmp_path / "resources"),
                BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"))


@pytest.fixture(scope="session")
def zips(tmp_path_factory):
    """``python blender/build.py`` for Linux x86-64, and the extension without wheels."""
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, str(ADDON_DIR / "build.py"), "--platform", "linux-x64", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    r2 = subprocess.run([sys.executable, str(ADDON_DIR / "build.py"), "--no-wheels", "--out", str(out)],
                        capture_output=True, text=True, timeout=300)
    assert r2.returncode == 0, r2.stdout + r2.stderr
    return {"linux-x64": out / f"meshslide-{VERSION}-linux-x64.zip", "none": out / f"meshslide-{VERSION}.zip",
            "log": r.stdout + r2.stdout, "dir": out}


# ---------------------------------------------------------------------------- the build

def test_build_makes_a_zip_with_its_wheels(zips):
    z = zipfile.ZipFile(zips["linux-x64"])
    names = z.namelist()
    import tomllib
    manifest = tomllib.loads(z.read("blender_manifest.toml").decode())
    wheels = manifest["wheels"]
    assert manifest["platforms"] == ["linux-x64"] and manifest["version"] == VERSION
    kinds = sorted(pathlib.PurePosixPath(w).name.split("-")[0] for w in wheels)
    assert kinds == ["llvmlite", "meshslide", "numba"]
    assert all(w.startswith("./wheels/") and w[2:] in names for w in wheels)
    assert all("manylinux" in w for w in wheels if "meshslide" not in w)
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)
    assert {"__init__.py", "operators.py", "deformer.py", "footprint.py", "pointcache.py"} <= set(names)
    # meshslide's wheel holds the library, not the checkout's numba cache.
    own = next(w for w in wheels if "meshslide" in w)
    import io
    inner = zipfile.ZipFile(io.BytesIO(z.read(own[2:]))).namelist()
    assert "meshslide/core/strokes.py" in inner and not any(n.endswith((".nbi", ".nbc")) for n in inner)
    bare = zipfile.ZipFile(zips["none"])
    assert "wheels" not in tomllib.loads(bare.read("blender_manifest.toml").decode())
    assert not any(n.startswith("wheels/") for n in bare.namelist())
    # Nothing but the zips is left in the output folder, and the checkout has no build/.
    assert sorted(p.name for p in zips["dir"].iterdir()) == sorted([zips["linux-x64"].name, zips["none"].name])
    assert not (ROOT / "build").exists()


def test_build_refuses_an_unknown_platform_and_names_it():
    with pytest.raises(build.BuildError, match="unknown platform 'amiga'"):
        build.build(["amiga"])


def test_manifest_wheels_are_top_level_keys():
    import tomllib
    text = build.manifest_text(["a-1-py3-none-any.whl"], ["linux-x64"])
    m = tomllib.loads(text)
    assert m["wheels"] == ["./wheels/a-1-py3-none-any.whl"] and m["platforms"] == ["linux-x64"]
    assert m["build"]["paths_exclude_pattern"]          # the tables after them are intact


@needs_bpy
def test_blender_validates_the_built_zips(zips, tmp_path):
    out = run(f"""
        import os, subprocess, sys
        tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
        for key, z in (("wheels", {str(zips["linux-x64"])!r}), ("none", {str(zips["none"])!r})):
            r = subprocess.run([sys.executable, tool, "validate", z], capture_output=True, text=True)
            out[key] = [r.returncode, r.stdout[-500:] + r.stderr[-500:]]
    """, tmp_path, prelude=BARE)
    assert out["wheels"][0] == 0, out
    assert out["none"][0] == 0, out


# ---------------------------------------------------------------------------- installing as an artist does

@needs_bpy
def test_install_from_disk_compiles_in_the_background_and_slides_suzanne_on_its_surface(zips, tmp_path):
    """In bpy without meshslide: the zip installed into a fresh user folder and enabled;
    a stroke started while the kernels compile waits with a status and the interface
    keeps answering; then strokes move the vertices of a subdivided Suzanne, which stay
    on the original surface; the next stroke takes under a second."""
    out = run(f"""
        import time, importlib.util
        out["before"] = importlib.util.find_spec("meshslide") is None
        t0 = time.perf_counter()
        bpy.ops.extensions.package_install_files(filepath={str(zips["linux-x64"])!r}, repo="user_default",
                                                 enable_on_install=True)
        out["install_s"] = time.perf_counter() - t0
        import meshslide, bl_ext.user_default.meshslide as addon
        out["library"] = meshslide.__file__
        out["enabled"] = "bl_ext.user_default.meshslide" in bpy.context.preferences.addons
        out["op"] = hasattr(bpy.types, "MESH_OT_meshslide_slide")
        Op = addon.operators.MESH_OT_meshslide_slide
        job = addon.warmup.job()
        out["compiling_at_enable"] = not job.ready

        o = suzanne(1)
        P0, totals, loops = mesh_arrays(o.data)
        tree = surface_tree(P0, totals, loops)
        h = 100
        edit_with_active(o, h)
        ctx, status, timers = fake_view(o)
        op = fake_op(Op, radius=0.4, fold_free=False)
        # The panel says so too.
        labels = []
        import types
        row = types.SimpleNamespace(label=lambda text="", icon="": labels.append(text), alert=False)
        layout = types.SimpleNamespace(row=lambda: row, column=lambda align=False: types.SimpleNamespace(
            label=lambda **k: None, operator=lambda *a, **k: types.SimpleNamespace(), row=lambda align=False:
            types.SimpleNamespace(operator=lambda *a, **k: types.SimpleNamespace())))
        if not job.ready:
            addon.panel.VIEW3D_PT_meshslide.draw(types.SimpleNamespace(layout=layout), ctx)
        out["panel"] = labels
        out["invoke"] = sorted(Op.invoke(op, ctx, event("LEFTMOUSE", 100, 100, "PRESS")))
        out["waiting"] = op._session is None
        out["wait_status"] = status[-1] if status else None
        Op.modal(op, ctx, event("MOUSEMOVE", 130, 120))            # moved while waiting
        slowest, ticks = 0.0, 0
        while op._session is None and ticks < 6000:
            time.sleep(0.1)                                        # the interface idles; the compile runs
            t = time.perf_counter()
            Op.modal(op, ctx, event("TIMER"))
            slowest = max(slowest, time.perf_counter() - t) if op._session is None else slowest
            ticks += 1
        out["ticks"] = ticks
        out["slowest_tick_s"] = slowest
        out["compile_s"] = time.perf_counter() - t0
        out["started"] = op._session is not None
        out["moved_on_start"] = float(np.abs(current(o) - P0).max())    # the move made while waiting
        Op.modal(op, ctx, event("MOUSEMOVE", 160, 90))
        out["confirm"] = sorted(Op.modal(op, ctx, event("LEFTMOUSE", 160, 90, "RELEASE")))
        P1 = current(o)

        # The next strokes: each under a second, and stroke after stroke on the original surface.
        times = []
        for k, d in enumerate([(0.0, 0.15, 0.05), (0.1, -0.1, 0.0), (-0.05, 0.1, 0.1), (0.0, -0.2, 0.0)]):
            t = time.perf_counter()
            bpy.ops.mesh.meshslide_slide(radius=0.4, displacement=d, fold_free=False)
            times.append(time.perf_counter() - t)
        P2 = current(o)
        out["stroke_s"] = times
        out["moved"] = float(np.abs(P2 - P0).max())
        out["n_moved"] = int(np.sum(np.any(P2 != P0, axis=1)))
        out["off_surface"] = surface_distance(tree, P2[np.any(P2 != P0, axis=1)])
        bpy.ops.object.mode_set(mode="OBJECT")
        bpy.ops.preferences.addon_disable(module="bl_ext.user_default.meshslide")
        out["off"] = not hasattr(bpy.types, "MESH_OT_meshslide_slide") and not hasattr(bpy.types.Object,
                                                                                      "meshslide_deformer")
    """, tmp_path, prelude=BARE, **fresh_user(tmp_path))
    assert out["before"], "meshslide must not be installed in the bpy environment for this test"
    assert out["library"].startswith(str(tmp_path / "resources")), out["library"]
    assert out["enabled"] and out["op"]
    assert out["invoke"] == ["RUNNING_MODAL"]
    if out["compiling_at_enable"]:                   # a fresh folder: numba has no cache there
        assert out["waiting"] and "compiling" in out["wait_status"], out
        assert any("compiling" in t for t in out["panel"]), out["panel"]
        assert out["slowest_tick_s"] < 0.5, out      # the interface answers while it compiles
    assert out["started"] and out["confirm"] == ["FINISHED"] and out["moved_on_start"] > 0.01
    assert max(out["stroke_s"]) < 1.0, out["stroke_s"]
    assert out["moved"] > 0.1 and out["n_moved"] > 50
    assert out["off_surface"] <= 1e-4, out["off_surface"]
    assert out["off"]
    print(json.dumps({k: out[k] for k in ("install_s", "compiling_at_enable", "ticks", "slowest_tick_s", "compile_s",
                                          "stroke_s", "off_surface")}))


@needs_bpy
def test_without_its_wheels_enabling_reports_one_message_and_registers_nothing(zips, tmp_path):
    out, log = run(f"""
        import importlib.util
        out["before"] = importlib.util.find_spec("meshslide") is None
        reports = []
        try:
            bpy.ops.extensions.package_install_files(filepath={str(zips["none"])!r}, repo="user_default",
                                                     enable_on_install=True)
        except RuntimeError as e:
            reports.append(str(e))
        print("--- Preferences: enable ---", flush=True)
        try:
            bpy.ops.preferences.addon_enable(module="bl_ext.user_default.meshslide")
        except RuntimeError as e:
            reports.append(str(e))
        out["reports"] = reports
        out["enabled"] = "bl_ext.user_default.meshslide" in bpy.context.preferences.addons
        out["registered"] = [n for n in dir(bpy.types) if "meshslide" in n.lower()]
        out["prop"] = hasattr(bpy.types.Object, "meshslide_deformer")
        out["handlers"] = [h.__name__ for h in bpy.app.handlers.frame_change_post if "meshslide" in
                           getattr(h, "__module__", "")]
        out["menu"] = [f.__module__ for f in getattr(bpy.types.VIEW3D_MT_edit_mesh_vertices, "_dyn_ui_initialize",
                                                       lambda: [])() if "meshslide" in getattr(f, "__module__", "")]
    """, tmp_path, prelude=BARE, check=False, **fresh_user(tmp_path))
    assert out["before"]
    assert not out["enabled"] and out["registered"] == [] and not out["prop"] and out["handlers"] == []
    assert out["menu"] == []
    print(json.dumps(out["reports"]))
    assert len(out["reports"]) == 2, out["reports"]
    for msg in out["reports"]:
        lines = [ln for ln in msg.strip().splitlines() if ln.strip()]
        assert len(lines) == 1 and "meshslide cannot start" in lines[0] and "Install from Disk" in lines[0], msg
    # Installing and enabling print no traceback; Blender's Preferences operator prints
    # one to the console for any add-on that fails to enable (its report is the one line).
    install_log = log.split("--- Preferences: enable ---")[0]
    assert "Traceback" not in install_log and "TypeError" not in log, install_log
    assert "meshslide cannot start" in install_log


# ---------------------------------------------------------------------------- the Slide tool

@needs_bpy
def test_register_and_unregister_with_the_draw_handler(tmp_path):
    out = run("""
        from meshslide_blender import footprint
        from meshslide_blender.operators import MESH_OT_meshslide_slide as Op
        out["op"] = hasattr(bpy.types, "MESH_OT_meshslide_slide")
        out["bake"] = hasattr(bpy.types, "OBJECT_OT_meshslide_bake")
        out["prop"] = hasattr(bpy.types.Object, "meshslide_deformer")
        out["handler"] = any(getattr(h, "__name__", "") == "on_frame_change" for h in bpy.app.handlers.frame_change_post)
        from bl_ui.space_toolsystem_common import ToolSelectPanelHelper
        def tool_ids():
            cls = ToolSelectPanelHelper._tool_class_from_space_type("VIEW_3D")
            return [t.idname for t in ToolSelectPanelHelper._tools_flatten(cls.tools_from_context(bpy.context,
                    mode="EDIT_MESH")) if t is not None]
        out["tool"] = "meshslide.slide_tool" in tool_ids()
        o = suzanne(1)
        edit_with_active(o, 100)
        ctx, status, timers = fake_view(o)
        a = fake_op(Op)
        Op.invoke(a, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))
        out["drawing"] = a._footprint.registered and a._footprint in footprint._live
        out["segments"] = int(a._footprint.segments.shape[0])
        Op.modal(a, ctx, event("ESC", 100, 100, "PRESS"))
        out["removed_on_cancel"] = not a._footprint.registered and not footprint._live
        b = fake_op(Op)
        Op.invoke(b, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))
        Op.modal(b, ctx, event("MOUSEMOVE", 120, 110))
        Op.modal(b, ctx, event("LEFTMOUSE", 120, 110, "RELEASE"))
        out["removed_on_confirm"] = not b._footprint.registered and not footprint._live
        c = fake_op(Op)
        Op.invoke(c, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))  # a stroke still running at unregister
        bpy.ops.object.mode_set(mode="OBJECT")
        addon.unregister()
        out["tool_gone"] = "meshslide.slide_tool" not in tool_ids()
        out["gone"] = (not hasattr(bpy.types.Object, "meshslide_deformer") and not footprint._live
                       and not c._footprint.registered and not hasattr(bpy.types, "MESH_OT_meshslide_slide")
                       and not any(getattr(h, "__name__", "") == "on_frame_change"
                                   for h in bpy.app.handlers.frame_change_post))
        addon.register()
        out["again"] = hasattr(bpy.types, "MESH_OT_meshslide_slide")
    """, tmp_path)
    assert out == {"op": True, "bake": True, "prop": True, "handler": True, "tool": True, "tool_gone": True,
                   "drawing": True,
                   "segments": out["segments"], "removed_on_cancel": True, "removed_on_confirm": True,
                   "gone": True, "again": True}
    assert out["segments"] > 20


def test_footprint_is_the_sphere_cut_on_the_faces():
    fp = _module("meshslide_blender_footprint", ADDON_DIR / "meshslide_blender" / "footprint.py")
    import meshslide as ms
    n = 21
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    V = np.c_[i.ravel(), j.ravel(), np.zeros(n * n)].astype(np.float64) * 0.1
    q = (i[:-1, :-1] * n + j[:-1, :-1]).ravel()
    mesh = ms.Mesh(V, np.c_[q, q + n, q + n + 1, q + 1])
    c = V[10 * n + 10]
    S = fp.segments_of(mesh, mesh.vertices, c, 0.55, lift_fraction=0.0)
    d = np.linalg.norm(S.reshape(-1, 3) - c, axis=1)
    assert S.shape[0] >= 16 and np.allclose(S[..., 2], 0.0)
    assert np.all(np.abs(d - 0.55) < 0.02)           # on the circle, up to the edges' chords
    M = np.eye(4)
    M[:3, 3] = (1.0, 2.0, 3.0)
    assert np.allclose(fp.segments_of(mesh, mesh.vertices, c, 0.55, M, lift_fraction=0.0), S + (1.0, 2.0, 3.0))
    assert fp.segments_of(mesh, mesh.vertices, c + 100.0, 0.5).shape == (0, 2, 3)   # the sphere misses the mesh
    assert fp.segments_of(mesh, mesh.vertices, c, 1e-3).shape == (4, 2, 3)           # round the handle only
    lifted = fp.segments_of(mesh, mesh.vertices, c, 0.55, lift_fraction=0.01)
    assert np.allclose(lifted[..., 2], 0.0055)      # along the normal, off the surface


@needs_bpy
def test_a_stroke_before_the_compile_waits_with_a_status(tmp_path):
    """Until the kernels are ready a stroke waits, its status saying so, the mouse's moves
    kept; the panel shows the progress; when they are ready the stroke starts where the
    mouse is."""
    out = run("""
        import types
        from meshslide_blender import warmup, panel
        from meshslide_blender.operators import MESH_OT_meshslide_slide as Op
        real = warmup._job
        warmup._job = job = types.SimpleNamespace(ready=False, error=None, progress=0.25,
                                                  message="compiling kernels 4/15: slide", wait=lambda t=None: False)
        o = suzanne(1)
        edit_with_active(o, 100)
        P0 = current(o)
        ctx, status, timers = fake_view(o)
        a = fake_op(Op, fold_free=False)
        out["invoke"] = sorted(Op.invoke(a, ctx, event("LEFTMOUSE", 100, 100, "PRESS")))
        out["timer"] = list(timers)
        out["status"] = status[-1]
        labels = []
        row = types.SimpleNamespace(label=lambda text="", icon="": labels.append((text, icon)), alert=False)
        sub = types.SimpleNamespace(label=lambda **k: None, operator=lambda *a, **k: types.SimpleNamespace(),
                                    row=lambda align=False: types.SimpleNamespace(operator=lambda *a, **k: types.SimpleNamespace()))
        panel.VIEW3D_PT_meshslide.draw(types.SimpleNamespace(layout=types.SimpleNamespace(row=lambda: row,
                                       column=lambda align=False: sub)), ctx)
        out["panel"] = labels
        Op.modal(a, ctx, event("MOUSEMOVE", 140, 120))
        out["still"] = [sorted(Op.modal(a, ctx, event("TIMER"))), a._session is None,
                        bool(np.array_equal(current(o), P0))]
        job.ready = True
        out["go"] = sorted(Op.modal(a, ctx, event("TIMER")))
        out["timer_removed"] = timers == []
        out["moved"] = float(np.abs(current(o) - P0).max())
        out["drawing"] = a._footprint.registered
        out["done"] = sorted(Op.modal(a, ctx, event("LEFTMOUSE", 140, 120, "RELEASE")))
        # Pressed, dragged and released while it waits: the stroke is made when it can be.
        job.ready = False
        P1 = current(o)
        b = fake_op(Op, fold_free=False)
        Op.invoke(b, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))
        Op.modal(b, ctx, event("MOUSEMOVE", 90, 130))
        out["released_waiting"] = sorted(Op.modal(b, ctx, event("LEFTMOUSE", 90, 130, "RELEASE")))
        job.ready = True
        out["released_done"] = sorted(Op.modal(b, ctx, event("TIMER")))
        out["released_moved"] = float(np.abs(current(o) - P1).max())
        out["released_drawing"] = b._footprint.registered or bool(timers)
        warmup._job = real
    """, tmp_path)
    assert out["invoke"] == ["RUNNING_MODAL"] and out["timer"] == [0.1]
    assert "compiling... 25 %" in out["status"] and "Esc cancel" in out["status"]
    assert out["panel"][0][0].startswith("compiling... 25 %") and out["panel"][0][1] == "TIME"
    assert out["still"] == [["RUNNING_MODAL"], True, True]
    assert out["go"] == ["RUNNING_MODAL"] and out["timer_removed"] and out["drawing"]
    assert out["moved"] > 0.01                         # the move made while it waited
    assert out["done"] == ["FINISHED"]
    assert out["released_waiting"] == ["RUNNING_MODAL"] and out["released_done"] == ["FINISHED"]
    assert out["released_moved"] > 0.01 and not out["released_drawing"]


@needs_bpy
def test_fold_free_strokes_leave_no_flipped_face_where_the_papers_slide_does(tmp_path):
    """A long drag: the paper's slide turns faces over (and the status bar says how many);
    the fold-free default turns none, and its vertices stay on the surface."""
    out = run("""
        from meshslide_blender.operators import MESH_OT_meshslide_slide as Op
        def normals(P, totals, loops):
            starts = np.r_[0, np.cumsum(totals)[:-1]]
            n = np.zeros((len(totals), 3))
            for k in range(4):                          # Newell's normal of the quads
                a = P[loops[starts + k % totals]]
                b = P[loops[starts + (k + 1) % totals]]
                n += np.cross(a, b)
            return n
        h = 100
        for fold_free in (False, True):                  # each on a Suzanne of its own
            if bpy.context.object is not None and bpy.context.object.mode == "EDIT":
                bpy.ops.object.mode_set(mode="OBJECT")
            o = suzanne(1)
            edit_with_active(o, h)
            P0, totals, loops = mesh_arrays(o.data)
            tree = surface_tree(P0, totals, loops)
            n0 = normals(P0, totals, loops)
            ctx, status, timers = fake_view(o, scale=0.5)
            a = fake_op(Op, radius=0.3, fold_free=fold_free)
            Op.invoke(a, ctx, event("LEFTMOUSE", 400, 300, "PRESS"))
            for x in range(400, 461, 10):                # 0.3 to the side: the radius
                Op.modal(a, ctx, event("MOUSEMOVE", x, 300))
            key = "fold_free" if fold_free else "paper"
            out[key + "_status"] = status[-1]
            out[key + "_folds"] = a._session.folds
            Op.modal(a, ctx, event("LEFTMOUSE", 460, 300, "RELEASE"))
            P = current(o)
            flipped = np.einsum("ij,ij->i", normals(P, totals, loops), n0) <= 0
            out[key + "_flipped"] = int(flipped.sum())
            out[key + "_moved"] = float(np.abs(P - P0).max())
            out[key + "_off_surface"] = surface_distance(tree, P[np.any(P != P0, axis=1)])
    """, tmp_path)
    assert out["paper_flipped"] > 0 and out["paper_folds"] > 0, out
    assert "folded over: switch Fold-free on" in out["paper_status"], out["paper_status"]
    assert out["fold_free_flipped"] == 0 and out["fold_free_folds"] == 0, json.dumps(out)
    assert "folded" not in out["fold_free_status"]
    assert out["fold_free_moved"] > 0.1
    assert out["fold_free_off_surface"] <= 1e-4 and out["paper_off_surface"] <= 1e-4


def test_footprint_draw_calls_blenders_gpu_module(monkeypatch):
    """The draw callback, against a stand-in ``gpu`` that records what it is asked
    (headless bpy has no GPU to draw with: "GPU functions for drawing are not available
    in background mode")."""
    import types
    fp = _module("meshslide_blender_footprint", ADDON_DIR / "meshslide_blender" / "footprint.py")
    calls = []

    class Shader:
        def __init__(self, name):
            self.name = name

        def uniform_float(self, key, value):
            calls.append((self.name, key, tuple(np.ravel(value))))

    class Batch:
        def __init__(self, shader, kind, content):
            calls.append(("batch", kind, np.asarray(content["pos"], dtype=np.float32).shape))

        def draw(self, shader):
            calls.append(("draw", shader.name))

    state = types.SimpleNamespace(blend_set=lambda m: calls.append(("blend", m)),
                                  depth_test_set=lambda m: calls.append(("depth", m)),
                                  viewport_get=lambda: (0, 0, 640, 480),
                                  point_size_set=lambda s: calls.append(("point_size", s)))
    gpu = types.SimpleNamespace(shader=types.SimpleNamespace(from_builtin=Shader), state=state)
    monkeypatch.setitem(sys.modules, "gpu", gpu)
    monkeypatch.setitem(sys.modules, "gpu_extras", types.SimpleNamespace())
    monkeypatch.setitem(sys.modules, "gpu_extras.batch", types.SimpleNamespace(batch_for_shader=Batch))
    f = fp.Footprint()
    f._draw()                                          # nothing set: draws nothing
    assert calls == []
    f.set(np.zeros((7, 2, 3)), (1.0, 2.0, 3.0))
    f._draw()
    assert ("batch", "LINES", (14, 3)) in calls and ("batch", "POINTS", (1, 3)) in calls
    assert ("POLYLINE_UNIFORM_COLOR", "viewportSize", (640.0, 480.0)) in calls
    assert ("POLYLINE_UNIFORM_COLOR", "color", fp.COLOR) in calls
    assert ("draw", "POLYLINE_UNIFORM_COLOR") in calls and ("draw", "POINT_UNIFORM_COLOR") in calls
    assert calls[-2:] == [("depth", "NONE"), ("blend", "NONE")]    # the state is left as it was found


@needs_bpy
def test_slide_suzanne_matches_library_and_undo_restores(tmp_path):
    out = run("""
        o = suzanne(1)
        h = 100
        edit_with_active(o, h)
        P0 = current(o)
        mesh, order = io.to_meshslide(o.data, P0)
        out["faces"] = sorted(set(int(n) for n in mesh.topology.face_sizes))
        d = (0.05, 0.1, 0.02)
        bpy.ops.ed.undo_push(message="before")           # undo is off at start-up in background mode
        r = bpy.ops.mesh.meshslide_slide("EXEC_DEFAULT", True, radius=0.4, displacement=d, mode="SLIDE",
                                         fold_free=False)
        out["ret"] = sorted(r)
        P1 = current(o)
        res = ms.slide(mesh, h, d, radius=0.4, steps=1)
        inactive = np.setdiff1d(np.arange(len(P0)), res.active)
        out["moved"] = float(np.abs(P1 - P0).max())
        out["err"] = float(np.abs(P1 - f32(res.positions)).max())
        out["inactive_exact"] = bool(np.array_equal(P1[inactive], P0[inactive]))
        out["mode"] = o.mode
        bpy.ops.ed.undo()
        out["undo_err"] = float(np.abs(current(o) - P0).max())
    """, tmp_path)
    assert out["ret"] == ["FINISHED"] and out["mode"] == "EDIT"
    assert out["faces"] == [4]                         # Suzanne subdivided once: all quads
    assert out["moved"] > 0.05
    assert out["err"] < 1e-6                           # Blender stores float32
    assert out["inactive_exact"]
    assert out["undo_err"] == 0.0


@needs_bpy
def test_strokes_stay_on_the_original_surface_and_follow_blenders_undo(tmp_path):
    """Stroke after stroke the vertices stay on the surface the first stroke started
    from (a slide computed on a slid mesh alone lands on that mesh's chords); Blender's
    undo takes the history back with it, so the stroke after an undo is the one on the
    undone mesh."""
    out = run("""
        o = suzanne(1)
        h = 100
        edit_with_active(o, h)
        P0, totals, loops = mesh_arrays(o.data)
        tree = surface_tree(P0, totals, loops)
        mesh, order = io.to_meshslide(o.data, P0)
        bpy.ops.ed.undo_push(message="before")
        ds = [(0.0, 0.12, 0.04), (0.0, -0.12, -0.04)] * 4 + [(0.08, 0.05, 0.0)]
        drift = mesh                                   # the same slides, each on the last one's mesh
        for d in ds:
            bpy.ops.mesh.meshslide_slide("EXEC_DEFAULT", True, radius=0.4, displacement=d, fold_free=False)
            drift = drift.with_positions(ms.DeformationSpace(drift, h, radius=0.4).displace(d).positions)
        P1 = current(o)
        moved = np.any(P1 != P0, axis=1)
        out["n_moved"] = int(moved.sum())
        out["off_surface"] = surface_distance(tree, P1[moved])
        out["drift_off_surface"] = surface_distance(tree, drift.vertices[moved])
        bpy.ops.ed.undo()                              # back one stroke in Blender
        P_undone = current(o)
        d = (0.0, 0.05, 0.05)
        bpy.ops.mesh.meshslide_slide("EXEC_DEFAULT", True, radius=0.4, displacement=d, fold_free=False)
        from meshslide_blender.operators import _histories
        hist = _histories[o.data.name_full]
        out["history_undo_len"] = len(hist._undo)
        P2 = current(o)
        out["after_undo_off_surface"] = surface_distance(tree, P2[np.any(P2 != P0, axis=1)])
        out["after_undo_from_undone"] = bool(np.array_equal(hist._undo[-1][0].astype(np.float32),
                                                           P_undone.astype(np.float32)))
    """, tmp_path)
    assert out["n_moved"] > 50
    assert out["off_surface"] <= 1e-4, out
    assert out["drift_off_surface"] > 10 * max(out["off_surface"], 1e-6), out
    assert out["after_undo_off_surface"] <= 1e-4 and out["after_undo_from_undone"]
    assert out["history_undo_len"] == 9                # 9 strokes, one undone, one more
    print(json.dumps({k: out[k] for k in ("off_surface", "drift_off_surface", "after_undo_off_surface")}))


@needs_bpy
def test_triangles_and_ngons(tmp_path):
    out = run("""
        res_out = []
        bpy.ops.mesh.primitive_monkey_add()                          # triangles and quads
        monkey = bpy.context.active_object
        bpy.ops.object.select_all(action="DESELECT")
        bpy.ops.mesh.primitive_cylinder_add(vertices=12, end_fill_type="NGON", location=(5, 0, 0))   # 12-gon caps
        cyl = bpy.context.active_object
        for o, h, d, r in ((monkey, 10, (0.05, 0.05, 0.05), 0.5), (cyl, 0, (0.1, 0.3, -0.2), 0.9)):
            bpy.ops.object.mode_set(mode="OBJECT")
            bpy.ops.object.select_all(action="DESELECT")
            o.select_set(True)
            edit_with_active(o, h)
            P0 = current(o)
            mesh, order = io.to_meshslide(o.data, P0)
            bpy.ops.mesh.meshslide_slide(radius=r, mode="SLIDE", displacement=d, fold_free=False)
            ref = ms.slide(mesh, h, d, radius=r, steps=1).positions
            res_out.append([sorted(set(int(n) for n in mesh.topology.face_sizes)),
                            float(np.abs(current(o) - f32(ref)).max()), float(np.abs(current(o) - P0).max())])
        out["cases"] = res_out
    """, tmp_path)
    (sizes_m, err_m, moved_m), (sizes_c, err_c, moved_c) = out["cases"]
    assert sizes_m == [3, 4] and sizes_c == [4, 12]
    assert err_m < 1e-6 and err_c < 1e-6 and moved_m > 0.01 and moved_c > 0.01


@needs_bpy
def test_modal_drag_resize_cancel_and_confirm(tmp_path):
    """The modal operator's own invoke / modal code, driven with synthetic events in a
    fake orthographic view (bpy has no window headless)."""
    out = run("""
        from meshslide_blender.operators import MESH_OT_meshslide_slide as Op, RESIZE_STEP
        o = suzanne(1)
        o.rotation_euler = (0.3, 0.0, 0.5)                 # object space != world space
        bpy.context.view_layer.update()
        h = 100
        edit_with_active(o, h)
        P0 = current(o)
        mesh, order = io.to_meshslide(o.data, P0)
        ctx, status, timers = fake_view(o, scale=0.5)
        region = ctx.region
        Minv = np.linalg.inv(np.array(o.matrix_world.to_3x3()))
        def expected(dx, dy):                                # the drag in the view plane, in object space
            return Minv @ np.array([2 * dx / (region.width * 0.5), 2 * dy / (region.height * 0.5), 0.0])

        a = fake_op(Op, fold_free=False)
        out["invoke"] = sorted(Op.invoke(a, ctx, event("LEFTMOUSE", 100, 100, "PRESS")))
        errs = []
        for x, y in ((110, 105), (130, 120), (160, 90)):
            Op.modal(a, ctx, event("MOUSEMOVE", x, y))
            d = expected(x - 100, y - 100)
            errs.append(float(np.abs(current(o) - f32(ms.slide(mesh, h, d, radius=0.4, steps=1).positions)).max()))
            errs.append(float(np.abs(np.array(a.displacement) - d).max()))
        out["drag_err"] = max(errs)
        out["moved"] = float(np.abs(current(o) - P0).max())
        out["status"] = status[-1]
        # The wheel: one notch up, and the slide redone with the bigger region.
        Op.modal(a, ctx, event("WHEELUPMOUSE", 160, 90, "PRESS"))
        out["wheel_radius"] = a.radius
        d = expected(60, -10)
        out["wheel_err"] = float(np.abs(current(o) - f32(ms.slide(mesh, h, d, radius=0.4 * RESIZE_STEP,
                                                                  steps=1).positions)).max())
        # F: the radius follows the mouse's distance from the handle in the view plane.
        Op.modal(a, ctx, event("F", 160, 90, "PRESS"))
        Op.modal(a, ctx, event("MOUSEMOVE", 220, 90))
        out["f_radius"] = a.radius
        out["f_status"] = status[-1]
        Op.modal(a, ctx, event("F", 220, 90, "PRESS"))       # back to sliding, from here
        Op.modal(a, ctx, event("MOUSEMOVE", 230, 90))
        out["after_f_d"] = float(np.abs(np.array(a.displacement) - (d + expected(10, 0))).max())
        out["cancel"] = sorted(Op.modal(a, ctx, event("RIGHTMOUSE", 230, 90, "PRESS")))
        out["cancel_exact"] = bool(np.array_equal(current(o), P0))

        b = fake_op(Op, fold_free=False)
        Op.invoke(b, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))
        Op.modal(b, ctx, event("MOUSEMOVE", 140, 130))
        out["confirm"] = sorted(Op.modal(b, ctx, event("LEFTMOUSE", 140, 130, "RELEASE")))
        out["confirm_err"] = float(np.abs(current(o) - f32(ms.slide(mesh, h, expected(40, 30), radius=0.4, steps=1).positions)).max())
        out["redo_handle"] = b.handle
        out["status_cleared"] = status[-1] is None

        c = fake_op(Op, mode="GATHER")
        Op.invoke(c, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))
        Op.modal(c, ctx, event("MOUSEMOVE", 100 + 90, 100 + 120))          # 150 px: amount 0.5
        P_now = current(o)
        Op.modal(c, ctx, event("ESC", 190, 220, "PRESS"))
        out["gather_amount"] = c.amount
        out["gather_moved"] = float(np.abs(P_now - current(o)).max())
        out["reports"] = a.reports + b.reports + c.reports
        # The toolbar's tool: the handle is the vertex under the press (the view looks down -z).
        bpy.ops.object.mode_set(mode="OBJECT")
        o.rotation_euler = (0.0, 0.0, 0.0)
        bpy.context.view_layer.update()
        bpy.ops.object.mode_set(mode="EDIT")
        P = current(o)
        t = fake_op(Op, pick=True)
        x, y = 400 + 0.1 * 200, 300 + 0.2 * 150         # the point (0.1, 0.2) of the view plane
        out["pick_invoke"] = sorted(Op.invoke(t, ctx, event("LEFTMOUSE", x, y, "PRESS")))
        out["picked"] = t.handle
        near = np.linalg.norm(P[:, :2] - (0.1, 0.2), axis=1) < 0.2     # about two edges round the point
        out["picked_top"] = [float(np.linalg.norm(P[t.handle, :2] - (0.1, 0.2))), float(P[t.handle, 2]),
                             float(P[near, 2].max(initial=-np.inf)), P[t.handle].tolist(), int(len(P))]
        out["picked_active"] = bmesh.from_edit_mesh(o.data).select_history.active.index
        Op.modal(t, ctx, event("ESC", x, y, "PRESS"))
        miss = fake_op(Op, pick=True)
        out["miss"] = sorted(Op.invoke(miss, ctx, event("LEFTMOUSE", 5, 5, "PRESS")))   # beside the mesh
    """, tmp_path)
    assert out["invoke"] == ["RUNNING_MODAL"]
    assert out["pick_invoke"] == ["RUNNING_MODAL"] and out["picked_active"] == out["picked"]
    dist, z, top = out["picked_top"][:3]
    assert dist < 0.2 and z > top - 0.1, out["picked_top"]        # a vertex under the press, on top
    assert out["miss"] == ["PASS_THROUGH"]
    assert out["drag_err"] < 1e-6 and out["moved"] > 0.01
    assert "radius 0.4 (wheel, F)" in out["status"] and "RMB / Esc cancel" in out["status"]
    assert abs(out["wheel_radius"] - 0.44) < 1e-9 and out["wheel_err"] < 1e-6
    assert "move to resize" in out["f_status"]
    assert out["cancel"] == ["CANCELLED"] and out["cancel_exact"]
    assert out["confirm"] == ["FINISHED"] and out["confirm_err"] < 1e-6
    assert out["redo_handle"] == 100 and out["status_cleared"]
    assert abs(out["gather_amount"] - 0.5) < 1e-9 and out["gather_moved"] > 1e-3
    assert out["reports"] == []
    assert out["after_f_d"] < 1e-6                     # mathutils' view points are float32


@needs_bpy
def test_gather_spread_and_carried_uvs(tmp_path):
    out = run("""
        def uv_of(o, order):
            edit = o.mode == "EDIT"
            if edit:
                bpy.ops.object.mode_set(mode="OBJECT")
            uv = io.get_uv(o.data, order)
            if edit:
                bpy.ops.object.mode_set(mode="EDIT")
            return uv
        o = suzanne(1)
        h = 100
        edit_with_active(o, h)
        P0 = current(o)
        mesh, order = io.to_meshslide(o.data, P0)
        uv0 = uv_of(o, order)
        space = ms.DeformationSpace(mesh, h, radius=0.4)
        bpy.ops.ed.undo_push(message="before")
        for mode, a in (("GATHER", 0.5), ("SPREAD", -0.5)):
            bpy.ops.mesh.meshslide_slide("EXEC_DEFAULT", True, radius=0.4, mode=mode, amount=abs(a))
            out[mode] = float(np.abs(current(o) - f32(space.displace_radial(a).positions)).max())
            bpy.ops.ed.undo()
            out[mode + "_undone"] = bool(np.array_equal(current(o), P0))
        d = (0.0, 0.1, 0.05)
        bpy.ops.mesh.meshslide_slide("EXEC_DEFAULT", True, radius=0.4, mode="SLIDE", displacement=d, carry_uv=True,
                                     fold_free=False)
        res = space.displace(d)
        uv_ref, kept = res.carry(uv0)
        uv1 = uv_of(o, order)
        out["uv_err"] = float(np.abs(uv1 - f32(uv_ref)).max())
        out["uv_changed"] = float(np.abs(uv1 - uv0).max())
        out["uv_mode"] = o.mode
        out["pos_err"] = float(np.abs(current(o) - f32(res.positions)).max())
        bpy.ops.ed.undo()
        out["uv_undone"] = bool(np.array_equal(uv_of(o, order), uv0)) and bool(np.array_equal(current(o), P0))
        out["undo_mode"] = o.mode
    """, tmp_path)
    assert out["GATHER"] < 1e-6 and out["SPREAD"] < 1e-6 and out["GATHER_undone"] and out["SPREAD_undone"]
    assert out["uv_err"] < 1e-6 and out["uv_changed"] > 1e-3
    assert out["uv_mode"] == "EDIT" and out["pos_err"] < 1e-6
    assert out["uv_undone"] and out["undo_mode"] == "EDIT"


@needs_bpy
def test_cancel_restores_exact_coordinates_on_spot(tmp_path):
    out = run(f"""
        from meshslide_blender.operators import StrokeSession
        bpy.ops.wm.obj_import(filepath={str(DATA / "spot_quadrangulated.obj")!r})
        o = bpy.context.selected_objects[0]
        bpy.context.view_layer.objects.active = o
        h = 500
        edit_with_active(o, h)
        P0 = current(o)
        mesh, order = io.to_meshslide(o.data, P0)
        out["faces"] = sorted(set(int(n) for n in mesh.topology.face_sizes))
        s = StrokeSession(o, h, 0.3, "cubic", fold_free=False, carry_uv=True)       # mouse-down
        errs = []
        for k in range(1, 6):                                     # drags
            d = (0.0, 0.02 * k, 0.01 * k)
            s.slide("SLIDE", d)
            errs.append(float(np.abs(current(o) - f32(ms.slide(mesh, h, d, radius=0.3, steps=1).positions)).max()))
        out["drag_err"] = max(errs)
        out["moved"] = float(np.abs(current(o) - P0).max())
        s.cancel()                                                # Esc / right-click
        out["cancel_exact"] = bool(np.array_equal(current(o), P0))
        out["mode"] = o.mode
        bm = bmesh.from_edit_mesh(o.data)
        out["active"] = bm.select_history.active.index
        before = current(o)
        try:                                                      # a bad handle: an error report, mesh untouched
            bpy.ops.mesh.meshslide_slide(radius=0.3, displacement=(0, 0.05, 0.05), handle=10 ** 6)
            out["bad"] = "no error"
        except RuntimeError as e:
            out["bad"] = str(e)
        out["bad_untouched"] = bool(np.array_equal(current(o), before))
        try:
            bpy.ops.mesh.meshslide_slide(radius=0.3, displacement=(0, 0.05, 0.05), handle=10 ** 6, carry_uv=True)
            out["bad_uv"] = "no error"
        except RuntimeError as e:
            out["bad_uv"] = str(e)
        out["bad_uv_mode"] = o.mode
    """, tmp_path)
    assert out["faces"] == [4]
    assert out["drag_err"] < 1e-6 and out["moved"] > 0.02
    assert out["cancel_exact"] and out["active"] == 500 and out["mode"] == "EDIT"
    assert "handle" in out["bad"] and out["bad_untouched"]
    assert "handle" in out["bad_uv"] and out["bad_uv_mode"] == "EDIT"


# ---------------------------------------------------------------------------- the deformer

def test_pc2_round_trip_and_errors(tmp_path):
    pc = _module("meshslide_blender_pointcache", ADDON_DIR / "meshslide_blender" / "pointcache.py")
    F = np.random.default_rng(1).normal(size=(5, 7, 3)).astype(np.float32)
    path = tmp_path / "a.pc2"
    pc.write_pc2(path, F, start=3.0, rate=1.0)
    G, start, rate = pc.read_pc2(path)
    assert np.array_equal(F, G) and start == 3.0 and rate == 1.0
    assert path.stat().st_size == 32 + F.nbytes
    path.write_bytes(path.read_bytes()[:-4])
    with pytest.raises(pc.PointCacheError, match="the header says 5 samples of 7 points"):
        pc.read_pc2(path)
    with pytest.raises(pc.PointCacheError, match="expected .samples, points, 3."):
        pc.write_pc2(tmp_path / "b.pc2", F[0], start=1.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pc2"]      # nothing half-written


DEFORMER_SETUP = f"""
from meshslide_blender import deformer
from meshslide_blender.pointcache import read_pc2
bpy.ops.wm.obj_import(filepath={str(DATA / "spot_quadrangulated.obj")!r})
o = bpy.context.selected_objects[0]                # imported with a Y-up rotation: object space matters
bpy.context.view_layer.objects.active = o
me = o.data
P0 = io.positions(me)
h = 500
dist = np.linalg.norm(P0 - P0[h], axis=1)
vg = o.vertex_groups.new(name="slide")
for i in np.flatnonzero(dist < 0.3):               # test set-up only; the add-on never loops like this per frame
    vg.add([int(i)], float(1.0 - dist[i] / 0.3), "REPLACE")
# The mesh is animated: a shape key that swells and shears it, keyed 0 -> 1 over frames 1..10.
o.shape_key_add(name="Basis", from_mix=False)
pose = o.shape_key_add(name="pose", from_mix=False)
shear = np.array([[1.1, 0.2, 0.0], [0.0, 1.0, 0.0], [0.0, 0.1, 0.9]])
swell = P0 @ shear.T
pose.data.foreach_set("co", swell.astype(np.float32).ravel())
pose.value = 0.0; pose.keyframe_insert("value", frame=1)
pose.value = 1.0; pose.keyframe_insert("value", frame=10)
bpy.ops.object.empty_add(location=(0, 0, 0)); start = bpy.context.active_object
bpy.ops.object.empty_add(location=(0, 0, 0)); end = bpy.context.active_object
end.keyframe_insert("location", frame=1)
end.location = (0.0, 0.0, 0.12)
end.keyframe_insert("location", frame=10)
s = o.meshslide_deformer
s.handle, s.vertex_group, s.start, s.end = h, "slide", start, end
sc = bpy.context.scene
sc.frame_start, sc.frame_end = 1, 10
bpy.context.view_layer.objects.active = o

def final():
    dg = bpy.context.evaluated_depsgraph_get()
    ev = o.evaluated_get(dg)
    m = ev.to_mesh()
    P = io.positions(m)
    ev.to_mesh_clear()
    return P

mesh, _ = io.to_meshslide(me, P0)
W = io.group_weights(o, "slide")
Minv = np.linalg.inv(np.array(o.matrix_world.to_3x3()))
def posed_at(f):
    sc.frame_set(f)
    w = o.data.shape_keys.key_blocks["pose"].value
    return f32(P0 + w * (f32(swell) - P0))
def d_at(f):
    sc.frame_set(f)
    return Minv @ (np.array(end.matrix_world.translation) - np.array(start.matrix_world.translation))
"""


@needs_bpy
def test_deformer_live_and_baked_to_a_point_cache_on_every_frame(tmp_path):
    """Live on frame changes, then baked to a .pc2 file that a Mesh Cache modifier plays:
    the file read back and the modifier's result equal the slide on every frame, in
    both modes (rest: the rest space's ``displace`` with the frame's displacement, its
    map applied to the posed mesh)."""
    out = run(DEFORMER_SETUP + textwrap.dedent(f"""
        from meshslide.deform.deformer import handle_bases, rest_slide
        rest_space = ms.DeformationSpace.from_handles(mesh, [ms.Handle(h, None, "cubic", W)])
        bases = handle_bases(mesh, rest_space.handles)
        def expected(mode, f):
            posed = mesh.with_positions(posed_at(f))
            D = d_at(f)[None]
            if mode == "REST":
                return rest_slide(rest_space, bases, posed, D)[1]
            return ms.DeformationSpace.from_handles(posed, [ms.Handle(h, None, "cubic", W)]).displace(D).positions

        for mode in ("PER_FRAME", "REST"):
            s.mode = mode
            s.enabled = True
            live = []
            for f in (1, 5, 10, 5):
                sc.frame_set(f)
                live.append(float(np.abs(final() - expected(mode, f)).max()))
            out[mode + "_live"] = max(live)
            s.enabled = False
            out[mode + "_off"] = float(np.abs(final() - posed_at(sc.frame_current)).max())
            s.enabled = True
            s.cache_path = {str(tmp_path / "cache")!r} + f"/spot_{{mode}}.pc2"
            out[mode + "_bake"] = sorted(bpy.ops.object.meshslide_bake())
            F, first, rate = read_pc2(s.cache_path)
            out[mode + "_header"] = [int(F.shape[0]), int(F.shape[1]), first, rate]
            file_err, mod_err = [], []
            for k, f in enumerate(range(1, 11)):
                e = expected(mode, f)
                file_err.append(float(np.abs(F[k] - e).max()))
                sc.frame_set(f)
                mod_err.append(float(np.abs(final() - e).max()))
            out[mode + "_file"] = max(file_err)
            out[mode + "_modifier"] = max(mod_err)
            out[mode + "_moved"] = float(np.abs(F[-1] - posed_at(10)).max())
            out[mode + "_moved1"] = float(np.abs(F[0] - posed_at(1)).max())
            out[mode + "_keys"] = [k.name for k in me.shape_keys.key_blocks]
            out[mode + "_mods"] = [(m.name, m.type, m.cache_format) for m in o.modifiers]
            out[mode + "_enabled_after"] = s.enabled
        out["modes_differ"] = float(np.abs(read_pc2({str(tmp_path / "cache" / "spot_REST.pc2")!r})[0] -
                                           read_pc2({str(tmp_path / "cache" / "spot_PER_FRAME.pc2")!r})[0]).max())
        s.cache_path = "//relative.pc2"                # the .blend file is unsaved
        try:
            bpy.ops.object.meshslide_bake()
            out["unsaved"] = "no error"
        except RuntimeError as e:
            out["unsaved"] = str(e)
    """), tmp_path)
    for mode in ("PER_FRAME", "REST"):
        assert out[mode + "_live"] < 1e-6, out
        assert out[mode + "_off"] < 1e-6
        assert out[mode + "_bake"] == ["FINISHED"]
        assert out[mode + "_header"][:2] == [10, 2930] and out[mode + "_header"][2:] == [1.0, 1.0]
        assert out[mode + "_file"] < 1e-6 and out[mode + "_modifier"] < 1e-6, json.dumps(out)
        assert out[mode + "_moved"] > 0.05 and out[mode + "_moved1"] == 0.0
        assert out[mode + "_keys"] == ["Basis", "pose"]            # one cache, not a shape key a frame
        assert out[mode + "_mods"] == [["meshslide cache", "MESH_CACHE", "PC2"]]
        assert not out[mode + "_enabled_after"]
    assert out["modes_differ"] > 1e-4                  # a shear is not rigid: the modes differ
    assert "not saved" in out["unsaved"]


@needs_bpy
def test_deformer_modes_equal_meshslide_deform_on_the_same_rig(tmp_path):
    """The same animation and rig, as a USD stage and a rig file, through
    ``meshslide.deform.Deformer``: every frame equal to the add-on's bake, in rest mode
    and per-frame mode."""
    pxr = pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom, Vt
    out = run(DEFORMER_SETUP + textwrap.dedent(f"""
        np.save({str(tmp_path / "weights.npy")!r}, W)
        frames = {{"posed": [], "d": []}}
        for f in range(1, 11):
            frames["posed"].append(posed_at(f).tolist())
            frames["d"].append(d_at(f).tolist())
        totals, loops, _ = io.polygons(me)
        out["mesh"] = {{"rest": P0.tolist(), "totals": totals.tolist(), "loops": loops.tolist()}}
        out["frames"] = frames
        for mode in ("PER_FRAME", "REST"):
            s.mode = mode
            s.enabled = True
            s.cache_path = {str(tmp_path)!r} + f"/spot_{{mode}}.pc2"
            bpy.ops.object.meshslide_bake()
            o.modifiers.remove(o.modifiers["meshslide cache"])
    """), tmp_path)
    stage = Usd.Stage.CreateNew(str(tmp_path / "anim.usda"))
    m = UsdGeom.Mesh.Define(stage, "/spot")
    m.GetFaceVertexCountsAttr().Set(Vt.IntArray(out["mesh"]["totals"]))
    m.GetFaceVertexIndicesAttr().Set(Vt.IntArray(out["mesh"]["loops"]))
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.asarray(out["mesh"]["rest"], np.float32)))
    for k, P in enumerate(out["frames"]["posed"]):
        m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.asarray(P, np.float32)), Usd.TimeCode(k + 1))
    stage.GetRootLayer().Save()
    keys = ", ".join(f"[{k + 1}, {d[0]!r}, {d[1]!r}, {d[2]!r}]" for k, d in enumerate(out["frames"]["d"]))
    from meshslide.deform import Deformer, load_rig
    pc = _module("meshslide_blender_pointcache", ADDON_DIR / "meshslide_blender" / "pointcache.py")
    for mode, name in (("PER_FRAME", "per-frame"), ("REST", "rest")):
        (tmp_path / "rig.toml").write_text(textwrap.dedent(f"""
            stage = "anim.usda"
            mode = "{name}"
            [[slider]]
            handle = 500
            weights = {{ file = "weights.npy" }}
            start = [0.0, 0.0, 0.0]
            end = {{ keys = [{keys}] }}
        """))
        rig = load_rig(tmp_path / "rig.toml")
        deformer = Deformer(rig)
        F, _, _ = pc.read_pc2(tmp_path / f"spot_{mode}.pc2")
        errs = [float(np.abs(F[k] - deformer.frame(k + 1).positions).max()) for k in range(10)]
        assert max(errs) < 1e-6, (mode, errs)
