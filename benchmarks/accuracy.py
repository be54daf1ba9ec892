"""Accuracy tables against the continuous reference (docs/contract.md), written to
``benchmarks/results/accuracy.md`` and quoted in ``docs/algorithm.md``.

Run: ``python benchmarks/accuracy.py``.
"""

from __future__ import annotations

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import accuracy as A  # noqa: E402


def pct(s, digits=3):
    return f"{100 * s['mean']:.{digits}f} / {100 * s['max']:.{digits}f}"


def main() -> None:
    lines = ["# Accuracy against the continuous reference", "",
             "Tangential error / |d_p| in percent (mean / max over active vertices with falloff > 0.1),",
             "|d| = 1.5 edge lengths.  `chart`: `geodesic` (default) or `paper`; `transport`:",
             "`geodesic` (default), `fan`, `normal-curve`, `upwind` or `paper`.  *chart part* replaces the carried basis by the",
             "exact parallel transport, so what remains is the chart and locate steps alone; the",
             "transport columns give the carried basis's angle to exact parallel transport.", "",
             "| case | target | default | chart part | paper chart | paper transport | paper (both) | normal-curve transport | upwind transport | transport angle, default (°) | transport angle, normal-curve (°) | transport angle, upwind (°) | transport angle, paper (°) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, name, kw, mean, worst in A.CASES:
        d = A.measure(name, **kw)
        c = A.measure(name, exact_transport=True, **kw)
        pc = A.measure(name, chart="paper", **kw)
        pt = A.measure(name, transport="paper", **kw)
        pb = A.measure(name, chart="paper", transport="paper", **kw)
        nc = A.measure(name, transport="normal-curve", **kw)
        uw = A.measure(name, transport="upwind", **kw)
        tn = A.transport_angle(name, transport="normal-curve", **kw)
        tu = A.transport_angle(name, transport="upwind", **kw)
        ta = A.transport_angle(name, **kw)
        tp = A.transport_angle(name, transport="paper", **kw)
        target = f"{100 * mean:.3g} / {100 * worst:.3g}"
        lines.append(f"| {label} | {target} | {pct(d)} | {pct(c)} | {pct(pc)} | {pct(pt)} | {pct(pb)} | {pct(nc)} | {pct(uw)} | "
                     f"{ta['mean']:.4f} / {ta['max']:.4f} | {tn['mean']:.4f} / {tn['max']:.4f} | {tu['mean']:.4f} / {tu['max']:.4f} | {tp['mean']:.3f} / {tp['max']:.3f} |")
    lines += ["", "## Convergence (default options)", "",
              "| case | resolution | mean % | max % |", "| --- | --- | --- | --- |"]
    for name, label, ns, kw in [("cylinder", "cylinder, 45° (n around)", (16, 32, 64, 128), {"angle": 45.0}),
                                ("quad_sphere", "quad sphere, region 0.7R (n per cube side)", (6, 12, 24, 48), {"r": 0.7}),
                                ("latlong_sphere", "lat-long sphere, region 0.7R (rings)", (8, 16, 32, 64), {"r": 0.7})]:
        for n in ns:
            s = A.measure(name, n=n, **kw)
            lines.append(f"| {label} | {n} | {100 * s['mean']:.4f} | {100 * s['max']:.4f} |")
    lines += ["", "## Surfaces whose geodesics are not normal sections", "",
              "The reference integrated numerically (`tests/reference.py`: geodesics and parallel transport on the",
              "implicit surface, DOP853, the log map by shooting).  Region radius 0.3 on the torus (R 1, r 0.4),",
              "0.35 on the ellipsoid and the saddle; *coarse → fine* is the default's mean and max ratio",
              "(×4 is second order).  The geodesic peer is potpourri3d's vector-heat transport and exact",
              "geodesic trace on the fan-triangulated mesh (`benchmarks/bench_peers.py`).", "",
              "| case | n | default (geodesic) | chart part | fan | upwind | geodesic peer | coarse → fine |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, name, kw, coarse, fine in A.GEODESIC_CASES:
        got = {}
        for n in (coarse, fine):
            got[n] = A.measure(name, n=n, **kw)
            c = A.measure(name, n=n, exact_transport=True, **kw)
            fa = A.measure(name, n=n, transport="fan", **kw)
            uw = A.measure(name, n=n, transport="upwind", **kw)
            try:
                peer = pct(A.measure_peer(name, n=n, **kw), 4)
            except ImportError:
                peer = "needs potpourri3d"
            ratio = ""
            if n == fine:
                a, b = got[coarse], got[fine]
                ratio = f"× {a['mean'] / b['mean']:.1f} / × {a['max'] / b['max']:.1f}"
            lines.append(f"| {label} | {n} | {pct(got[n], 4)} | {pct(c, 4)} | {pct(fa, 4)} | {pct(uw, 4)} | {peer} | "
                         f"{ratio} |")
    out = ROOT / "benchmarks" / "results" / "accuracy.md"
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
