"""The brush's web page: a viser server, its GUI, and the callbacks that feed the worker.

Every callback here is ``async`` and does nothing but post to the
:class:`~meshslide.viewer.worker.Worker` (viser awaits async callbacks in order on its
event loop, so a drag's start, updates and end arrive in order); everything that
touches the mesh runs on the worker thread.

On the page:

* drag on the mesh: mouse-down picks the handle under the pointer (the ray from the
  camera through the point viser reports, cast on the server's own geometry) and
  builds the deformation space; the drag displaces by pointer-now minus
  pointer-at-mouse-down; mouse-up commits.  Drag on the background to orbit;
* click on the mesh: picks the handle and puts a gizmo there, whose tangent-plane
  arrows and plane handles drag the same way;
* brush size (the region radius): the slider, or the keys B and Shift+B; mode
  (slide, gather, spread); falloff; undo and redo (Ctrl+Z, Ctrl+Shift+Z); save.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .. import FALLOFFS
from ..errors import MeshslideError
from .pattern import face_classes
from .scene import Layout, MeshView
from .session import MODES, BrushSession, DragUpdate, mode_available
from .worker import Worker

__all__ = ["BrushApp"]

HANDLE_COLOUR = (226, 62, 44)
RING_COLOUR = (255, 170, 40)


def _tangent_frame(n: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose columns are a tangent basis and the normal ``n``."""
    n = n / (np.linalg.norm(n) or 1.0)
    ref = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a1 = ref - (ref @ n) * n
    a1 /= np.linalg.norm(a1)
    return np.stack([a1, np.cross(n, a1), n], axis=1)


def _wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    import viser.transforms as vtf

    return tuple(float(x) for x in vtf.SO3.from_matrix(R).wxyz)


class BrushApp:
    """The brush served on a local web page.

    Parameters
    ----------
    mesh : Mesh
    host : str
        Listen address; ``127.0.0.1`` (this machine only) unless told otherwise.
    port : int
        viser takes the next free port if this one is in use; see :attr:`port`.
    radius, falloff :
        The brush's first size and falloff (see :class:`BrushSession`).
    save_path : path, optional
        The save box's first value.
    smoothing, max_rate :
        The worker's easing between pointer events (see :class:`Worker`).
    verbose : bool
        Let viser print its banner.
    camera : ((3,), (3,)), optional
        The first view, as (position, look_at); default: the whole mesh from +z.
    """

    def __init__(self, mesh, *, host: str = "127.0.0.1", port: int = 8080, radius: float | None = None,
                 falloff: str = "cubic", save_path=None, smoothing: float = 0.03, max_rate: float = 60.0,
                 chunk_faces: int = 8192, verbose: bool = False, label: str = "meshslide brush", camera=None):
        import viser

        self.session = BrushSession(mesh, radius=radius, falloff=falloff)
        P = mesh.vertices
        lo, hi = (P.min(axis=0), P.max(axis=0)) if P.size else (np.zeros(3), np.ones(3))
        self.diagonal = float(np.linalg.norm(hi - lo)) or 1.0
        self.edge = float(mesh.mean_edge_length) or self.diagonal / 100
        self.selected: int | None = None
        #: The last drag frame sent to the page (a :class:`DragUpdate`).
        self.last_update: DragUpdate | None = None
        self.message = ""
        self._last_note = ("", 0.0)
        self._last_stats = 0.0
        self._stroke = (0, None)
        self._normals = np.array(mesh.vertex_normals)

        self.server = server = viser.ViserServer(host=host, port=port, label=label, verbose=verbose)
        try:
            self._build_scene(mesh, lo, hi, chunk_faces, camera)
            self._build_gui(save_path)
        except BaseException:
            server.stop()
            raise
        self.worker = Worker(self.session, on_frame=self._on_frame, on_error=self._on_error,
                             smoothing=smoothing, max_rate=max_rate).start()

    # ------------------------------------------------------------------ set-up
    @property
    def host(self) -> str:
        return self.server.get_host()

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.host
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.port}"

    def _build_scene(self, mesh, lo, hi, chunk_faces, camera):
        scene = self.server.scene
        scene.set_up_direction("+y")
        centre = (lo + hi) / 2
        cam = self.server.initial_camera
        cam.look_at = tuple(centre)
        cam.position = tuple(centre + np.array([0.0, 0.0, 0.8 * self.diagonal]))
        cam.up = (0.0, 1.0, 0.0)
        if camera is not None:
            cam.position, cam.look_at = (tuple(float(x) for x in v) for v in camera)
        cam.near = self.diagonal / 500
        cam.far = self.diagonal * 50
        self.layout = Layout(mesh, face_classes(mesh), chunk_faces=chunk_faces)
        self.view = MeshView(scene, self.layout, mesh.vertices, self._normals, lift=0.04 * self.edge)
        for h in self.view.mesh_handles:
            h.on_drag("left")(self._on_mesh_drag)
        r = 0.45 * self.edge
        self.marker = scene.add_icosphere("/brush/handle", radius=r, color=HANDLE_COLOUR, visible=False,
                                          cast_shadow=False, receive_shadow=False)
        self.ring = scene.add_line_segments("/brush/ring", np.zeros((64, 2, 3), np.float32), RING_COLOUR,
                                            thickness=2.5, thickness_units="screen", visible=False)
        self.gizmo = scene.add_transform_controls("/brush/gizmo", scale=max(3 * self.edge, 0.08 * self.diagonal),
                                                  disable_rotations=True, active_axes=(True, True, False),
                                                  depth_test=False, visible=False)
        self.gizmo.on_update(self._on_gizmo)
        scene.on_click()(self._on_click)

    def _build_gui(self, save_path):
        gui = self.server.gui
        gui.configure_theme(control_width="medium")
        main = getattr(gui, "main_panel", None)  # viser >= 1.1: dock the panel beside the canvas, not over it
        if main is not None and hasattr(main, "dock_right"):
            main.dock_right()
        gui.add_markdown("**meshslide brush** — drag on the mesh to slide its vertices over the surface; "
                         "click to pick a handle and drag its arrows; drag the background to orbit.")
        r = self.session.radius
        hi = max(0.5 * self.diagonal, 2 * r)
        lo = float(f"{0.5 * self.edge:.2g}")
        step = float(f"{self.edge / 20:.1g}") or 1e-6
        self.radius_slider = gui.add_slider("Brush radius", min=lo, max=float(f"{hi:.3g}"), step=step,
                                            initial_value=float(np.clip(round(r / step) * step, lo, hi)),
                                            hint="the region radius in 3D (keys: B bigger, Shift+B smaller)")
        self.radius_slider.on_update(self._on_radius)
        self._mode_labels = {m if mode_available(m) else f"{m} (unavailable)": m for m in MODES}
        self.mode_dropdown = gui.add_dropdown("Mode", list(self._mode_labels), initial_value="slide",
                                              hint="slide along the drag; gather toward / spread from the handle")
        self.mode_dropdown.on_update(self._on_mode)
        self.falloff_dropdown = gui.add_dropdown("Falloff", sorted(FALLOFFS), initial_value=self.session.falloff)
        self.falloff_dropdown.on_update(self._on_falloff)
        self.wire_checkbox = gui.add_checkbox("Wireframe", initial_value=True,
                                              hint="the polygon edges, to see the vertices slide")
        self.wire_checkbox.on_update(self._on_wire)
        self.undo_button = gui.add_button("Undo", disabled=True, hint="Ctrl+Z")
        self.redo_button = gui.add_button("Redo", disabled=True, hint="Ctrl+Shift+Z")
        self.undo_button.on_click(self._on_undo)
        self.redo_button.on_click(self._on_redo)
        default = save_path or Path.cwd() / "slid.obj"
        self.save_text = gui.add_text("Save to", initial_value=str(default))
        self.save_button = gui.add_button("Save")
        self.save_button.on_click(self._on_save)
        self.stats_md = gui.add_markdown("No drag yet.")
        self.status_md = gui.add_markdown(" ")
        for label, key, mod, cb in (("Brush bigger", "B", None, self._on_bigger),
                                    ("Brush smaller", "B", "shift", self._on_smaller),
                                    ("Undo", "Z", "cmd/ctrl", self._on_undo),
                                    ("Redo", "Z", "cmd/ctrl+shift", self._on_redo)):
            gui.add_command(label, hotkey=key, modifier=mod).on_trigger(cb)

    def stop(self) -> None:
        """Stop the worker and the server."""
        self.worker.stop()
        self.server.stop()

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until every posted call has run."""
        return self.worker.wait_idle(timeout)

    # ------------------------------------------------------------------ page callbacks (event loop)
    async def _on_click(self, event) -> None:
        self.worker.submit(self._do_select, np.array(event.ray_origin), np.array(event.ray_direction))

    async def _on_mesh_drag(self, event) -> None:
        if event.phase == "start":
            point = np.array(event.start_position, dtype=np.float64)
            self._drag_from = point
            cam = getattr(event.client, "camera", None)
            origin = np.array(cam.position, dtype=np.float64) if cam is not None else None
            self.worker.submit(self._do_press, origin, point)
        elif event.phase == "update":
            self.worker.drag(np.array(event.end_position) - self._drag_from)
        else:
            self.worker.release(np.array(event.end_position) - self._drag_from)
            self.worker.submit(self._do_after_commit)

    async def _on_gizmo(self, event) -> None:
        pos = np.array(event.target.position, dtype=np.float64)
        if event.phase == "start":
            self._gizmo_from = pos
            self.worker.submit(self._do_press_selected)
        elif event.phase == "update":
            self.worker.drag(pos - self._gizmo_from)
        else:
            self.worker.release(pos - self._gizmo_from)
            self.worker.submit(self._do_after_commit)

    async def _on_radius(self, event) -> None:
        self.worker.submit(self._do_radius, float(self.radius_slider.value))

    async def _on_bigger(self, event) -> None:
        self.radius_slider.value = min(self.radius_slider.max, self.session.radius * 1.25)

    async def _on_smaller(self, event) -> None:
        self.radius_slider.value = max(self.radius_slider.min, self.session.radius / 1.25)

    async def _on_mode(self, event) -> None:
        label = self.mode_dropdown.value
        mode = self._mode_labels.get(label, label)
        if not mode_available(mode):
            self._on_error(f"mode {mode!r} is unavailable: this meshslide has no DeformationSpace.displace_radial")
            self.mode_dropdown.value = next(k for k, v in self._mode_labels.items() if v == self.session.mode)
            return
        self.worker.submit(lambda s: s.set_mode(mode))

    async def _on_falloff(self, event) -> None:
        f = self.falloff_dropdown.value
        self.worker.submit(lambda s: s.set_falloff(f))

    async def _on_wire(self, event) -> None:
        self.view.show_wireframe(self.wire_checkbox.value)

    async def _on_undo(self, event) -> None:
        self.worker.submit(self._do_history, "undo")

    async def _on_redo(self, event) -> None:
        self.worker.submit(self._do_history, "redo")

    async def _on_save(self, event) -> None:
        self.worker.submit(self._do_save, self.save_text.value)

    # ------------------------------------------------------------------ jobs (worker thread)
    def _show_brush(self, s: BrushSession, vertex: int | None) -> None:
        if vertex is None:
            for h in (self.marker, self.ring, self.gizmo):
                h.visible = False
            return
        p = s.positions[vertex]
        R = _tangent_frame(s.mesh.vertex_normals[vertex])
        t = np.linspace(0.0, 2 * np.pi, self.ring.points.shape[0] + 1)
        circle = p + s.radius * (np.cos(t)[:, None] * R[:, 0] + np.sin(t)[:, None] * R[:, 1])
        with self.server.atomic():
            self.marker.position = tuple(p)
            self.ring.points = np.stack([circle[:-1], circle[1:]], axis=1).astype(np.float32)
            self.gizmo.position = tuple(p)
            self.gizmo.wxyz = _wxyz(R)
            self.marker.visible = self.ring.visible = self.gizmo.visible = True

    def _do_select(self, s: BrushSession, origin, direction):
        pick = s.cast(origin, direction)
        if pick is not None:
            self.selected = pick.vertex
            self._show_brush(s, pick.vertex)
        return pick

    def _begin(self, s: BrushSession) -> None:
        self.selected = s.pick.vertex
        self._normals[s.space.active] = s.mesh.vertex_normals[s.space.active]
        self.view.focus(s.space.active)
        self._stroke = (self.worker.stats.frames, None)
        self._show_brush(s, self.selected)
        self._set_status(f"handle {self.selected}: {s.space.n_active:,} active vertices; "
                         f"deformation space built in {1e3 * s.space_seconds:.0f} ms")

    def _do_press(self, s: BrushSession, origin, point):
        direction = None if origin is None else point - origin
        pick = s.press(origin, direction, near=point) if origin is not None else None
        if pick is None:
            pick = s.nearest(point)
            if pick is None:
                return None
            s.press_vertex(pick.vertex, pick)
        self._begin(s)
        return pick

    def _do_press_selected(self, s: BrushSession):
        if self.selected is None:
            return None
        s.press_vertex(self.selected)
        self._begin(s)
        return self.selected

    def _do_after_commit(self, s: BrushSession) -> None:
        s.cancel()
        self._show_brush(s, self.selected)
        self._sync_history()

    def _do_radius(self, s: BrushSession, r: float) -> None:
        s.set_radius(r)
        if self.selected is not None and not s.pressed:
            self._show_brush(s, self.selected)

    def _do_history(self, s: BrushSession, which: str) -> bool:
        before = s.mesh.vertices
        done = s.undo() if which == "undo" else s.redo()
        if done:
            after = s.mesh.vertices
            changed = np.flatnonzero(np.any(before != after, axis=1))
            self._normals[changed] = s.mesh.vertex_normals[changed]
            self.view.focus(changed)
            with self.server.atomic():
                self.view.show(after, self._normals)
            self._show_brush(s, self.selected)
            self._set_status(f"{which}: {changed.size:,} vertices restored")
        else:
            self._set_status(f"nothing to {which}")
        self._sync_history()
        return done

    def _do_save(self, s: BrushSession, path: str) -> Path:
        if not str(path).strip():
            raise MeshslideError("give a file name to save to (.obj .ply .off .usd .usda .usdc)")
        p = s.save(path)
        self._set_status(f"saved {s.mesh.n_vertices:,} vertices to {p}")
        return p

    def _sync_history(self) -> None:
        self.undo_button.disabled = not self.session.can_undo
        self.redo_button.disabled = not self.session.can_redo

    # ------------------------------------------------------------------ worker hooks
    def _on_frame(self, upd: DragUpdate) -> None:
        res = upd.result
        self.last_update = upd
        self._normals[res.active] = res.mesh.face_normals[res.face]  # the landing faces, on the original surface
        with self.server.atomic():
            self.view.show(upd.positions, self._normals)
            if self.selected is not None:
                self.marker.position = tuple(upd.positions[self.selected])
        now = time.perf_counter()
        st = self.worker.stats
        f0, t0 = self._stroke
        if t0 is None:
            self._stroke = (st.frames, now)
        if now - self._last_stats > 0.25 or t0 is None:
            self._last_stats = now
            eng, snd = st.mean_ms()
            n = st.frames - f0
            rate = f"{n / (now - t0):.3g}/s this stroke" if t0 is not None and now > t0 and n > 1 else "first frame"
            self.stats_md.content = (
                f"**Server per update:** {1e3 * upd.seconds:.1f} ms engine + {1e3 * st.send_seconds:.1f} ms send "
                f"(mean {eng:.1f} + {snd:.1f})  \n"
                f"**Updates sent:** {rate} · {res.active.size:,} active vertices · "
                f"{int(np.count_nonzero(res.status))} stopped at a boundary")

    def _set_status(self, text: str) -> None:
        self.message = text
        self.status_md.content = text

    def _on_error(self, msg: str) -> None:
        self._set_status(f"**Error:** {msg}")
        now = time.perf_counter()
        if msg != self._last_note[0] or now - self._last_note[1] > 2.0:
            self._last_note = (msg, now)
            for client in self.server.get_clients().values():
                client.add_notification("meshslide", msg, color="red", auto_close_seconds=6.0)
