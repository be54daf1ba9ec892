"""The sliding deformer for animation: handle, vertex-group weights, start / end Empties.

At every frame the object's evaluated (animated) mesh — without the deformer's own
effect — is slid by ``end - start`` (in object space), in one of the two modes of
:mod:`meshslide.deform` and computed by the same functions:

* **Per Frame** (the paper's deformer): a deformation space built on the frame's own
  surface and displaced by ``d``;
* **Rest**: one space built on the rest mesh (the reference shape key), ``d`` taken in
  the handle's tangent basis on the frame and re-expressed in the rest pose's, the
  sliding map evaluated on the frame's surface (:func:`meshslide.deform.deformer.rest_slide`).

Live, the result is written as the offset of one shape key named ``meshslide`` (exact
for shape-key and object-transform animation; with deforming modifiers it is added
before them).  *Bake* writes every frame of the scene's range to a ``.pc2`` point
cache and plays it with a Mesh Cache modifier at the end of the stack (exact with any
modifiers that keep the vertex count).
"""

import os

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

import meshslide as ms
from meshslide.deform.deformer import handle_bases, rest_slide

from . import _mesh_io as io
from .operators import FALLOFF_ITEMS
from .pointcache import write_pc2

KEY_NAME = "meshslide"
CACHE_MODIFIER = "meshslide cache"
MODE_ITEMS = [
    ("PER_FRAME", "Per Frame", "The paper's deformer: the region is built on every frame's own surface"),
    ("REST", "Rest", "The region is built once on the rest mesh and its sliding map follows the animation"),
]
_cache = {}          # object name -> (signature, weights or None, rest space or None, rest bases)
_busy = False


def _invalidate(self, context):
    _cache.clear()


def _toggle(self, context):
    """Switching the deformer on slides the mesh now (and mutes an earlier bake's cache
    modifier, which would overwrite it; the next bake unmutes it); off mutes its shape key."""
    _cache.clear()
    obj = self.id_data
    if self.enabled:
        mod = obj.modifiers.get(CACHE_MODIFIER)
        if mod is not None:
            mod.show_viewport = mod.show_render = False
        try:
            apply(obj)
        except ValueError as e:
            print(f"meshslide: {e}")
    elif obj.data.shape_keys and KEY_NAME in obj.data.shape_keys.key_blocks:
        obj.data.shape_keys.key_blocks[KEY_NAME].mute = True
        obj.data.update()


def _is_empty(self, obj):
    return obj.type == "EMPTY"


class MeshslideDeformerSettings(bpy.types.PropertyGroup):
    enabled: BoolProperty(name="Enabled", default=False, update=_toggle)
    mode: EnumProperty(name="Mode", items=MODE_ITEMS, default="PER_FRAME", update=_invalidate)
    handle: IntProperty(name="Handle Vertex", default=0, min=0, update=_invalidate)
    vertex_group: StringProperty(name="Weights", description="Vertex group used as the weight map "
                                 "(empty: radius and falloff)", default="", update=_invalidate)
    radius: FloatProperty(name="Radius", default=0.5, min=1e-6, subtype="DISTANCE", update=_invalidate)
    falloff: EnumProperty(name="Falloff", items=FALLOFF_ITEMS, default="cubic", update=_invalidate)
    start: PointerProperty(name="Start", type=bpy.types.Object, poll=_is_empty, update=_invalidate)
    end: PointerProperty(name="End", type=bpy.types.Object, poll=_is_empty, update=_invalidate)
    cache_path: StringProperty(name="Point Cache", subtype="FILE_PATH", default="//meshslide_cache.pc2",
                               description="The .pc2 file the bake writes (// is the .blend file's folder)")


def _rest_positions(obj):
    me = obj.data
    if me.shape_keys is not None and me.shape_keys.reference_key is not None:
        return _key_co(me.shape_keys.reference_key)
    return io.positions(me)


def _key_co(kb):
    co = np.empty(len(kb.data) * 3, dtype=np.float32)
    kb.data.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def _handle(obj):
    """The rig's handle and, once per setting, its weights and rest-mode space."""
    s = obj.meshslide_deformer
    me = obj.data
    sig = (s.mode, s.handle, s.vertex_group, s.radius, s.falloff, len(me.vertices), len(me.polygons), len(me.loops))
    hit = _cache.get(obj.name)
    if hit is not None and hit[0] == sig:
        return hit[1:]
    weights = io.group_weights(obj, s.vertex_group) if s.vertex_group else None
    handle = ms.Handle(s.handle, None if weights is not None else s.radius, s.falloff, weights)
    rest_mesh, _ = io.to_meshslide(me, _rest_positions(obj))
    space = bases = None
    if s.mode == "REST":
        space = ms.DeformationSpace.from_handles(rest_mesh, [handle])
        bases = handle_bases(rest_mesh, space.handles)
    _cache[obj.name] = (sig, handle, rest_mesh, space, bases)
    return handle, rest_mesh, space, bases


def displacement(obj, depsgraph=None):
    """(3,): ``end - start`` in world space, brought into the object's frame."""
    s = obj.meshslide_deformer
    depsgraph = depsgraph or bpy.context.evaluated_depsgraph_get()
    a = s.start.evaluated_get(depsgraph).matrix_world.translation
    b = s.end.evaluated_get(depsgraph).matrix_world.translation
    M = np.array(obj.evaluated_get(depsgraph).matrix_world.to_3x3())
    return np.linalg.solve(M, np.array(b - a))


def _live_key(obj):
    me = obj.data
    if me.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    kb = me.shape_keys.key_blocks.get(KEY_NAME)
    if kb is None:
        kb = obj.shape_key_add(name=KEY_NAME, from_mix=False)
    kb.value = 1.0
    return kb


def posed_positions(obj, n_vertices):
    """(V, 3) float32: the object's evaluated mesh at the current frame without the
    deformer's own effect (its shape key muted, its cache modifier off)."""
    kb = obj.data.shape_keys.key_blocks.get(KEY_NAME) if obj.data.shape_keys else None
    mod = obj.modifiers.get(CACHE_MODIFIER)
    saved = (kb.mute if kb is not None else None, mod.show_viewport if mod is not None else None)
    changed = False
    if kb is not None and not kb.mute:
        kb.mute, changed = True, True
    if mod is not None and mod.show_viewport:
        mod.show_viewport, changed = False, True
    try:
        if changed:
            bpy.context.view_layer.update()
        depsgraph = bpy.context.evaluated_depsgraph_get()
        ev = obj.evaluated_get(depsgraph)
        tmp = ev.to_mesh()
        try:
            if len(tmp.vertices) != n_vertices:
                raise ms.MeshslideError(f"the evaluated mesh of {obj.name!r} has {len(tmp.vertices)} vertices, the rest "
                                        f"mesh {n_vertices}: a modifier changes the vertex count")
            return io.positions32(tmp)
        finally:
            ev.to_mesh_clear()
    finally:
        if kb is not None:
            kb.mute = saved[0]
        if mod is not None:
            mod.show_viewport = saved[1]
        if changed:
            bpy.context.view_layer.update()


def evaluate(obj):
    """The slid positions of ``obj`` at the current frame: (V, 3) object space, and the posed ones.

    Raises
    ------
    meshslide.MeshslideError
        No start or end Empty, a modifier that changes the vertex count, a handle or
        weights the library refuses (the message says which).
    """
    s = obj.meshslide_deformer
    if s.start is None or s.end is None:
        raise ms.MeshslideError(f"the meshslide deformer on {obj.name!r} needs a start and an end Empty")
    handle, rest_mesh, space, bases = _handle(obj)
    posed32 = posed_positions(obj, rest_mesh.n_vertices)
    posed = rest_mesh.with_positions(posed32.astype(np.float64))
    D = displacement(obj)[None]
    if s.mode == "REST":
        _, slid = rest_slide(space, bases, posed, D)
    else:
        slid = ms.DeformationSpace.from_handles(posed, [handle]).displace(D).positions
    return slid, posed.vertices


def apply(obj):
    """Evaluate the deformer and write the offset into the ``meshslide`` shape key."""
    slid, posed = evaluate(obj)
    kb = _live_key(obj)
    kb.mute = False
    base = _key_co(obj.data.shape_keys.reference_key)
    kb.data.foreach_set("co", (base + slid - posed).astype(np.float32).ravel())
    obj.data.update()
    return slid


@persistent
def on_frame_change(scene, depsgraph=None):
    global _busy
    if _busy:
        return
    _busy = True
    try:
        for obj in scene.objects:
            if obj.type == "MESH" and obj.meshslide_deformer.enabled:
                try:
                    apply(obj)
                except ValueError as e:
                    print(f"meshslide: {e}")
    finally:
        _busy = False


def cache_file(obj) -> str:
    """The bake's absolute ``.pc2`` path.

    Raises
    ------
    meshslide.MeshslideError
        A path relative to the .blend file (``//``) while the file is unsaved.
    """
    path = obj.meshslide_deformer.cache_path
    if path.startswith("//") and not bpy.data.filepath:
        raise ms.MeshslideError(f"the point cache path {path!r} is relative to the .blend file, which is not saved: "
                                "save it first or give an absolute path")
    return os.path.abspath(bpy.path.abspath(path))


class OBJECT_OT_meshslide_bake(bpy.types.Operator):
    """Bake the sliding deformer over the scene's frame range to a .pc2 point cache, played by a Mesh Cache modifier"""

    bl_idname = "object.meshslide_bake"
    bl_label = "Bake to Point Cache"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and obj.meshslide_deformer.start and obj.meshslide_deformer.end

    def execute(self, context):
        scene, obj = context.scene, context.active_object
        frames = range(scene.frame_start, scene.frame_end + 1)
        keep = scene.frame_current
        s = obj.meshslide_deformer
        try:
            path = cache_file(obj)
            baked = []
            for f in frames:                           # every frame first, then the file and the modifier
                scene.frame_set(f)
                slid, _ = evaluate(obj)
                baked.append(slid.astype(np.float32))
            write_pc2(path, np.stack(baked), start=float(frames[0]), rate=1.0)
        except (ValueError, OSError) as e:
            scene.frame_set(keep)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        s.enabled = False                              # the cache plays the slide now
        if obj.data.shape_keys and KEY_NAME in obj.data.shape_keys.key_blocks:
            obj.shape_key_remove(obj.data.shape_keys.key_blocks[KEY_NAME])
        mod = obj.modifiers.get(CACHE_MODIFIER) or obj.modifiers.new(CACHE_MODIFIER, "MESH_CACHE")
        mod.cache_format = "PC2"
        mod.filepath = bpy.path.relpath(path) if bpy.data.filepath else path
        mod.time_mode = "FRAME"
        mod.play_mode = "SCENE"
        mod.deform_mode = "OVERWRITE"
        mod.interpolation = "LINEAR"
        mod.frame_start = float(frames[0])             # the cache's sample 0 plays at the first frame
        mod.frame_scale = 1.0
        mod.show_viewport = mod.show_render = True
        i = list(obj.modifiers).index(mod)
        if i != len(obj.modifiers) - 1:                # last: it overwrites the whole stack's result
            obj.modifiers.move(i, len(obj.modifiers) - 1)
        scene.frame_set(keep)
        self.report({"INFO"}, f"baked {len(frames)} frames to {path}")
        return {"FINISHED"}


class OBJECT_OT_meshslide_refresh(bpy.types.Operator):
    """Rebuild the deformer's region (after painting the weights or editing the rest mesh)"""

    bl_idname = "object.meshslide_refresh"
    bl_label = "Refresh Deformer"

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and obj.meshslide_deformer.enabled

    def execute(self, context):
        _cache.clear()
        try:
            apply(context.active_object)
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


classes = (MeshslideDeformerSettings, OBJECT_OT_meshslide_bake, OBJECT_OT_meshslide_refresh)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Object.meshslide_deformer = PointerProperty(type=MeshslideDeformerSettings)
    if on_frame_change not in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.append(on_frame_change)


def unregister():
    if on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(on_frame_change)
    del bpy.types.Object.meshslide_deformer
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
    _cache.clear()
