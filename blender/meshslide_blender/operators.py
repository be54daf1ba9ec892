"""The Slide tool: a modal operator in Edit Mode over :class:`meshslide.Strokes`.

Every mesh keeps a stroke history (:class:`meshslide.Strokes`) whose reference is the
surface as it was before its first stroke: each stroke is computed on the current
positions and its landing points are taken back onto the reference, so stroke after
stroke the vertices stay on the original surface.  Blender's own undo restores the
mesh; the history follows it (:func:`history_for` finds the state Blender's mesh is in).

Mouse-down (invoke) builds the deformation space once; every mouse move displaces it
(fold-free by default, the paper's slide when *Fold-free* is off) and writes the
positions back with ``foreach_set``; the wheel and F resize the brush, whose footprint
is drawn on the surface; the number of folded faces is in the status bar; Esc or
right-click restores the exact input coordinates; release (or Enter) confirms as one
undo step.  ``execute`` runs the same stroke with the ``displacement`` / ``amount``
properties, for scripts and the redo panel.
"""

import bpy
import bmesh
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty

import meshslide as ms

from . import _mesh_io as io
from . import footprint, warmup

FALLOFF_ITEMS = [(name, name.capitalize(), f"The {name} falloff") for name in ms.FALLOFFS]
MODE_ITEMS = [
    ("SLIDE", "Slide", "Slide the region along the drag"),
    ("GATHER", "Gather", "Pull the vertices toward the handle (more resolution there)"),
    ("SPREAD", "Spread", "Push the vertices away from the handle (less resolution there)"),
]
RESIZE_STEP = 1.1                                      # one wheel notch
HISTORY_STROKES = 32                                   # strokes kept for undo: Blender's default undo steps

_histories = {}                                        # mesh name -> Strokes


def displace(space, d, fold_free):
    """``space.displace(d)``: the fold-free flow, or the paper's slide."""
    return space.displace(np.asarray(d, dtype=np.float64), fold_free=bool(fold_free))


def _same_topology(strokes, mesh) -> bool:
    a, b = strokes.reference.topology, mesh.topology
    return (a.face_offsets.shape == b.face_offsets.shape and a.face_vertices.shape == b.face_vertices.shape
            and np.array_equal(a.face_offsets, b.face_offsets) and np.array_equal(a.face_vertices, b.face_vertices))


def history_for(me, mesh, P32) -> ms.Strokes:
    """The stroke history of the Blender mesh ``me`` in the state its float32 positions
    ``P32`` are in: the current one, or one Blender's undo or redo went back to (the
    history steps there too); a new history on ``mesh`` when none matches (the mesh was
    edited in another way)."""
    h = _histories.get(me.name_full)
    if h is not None and _same_topology(h, mesh):
        def here():
            return np.array_equal(h.positions.astype(np.float32), P32)
        if here():
            return h
        for move, back in ((h.undo, h.redo), (h.redo, h.undo)):
            steps = 0
            while move():
                steps += 1
                if here():
                    return h
            for _ in range(steps):
                back()
    h = ms.Strokes(mesh, history=HISTORY_STROKES)
    _histories[me.name_full] = h
    return h


class StrokeSession:
    """One stroke on an Edit-Mode mesh: begin (mouse-down), update (drag), cancel or confirm."""

    def __init__(self, obj, handle, radius, falloff="cubic", fold_free=True, carry_uv=False):
        self.obj, self.me = obj, obj.data
        obj.update_from_editmode()                      # the edit-mesh into obj.data
        # UVs are out of reach of foreach_get in Edit Mode: a UV stroke runs on the
        # object-mode data and goes back to Edit Mode when it ends.
        self._back_to_edit = bool(carry_uv and obj.mode == "EDIT" and obj.data.uv_layers.active is not None)
        if self._back_to_edit:
            bpy.ops.object.mode_set(mode="OBJECT")
        self.handle = int(handle)
        self.falloff, self.fold_free = falloff, bool(fold_free)
        self.result = None                              # the drag's slide, taken back onto the reference
        self.folds = 0
        try:
            self.rest32 = io.positions32(self.me)
            mesh, self.order = io.to_meshslide(self.me, self.rest32.astype(np.float64))
            if not 0 <= self.handle < mesh.n_vertices:
                raise ms.SlideError(f"handle {self.handle} is out of range: the mesh has {mesh.n_vertices} vertices")
            self.strokes = history_for(self.me, mesh, self.rest32)
            self.current = self.strokes.mesh            # where the stroke starts (on the reference)
            self.uv = io.get_uv(self.me, self.order) if carry_uv else None
            self.set_radius(radius)
        except BaseException:
            self.finish()
            raise

    def set_radius(self, radius):
        """(Re)build the deformation space with this region radius (mouse-down, wheel, F)."""
        self.radius = float(radius)
        self.space = ms.DeformationSpace(self.current, self.handle, radius=self.radius, falloff=self.falloff)

    def slide(self, mode, displacement=(0.0, 0.0, 0.0), amount=0.0):
        if mode == "SLIDE":
            raw = displace(self.space, displacement, self.fold_free)
        else:
            a = abs(float(amount))
            raw = self.space.displace_radial(a if mode == "GATHER" else -a)
        res = self.strokes.take_back(raw)               # onto the original surface
        self.result = res
        self.folds = int(res.quality()["flipped_faces"].size)
        uv = raw.carry(self.uv)[0] if self.uv is not None else None
        self._write(res.positions, uv)
        return res

    def footprint(self):
        """The footprint's segments and the handle, in world space."""
        M = np.array(self.obj.matrix_world)
        P = self.current.vertices
        S = footprint.segments_of(self.current, P, P[self.handle], self.radius, M)
        return S, M[:3, :3] @ P[self.handle] + M[:3, 3]

    def cancel(self):
        """Restore the exact coordinates (and UVs) the stroke started from."""
        self.result = None
        self._write(self.rest32, self.uv)
        self.finish()

    def confirm(self):
        """Make the stroke part of the mesh's history (Blender's undo step is the operator's)."""
        if self.result is not None:
            self.strokes.commit(self.result)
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


def vertex_under_mouse(context, obj, xy):
    """The vertex nearest to where the ray under the region pixel ``xy`` first meets the
    Edit-Mode mesh ``obj`` (made the active vertex), or None where it meets nothing."""
    from bpy_extras import view3d_utils
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree
    region, rv3d = context.region, context.region_data
    origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, xy)
    direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, xy)
    inv = obj.matrix_world.inverted()
    o = inv @ origin
    d = (inv.to_3x3() @ direction).normalized()
    bm = bmesh.from_edit_mesh(obj.data)
    bm.faces.ensure_lookup_table()
    hit, _, face, _ = BVHTree.FromBMesh(bm).ray_cast(o, d)
    if hit is None:
        return None
    v = min(bm.faces[face].verts, key=lambda v: (v.co - Vector(hit)).length)
    bm.select_history.clear()
    bm.select_history.add(v)
    v.select = True
    bmesh.update_edit_mesh(obj.data, loop_triangles=False, destructive=False)
    return v.index


class MESH_OT_meshslide_slide(bpy.types.Operator):
    """Slide the region round the active vertex over the surface, keeping the shape"""

    bl_idname = "mesh.meshslide_slide"
    bl_label = "Slide (meshslide)"
    bl_options = {"REGISTER", "UNDO", "BLOCKING", "GRAB_CURSOR"}

    radius: FloatProperty(name="Radius", description="Region radius in object space (wheel or F during the stroke)",
                          default=0.5, min=1e-6, soft_max=10.0, subtype="DISTANCE")
    falloff: EnumProperty(name="Falloff", items=FALLOFF_ITEMS, default="cubic")
    mode: EnumProperty(name="Mode", items=MODE_ITEMS, default="SLIDE")
    fold_free: BoolProperty(name="Fold-free", default=True,
                            description="Slide as a flow that never folds the mesh; off: the paper's slide, "
                                        "which can fold faces over on long drags")
    carry_uv: BoolProperty(name="Carry UVs", description="Re-sample the active UV map at the landing points",
                           default=False)
    displacement: FloatVectorProperty(name="Displacement", description="Handle displacement (object space)",
                                      size=3, default=(0.0, 0.0, 0.0), subtype="TRANSLATION",
                                      options={"SKIP_SAVE"})
    amount: FloatProperty(name="Amount", description="Gather / spread fraction", default=0.0,
                          min=0.0, max=0.95, options={"SKIP_SAVE"})
    handle: IntProperty(name="Handle", description="Handle vertex (-1: the active vertex)",
                        default=-1, min=-1, options={"SKIP_SAVE"})
    pick: BoolProperty(name="Pick Under Mouse", description="The handle is the vertex under the mouse at the press "
                       "(the toolbar's Slide tool); off: the active vertex", default=False, options={"SKIP_SAVE"})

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
            return StrokeSession(obj, h, self.radius, self.falloff, self.fold_free, self.carry_uv)
        except ValueError as e:                        # meshslide errors derive from ValueError
            self.report({"ERROR"}, str(e))
            return None

    # ------------------------------------------------------------------ scripts, redo panel
    def execute(self, context):
        warmup.job().wait()                            # a script waits for the compile
        session = self._begin(context)
        if session is None:
            return {"CANCELLED"}
        try:
            session.slide(self.mode, self.displacement, self.amount)
        except ValueError as e:
            session.cancel()
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        session.confirm()
        if session.folds:
            self.report({"WARNING"}, _folds_text(session.folds, self.fold_free))
        return {"FINISHED"}

    # ------------------------------------------------------------------ interactive
    def invoke(self, context, event):
        if context.area is None or context.area.type != "VIEW_3D":
            return self.execute(context)
        obj = context.active_object
        if self.pick and self.handle < 0:
            picked = vertex_under_mouse(context, obj, (event.mouse_region_x, event.mouse_region_y))
            if picked is None:
                return {"PASS_THROUGH"}                # nothing under the mouse: the click is not a stroke
            self.handle = picked
        if (self.handle if self.handle >= 0 else active_vertex(obj)) is None:
            self.report({"ERROR"}, "Select a vertex: the active vertex is the handle")
            return {"CANCELLED"}
        self._session = None
        self._timer = None
        self._resizing = self._released = False
        self._footprint = footprint.Footprint()
        self._mouse = (event.mouse_region_x, event.mouse_region_y)
        self._origin, self._d_base = self._mouse, np.zeros(3)
        context.window_manager.modal_handler_add(self)
        if not warmup.done():                          # the stroke waits for the compile
            self._timer = context.window_manager.event_timer_add(0.1, window=context.window)
            self._status(context)
            return {"RUNNING_MODAL"}
        return self._start(context)

    def _start(self, context):
        """Mouse-down proper: the deformation space, the footprint."""
        self._session = self._begin(context)
        if self._session is None:
            return self._end(context, {"CANCELLED"})
        self.handle = self._session.handle             # redo from the panel re-slides the same handle
        obj = context.active_object
        self._anchor = obj.matrix_world @ obj.data.vertices[self._session.handle].co
        self._update_footprint()
        self._footprint.add()
        if self._mouse != self._origin:
            self._drag(context)
        self._status(context)
        return {"RUNNING_MODAL"}

    def _update_footprint(self):
        self._footprint.set(*self._session.footprint())

    def _status(self, context):
        if self._session is None:
            text = f"meshslide: {warmup.status()}: the stroke starts when the kernels are ready  |  Esc cancel"
        else:
            how = "fold-free" if self.fold_free else "the paper's slide"
            text = (f"meshslide {self.mode.lower()} ({how}): radius {self._session.radius:.4g} (wheel, F)  |  "
                    f"LMB / Enter confirm, RMB / Esc cancel")
            if self._resizing:
                text = f"meshslide: radius {self._session.radius:.4g}: move to resize, F / LMB / Enter to go on sliding"
            elif self._session.folds:
                text += "  |  " + _folds_text(self._session.folds, self.fold_free)
        context.workspace.status_text_set(text)

    def _view_point(self, context, xy):
        """The point of the view plane through the handle under the region pixel ``xy`` (world)."""
        from bpy_extras import view3d_utils
        return np.array(view3d_utils.region_2d_to_location_3d(context.region, context.region_data, xy, self._anchor))

    def _drag(self, context):
        now = self._mouse
        if self.mode == "SLIDE":
            d_world = self._view_point(context, now) - self._view_point(context, self._origin)
            M = np.array(context.active_object.matrix_world.to_3x3())
            self.displacement = self._d_base + np.linalg.solve(M, d_world)
        else:
            px = float(np.hypot(now[0] - self._origin[0], now[1] - self._origin[1]))
            self.amount = min(px / 300.0, 0.95)
        self._session.slide(self.mode, self.displacement, self.amount)

    def _resize_to_mouse(self, context):
        """F: the radius is the distance from the handle to the mouse, in the view plane."""
        M = np.array(context.active_object.matrix_world)
        p = np.linalg.solve(M, np.r_[self._view_point(context, self._mouse), 1.0])[:3]
        r = float(np.linalg.norm(p - self._session.current.vertices[self._session.handle]))
        self._set_radius(max(r, 1e-6))

    def _set_radius(self, r):
        self.radius = r
        self._session.set_radius(r)
        self._update_footprint()
        self._session.slide(self.mode, self.displacement, self.amount)

    def _end(self, context, result):
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        self._footprint.remove()
        context.workspace.status_text_set(None)
        return result

    def modal(self, context, event):
        kind, value = event.type, event.value
        if kind in {"RIGHTMOUSE", "ESC"} and value == "PRESS":
            if self._session is not None:
                self._session.cancel()
            return self._end(context, {"CANCELLED"})
        if kind == "MOUSEMOVE":
            self._mouse = (event.mouse_region_x, event.mouse_region_y)
        if self._session is None:                      # waiting for the compile
            if kind == "TIMER":
                if warmup.done():
                    context.window_manager.event_timer_remove(self._timer)
                    self._timer = None
                    result = self._start(context)
                    if result == {"RUNNING_MODAL"} and self._released:
                        self._session.confirm()
                        return self._end(context, {"FINISHED"})
                    return result
                self._status(context)
            elif kind in {"LEFTMOUSE", "RET", "NUMPAD_ENTER"} and value == "RELEASE":
                self._released = True                  # the stroke is made, as dragged, once it starts
            return {"RUNNING_MODAL"}
        try:
            if kind == "MOUSEMOVE":
                if self._resizing:
                    self._resize_to_mouse(context)
                else:
                    self._drag(context)
            elif kind in {"WHEELUPMOUSE", "WHEELDOWNMOUSE"}:
                self._set_radius(self.radius * (RESIZE_STEP if kind == "WHEELUPMOUSE" else 1.0 / RESIZE_STEP))
            elif kind == "F" and value == "PRESS":
                self._resizing = not self._resizing
                self._go_on_from_here()
            elif kind in {"LEFTMOUSE", "RET", "NUMPAD_ENTER"} and value == "RELEASE":
                if self._resizing:
                    self._resizing = False
                    self._go_on_from_here()
                else:
                    self._session.confirm()
                    return self._end(context, {"FINISHED"})
            else:
                return {"RUNNING_MODAL"}
        except ValueError as e:
            self.report({"WARNING"}, str(e))
        self._status(context)
        return {"RUNNING_MODAL"}

    def _go_on_from_here(self):
        """After a resize the drag goes on from where the mouse is, with the slide it had."""
        self._origin, self._d_base = self._mouse, np.array(self.displacement, dtype=np.float64)


def _folds_text(n, fold_free):
    hint = "" if fold_free else ": switch Fold-free on"
    return f"{n} face{'s' if n != 1 else ''} folded over{hint}"


class MeshslideSlideTool(bpy.types.WorkSpaceTool):
    """The toolbar's Slide tool: press on the surface, drag, release."""

    bl_space_type = "VIEW_3D"
    bl_context_mode = "EDIT_MESH"
    bl_idname = "meshslide.slide_tool"
    bl_label = "Slide (meshslide)"
    bl_description = ("Slide the surface under the brush over itself, keeping the shape: press on the mesh, drag; "
                      "wheel or F resize, Esc cancels")
    bl_icon = "ops.transform.vert_slide"
    bl_keymap = ((MESH_OT_meshslide_slide.bl_idname, {"type": "LEFTMOUSE", "value": "PRESS"},
                  {"properties": [("pick", True)]}),)

    def draw_settings(context, layout, tool):
        props = tool.operator_properties(MESH_OT_meshslide_slide.bl_idname)
        for name in ("radius", "falloff", "mode", "fold_free", "carry_uv"):
            layout.prop(props, name)


classes = (MESH_OT_meshslide_slide,)
tools = (MeshslideSlideTool,)
