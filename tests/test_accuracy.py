"""Against the continuous reference of docs/contract.md: the engine's accuracy table, the paper's
own steps measured beside it, and convergence under refinement."""

import pytest

import accuracy as A


@pytest.mark.parametrize("label, name, kw, mean, worst", A.CASES, ids=[c[0] for c in A.CASES])
def test_default_meets_the_accuracy_table(label, name, kw, mean, worst):
    s = A.measure(name, **kw)
    assert s["status"][1:] == [0, 0], s
    assert s["mean"] <= mean and s["max"] <= worst, s


@pytest.mark.parametrize("r", [0.7, 1.2])
def test_the_paper_transport_drifts_and_the_default_does_not(r):
    """§3.2's breadth-first propagation follows the staircase of the rings: it is tens of
    times further from parallel transport than the normal-curve transport."""
    paper = A.transport_angle("quad_sphere", transport="paper", r=r)
    ours = A.transport_angle("quad_sphere", r=r)
    assert paper["mean"] > 0.3 and paper["max"] > 2.0
    assert ours["mean"] < 0.02 and ours["max"] < 0.06
    err_paper = A.measure("quad_sphere", transport="paper", r=r)
    err = A.measure("quad_sphere", r=r)
    assert err_paper["mean"] > 10 * err["mean"]


def test_the_paper_chart_is_less_accurate_on_the_cylinder():
    paper = A.measure("cylinder", chart="paper", angle=60.0)
    ours = A.measure("cylinder", angle=60.0)
    assert paper["mean"] > 1.5 * ours["mean"] and paper["max"] > 1.3 * ours["max"]


def test_exact_transport_isolates_the_chart_part():
    both = A.measure("quad_sphere", r=0.7)
    chart_only = A.measure("quad_sphere", r=0.7, exact_transport=True)
    assert chart_only["mean"] <= both["mean"]
    # The chart, its landing points lifted off the flat faces, leaves the larger part of
    # what is left to the carried basis (the vertex normals' own error).
    assert chart_only["mean"] < 0.5 * both["mean"]


@pytest.mark.parametrize(
    "name, coarse, fine, kw",
    [
        ("cylinder", 32, 64, {"angle": 45.0}),
        ("quad_sphere", 12, 24, {"r": 0.7}),
        ("latlong_sphere", 16, 32, {"r": 0.7}),
    ],
)
def test_error_shrinks_as_the_mesh_is_refined(name, coarse, fine, kw):
    # |d| is 1.5 edge lengths at each resolution, so the relative error should fall
    # about fourfold per halving of the edge (second order).
    a = A.measure(name, n=coarse, **kw)
    b = A.measure(name, n=fine, **kw)
    assert b["mean"] < a["mean"] / 2.5, (a, b)
    assert b["max"] < a["max"] / 2.0, (a, b)


@pytest.mark.parametrize("name, kw", [("cylinder", {"angle": 45.0}), ("quad_sphere", {"r": 0.7}),
                                      ("quad_sphere", {"r": 1.2}),
                                      ("latlong_sphere", {"r": 0.7, "at": (0.05, 0.03, 1.0)})])
def test_the_fan_gives_each_vertex_its_own_normal_curves_frame(name, kw):
    """The fan transport reads the frames off a fan of normal curves from the handle;
    on the reference surfaces that is, to a hundredth of a degree, what each vertex's
    own normal curve carries, and as close to parallel transport."""
    import numpy as np

    import meshslide as ms

    V, F, h, d, r, ref, proj = A.case(name, **kw)
    mesh = ms.Mesh(V, F)
    fan = ms.DeformationSpace(mesh, h, r, transport="fan")
    own = ms.DeformationSpace(mesh, h, r, transport="normal-curve")
    assert np.array_equal(fan.active, own.active)
    s = np.linalg.norm(np.cross(fan.frames[:, 0], own.frames[:, 0]), axis=1)
    assert np.degrees(np.arcsin(np.minimum(s, 1.0))).max() < 1e-2
    a, b = A.transport_angle(name, transport="fan", **kw), A.transport_angle(name, transport="normal-curve", **kw)
    assert abs(a["mean"] - b["mean"]) < 1e-3 and abs(a["max"] - b["max"]) < 2e-3
