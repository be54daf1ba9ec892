"""The brush's web page: a viser server, its GUI, and the callbacks that feed the worker.

Every callback here is ``async`` and does nothing but post to the
:class:`~meshslide.viewer.worker.Worker` (viser awaits async callbacks in order on its
event loop, so a drag's start, updates and end arrive in order); everything that
touches the mesh runs on the worker thread.

On the page:

* drag on the mesh: mouse-down picks the handle under the pointer (the ray from the
  camera through the point viser reports, cast on the server's own geometry) and
  builds the deformation space; the drag displaces by pointer-now minus
  pointer-at-mouse-down; mouse-up commits; Esc during the drag cancels it and
  restores the positions exactly.  A drag that starts on the mesh always slides
  (nothing is left on the surface to catch it); drag the background to orbit;
* click on the mesh: picks the handle and draws the brush's footprint there, the
  rim of its region on the surface (:mod:`~meshslide.viewer.footprint`);
* brush size (the region radius): the slider, or the keys ``]`` / ``[`` (and B,
  Shift+B).  Not the wheel: viser's page sends the server clicks, drags, box
  selections and key presses but no wheel events (its pointer events are ``"click"``
  and ``"rect-select"``), and its camera takes the wheel to zoom; region (ball or over the surface); mode (slide, gather, spread);
  fold-free (on: the flow that turns no face over; off: the paper's map); falloff;
  undo and redo (Ctrl+Z, Ctrl+Shift+Z); save.  The stats line counts the folded
  faces of every update.

The page opens at once and compiles (or loads) the kernels in the background
(``meshslide.warm_up``), saying "compiling kernels..." until they are ready; a press
before then is refused with that message rather than freezing the page for minutes.

An error shows in the status line and as one notification, whose count goes up when
it repeats (a drag that fails fails on every frame); the next press clears them.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from .. import FALLOFFS
from ..errors import MeshslideError
from ..core.region import REGIONS
from .footprint import level_segments, region_distance
from .pattern import face_classes
from .scene import Layout, MeshView
from .session import MODES, BrushSession, DragUpdate, mode_available
from .worker import Worker

__all__ = ["BrushApp"]

HANDLE_COLOUR = (226, 62, 44)
RIM_COLOUR = (255, 170, 40)


class BrushApp:
    """The brush served on a local web page.

    Parameters
    ----------
    mesh : Mesh
    host : str
        Listen address; ``127.0.0.1`` (this machine only) unless told otherwise.
    port : int
        viser takes the next free port if this one is in use; see :attr:`port`.
    radius, falloff, region, fold_free :
        The brush's first size, falloff, region and slide (see :class:`BrushSession`).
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
                 falloff: str = "cubic", region: str = "ball", fold_free: bool = True, save_path=None,
                 smoothing: float = 0.03,
                 max_rate: float = 60.0, chunk_faces: int = 8192, verbose: bool = False,
                 label: str = "meshslide brush", camera=None):
        import viser

        from ..warmup import warm_up

        self.session = BrushSession(mesh, radius=radius, falloff=falloff, region=region, fold_free=fold_free)
        P = mesh.vertices
        lo, hi = (P.min(axis=0), P.max(axis=0)) if P.size else (np.zeros(3), np.ones(3))
        self.diagonal = float(np.linalg.norm(hi - lo)) or 1.0
        self.edge = float(mesh.mean_edge_length) or self.diagonal / 100
        self.selected: int | None = None
        #: The last drag frame sent to the page (a :class:`DragUpdate`).
        self.last_update: DragUpdate | None = None
        #: Bytes of vertex positions the last drag frame sent.
        self.last_bytes = 0
        #: This press's moves of the patch (the fold-free region travelling with the
        #: handle) and the bytes they sent: face lists and whole chunks, once a move.
        self.patch_moves = 0
        self.patch_move_bytes = 0
        self.message = ""
        #: The errors notified since the last press, and how often each came: {message: count}.
        self.errors: dict[str, int] = {}
        self._notes: dict[str, list] = {}  # each error's notifications (one a client) and when last updated
        self._notes_shown: dict[str, float] = {}
        self._last_stats = 0.0
        self._stroke = (0, None)
        self._drag: dict | None = None  # the drag in progress on the page: {"from": point, "cancelled": bool}
        self._normals = np.array(mesh.vertex_normals)
        self._shown = mesh.vertices  # the positions the page shows
        self._moved = np.zeros(mesh.n_vertices, bool)

        self.server = server = viser.ViserServer(host=host, port=port, label=label, verbose=verbose)
        try:
            self._build_scene(mesh, lo, hi, chunk_faces, camera)
            self._build_gui(save_path)
        except BaseException:
            server.stop()
            raise
        self.worker = Worker(self.session, on_frame=self._on_frame, on_error=self._on_error,
                             smoothing=smoothing, max_rate=max_rate).start()
        self._stopped = False
        #: The kernels' warm-up (``meshslide.warm_up`` in the background); presses wait for it.
        self.warm = warm_up(background=True)
        self._warm_thread = threading.Thread(target=self._watch_warm_up, name="meshslide-warm-up-status", daemon=True)
        self._warm_thread.start()

    def _watch_warm_up(self) -> None:
        """Say "compiling kernels..." on the page until the warm-up ends."""
        while True:
            warm = self.warm  # read once a pass: the app's warm-up may be replaced meanwhile
            if warm.wait(0.5):
                break
            if self._stopped:
                return
            self._set_status(f"{warm.message}... the brush takes strokes when they are ready")
        if self._stopped:
            return
        if warm.error is not None:
            self._set_status(f"the warm-up stopped ({warm.error}); the kernels compile on first use")
        else:
            self._set_status(f"kernels ready in {warm.seconds:.1f} s: drag on the mesh to slide")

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
        self.marker = scene.add_icosphere("/brush/handle", radius=0.45 * self.edge, color=HANDLE_COLOUR,
                                          visible=False, cast_shadow=False, receive_shadow=False)
        self.rim = scene.add_line_segments("/brush/rim", np.zeros((1, 2, 3), np.float32), RIM_COLOUR,
                                           thickness=3.0, thickness_units="screen", visible=False)
        scene.on_click()(self._on_click)

    def _build_gui(self, save_path):
        gui = self.server.gui
        gui.configure_theme(control_width="medium")
        main = getattr(gui, "main_panel", None)  # viser >= 1.1: dock the panel beside the canvas, not over it
        if main is not None and hasattr(main, "dock_right"):
            main.dock_right()
        gui.add_markdown("**meshslide brush** — drag on the mesh to slide its vertices over the surface "
                         "(Esc cancels the drag); drag the background to orbit; `[` `]` resize the brush.")
        r = self.session.radius
        hi = max(0.5 * self.diagonal, 2 * r)
        lo = float(f"{0.5 * self.edge:.2g}")
        step = float(f"{self.edge / 20:.1g}") or 1e-6
        self.radius_slider = gui.add_slider("Brush radius", min=lo, max=float(f"{hi:.3g}"), step=step,
                                            initial_value=float(np.clip(round(r / step) * step, lo, hi)),
                                            hint="the region radius (keys: ] or B bigger, [ or Shift+B smaller)")
        self.radius_slider.on_update(self._on_radius)
        self.region_dropdown = gui.add_dropdown("Region", list(REGIONS), initial_value=self.session.region,
                                                hint="ball: within the radius in 3D (one lip pulls the other); "
                                                     "surface: within the radius over the surface")
        self.region_dropdown.on_update(self._on_region)
        self._mode_labels = {m if mode_available(m) else f"{m} (unavailable)": m for m in MODES}
        self.mode_dropdown = gui.add_dropdown("Mode", list(self._mode_labels), initial_value="slide",
                                              hint="slide along the drag; gather toward / spread from the handle "
                                                   "(a drag of one brush radius is the strongest)")
        self.mode_dropdown.on_update(self._on_mode)
        self.fold_free_checkbox = gui.add_checkbox("Fold-free", initial_value=self.session.fold_free,
                                                   hint="on: the slide as a flow, which turns no face over at any "
                                                        "drag; off: the paper's map, which folds long drags")
        self.fold_free_checkbox.on_update(self._on_fold_free)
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
        # viser's hotkeys are typed as letters, digits and named keys; its client matches
        # any key name against the browser's KeyboardEvent.key, so "[" and "]" work too.
        for label, key, mod, cb in (("Brush bigger", "]", None, self._on_bigger),
                                    ("Brush smaller", "[", None, self._on_smaller),
                                    ("Brush bigger (B)", "B", None, self._on_bigger),
                                    ("Brush smaller (Shift+B)", "B", "shift", self._on_smaller),
                                    ("Cancel the drag", "escape", None, self._on_escape),
                                    ("Undo", "Z", "cmd/ctrl", self._on_undo),
                                    ("Redo", "Z", "cmd/ctrl+shift", self._on_redo)):
            gui.add_command(label, hotkey=key, modifier=mod).on_trigger(cb)

    def stop(self) -> None:
        """Stop the worker and the server."""
        self._stopped = True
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
            self._drag = {"from": point, "cancelled": False}
            cam = getattr(event.client, "camera", None)
            origin = np.array(cam.position, dtype=np.float64) if cam is not None else None
            self.worker.submit(self._do_press, origin, point)
            return
        drag, d = self._drag, None
        if drag is None or drag["cancelled"]:
            if event.phase == "end":
                self._drag = None
            return
        d = np.array(event.end_position) - drag["from"]
        if event.phase == "update":
            self.worker.drag(d)
        else:
            self._drag = None
            self.worker.release(d)
            self.worker.submit(self._do_after_commit)

    async def _on_escape(self, event) -> None:
        drag = self._drag
        if drag is not None and not drag["cancelled"]:
            drag["cancelled"] = True
            self.worker.submit(self._do_cancel)

    async def _on_radius(self, event) -> None:
        self.worker.submit(self._do_radius, float(self.radius_slider.value))

    async def _on_bigger(self, event) -> None:
        self.radius_slider.value = min(self.radius_slider.max, self.session.radius * 1.25)

    async def _on_smaller(self, event) -> None:
        self.radius_slider.value = max(self.radius_slider.min, self.session.radius / 1.25)

    async def _on_region(self, event) -> None:
        region = self.region_dropdown.value
        self.worker.submit(self._do_region, region)

    async def _on_fold_free(self, event) -> None:
        on = bool(self.fold_free_checkbox.value)
        self.worker.submit(lambda s: s.set_fold_free(on))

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
        """The handle's marker and the region's rim on the committed surface (none: hide them)."""
        if vertex is None:
            self.marker.visible = self.rim.visible = False
            return
        P = s.mesh.vertices
        dist = region_distance(s.mesh, P, vertex, s.radius, s.region)
        points, normals = level_segments(P, s.mesh.vertex_normals, self.session.triangles, dist - s.radius)
        points = points + (0.08 * self.edge) * normals  # above the wireframe, not lost in the surface's depth
        with self.server.atomic():
            self.marker.position = tuple(P[vertex])
            self.marker.visible = True
            if points.shape[0]:
                self.rim.points = points.astype(np.float32)
            self.rim.visible = points.shape[0] > 0

    def _do_select(self, s: BrushSession, origin, direction):
        pick = s.cast(origin, direction)
        if pick is not None:
            self.selected = pick.vertex
            self._show_brush(s, pick.vertex)
        return pick

    def _begin(self, s: BrushSession) -> None:
        self.selected = s.pick.vertex
        self._clear_errors()
        active = s.space.active
        self._normals[active] = s.mesh.vertex_normals[active]
        self._shown = s.mesh.vertices
        self._moved = np.zeros(s.mesh.n_vertices, bool)  # every vertex a frame of this press moved
        self.patch_moves = self.patch_move_bytes = 0
        with self.server.atomic():
            self.view.begin(active, s.mesh.vertices, self._normals)
        self._stroke = (self.worker.stats.frames, None)
        self._show_brush(s, self.selected)
        self._set_status(f"handle {self.selected}: {s.space.n_active:,} active vertices; "
                         f"deformation space built in {1e3 * s.space_seconds:.0f} ms")

    def _do_press(self, s: BrushSession, origin, point):
        if not self.warm.done:
            self._set_status(f"{self.warm.message}... the brush takes strokes when they are ready")
            return None
        direction = None if origin is None else point - origin
        pick = s.press(origin, direction, near=point) if origin is not None else None
        if pick is None:
            pick = s.nearest(point)
            if pick is None:
                return None
            s.press_vertex(pick.vertex, pick)
        self._begin(s)
        return pick

    def _end(self, s: BrushSession) -> None:
        """The patch back into the chunks at the committed positions, their normals fresh."""
        patch = self.view.patch
        if patch is None:
            return
        moved = np.union1d(np.concatenate([v for _, v, _ in patch.colours] or [np.zeros(0, np.int64)]),
                           np.flatnonzero(self._moved))
        self._normals[moved] = s.mesh.vertex_normals[moved]
        with self.server.atomic():
            self.view.end(s.mesh.vertices, self._normals)

    def _do_after_commit(self, s: BrushSession) -> None:
        s.cancel()
        self._end(s)
        self._show_brush(s, self.selected)
        self._sync_history()
        upd = self.last_update
        if upd is not None and not self.errors:
            res = upd.result
            slide = ("fold-free" if s.fold_free else "the paper's map") if s.mode == "slide" else (
                f"{s.mode}, fold-free" if s.fold_free else s.mode)
            self._set_status(f"stroke committed ({slide}): {res.active.size:,} vertices slid, "
                             f"{res.quality()['flipped_faces'].size} folded faces")

    def _do_cancel(self, s: BrushSession) -> None:
        """Esc: drop the drag in progress; the page shows the committed positions again, exactly."""
        pressed = s.pressed
        s.cancel()
        self._end(s)
        self._show_brush(s, self.selected)
        if pressed:
            self._set_status("drag cancelled: the positions are restored")

    def _do_radius(self, s: BrushSession, r: float) -> None:
        s.set_radius(r)
        if self.selected is not None and not s.pressed:
            self._show_brush(s, self.selected)

    def _do_region(self, s: BrushSession, region: str) -> None:
        s.set_region(region)
        if self.selected is not None and not s.pressed:
            self._show_brush(s, self.selected)

    def _do_history(self, s: BrushSession, which: str) -> bool:
        s.cancel()
        self._end(s)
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
        # The vertices this frame moves: the fold-free flow's result holds every vertex
        # the press has moved so far, most of them left behind by the handle.
        shown = self._shown
        moving = res.active[np.any(upd.positions[res.active] != shown[res.active], axis=1)]
        self._shown = upd.positions
        self._moved[moving] = True
        with self.server.atomic():
            if not self.view.covers(moving):
                # The fold-free slide's region travels with the handle: the patch moves to
                # the vertices this frame moves and those a brush radius and a quarter round
                # the handle now, and gives the rest back to their chunks (sent once, as
                # at the press).
                near = np.flatnonzero(np.linalg.norm(upd.positions - upd.positions[self.selected], axis=1)
                                      < 1.25 * self.session.space_radius)
                self.patch_moves += 1
                self.patch_move_bytes += self.view.move(np.union1d(moving, near), upd.positions, self._normals)
            self.last_bytes = self.view.show_patch(upd.positions, self._normals)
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
            q = res.quality()
            folds = q["flipped_faces"].size
            n_held = q["held_back"].size
            held = f" · {n_held} held back by the fold guard" if n_held else ""
            self.stats_md.content = (
                f"**Server per update:** {1e3 * upd.seconds:.1f} ms engine + {1e3 * st.send_seconds:.1f} ms send "
                f"(mean {eng:.1f} + {snd:.1f}), {self.last_bytes / 1e3:.1f} kB  \n"
                f"**Updates sent:** {rate} · {res.active.size:,} active vertices · "
                f"**{folds} folds**{held} · {int(np.count_nonzero(res.status))} stopped at a boundary")

    def _set_status(self, text: str) -> None:
        self.message = text
        self.status_md.content = text

    def _clear_errors(self) -> None:
        """A new press: the errors of the last one are stale; their notifications go."""
        notes, self._notes, self._notes_shown, self.errors = self._notes, {}, {}, {}
        for handles in notes.values():
            for h in handles:
                try:
                    h.remove()
                except Exception:  # noqa: BLE001 - a client that left took its notification with it
                    pass

    def _on_error(self, msg: str) -> None:
        """The status line shows every error with its count, and each message has one
        notification, its count updated as it repeats (at most four times a second), kept
        until the user closes it or presses again: never a pile of the same message."""
        count = self.errors.get(msg, 0) + 1
        self.errors[msg] = count
        self._set_status(f"**Error:** {msg}" + (f" (×{count})" if count > 1 else ""))
        now = time.perf_counter()
        if count == 1:
            self._notes[msg] = [client.add_notification("meshslide", msg, color="red", auto_close_seconds=None)
                                for client in self.server.get_clients().values()]
            self._notes_shown[msg] = now
        elif now - self._notes_shown.get(msg, 0.0) > 0.25:
            self._notes_shown[msg] = now
            for h in self._notes.get(msg, ()):
                h.body = f"{msg} (×{count})"
