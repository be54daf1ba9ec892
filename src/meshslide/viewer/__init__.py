"""The brush: the paper's interactive sliding tool (§4), in the browser.

``meshslide view MESH`` serves a local web page (viser) where a modeler slides vertices
with a brush.  The logic is in :class:`BrushSession`, plain Python calls that the tests
drive without a browser; :class:`~meshslide.viewer.app.BrushApp` is the page, and
:class:`~meshslide.viewer.worker.Worker` the one thread that runs the engine.

Only :func:`run` and :class:`~meshslide.viewer.app.BrushApp` need the ``viewer`` extra
(viser); importing this package does not import it.
"""

from __future__ import annotations

import time

from .picking import Pick, cast_ray, fan_triangles, pick_handle
from .session import MODES, BrushSession, DragUpdate, ModeUnavailable, _apply, mode_available
from .worker import Worker

__all__ = ["run", "serve", "BrushSession", "DragUpdate", "Worker", "Pick", "MODES", "ModeUnavailable",
           "mode_available", "cast_ray", "fan_triangles", "pick_handle"]


def _require_viser():
    try:
        import viser  # noqa: F401
    except ImportError:
        from ..errors import MeshslideError

        raise MeshslideError("the brush needs viser: pip install 'meshslide[viewer]'") from None


def serve(mesh, *, host: str = "127.0.0.1", port: int = 8080, **options):
    """Start the brush on ``mesh`` (a Mesh or a path) and return the running
    :class:`~meshslide.viewer.app.BrushApp` (stop it with ``.stop()``)."""
    _require_viser()
    from ..io import load
    from ..mesh import Mesh
    from .app import BrushApp

    if not isinstance(mesh, Mesh):
        mesh = load(mesh)
    return BrushApp(mesh, host=host, port=port, **options)


def run(mesh_path, host: str = "127.0.0.1", port: int = 8080, *, radius: float | None = None,
        falloff: str = "cubic", save_path=None, print_fn=print, **options) -> int:
    """Serve the brush on the mesh at ``mesh_path`` until interrupted (Ctrl+C).

    Parameters
    ----------
    mesh_path : path
    host : str
        Listen address: ``127.0.0.1`` (this machine only) unless told otherwise.
    port : int
        The first port to try; viser takes the next free one if it is in use.
    radius, falloff, save_path :
        The brush's first size and falloff, and the save box's first value (default:
        ``<name>_slid<suffix>`` beside the input).

    Returns
    -------
    int
        0 (for a command line's exit status).
    """
    from pathlib import Path

    p = Path(mesh_path)
    if save_path is None:
        save_path = p.with_name(f"{p.stem}_slid{p.suffix or '.obj'}")
    app = serve(p, host=host, port=port, radius=radius, falloff=falloff, save_path=save_path, **options)
    print_fn(f"meshslide brush on {p.name}: open {app.url}  (Ctrl+C to stop)")
    if app.host not in ("127.0.0.1", "localhost", "::1"):
        print_fn(f"warning: listening on {app.host}: anyone who can reach this machine can edit and save files")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
    return 0
