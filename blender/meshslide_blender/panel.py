"""The UI: the Slide tool in the Edit-Mode Vertex menu, and the sidebar's panel."""

import bpy

from . import warmup
from .operators import MESH_OT_meshslide_slide


class VIEW3D_PT_meshslide(bpy.types.Panel):
    bl_label = "meshslide"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "meshslide"

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and context.active_object.type == "MESH"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        if not warmup.ready():
            job = warmup.job()
            row = layout.row()
            row.alert = job.error is not None
            row.label(text=warmup.status(), icon="ERROR" if job.error is not None else "TIME")
            if not warmup.done():
                _redraw_while_compiling(context)
        if obj.mode == "EDIT":
            col = layout.column(align=True)
            col.label(text="Slide (active vertex = handle)")
            col.operator(MESH_OT_meshslide_slide.bl_idname, text="Slide", icon="MOD_SHRINKWRAP").mode = "SLIDE"
            row = col.row(align=True)
            row.operator(MESH_OT_meshslide_slide.bl_idname, text="Gather").mode = "GATHER"
            row.operator(MESH_OT_meshslide_slide.bl_idname, text="Spread").mode = "SPREAD"
            return
        s = obj.meshslide_deformer
        box = layout.box()
        box.prop(s, "enabled", text="Sliding Deformer")
        col = box.column()
        col.active = s.enabled
        col.prop(s, "mode")
        col.prop(s, "handle")
        col.prop_search(s, "vertex_group", obj, "vertex_groups")
        sub = col.column()
        sub.active = not s.vertex_group
        sub.prop(s, "radius")
        sub.prop(s, "falloff")
        col.prop(s, "start")
        col.prop(s, "end")
        box.prop(s, "cache_path")
        row = box.row(align=True)
        row.operator("object.meshslide_refresh", icon="FILE_REFRESH")
        row.operator("object.meshslide_bake", icon="MOD_MESHDEFORM")


def _redraw_while_compiling(context):
    """Redraw the 3D views every half second until the compile ends, so that its progress shows."""
    if not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=0.5)


def _tick():
    wm = bpy.context.window_manager
    for window in (wm.windows if wm is not None else ()):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
    return None if warmup.done() else 0.5


def menu_func(self, context):
    self.layout.operator(MESH_OT_meshslide_slide.bl_idname, text="Slide (meshslide)")


classes = (VIEW3D_PT_meshslide,)
