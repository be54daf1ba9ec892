"""Updates a second the brush sends to its page during a drag.

Serves the ICT head with the real viser server on 127.0.0.1 (no browser attached: a
headless, software-rendered Chromium draws only a frame or two a second, so the page's
own rate cannot be measured on this machine), presses a handle whose brush (radius 10)
covers about 23k vertices, drags back and forth for three seconds through the worker,
and reports the frames sent with the server's engine and send time per frame.

Run: ``python benchmarks/brush_rate.py`` (needs the ``viewer`` extra).
"""

from __future__ import annotations

import pathlib
import socket
import time

import numpy as np

import meshslide as ms
from meshslide.viewer import serve

HEAD = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "generic_neutral_mesh.obj"


def main(handle: int = 11936, radius: float = 10.0, seconds: float = 3.0) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    mesh = ms.load(HEAD)
    app = serve(mesh, port=port, smoothing=0.0, max_rate=0, radius=radius)
    try:
        app.worker.submit(lambda session: session.press_vertex(handle)).result(120)
        n = mesh.vertex_normals[handle]
        t = np.cross(n, [1.0, 0.0, 0.0])
        t /= np.linalg.norm(t)
        f0 = app.worker.stats.frames
        t0 = time.perf_counter()
        k = 0
        while time.perf_counter() - t0 < seconds:
            # A drag of up to one mean edge length, back and forth.
            app.worker.drag((0.15 + 0.15 * np.sin(0.01 * k)) * t)
            k += 1
            time.sleep(0.002)
        time.sleep(0.2)
        elapsed = time.perf_counter() - t0
        frames = app.worker.stats.frames - f0
        engine, send = app.worker.stats.mean_ms()
        active = app.session.space.n_active if app.session.space is not None else 0
        print(f"{active:,} active vertices: {frames} frames in {elapsed:.2f} s = {frames / elapsed:.1f} updates/s; "
              f"server per frame {engine:.1f} ms engine + {send:.1f} ms send")
    finally:
        app.stop()


if __name__ == "__main__":
    main()
