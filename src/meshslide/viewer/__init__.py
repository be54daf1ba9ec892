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

__all__ = ["run", "serve", "check_address", "BrushSession", "DragUpdate", "Worker", "Pick", "MODES", "ModeUnavailable",
           "mode_available", "cast_ray", "fan_triangles", "pick_handle"]


def _require_viser():
    try:
        import viser  # noqa: F401
    except ImportError:
        from ..errors import MeshslideError

        raise MeshslideError("the brush needs viser: pip install 'meshslide[viewer]'") from None


def check_address(host: str, port: int) -> None:
    """Refuse an address the server could not listen on, before it starts.

    viser binds in a thread of its own and, on an address that is not this machine's,
    retries port after port and never reports it (or dies there on a port out of
    range): so the host is resolved and a socket bound to it here, in the caller's
    thread.  A port in use is fine: viser takes the next free one.

    Raises
    ------
    MeshslideError
        A port outside 0-65535, a host that does not resolve, or one that is not an
        address of this machine.
    """
    import socket

    from ..errors import MeshslideError

    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise MeshslideError(f"--port must be a whole number from 0 to 65535; got {port!r}")
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError, ValueError) as exc:
        raise MeshslideError(f"--host {host}: not an address this machine can resolve ({exc})") from None
    errors = []
    for family, kind, proto, _, addr in infos:
        try:
            with socket.socket(family, kind, proto) as probe:
                probe.bind((addr[0], 0) + tuple(addr[2:]))
            return
        except OSError as exc:
            errors.append(exc.strerror or str(exc))
    raise MeshslideError(f"--host {host}: cannot listen there ({'; '.join(dict.fromkeys(errors))}): "
                         "give an address of this machine (127.0.0.1, or 0.0.0.0 for every network)")


def serve(mesh, *, host: str = "127.0.0.1", port: int = 8080, **options):
    """Start the brush on ``mesh`` (a Mesh or a path) and return the running
    :class:`~meshslide.viewer.app.BrushApp` (stop it with ``.stop()``).

    Raises
    ------
    MeshslideError
        A bad mesh, or an address the server cannot listen on (:func:`check_address`).
    """
    _require_viser()
    check_address(host, port)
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
