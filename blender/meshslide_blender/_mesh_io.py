"""Blender mesh data <-> numpy <-> meshslide, with foreach_get / foreach_set only.

Nothing here loops over vertices in Python, except :func:`group_weights` (Blender has
no bulk accessor for vertex-group weights); its result is cached by the callers.
"""

import numpy as np

import meshslide as ms


def positions32(me) -> np.ndarray:
    """(V, 3) float32 vertex positions of a Blender mesh (object space), as Blender stores them."""
    co = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def positions(me) -> np.ndarray:
    """(V, 3) float64 vertex positions of a Blender mesh (object space)."""
    return positions32(me).astype(np.float64)


def set_positions(me, P) -> None:
    me.vertices.foreach_set("co", np.ascontiguousarray(P, dtype=np.float32).ravel())
    me.update()


def polygons(me):
    """Blender's polygons as CSR: (loop_total per polygon, loop vertex_index in order)."""
    totals = np.empty(len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("loop_total", totals)
    starts = np.empty(len(me.polygons), dtype=np.int32)
    me.polygons.foreach_get("loop_start", starts)
    loops = np.empty(len(me.loops), dtype=np.int32)
    me.loops.foreach_get("vertex_index", loops)
    # Polygons normally store their loops in order; gather them if not.
    expected = np.zeros_like(starts)
    np.cumsum(totals[:-1], out=expected[1:])
    order = None
    if not np.array_equal(starts, expected):
        order = np.concatenate([np.arange(s, s + t) for s, t in zip(starts, totals)]) if len(starts) else loops
        loops = loops[order]
    return totals, loops, order


def to_meshslide(me, P=None):
    """A :class:`meshslide.Mesh` of a Blender mesh, and the loop order it uses (None: Blender's)."""
    totals, loops, order = polygons(me)
    return ms.Mesh.from_arrays(positions(me) if P is None else P, totals, loops), order


def get_uv(me, order=None):
    """(L, 2) float64 per-loop UVs of the active UV map (in meshslide's corner order), or None."""
    layer = me.uv_layers.active
    if layer is None:
        return None
    uv = np.empty(len(me.loops) * 2, dtype=np.float32)
    layer.uv.foreach_get("vector", uv) if hasattr(layer, "uv") else layer.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2).astype(np.float64)
    return uv if order is None else uv[order]


def set_uv(me, uv, order=None) -> None:
    layer = me.uv_layers.active
    if layer is None or uv is None:
        return
    if order is not None:
        full = np.empty_like(uv)
        full[order] = uv
        uv = full
    flat = np.ascontiguousarray(uv, dtype=np.float32).ravel()
    layer.uv.foreach_set("vector", flat) if hasattr(layer, "uv") else layer.data.foreach_set("uv", flat)


def group_weights(obj, name) -> np.ndarray:
    """(V,) weights of the vertex group ``name`` (0 where a vertex is not in it)."""
    vg = obj.vertex_groups.get(name)
    if vg is None:
        raise ms.MeshslideError(f"object {obj.name!r} has no vertex group {name!r}")
    gi = vg.index
    me = obj.data
    w = np.zeros(len(me.vertices))
    # Blender has no bulk accessor for group weights: one pass, cached by the caller.
    for v in me.vertices:
        for g in v.groups:
            if g.group == gi:
                w[v.index] = g.weight
                break
    return w
