"""The Blender add-on (``blender/meshslide_blender``), run headless in bpy.

bpy (the ``bpy`` wheel from the package index) needs Python 3.11 and numpy < 2, so it
lives in its own virtual environment and each test runs a script there:

    python3.11 -m venv tests/.venv-blender
    tests/.venv-blender/bin/pip install "bpy==5.0.*" "numpy<2" numba
    tests/.venv-blender/bin/pip install -e . --no-deps

The environment is ``$MESHSLIDE_BLENDER_VENV``, else ``tests/.venv-blender``, else
``.venv-blender``; without one (or without bpy in it) these tests are skipped.
"""

import json
import os
import pathlib
import subprocess
import sys
import textwrap

import pytest

HERE = pathlib.Path(__file__).parent
ROOT = HERE.parent
ADDON_DIR = ROOT / "blender"
DATA = HERE / "data"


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
                       '"numpy<2" numba && tests/.venv-blender/bin/pip install -e . --no-deps)')
    r = subprocess.run([str(PY), "-c", "import bpy, meshslide"], capture_output=True, text=True, timeout=300)
    if r.returncode:
        return False, f"{PY} cannot import bpy and meshslide: {r.stderr.strip().splitlines()[-1:]}"
    return True, ""


_OK, _WHY = _bpy_ok()
needs_bpy = pytest.mark.skipif(not _OK, reason=_WHY)

PRELUDE = f"""
import json, sys
sys.path.insert(0, {str(ADDON_DIR)!r})
import bpy, bmesh
import numpy as np
import meshslide as ms
import meshslide_blender as addon
from meshslide_blender import _mesh_io as io
addon.register()
addon.warm_up(background=False)

def f32(P):
    return np.asarray(P, dtype=np.float32).astype(np.float64)

def suzanne():
    bpy.ops.mesh.primitive_monkey_add()
    o = bpy.context.active_object
    m = o.modifiers.new("subd", "SUBSURF")
    m.levels = 1
    bpy.ops.object.modifier_apply(modifier="subd")
    return o

def spot():
    bpy.ops.wm.obj_import(filepath={str(DATA / "spot_quadrangulated.obj")!r})
    o = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = o
    return o

def edit_with_active(o, h):
    bpy.context.view_layer.objects.active = o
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

def uv_of(o, order):
    # The active UV map per corner (UVs are out of reach of foreach_get in Edit Mode).
    edit = o.mode == "EDIT"
    if edit:
        bpy.ops.object.mode_set(mode="OBJECT")
    uv = io.get_uv(o.data, order)
    if edit:
        bpy.ops.object.mode_set(mode="EDIT")
    return uv

def current(o):
    if o.mode == "EDIT":
        o.update_from_editmode()
    return io.positions(o.data)

out = {{}}
"""


def run(script, tmp_path, prelude=PRELUDE, **env_extra):
    path = tmp_path / "script.py"
    path.write_text(prelude + textwrap.dedent(script) + "\nprint('RESULT ' + json.dumps(out))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(VENV / "numba-cache"), **env_extra)
    r = subprocess.run([str(PY), str(path)], capture_output=True, text=True, timeout=900, env=env, cwd=tmp_path)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
    assert r.returncode == 0 and lines, f"bpy script failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return json.loads(lines[-1][7:])


@needs_bpy
def test_register_and_unregister(tmp_path):
    out = run("""
        out["op"] = hasattr(bpy.types, "MESH_OT_meshslide_slide")
        out["bake"] = hasattr(bpy.types, "OBJECT_OT_meshslide_bake")
        out["prop"] = hasattr(bpy.types.Object, "meshslide_deformer")
        out["handler"] = any(getattr(h, "__name__", "") == "on_frame_change" for h in bpy.app.handlers.frame_change_post)
        addon.unregister()
        out["gone"] = not hasattr(bpy.types.Object, "meshslide_deformer") and not any(
            getattr(h, "__name__", "") == "on_frame_change" for h in bpy.app.handlers.frame_change_post)
        addon.register()
    """, tmp_path)
    assert out == {"op": True, "bake": True, "prop": True, "handler": True, "gone": True}


@needs_bpy
def test_installs_as_an_extension_and_as_a_legacy_addon(tmp_path):
    """What an artist does: Install from Disk (a zip), then enable."""
    out = run(f"""
        import os, shutil, subprocess, sys
        src = {str(ADDON_DIR)!r}
        # Blender's own builder (`blender --command extension build`) validates the manifest.
        tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
        subprocess.run([sys.executable, tool, "build", "--source-dir", src + "/meshslide_blender",
                        "--output-dir", {str(tmp_path)!r}], check=True, capture_output=True)
        ext = {str(tmp_path / "meshslide-0.1.0.zip")!r}
        out["zip_clean"] = not any("__pycache__" in n for n in __import__("zipfile").ZipFile(ext).namelist())
        bpy.ops.extensions.package_install_files(filepath=ext, repo="user_default", enable_on_install=True)
        out["ext"] = hasattr(bpy.types, "MESH_OT_meshslide_slide") and "bl_ext.user_default.meshslide" in bpy.context.preferences.addons
        bpy.ops.preferences.addon_disable(module="bl_ext.user_default.meshslide")
        out["ext_off"] = not hasattr(bpy.types, "MESH_OT_meshslide_slide")
        legacy = shutil.make_archive({str(tmp_path / "legacy")!r}, "zip", src, "meshslide_blender")
        bpy.ops.preferences.addon_install(filepath=legacy)
        bpy.ops.preferences.addon_enable(module="meshslide_blender")
        out["legacy"] = hasattr(bpy.types, "MESH_OT_meshslide_slide")
    """, tmp_path, prelude="import json, bpy\nout = {}\n", HOME=str(tmp_path / "home"),
              BLENDER_USER_RESOURCES=str(tmp_path / "resources"), BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"))
    assert out == {"zip_clean": True, "ext": True, "ext_off": True, "legacy": True}


@needs_bpy
def test_slide_suzanne_matches_library_and_undo_restores(tmp_path):
    out = run("""
        o = suzanne()
        h = 100
        edit_with_active(o, h)
        P0 = current(o)
        mesh, order = io.to_meshslide(o.data, P0)
        out["faces"] = sorted(set(int(n) for n in mesh.topology.face_sizes))
        d = (0.05, 0.1, 0.02)
        bpy.ops.ed.undo_push(message="before")           # undo is off at start-up in background mode
        r = bpy.ops.mesh.meshslide_slide("EXEC_DEFAULT", True, radius=0.4, displacement=d, mode="SLIDE")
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
            bpy.ops.mesh.meshslide_slide(radius=r, mode="SLIDE", displacement=d)
            ref = ms.slide(mesh, h, d, radius=r, steps=1).positions
            res_out.append([sorted(set(int(n) for n in mesh.topology.face_sizes)),
                            float(np.abs(current(o) - f32(ref)).max()), float(np.abs(current(o) - P0).max())])
        out["cases"] = res_out
    """, tmp_path)
    (sizes_m, err_m, moved_m), (sizes_c, err_c, moved_c) = out["cases"]
    assert sizes_m == [3, 4] and sizes_c == [4, 12]
    assert err_m < 1e-6 and err_c < 1e-6 and moved_m > 0.01 and moved_c > 0.01


@needs_bpy
def test_modal_drag_cancel_and_confirm(tmp_path):
    """The modal operator's own invoke / modal code, driven with synthetic events in a
    fake orthographic view (bpy has no window headless)."""
    out = run("""
        import types
        from mathutils import Matrix
        from meshslide_blender.operators import MESH_OT_meshslide_slide as Op
        o = suzanne()
        o.rotation_euler = (0.3, 0.0, 0.5)                 # object space != world space
        bpy.context.view_layer.update()
        h = 100
        edit_with_active(o, h)
        P0 = current(o)
        mesh, order = io.to_meshslide(o.data, P0)
        scale = 0.5
        rv3d = types.SimpleNamespace(is_perspective=False, view_perspective="ORTHO", view_matrix=Matrix.Identity(4),
                                     perspective_matrix=Matrix.Diagonal((scale, scale, scale, 1.0)))
        region = types.SimpleNamespace(width=800, height=600)
        status = []
        ctx = types.SimpleNamespace(area=types.SimpleNamespace(type="VIEW_3D"), region=region, region_data=rv3d,
                                    active_object=o, workspace=types.SimpleNamespace(status_text_set=status.append),
                                    window_manager=types.SimpleNamespace(modal_handler_add=lambda op: None))

        def event(kind, x, y, value="NOTHING"):
            return types.SimpleNamespace(type=kind, value=value, mouse_region_x=x, mouse_region_y=y)

        def op():
            self = types.SimpleNamespace(radius=0.4, falloff="cubic", mode="SLIDE", carry_uv=False,
                                         displacement=(0.0, 0.0, 0.0), amount=0.0, handle=-1, reports=[])
            self.report = lambda kind, msg: self.reports.append(msg)
            for name in ("_begin", "_drag", "execute"):
                setattr(self, name, types.MethodType(getattr(Op, name), self))
            return self

        Minv = np.linalg.inv(np.array(o.matrix_world.to_3x3()))
        def expected(dx, dy):                                # the drag in the view plane, in object space
            d_world = np.array([2 * dx / (region.width * scale), 2 * dy / (region.height * scale), 0.0])
            return Minv @ d_world

        a = op()
        out["invoke"] = sorted(Op.invoke(a, ctx, event("LEFTMOUSE", 100, 100, "PRESS")))
        errs = []
        for x, y in ((110, 105), (130, 120), (160, 90)):
            Op.modal(a, ctx, event("MOUSEMOVE", x, y))
            d = expected(x - 100, y - 100)
            errs.append(float(np.abs(current(o) - f32(ms.slide(mesh, h, d, radius=0.4, steps=1).positions)).max()))
            errs.append(float(np.abs(np.array(a.displacement) - d).max()))
        out["drag_err"] = max(errs)
        out["moved"] = float(np.abs(current(o) - P0).max())
        out["cancel"] = sorted(Op.modal(a, ctx, event("RIGHTMOUSE", 160, 90, "PRESS")))
        out["cancel_exact"] = bool(np.array_equal(current(o), P0))

        b = op()
        Op.invoke(b, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))
        Op.modal(b, ctx, event("MOUSEMOVE", 140, 130))
        out["confirm"] = sorted(Op.modal(b, ctx, event("LEFTMOUSE", 140, 130, "RELEASE")))
        out["confirm_err"] = float(np.abs(current(o) - f32(ms.slide(mesh, h, expected(40, 30), radius=0.4, steps=1).positions)).max())
        out["redo_handle"] = b.handle
        out["status_cleared"] = status[-1] is None

        c = op(); c.mode = "GATHER"
        Op.invoke(c, ctx, event("LEFTMOUSE", 100, 100, "PRESS"))
        Op.modal(c, ctx, event("MOUSEMOVE", 100 + 90, 100 + 120))          # 150 px: amount 0.5
        P_now = current(o)
        Op.modal(c, ctx, event("ESC", 190, 220, "PRESS"))
        out["gather_amount"] = c.amount
        out["gather_moved"] = float(np.abs(P_now - current(o)).max())
        out["reports"] = a.reports + b.reports + c.reports
    """, tmp_path)
    assert out["invoke"] == ["RUNNING_MODAL"]
    assert out["drag_err"] < 1e-6 and out["moved"] > 0.01
    assert out["cancel"] == ["CANCELLED"] and out["cancel_exact"]
    assert out["confirm"] == ["FINISHED"] and out["confirm_err"] < 1e-6
    assert out["redo_handle"] == 100 and out["status_cleared"]
    assert abs(out["gather_amount"] - 0.5) < 1e-9 and out["gather_moved"] > 1e-3
    assert out["reports"] == []


@needs_bpy
def test_gather_spread_and_carried_uvs(tmp_path):
    out = run("""
        o = suzanne()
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
        bpy.ops.mesh.meshslide_slide("EXEC_DEFAULT", True, radius=0.4, mode="SLIDE", displacement=d, carry_uv=True)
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
    out = run("""
        from meshslide_blender.operators import SlideSession
        o = spot()
        h = 500
        edit_with_active(o, h)
        P0 = current(o)
        mesh, order = io.to_meshslide(o.data, P0)
        out["faces"] = sorted(set(int(n) for n in mesh.topology.face_sizes))
        uv0 = uv_of(o, order)
        s = SlideSession(o, h, 0.3, "cubic", carry_uv=True)       # mouse-down
        errs = []
        for k in range(1, 6):                                     # drags
            d = (0.0, 0.02 * k, 0.01 * k)
            s.slide("SLIDE", d)
            errs.append(float(np.abs(current(o) - f32(ms.slide(mesh, h, d, radius=0.3, steps=1).positions)).max()))
        out["drag_err"] = max(errs)
        out["moved"] = float(np.abs(current(o) - P0).max())
        s.cancel()                                                # Esc / right-click
        out["cancel_exact"] = bool(np.array_equal(current(o), P0))
        out["uv_exact"] = bool(np.array_equal(uv_of(o, order), uv0))
        out["mode"] = o.mode
        bm = bmesh.from_edit_mesh(o.data)
        out["active"] = bm.select_history.active.index
        # The operator on the quad Spot equals the library too.
        d = (0.0, 0.05, 0.05)
        bpy.ops.mesh.meshslide_slide(radius=0.3, displacement=d)
        out["op_err"] = float(np.abs(current(o) - f32(ms.slide(mesh, h, d, radius=0.3, steps=1).positions)).max())
        # A bad handle is an error report, not a crash, and leaves the mesh alone.
        before = current(o)
        try:
            bpy.ops.mesh.meshslide_slide(radius=0.3, displacement=d, handle=10 ** 6)
            out["bad"] = "no error"
        except RuntimeError as e:
            out["bad"] = str(e)
        out["bad_untouched"] = bool(np.array_equal(current(o), before))
        try:                                                      # the same with carry_uv (a mode switch)
            bpy.ops.mesh.meshslide_slide(radius=0.3, displacement=d, handle=10 ** 6, carry_uv=True)
            out["bad_uv"] = "no error"
        except RuntimeError as e:
            out["bad_uv"] = str(e)
        out["bad_uv_mode"] = o.mode
    """, tmp_path)
    assert out["faces"] == [4]
    assert out["drag_err"] < 1e-6 and out["moved"] > 0.02
    assert out["cancel_exact"] and out["uv_exact"] and out["active"] == 500 and out["mode"] == "EDIT"
    assert out["op_err"] < 1e-6
    assert "handle" in out["bad"] and out["bad_untouched"]
    assert "handle" in out["bad_uv"] and out["bad_uv_mode"] == "EDIT"


@needs_bpy
def test_deformer_moves_vertices_on_frame_change_and_bakes(tmp_path):
    out = run("""
        from meshslide_blender import deformer
        o = spot()                                     # imported with a Y-up rotation: object space matters
        me = o.data
        P0 = io.positions(me)
        h = 500
        dist = np.linalg.norm(P0 - P0[h], axis=1)
        vg = o.vertex_groups.new(name="slide")
        for i in np.flatnonzero(dist < 0.3):           # test set-up only; the add-on never loops like this per frame
            vg.add([int(i)], float(1.0 - dist[i] / 0.3), "REPLACE")
        # The mesh is animated too: a shape key that swells it, keyed 0 -> 1 over frames 1..10.
        o.shape_key_add(name="Basis", from_mix=False)
        pose = o.shape_key_add(name="pose", from_mix=False)
        swell = P0 * 1.1
        pose.data.foreach_set("co", swell.astype(np.float32).ravel())
        pose.value = 0.0; pose.keyframe_insert("value", frame=1)
        pose.value = 1.0; pose.keyframe_insert("value", frame=10)
        bpy.ops.object.empty_add(location=(0, 0, 0)); start = bpy.context.active_object
        bpy.ops.object.empty_add(location=(0, 0, 0)); end = bpy.context.active_object
        end.keyframe_insert("location", frame=1)
        end.location = (0.0, 0.0, 0.1)
        end.keyframe_insert("location", frame=10)
        s = o.meshslide_deformer
        s.handle, s.vertex_group, s.start, s.end, s.enabled = h, "slide", start, end, True
        sc = bpy.context.scene
        sc.frame_start, sc.frame_end = 1, 10

        def final():
            dg = bpy.context.evaluated_depsgraph_get()
            ev = o.evaluated_get(dg)
            m = ev.to_mesh()
            P = io.positions(m)
            ev.to_mesh_clear()
            return P

        mesh, _ = io.to_meshslide(me, P0)
        space = ms.DeformationSpace(mesh, h, weights=io.group_weights(o, "slide"))
        Minv = np.linalg.inv(np.array(o.matrix_world.to_3x3()))
        frames = {}
        for f in (1, 5, 10, 5):
            sc.frame_set(f)
            P = final()
            d = Minv @ (np.array(end.matrix_world.translation) - np.array(start.matrix_world.translation))
            frames[f] = P
            w = o.data.shape_keys.key_blocks["pose"].value
            posed = f32(P0 + w * (f32(swell) - P0))
            out[f"err{f}"] = float(np.abs(P - space.displace(d).apply_to(posed)).max())
        s.enabled = False                              # off: the animated mesh alone
        w = o.data.shape_keys.key_blocks["pose"].value
        out["off_err"] = float(np.abs(final() - f32(P0 + w * (f32(swell) - P0))).max())
        s.enabled = True                               # on again: slid at once, no frame change needed
        out["on_err"] = float(np.abs(final() - frames[5]).max())
        i0 = int(np.flatnonzero(dist < 0.3)[0])
        vg.add([i0], float(1.0 - dist[i0] / 0.3), "REPLACE")         # "repaint" (same value), then refresh
        bpy.context.view_layer.objects.active = o
        out["refresh"] = sorted(bpy.ops.object.meshslide_refresh())
        out["moved10"] = float(np.abs(frames[10] - P0).max())
        out["slid10"] = float(np.abs(frames[10] - f32(swell)).max())     # not just the swell
        out["moved1"] = float(np.abs(frames[1] - P0).max())
        bpy.context.view_layer.objects.active = o
        out["bake"] = sorted(bpy.ops.object.meshslide_bake())
        out["keys"] = [k.name for k in me.shape_keys.key_blocks]
        for f in (10, 5, 1):
            sc.frame_set(f)
            out[f"baked{f}"] = float(np.abs(final() - frames[f]).max())
    """, tmp_path)
    for f in (1, 5, 10):
        assert out[f"err{f}"] < 1e-6, out
    assert out["moved1"] == 0.0 and out["moved10"] > 0.05 and out["slid10"] > 0.05
    assert out["off_err"] < 1e-6 and out["on_err"] < 1e-6 and out["refresh"] == ["FINISHED"]
    assert out["bake"] == ["FINISHED"]
    assert out["keys"] == ["Basis", "pose"] + [f"meshslide_{f:04d}" for f in range(1, 11)]
    for f in (1, 5, 10):
        assert out[f"baked{f}"] < 1e-6, out


def test_manifest_and_readme():
    manifest = (ADDON_DIR / "meshslide_blender" / "blender_manifest.toml").read_text()
    for field in ("schema_version", 'id = "meshslide"', 'type = "add-on"', "blender_version_min", "license"):
        assert field in manifest
    readme = (ADDON_DIR / "README.md").read_text()
    assert "pip install meshslide" in readme and "Install from Disk" in readme
