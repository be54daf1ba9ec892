"""The Slide tool: a modal operator in Edit Mode over :class:`meshslide.DeformationSpace`.

Mouse-down (invoke) builds the deformation space once; every mouse move calls
``space.displace`` (or ``displace_radial`` for gather / spread) and writes the
positions back with ``foreach_set``; Esc or right-click restores the exact input
coordinates; release (or Enter) confirms as one undo step.  ``execute`` runs the same
slide with the ``displacement`` / ``amount`` properties, for scripts and tests.
"""

import bpy
import bmesh
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty

import meshslide as ms

from . import _mesh_io as io

FALLOFF_ITEMS = [(name, name.capitalize(), f"The {name} falloff") for name in ms.FALLOFFS]
MODE_ITEMS = [
    ("SLIDE", "Slide", "Slide the region along the drag"),
    ("GATHER", "Gather", "Pull the vertices toward the handle (more resolution there)"),
    ("SPREAD", "Spread", "Push the vertices away from the handle (less resolution there)"),
]


class SlideSession:
    """One stroke on an Edit-Mode mesh: begin (mouse-down), update (drag), cancel or finish."""

    def __init__(self, obj, handle, radius, falloff="cubic", carry_uv=False, weights=None):
        self.obj, self.me = obj, obj.data
        obj.update_from_editmode()                      # the edit-mesh into obj.data
        # UVs are out of reach of foreach_get in Edit Mode: a UV stroke runs on the
        # object-mode data and goes back to Edit Mode when it ends.
        self._back_to_edit = bool(carry_uv and obj.mode == "EDIT" and obj.data.uv_layers.active is not None)
        if self._back_to_edit:
            bpy.ops.object.mode_set(mode="OBJECT")
        self.handle = int(handle)
        self.result = None
        try:
            self.rest = io.positions(self.me)
            self.mesh, self.order = io.to_meshslide(self.me, self.rest)
            self.uv = io.get_uv(self.me, self.order) if carry_uv else None
            self.space = ms.DeformationSpace(self.mesh, self.handle, radius=radius, falloff=falloff, weights=weights)
        except BaseException:
            self.finish()
            raise

    def slide(self, mode, displacement=(0.0, 0.0, 0.0), amount=0.0):
        if mode == "SLIDE":
            res = self.space.displace(np.asarray(displacement, dtype=np.float64))
        else:
            a = abs(float(amount))
            res = self.space.displace_radial(a if mode == "GATHER" else -a)
        self.result = res
        uv = res.carry(self.uv)[0] if self.uv is not None else None
        self._write(res.positions, uv)
        return res

    def cancel(self):
        """Restore the exact coordinates (and UVs) the stroke started from."""
        self.result = None
        self._write(self.rest, self.uv)
        self.finish()

    def finish(self):
        """End the stroke (back to Edit Mode if the stroke left it)."""
        if self._back_to_edit:
            self._back_to_edit = False
            bpy.ops.object.mode_set(mode="EDIT")
            bm = bmesh.from_edit_mesh(self.me)
            bm.verts.ensure_lookup_table()
            if 0 <= self.handle < len(bm.verts):
                bm.select_history.add(bm.verts[self.handle])

    def _write(self, P, uv):
        me = self.me
        io.set_positions(me, P)
        if uv is not None:
            io.set_uv(me, uv, self.order)
        if self.obj.mode == "EDIT":
            bm = bmesh.from_edit_mesh(me)
            bm.clear()
            bm.from_mesh(me)                           # C speed; keeps the selection flags
            bm.verts.ensure_lookup_table()
            bm.select_history.add(bm.verts[self.handle])
            bmesh.update_edit_mesh(me, loop_triangles=True, destructive=False)


def active_vertex(obj):
    """The handle: the active vertex of the Edit-Mode select history (or None)."""
    if obj.mode != "EDIT":
        return None
    bm = bmesh.from_edit_mesh(obj.data)
    elem = bm.select_history.active
    return elem.index if isinstance(elem, bmesh.types.BMVert) else None


class MESH_OT_meshslide_slide(bpy.types.Operator):
    """Slide the region round the active vertex over the surface, keeping the shape"""

    bl_idname = "mesh.meshslide_slide"
    bl_label = "Slide (meshslide)"
    bl_options = {"REGISTER", "UNDO", "BLOCKING", "GRAB_CURSOR"}

    radius: FloatProperty(name="Radius", description="Region radius in object space", default=0.5,
                          min=1e-6, soft_max=10.0, subtype="DISTANCE")
    falloff: EnumProperty(name="Falloff", items=FALLOFF_ITEMS, default="cubic")
    mode: EnumProperty(name="Mode", items=MODE_ITEMS, default="SLIDE")
    carry_uv: BoolProperty(name="Carry UVs", description="Re-sample the active UV map at the landing points",
                           default=False)
    displacement: FloatVectorProperty(name="Displacement", description="Handle displacement (object space)",
                                      size=3, default=(0.0, 0.0, 0.0), subtype="TRANSLATION",
                                      options={"SKIP_SAVE"})
    amount: FloatProperty(name="Amount", description="Gather / spread fraction", default=0.0,
                          min=0.0, max=0.95, options={"SKIP_SAVE"})
    handle: bpy.props.IntProperty(name="Handle", description="Handle vertex (-1: the active vertex)",
                                  default=-1, min=-1, options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and obj.mode == "EDIT"

    def _begin(self, context):
        obj = context.active_object
        h = self.handle if self.handle >= 0 else active_vertex(obj)
        if h is None:
            self.report({"ERROR"}, "Select a vertex: the active vertex is the handle")
            return None
        try:
            return SlideSession(obj, h, self.radius, self.falloff, self.carry_uv)
        except ValueError as e:                        # meshslide errors derive from ValueError
            self.report({"ERROR"}, str(e))
            return None

    # ------------------------------------------------------------------ scripts, redo panel
    def execute(self, context):
        session = self._begin(context)
        if session is None:
            return {"CANCELLED"}
        try:
            session.slide(self.mode, self.displacement, self.amount)
        except ValueError as e:
            session.cancel()
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        session.finish()
        return {"FINISHED"}

    # ------------------------------------------------------------------ interactive
    def invoke(self, context, event):
        if context.area is None or context.area.type != "VIEW_3D":
            return self.execute(context)
        self._session = self._begin(context)           # mouse-down: the deformation space
        if self._session is None:
            return {"CANCELLED"}
        self._start = (event.mouse_region_x, event.mouse_region_y)
        obj = context.active_object
        self._anchor = obj.matrix_world @ obj.data.vertices[self._session.handle].co
        context.window_manager.modal_handler_add(self)
        context.workspace.status_text_set("meshslide: drag to slide, LMB/Enter confirm, RMB/Esc cancel")
        return {"RUNNING_MODAL"}

    def _drag(self, context, event):
        from bpy_extras import view3d_utils
        region, rv3d = context.region, context.region_data
        now = (event.mouse_region_x, event.mouse_region_y)
        if self.mode == "SLIDE":
            a = view3d_utils.region_2d_to_location_3d(region, rv3d, self._start, self._anchor)
            b = view3d_utils.region_2d_to_location_3d(region, rv3d, now, self._anchor)
            d_world = np.array(b - a)                  # in the view plane through the handle
            M = np.array(context.active_object.matrix_world.to_3x3())
            self.displacement = np.linalg.solve(M, d_world)
        else:
            px = float(np.hypot(now[0] - self._start[0], now[1] - self._start[1]))
            self.amount = min(px / 300.0, 0.95)
        self._session.slide(self.mode, self.displacement, self.amount)

    def modal(self, context, event):
        if event.type == "MOUSEMOVE":
            try:
                self._drag(context, event)
            except ValueError as e:
                self.report({"WARNING"}, str(e))
            return {"RUNNING_MODAL"}
        if event.type in {"LEFTMOUSE", "RET", "NUMPAD_ENTER"} and event.value == "RELEASE":
            context.workspace.status_text_set(None)
            self._session.finish()
            self.handle = self._session.handle         # redo from the panel re-slides the same handle
            return {"FINISHED"}
        if event.type in {"RIGHTMOUSE", "ESC"}:
            self._session.cancel()
            context.workspace.status_text_set(None)
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}


classes = (MESH_OT_meshslide_slide,)
