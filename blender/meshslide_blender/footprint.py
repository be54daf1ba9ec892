"""The brush's footprint on the surface, drawn in the viewport during a stroke.

The footprint is where the region's sphere ``|x - P0| = r`` cuts the mesh: on every
edge whose ends lie on either side of it, the crossing point, joined face by face into
line segments that lie on the faces (:func:`contour`, numpy on the flat arrays).  It
is drawn by a ``gpu`` draw handler of the 3D view (:class:`Footprint`), registered
when a stroke starts and removed when it ends; :func:`remove_all` removes any left
(the add-on's ``unregister``).
"""

import numpy as np

# Draw state: every footprint whose handler is registered, to remove on unregister.
_live = set()

COLOR = (1.0, 0.55, 0.1, 0.9)
HANDLE_COLOR = (1.0, 1.0, 1.0, 1.0)


def contour(P, N, face_vertices, next_corner, center, radius, lift=0.0):
    """Where the sphere of ``radius`` round ``center`` cuts the mesh, as segments on its faces.

    Parameters
    ----------
    P, N : (V, 3) float64
        Positions and unit vertex normals.
    face_vertices, next_corner : (C,) int64
        The mesh's corners in face order and each corner's next corner in its face
        (meshslide's topology arrays): corner ``c`` is the edge from
        ``face_vertices[c]`` to ``face_vertices[next_corner[c]]``.
    center : (3,) float64
    radius : float
    lift : float
        Each point is moved this far along the interpolated normal, so that the lines
        are not hidden in the surface they lie on.

    Returns
    -------
    (S, 2, 3) float64
        Segment end points.  A face the sphere cuts twice gives one segment, four times
        (a saddle) two, joined in corner order.
    """
    P = np.asarray(P, dtype=np.float64)
    inside = np.linalg.norm(P - np.asarray(center, dtype=np.float64), axis=1) < radius
    a = np.asarray(face_vertices)
    b = a[np.asarray(next_corner)]
    cut = np.flatnonzero(inside[a] != inside[b])    # sorted: grouped by face, in corner order
    if cut.size == 0:
        return np.zeros((0, 2, 3))
    va, vb = a[cut], b[cut]
    fa = np.linalg.norm(P[va] - center, axis=1) - radius
    fb = np.linalg.norm(P[vb] - center, axis=1) - radius
    t = (fa / (fa - fb))[:, None]
    X = P[va] + t * (P[vb] - P[va])
    if lift:
        n = N[va] + t * (N[vb] - N[va])
        X += lift * n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    # A polygon's boundary crosses the sphere an even number of times: pair them in order.
    return X.reshape(-1, 2, 3)


def segments_of(mesh, positions, center, radius, matrix=None, lift_fraction=0.01):
    """:func:`contour` of a :class:`meshslide.Mesh` at ``positions``, in world space when
    ``matrix`` (a 4 x 4 object-to-world matrix) is given."""
    t = mesh.topology
    m = mesh.with_positions(positions)
    S = contour(m.vertices, m.vertex_normals, t.face_vertices, t.next_corner, center, radius,
                lift=lift_fraction * radius)
    if matrix is not None:
        M = np.asarray(matrix, dtype=np.float64)
        S = S @ M[:3, :3].T + M[:3, 3]
    return S


class Footprint:
    """A draw handler of the 3D view that draws segments (the footprint) and a point (the handle)."""

    def __init__(self):
        self.segments = np.zeros((0, 2, 3), dtype=np.float32)
        self.handle = None
        self._handler = None
        self._batch = None

    @property
    def registered(self) -> bool:
        return self._handler is not None

    def set(self, segments, handle_point) -> None:
        self.segments = np.ascontiguousarray(segments, dtype=np.float32).reshape(-1, 2, 3)
        self.handle = None if handle_point is None else tuple(float(x) for x in handle_point)
        self._batch = None                               # rebuilt at the next draw

    def add(self) -> None:
        import bpy
        if self._handler is None:
            self._handler = bpy.types.SpaceView3D.draw_handler_add(self._draw, (), "WINDOW", "POST_VIEW")
            _live.add(self)
            _redraw()

    def remove(self) -> None:
        import bpy
        if self._handler is not None:
            bpy.types.SpaceView3D.draw_handler_remove(self._handler, "WINDOW")
            self._handler = None
            _live.discard(self)
            _redraw()

    def _draw(self):
        import gpu
        from gpu_extras.batch import batch_for_shader
        if self.segments.size == 0 and self.handle is None:
            return
        shader = gpu.shader.from_builtin("POLYLINE_UNIFORM_COLOR")
        if self._batch is None:
            self._batch = batch_for_shader(shader, "LINES", {"pos": self.segments.reshape(-1, 3)})
        gpu.state.blend_set("ALPHA")
        gpu.state.depth_test_set("LESS_EQUAL")
        region = gpu.state.viewport_get()
        shader.uniform_float("viewportSize", (region[2], region[3]))
        shader.uniform_float("lineWidth", 2.0)
        shader.uniform_float("color", COLOR)
        self._batch.draw(shader)
        if self.handle is not None:
            point = gpu.shader.from_builtin("POINT_UNIFORM_COLOR")
            gpu.state.point_size_set(8.0)
            point.uniform_float("color", HANDLE_COLOR)
            batch_for_shader(point, "POINTS", {"pos": [self.handle]}).draw(point)
        gpu.state.depth_test_set("NONE")
        gpu.state.blend_set("NONE")


def _redraw():
    import bpy
    wm = getattr(bpy.context, "window_manager", None)
    for window in (wm.windows if wm is not None else ()):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def remove_all() -> None:
    for f in list(_live):
        f.remove()
