"""The UI: the Slide tool in the Edit-Mode Vertex menu, and the deformer's panel."""

import bpy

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
        col.prop(s, "handle")
        col.prop_search(s, "vertex_group", obj, "vertex_groups")
        sub = col.column()
        sub.active = not s.vertex_group
        sub.prop(s, "radius")
        sub.prop(s, "falloff")
        col.prop(s, "start")
        col.prop(s, "end")
        row = box.row(align=True)
        row.operator("object.meshslide_refresh", icon="FILE_REFRESH")
        row.operator("object.meshslide_bake", icon="SHAPEKEY_DATA")


def menu_func(self, context):
    self.layout.operator(MESH_OT_meshslide_slide.bl_idname, text="Slide (meshslide)")


classes = (VIEW3D_PT_meshslide,)
