"""The sliding deformer for animation: handle, vertex-group weights, start / end Empties.

On every frame change the object's evaluated (animated) mesh — without the deformer's
own shape key — is slid by ``end - start`` (in object space).  The deformation space
is built once on the rest mesh and cached; each frame is one ``space.displace`` and the
sliding map applied to the posed mesh (``res.apply_to``), so the skin slides over the
animation.  The result is written as the offset of a shape key named ``meshslide``
(value 1): exact when the animation comes from shape keys or object transforms; with
deforming modifiers the offset is added before them.
"""

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

import meshslide as ms

from . import _mesh_io as io
from .operators import FALLOFF_ITEMS

KEY_NAME = "meshslide"
_cache = {}          # object name -> (signature, DeformationSpace)
_busy = False


def _invalidate(self, context):
    _cache.clear()


def _toggle(self, context):
    """Switching the deformer on slides the mesh now; off mutes its shape key."""
    _cache.clear()
    obj = self.id_data
    if self.enabled:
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
    handle: IntProperty(name="Handle Vertex", default=0, min=0, update=_invalidate)
    vertex_group: StringProperty(name="Weights", description="Vertex group used as the weight map "
                                 "(empty: radius and falloff)", default="", update=_invalidate)
    radius: FloatProperty(name="Radius", default=0.5, min=1e-6, subtype="DISTANCE", update=_invalidate)
    falloff: EnumProperty(name="Falloff", items=FALLOFF_ITEMS, default="cubic", update=_invalidate)
    start: PointerProperty(name="Start", type=bpy.types.Object, poll=_is_empty, update=_invalidate)
    end: PointerProperty(name="End", type=bpy.types.Object, poll=_is_empty, update=_invalidate)


def _rest_positions(obj):
    me = obj.data
    if me.shape_keys is not None:
        return io.positions(me) if me.shape_keys.reference_key is None else _key_co(me.shape_keys.reference_key)
    return io.positions(me)


def _key_co(kb):
    co = np.empty(len(kb.data) * 3, dtype=np.float32)
    kb.data.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def _space(obj):
    s = obj.meshslide_deformer
    me = obj.data
    sig = (s.handle, s.vertex_group, s.radius, s.falloff, len(me.vertices), len(me.polygons), len(me.loops))
    hit = _cache.get(obj.name)
    if hit is not None and hit[0] == sig:
        return hit[1]
    mesh, _ = io.to_meshslide(me, _rest_positions(obj))
    if s.vertex_group:
        space = ms.DeformationSpace(mesh, s.handle, weights=io.group_weights(obj, s.vertex_group))
    else:
        space = ms.DeformationSpace(mesh, s.handle, radius=s.radius, falloff=s.falloff)
    _cache[obj.name] = (sig, space)
    return space


def _displacement(obj, depsgraph):
    s = obj.meshslide_deformer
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


def evaluate(obj, depsgraph=None):
    """The slid positions of ``obj`` at the current frame: (V, 3) object space, and the posed ones."""
    s = obj.meshslide_deformer
    if s.start is None or s.end is None:
        raise ms.MeshslideError(f"the meshslide deformer on {obj.name!r} needs a start and an end Empty")
    space = _space(obj)
    kb = obj.data.shape_keys.key_blocks.get(KEY_NAME) if obj.data.shape_keys else None
    was_muted = kb.mute if kb is not None else None
    if kb is not None and not kb.mute:
        kb.mute = True                                 # the pose without our own offset
        bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    tmp = ev.to_mesh()
    try:
        if len(tmp.vertices) != space.mesh.n_vertices:
            raise ms.MeshslideError(f"the evaluated mesh of {obj.name!r} has {len(tmp.vertices)} vertices, "
                                    f"the rest mesh {space.mesh.n_vertices}: a modifier changes the topology")
        posed = io.positions(tmp)
    finally:
        ev.to_mesh_clear()
        if kb is not None:
            kb.mute = was_muted
    res = space.displace(_displacement(obj, depsgraph))
    return res.apply_to(posed), posed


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


class OBJECT_OT_meshslide_bake(bpy.types.Operator):
    """Bake the sliding deformer to one keyframed shape key per frame of the scene range"""

    bl_idname = "object.meshslide_bake"
    bl_label = "Bake to Shape Keys"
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
        s.enabled = False                              # the live key must not feed back
        if obj.data.shape_keys:                        # the live key and any earlier bake
            for kb in [k for k in obj.data.shape_keys.key_blocks if k.name == KEY_NAME or k.name.startswith(KEY_NAME + "_")]:
                obj.shape_key_remove(kb)
        offsets = {}
        try:
            for f in frames:                           # every frame first, then the keys
                scene.frame_set(f)
                slid, posed = evaluate(obj)
                offsets[f] = slid - posed
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            scene.frame_set(keep)
            return {"CANCELLED"}
        if obj.data.shape_keys is None:
            obj.shape_key_add(name="Basis", from_mix=False)
        base = _key_co(obj.data.shape_keys.reference_key)
        for f in frames:
            kb = obj.shape_key_add(name=f"{KEY_NAME}_{f:04d}", from_mix=False)
            kb.data.foreach_set("co", (base + offsets[f]).astype(np.float32).ravel())
            for g, v in ((f - 1, 0.0), (f, 1.0), (f + 1, 0.0)):
                kb.value = v
                kb.keyframe_insert("value", frame=g)
        scene.frame_set(keep)
        self.report({"INFO"}, f"baked {len(frames)} frames to shape keys")
        return {"FINISHED"}


class OBJECT_OT_meshslide_refresh(bpy.types.Operator):
    """Rebuild the deformation space (after painting the weights or editing the rest mesh)"""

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
