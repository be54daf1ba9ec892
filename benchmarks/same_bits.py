"""Every result array of a set of slides, to compare two versions bit for bit.

Run: ``python benchmarks/same_bits.py OUT.npz`` (this checkout's package, or another's
with ``PYTHONPATH=OTHER/src``), then ``python benchmarks/same_bits.py --compare A.npz B.npz``,
which lists every array that differs (``np.array_equal``, NaNs equal) and exits 1 if one does.

The slides: on the real meshes (``/work/shared/meshes`` or ``tests/data``) and a quad
sphere from ``bench_meshes``, at two region sizes each, the default slide, the surface
region, each transport, the paper's chart (with its transport and alone), a fold-free slide, ``boundary="slide"``, gather and spread, a slide
in parts, two handles, a long displacement (charts grown, boundaries met), and the
brush's take-back onto the original surface; positions, active, face, face_coords,
status where there is one.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.append(str(HERE))

MESHES = ["spot_control_mesh.obj", "spot_quadrangulated.obj", "hand_lowres.obj", "generic_neutral_mesh.obj",
          "koala.obj"]


def _mesh_paths():
    for name in MESHES:
        for folder in (pathlib.Path("/work/shared/meshes"), HERE.parent / "tests" / "data"):
            if (folder / name).exists():
                yield name, folder / name
                break


def results() -> dict:
    import meshslide as ms
    import bench_meshes as BM

    meshes = [(name, ms.load(p)) for name, p in _mesh_paths()]
    V, F = BM.quad_sphere(24)
    meshes.append(("quad_sphere_24", ms.Mesh(V, F)))
    out = {}
    for name, mesh in meshes:
        P = mesh.vertices
        referenced = np.flatnonzero(np.diff(mesh.topology.vertex_offsets) > 0)
        h = int(referenced[len(referenced) // 3])
        e = mesh.mean_edge_length
        n = mesh.vertex_normals[h]
        t = np.cross(n, [0.3, 1.0, 0.2])
        t /= np.linalg.norm(t)
        for count in (60, 400):
            r = BM.radius_for_count(P, h, min(count, len(referenced) - 2), referenced)
            d = 1.5 * e * t
            runs = {
                "default": lambda: ms.DeformationSpace(mesh, h, r).displace(d),
                "long": lambda: ms.DeformationSpace(mesh, h, r).displace(6.0 * e * t),
                "surface": lambda: ms.DeformationSpace(mesh, h, r, region="surface").displace(d),
                "normal-curve": lambda: ms.DeformationSpace(mesh, h, r, transport="normal-curve").displace(d),
                "upwind": lambda: ms.DeformationSpace(mesh, h, r, transport="upwind").displace(d),
                "paper": lambda: ms.DeformationSpace(mesh, h, r, transport="paper", chart="paper").displace(d),
                "fan": lambda: ms.DeformationSpace(mesh, h, r, transport="fan").displace(d),
                "paper-chart": lambda: ms.DeformationSpace(mesh, h, r, chart="paper").displace(d),
                "fold-free": lambda: ms.DeformationSpace(mesh, h, r).displace(6.0 * e * t, fold_free=True),
                "fold-free-surface": lambda: ms.DeformationSpace(mesh, h, r, region="surface").displace(
                    3.0 * e * t, fold_free=True),
                "boundary-slide": lambda: ms.DeformationSpace(mesh, h, r, boundary="slide").displace(6.0 * e * t),
                "gather": lambda: ms.DeformationSpace(mesh, h, r).displace_radial(0.5),
                "spread": lambda: ms.DeformationSpace(mesh, h, r).displace_radial(-0.5),
                "parts": lambda: ms.slide(mesh, h, 9.0 * e * t, r, steps=3),
                "handles": lambda: ms.DeformationSpace.from_handles(
                    mesh, [ms.Handle(h, r), ms.Handle(int(referenced[len(referenced) // 2]), r)]).displace([d, -d]),
                "take-back": lambda: ms.Strokes(mesh).take_back(ms.DeformationSpace(mesh, h, r).displace(d)),
            }
            for what, fn in runs.items():
                res = fn()
                key = f"{name}/{count}/{what}"
                out[f"{key}/positions"] = res.positions
                for attr in ("active", "face", "face_coords", "status", "walked", "displacement", "falloff", "held"):
                    if getattr(res, attr, None) is not None:
                        out[f"{key}/{attr}"] = np.asarray(getattr(res, attr))
    return out


def compare(a: str, b: str) -> int:
    A, B = np.load(a), np.load(b)
    differ = sorted(k for k in set(A.files) & set(B.files) if not np.array_equal(A[k], B[k], equal_nan=True))
    only = sorted(set(A.files) ^ set(B.files))
    for k in differ:
        print("differs:", k)
    for k in only:
        print("in one only:", k)
    print(f"{len(set(A.files) & set(B.files))} arrays compared, {len(differ)} differ, {len(only)} in one only")
    return 1 if differ or only else 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--compare"]:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    np.savez(sys.argv[1], **results())
    print(sys.argv[1])
