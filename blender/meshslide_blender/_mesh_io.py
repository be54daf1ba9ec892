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


def warm_up(step=None) -> None:
    """Compile (or load from numba's cache) every kernel a stroke and the deformer call,
    on a tiny grid; ``step(fraction, what)`` is told how far it has got."""
    step = step or (lambda fraction, what: None)
    n = 5
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    V = np.c_[i.ravel(), j.ravel(), 0.1 * np.sin(i.ravel() + j.ravel())].astype(np.float64)
    q = (i[:-1, :-1] * n + j[:-1, :-1]).ravel()
    mesh = ms.Mesh(V, np.c_[q, q + n, q + n + 1, q + 1])
    h = 12
    calls = [
        ("the mesh", lambda: (mesh.vertex_normals, mesh.face_normals)),
        ("the deformation space", lambda: ms.DeformationSpace(mesh, h, radius=1.5)),
        ("the slide", lambda: ms.DeformationSpace(mesh, h, radius=1.5).displace([0.2, 0.1, 0.0])),
        ("gather and spread", lambda: ms.DeformationSpace(mesh, h, radius=1.5).displace_radial(0.3)),
        ("strokes", lambda: _warm_strokes(mesh, h)),
        ("the deformer", lambda: _warm_deformer(mesh, h)),
    ]
    for k, (what, call) in enumerate(calls):
        step(k / len(calls), what)
        call()


def _warm_strokes(mesh, h):
    from . import operators
    strokes = ms.Strokes(mesh)
    space = ms.DeformationSpace(strokes.mesh, h, radius=1.5)
    for fold_free in (True, False):
        res = strokes.take_back(operators.displace(space, [0.3, 0.1, 0.0], fold_free))
        res.quality()
    strokes.commit(res)
    strokes.undo()


def _warm_deformer(mesh, h):
    from meshslide.deform.deformer import handle_bases, rest_slide
    space = ms.DeformationSpace.from_handles(mesh, [ms.Handle(h, 1.5, "cubic", None)])
    rest_slide(space, handle_bases(mesh, space.handles), mesh, [[0.2, 0.1, 0.0]])
