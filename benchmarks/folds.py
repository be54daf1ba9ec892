"""Folds: the fold-free slide against the paper's, on four real meshes.

For each mesh, a handle away from open boundaries, two directions square to each other
in its tangent plane, radii of 7 and 10 mean edges and |d| from 0.1 r to 3 r, it
measures:

* the faces turned over (``SlideResult.quality()``) by the paper's slide, by the
  paper's slide in 16 parts, and by the fold-free slide (``fold_free=True``), and the
  vertices the fold-free slide's guard held back;
* every moved vertex's distance from its landing face (mean edges);
* where the fold-free slide puts the handle, against the paper's slide in 16 parts,
  in % of |d|;
* the region's shape after the fold-free slide, over the faces round the vertices it moved:
  the smallest face's area and roundness (area over the sum of its squared edges), each
  against the same face on the input, and the largest face's area against its input's;
* at |d| = 0.1 r, the mean over the active vertices of |fold-free - paper| / |d|;
* at |d| = r, the cost of a fold-free slide over the paper's one-part slide of the same
  region, both measured in this process, in turns (best of five each).

It also runs the handle by Spot's horns where the paper's slide folds on short drags
(the region wraps round a tip and the carried basis turns by up to 178° across an edge),
outside the targets.  Writes ``benchmarks/results/folds.md`` and ``folds.json``.

Run: ``python benchmarks/folds.py`` (about five minutes on two shared cores; ``--quick`` for one mesh).
"""

from __future__ import annotations

import datetime
import json
import pathlib
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))

import meshslide as ms  # noqa: E402

DATA = ROOT / "tests" / "data"
#: name -> (file, a point near which the handle is taken); Spot's horn is outside the targets.
MESHES = {
    "Spot": (DATA / "spot_quadrangulated.obj", (0.298, 0.073, 0.027)),
    "koala": (DATA / "koala.obj", (0.0, 0.5, 5.2)),
    "ICT head": (DATA / "generic_neutral_mesh.obj", (0.0, 8.0, 13.0)),
    "Blub": (DATA / "blub_quadrangulated.obj", (0.72, 0.1, 0.0)),
}
HORN = ("Spot, by the horns", DATA / "spot_quadrangulated.obj", (0.048, -0.072, 0.996))
RADII = (7, 10)
FRACTIONS = (0.1, 0.5, 1.0, 2.0, 3.0)


def _directions(m, h):
    n = m.vertex_normals[h]
    up = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    a = np.cross(n, up)
    a /= np.linalg.norm(a)
    return [("across", a), ("along", np.cross(n, a))]


def region_shape(m, P, vertices):
    """Over the faces round ``vertices`` at positions ``P``: the smallest area and roundness
    (area over the sum of squared edges) against the input's, and the largest area against
    the input's."""
    t = m.topology
    mark = np.zeros(m.n_faces, bool)
    for v in vertices:
        mark[t.corner_face[t.vertex_corners[t.vertex_offsets[v]:t.vertex_offsets[v + 1]]]] = True
    faces = np.flatnonzero(mark)
    lo, hi = t.face_offsets[faces], t.face_offsets[faces + 1]
    owner = np.repeat(np.arange(faces.size), hi - lo)
    corner = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi)])
    a, b = t.face_vertices[corner], t.face_vertices[t.next_corner[corner]]

    def measure(X):
        c = np.cross(X[a], X[b])
        area = 0.5 * np.linalg.norm(np.stack([np.bincount(owner, c[:, k], faces.size) for k in range(3)], 1), axis=1)
        return area, area / np.bincount(owner, np.sum((X[b] - X[a]) ** 2, axis=1), faces.size)

    area0, round0 = measure(m.vertices)
    area1, round1 = measure(P)
    return float((area1 / area0).min()), float((round1 / round0).min()), float((area1 / area0).max())


def _best(fn, n=5):
    best = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def measure(name, path, point, fractions=FRACTIONS, radii=RADII, timing=True):
    m = ms.load(path)
    e = m.mean_edge_length
    h = int(np.argmin(np.linalg.norm(m.vertices - np.asarray(point), axis=1)))
    rows = []
    for edges in radii:
        r = edges * e
        for dname, a in _directions(m, h):
            for frac in fractions:
                d = frac * r * a
                paper = ms.slide(m, h, d, radius=r, steps=1)
                in16 = ms.slide(m, h, d, radius=r, steps=16)
                t0 = time.perf_counter()
                ff = ms.slide(m, h, d, radius=r, fold_free=True)
                seconds = time.perf_counter() - t0
                q = ff.quality()
                row = {
                    "mesh": name, "handle": h, "radius_edges": edges, "direction": dname, "d_over_r": frac,
                    "active_paper": int(paper.active.size), "active_fold_free": int(ff.active.size),
                    "flipped_paper": int(paper.quality()["flipped_faces"].size),
                    "flipped_paper_16": int(in16.quality()["flipped_faces"].size),
                    "flipped_fold_free": int(q["flipped_faces"].size),
                    "held_back": int(q["held_back"].size),
                    "on_face_edges": float(q["surface_distance"] / e),
                    "handle_off_pct": float(100 * np.linalg.norm(ff.positions[h] - in16.positions[h]) / np.linalg.norm(d)),
                    "seconds": seconds,
                }
                row["least_area"], row["least_round"], row["most_area"] = region_shape(m, ff.positions, ff.active)
                if frac == 0.1:
                    both = np.intersect1d(paper.active, ff.active)
                    gap = np.linalg.norm(ff.positions[both] - paper.positions[both], axis=1)
                    row["agree_pct"] = float(100 * gap.mean() / np.linalg.norm(d))
                if frac == 1.0 and timing:
                    # In turns, in this process: the load on the machine changes from second to second.
                    tp = tf = np.inf
                    for _ in range(3):
                        tp = min(tp, _best(lambda: ms.slide(m, h, d, radius=r, steps=1)))
                        tf = min(tf, _best(lambda: ms.slide(m, h, d, radius=r, fold_free=True), 2))
                    row["paper_ms"], row["fold_free_ms"], row["cost_ratio"] = 1e3 * tp, 1e3 * tf, tf / tp
                rows.append(row)
                print(json.dumps(row), flush=True)
    return rows


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def table(rows, commit, date) -> str:
    lines = [
        "# Folds: the fold-free slide against the paper's",
        "",
        f"`python benchmarks/folds.py` on {date} at {commit}.  Handles away from open boundaries, two",
        "directions square to each other, radii of 7 and 10 mean edges.  Faces turned over by",
        "`SlideResult.quality()`: the paper's slide (one part), the paper's slide in 16 parts, and",
        "`fold_free=True` (with the vertices its guard held back); *on face*: the largest distance",
        "of a moved vertex from its landing face, in mean edges; *handle*: how far the fold-free",
        "slide puts the handle from the paper's slide in 16 parts, in % of |d| (worst of the two",
        "directions); *agree*: at |d| = 0.1 r, the mean over the active vertices of",
        "|fold-free - paper| / |d|; *cost*: a fold-free slide of |d| = r over the paper's one-part",
        "slide of the same region, measured in turns in one process (mean of the two directions);",
        "*shape*: over the faces round the vertices the fold-free slide moved, the smallest face's area",
        "and roundness (area over the sum of its squared edges) and the largest face's area, each",
        "against the same face on the input (worst of the two directions).",
        "",
        "| mesh | r (edges) | \\|d\\| / r | flipped: paper | paper, 16 parts | fold-free | held back | on face (edges) | handle (% of \\|d\\|) | shape: least area / roundness, most area | agree (% of \\|d\\|) | cost |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    keys = []
    for r in rows:
        k = (r["mesh"], r["radius_edges"], r["d_over_r"])
        if k not in keys:
            keys.append(k)
    for k in keys:
        g = [r for r in rows if (r["mesh"], r["radius_edges"], r["d_over_r"]) == k]
        s = lambda f: " + ".join(str(r[f]) for r in g)  # noqa: E731
        agree = " / ".join(f"{r['agree_pct']:.1f}" for r in g) if "agree_pct" in g[0] else ""
        cost = (f"{np.mean([r['cost_ratio'] for r in g]):.1f}× ({np.mean([r['fold_free_ms'] for r in g]):.1f} / "
                f"{np.mean([r['paper_ms'] for r in g]):.2f} ms)") if "cost_ratio" in g[0] else ""
        lines.append(f"| {k[0]} | {k[1]} | {k[2]:g} | {s('flipped_paper')} | {s('flipped_paper_16')} | "
                     f"{s('flipped_fold_free')} | {s('held_back')} | {max(r['on_face_edges'] for r in g):.1e} | "
                     f"{max(r['handle_off_pct'] for r in g):.2f} | {min(r['least_area'] for r in g):.3f} / "
                     f"{min(r['least_round'] for r in g):.3f}, {max(r['most_area'] for r in g):.1f} | {agree} | {cost} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="one mesh, one radius, two displacements (a smoke run)")
    args = p.parse_args(argv)
    rows = []
    if args.quick:
        name, (path, point) = next(iter(MESHES.items()))
        rows += measure(name, path, point, fractions=(0.1, 1.0), radii=(7,))
    else:
        for name, (path, point) in MESHES.items():
            rows += measure(name, path, point)
        rows += measure(HORN[0], HORN[1], HORN[2], timing=False)
    commit, date = _commit(), datetime.date.today().isoformat()
    out = ROOT / "benchmarks" / "results"
    stem = "folds_quick" if args.quick else "folds"
    text = table(rows, commit, date)
    if not args.quick:
        (out / f"{stem}.json").write_text(json.dumps({"commit": commit, "date": date, "rows": rows}, indent=1) + "\n")
        (out / f"{stem}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
