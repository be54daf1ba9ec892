"""Updates a second the brush sends to its page during a drag, fold-free and the paper's.

Serves the ICT head with the real viser server on 127.0.0.1 (no browser attached: a
headless, software-rendered Chromium draws only a frame or two a second, so the page's
own rate cannot be measured on this machine), presses a handle whose brush (radius 3,
about 11 mean edges) covers about 1.2k vertices, drags away from it for a few seconds
through the worker, as a pointer does, and reports for each slide the frames sent,
the server's engine and send time per frame, the bytes of positions per frame, the
patch's moves as the fold-free region travels with the handle (each sends face lists and
whole chunks once, outside the frames' bytes) and the folded faces at the end.  The two slides run one after the other in one process, so
their ratio is the figure to compare (the machine is shared and its speed swings).

``--burners K`` runs K busy-looping processes beside it for the whole run, so that the
rate is measured on a machine as loaded as a shared one gets (the load average the
table gives counts them).

Run: ``python benchmarks/brush_rate.py [--seconds S] [--burners K] [--out benchmarks/results/brush_rate.md]``
(needs the ``viewer`` extra).
"""

from __future__ import annotations

import argparse
import datetime
import os
import pathlib
import socket
import subprocess
import sys
import time

import numpy as np

import meshslide as ms
from meshslide.viewer import serve

ROOT = pathlib.Path(__file__).resolve().parent.parent
HEAD = ROOT / "tests" / "data" / "generic_neutral_mesh.obj"


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(mesh, fold_free: bool, handle: int, radius: float, seconds: float, travel: float) -> dict:
    app = serve(mesh, port=_port(), smoothing=0.0, max_rate=0, radius=radius, fold_free=fold_free)
    try:
        app.warm.wait(900)
        app.worker.submit(lambda s: (s.press_vertex(handle), app._begin(s))).result(300)
        active0 = app.session.space.n_active
        n = mesh.vertex_normals[handle]
        t = np.cross(n, [1.0, 0.0, 0.0])
        t /= np.linalg.norm(t)
        app.worker.drag(0.01 * t)  # the first frame (the fold-free first step reuses the press's space)
        app.wait_idle(300)
        f0, e0, s0 = app.worker.stats.frames, app.worker.stats.engine_total, app.worker.stats.send_total
        sent = []
        t0 = time.perf_counter()
        while (now := time.perf_counter() - t0) < seconds:
            # Away from the handle at a steady pointer speed, to ``travel`` at the end.
            app.worker.drag((0.01 + travel * now / seconds) * t)
            time.sleep(0.002)
            sent.append(app.last_bytes)
        app.wait_idle(300)
        elapsed = time.perf_counter() - t0
        st = app.worker.stats
        frames = st.frames - f0
        res = app.last_update.result
        return {"fold_free": fold_free, "active_press": active0, "active_end": int(res.active.size),
                "frames": frames, "seconds": elapsed, "rate": frames / elapsed,
                "engine_ms": 1e3 * (st.engine_total - e0) / max(frames, 1),
                "send_ms": 1e3 * (st.send_total - s0) / max(frames, 1),
                "kB": float(np.mean(sent)) / 1e3 if sent else 0.0,
                "moves": app.patch_moves, "move_MB": app.patch_move_bytes / 1e6,
                "travel": float(np.linalg.norm(app.session.space.mesh.vertices[handle] - res.positions[handle])),
                "flipped": int(res.quality()["flipped_faces"].size)}
    finally:
        app.stop()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--handle", type=int, default=11936)
    ap.add_argument("--radius", type=float, default=3.0)
    ap.add_argument("--burners", type=int, default=0, help="busy-looping processes to run beside it")
    ap.add_argument("--out", type=pathlib.Path, default=None, help="write the table here (markdown)")
    a = ap.parse_args(argv)
    mesh = ms.load(HEAD)
    travel = a.radius  # a drag of one brush radius: the paper's map folds there, the flow must not
    burners = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(max(a.burners, 0))]
    try:
        rows = [run(mesh, ff, a.handle, a.radius, a.seconds, travel) for ff in (True, False)]
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    finally:
        for b in burners:
            b.kill()
            b.wait()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or "?"
    lines = [f"# The brush's update rate (benchmarks/brush_rate.py)", "",
             f"{datetime.date.today().isoformat()}, commit {commit}, load average {load:.1f} on "
             f"{os.cpu_count()} cores{f' ({a.burners} busy loops beside it)' if a.burners else ''}; ICT head ({mesh.n_vertices:,} vertices), handle {a.handle}, "
             f"radius {a.radius:g}, a drag of one radius over {a.seconds:g} s.", "",
             "| slide | active at press / end | updates/s | engine ms | send ms | kB per update | "
             "patch moves (MB) | handle travel | flipped faces |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {'fold-free' if r['fold_free'] else 'paper'} | {r['active_press']:,} / {r['active_end']:,} "
                     f"| {r['rate']:.1f} | {r['engine_ms']:.1f} | {r['send_ms']:.1f} | {r['kB']:.1f} "
                     f"| {r['moves']} ({r['move_MB']:.1f}) "
                     f"| {r['travel']:.2f} | {r['flipped']} |")
    ff, paper = rows
    lines += ["", f"fold-free / paper: {ff['rate'] / paper['rate']:.2f}x the updates a second, "
                  f"{ff['engine_ms'] / paper['engine_ms']:.1f}x the engine time a frame."]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out is not None:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
