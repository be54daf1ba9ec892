"""meshslide for Blender: the Sliding Deformation brush and deformer (D. Pinskiy, EG 2010).

A thin layer over the ``meshslide`` library, which must be installed into Blender's
Python (see README.md).  Registers:

* ``mesh.meshslide_slide`` — the modal Slide tool in Edit Mode (Vertex menu, and the
  sidebar's *meshslide* tab): slide, gather, spread; radius, falloff, carry UVs.
* the sliding deformer on every mesh object (``Object.meshslide_deformer``), evaluated
  on every frame change, and ``object.meshslide_bake`` (bake to shape keys).
"""

bl_info = {
    "name": "meshslide: Sliding Deformation",
    "author": "meshslide developers",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "View3D > Edit Mode > Vertex > Slide (meshslide); Sidebar > meshslide",
    "description": "Slide vertices over the surface without changing the shape",
    "category": "Mesh",
}

import threading

import bpy

try:
    import meshslide  # noqa: F401
except ImportError as e:                                # say what to do, not a traceback
    raise ImportError("the meshslide add-on needs the meshslide library in Blender's Python: "
                      "<blender>/python/bin/python -m pip install meshslide") from e

from . import _mesh_io, deformer, operators, panel

_classes = operators.classes + panel.classes


def warm_up(background: bool = True):
    """Compile numba's kernels once (or load them from its cache), off the UI thread."""
    if not background:
        _mesh_io.warm_up()
        return None
    t = threading.Thread(target=_mesh_io.warm_up, name="meshslide-warm-up", daemon=True)
    t.start()
    return t


def register():
    for c in _classes:
        bpy.utils.register_class(c)
    deformer.register()
    bpy.types.VIEW3D_MT_edit_mesh_vertices.append(panel.menu_func)
    warm_up(background=True)


def unregister():
    bpy.types.VIEW3D_MT_edit_mesh_vertices.remove(panel.menu_func)
    deformer.unregister()
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
