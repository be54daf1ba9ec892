"""meshslide for Blender: the Sliding Deformation brush and deformer (D. Pinskiy, EG 2010).

A thin layer over the ``meshslide`` library, which the extension carries as wheels
(``blender/build.py``).  Registers:

* ``mesh.meshslide_slide`` — the modal Slide tool in Edit Mode (the toolbar, the Vertex
  menu and the sidebar's *meshslide* tab): slide, gather, spread; fold-free or the paper's slide;
  its footprint drawn on the surface; wheel and F resize it.
* the sliding deformer on every mesh object (``Object.meshslide_deformer``), evaluated
  on every frame change, and ``object.meshslide_bake`` (bake to a ``.pc2`` point cache
  read by a Mesh Cache modifier).

Enabling starts compiling meshslide's kernels in a background thread (:mod:`.warmup`).
"""

try:
    import numpy  # noqa: F401  (Blender's own)
    import meshslide  # noqa: F401  (from the extension's wheels: numba, llvmlite, meshslide)
except ImportError as exc:
    # Enabling then fails with this one line in Blender's report and registers nothing.
    # ``name`` is this module's: Blender's add-on loader words the message by it
    # ("Add-on not loaded: ..., cause: ...") and prints no traceback for it.
    raise ImportError(
        f"meshslide cannot start: its Python libraries are missing ({exc}). This zip was built without "
        "them: install the extension zip built for your platform (meshslide-<version>-<platform>.zip, "
        "made by `python blender/build.py`) with Install from Disk",
        name=__name__,
    ) from None

import bpy

from . import deformer, footprint, operators, panel, warmup

_classes = operators.classes + panel.classes


def register():
    undo = []                                          # what to take back if a step fails
    try:
        for c in _classes:
            bpy.utils.register_class(c)
            undo.append(lambda c=c: bpy.utils.unregister_class(c))
        deformer.register()
        undo.append(deformer.unregister)
        bpy.types.VIEW3D_MT_edit_mesh_vertices.append(panel.menu_func)
        undo.append(lambda: bpy.types.VIEW3D_MT_edit_mesh_vertices.remove(panel.menu_func))
        for t in operators.tools:
            bpy.utils.register_tool(t, after={"builtin.vertex_slide"})
            undo.append(lambda t=t: bpy.utils.unregister_tool(t))
    except BaseException:
        for step in reversed(undo):                    # nothing left half-registered
            step()
        raise
    warmup.start()


def unregister():
    footprint.remove_all()
    for t in operators.tools:
        bpy.utils.unregister_tool(t)
    bpy.types.VIEW3D_MT_edit_mesh_vertices.remove(panel.menu_func)
    deformer.unregister()
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
