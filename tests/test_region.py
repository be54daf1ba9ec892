"""meshslide.core.region as a module: the support region and its falloff values (§3)."""

import re

import numpy as np
import pytest

import meshes as Z
import meshslide as ms
from meshslide.core.falloff import FALLOFFS
from meshslide.core.region import REGIONS, support_region, surface_distances
from meshslide.errors import SlideError

pytestmark = pytest.mark.fast


def _tube():
    """A thin tube: its far side is near in 3D (the diameter) and far over the surface (half the girth)."""
    V, F = Z.cylinder(64, 40, radius=0.1, height=2.0)
    m = ms.Mesh(V, F)
    return m, int(np.argmin(np.linalg.norm(m.vertices - [0.1, 0.0, 0.0], axis=1)))


@pytest.mark.parametrize("falloff", sorted(FALLOFFS))
def test_the_ball_is_every_vertex_nearer_than_the_radius_with_its_falloff(falloff):
    m = ms.Mesh(*Z.icosphere(3))
    h, r = 17, 0.7
    active, f = support_region(m, h, r, falloff, None)
    dist = np.linalg.norm(m.vertices - m.vertices[h], axis=1)
    assert np.array_equal(active, np.flatnonzero(dist < r))  # sorted ids, the rim excluded
    assert np.array_equal(f, FALLOFFS[falloff](np.clip(dist[active] / r, 0.0, 1.0)))
    assert f[np.searchsorted(active, h)] == 1.0


def test_weights_set_the_region_and_unreferenced_vertices_are_never_active():
    V, F = Z.unreferenced_vertices()
    m = ms.Mesh(V, F)
    w = np.linspace(0.0, 1.0, m.n_vertices)
    active, f = support_region(m, 5, None, "cubic", w)
    referenced = np.zeros(m.n_vertices, bool)
    referenced[m.face_vertices] = True
    assert np.array_equal(active, np.flatnonzero((w > 0) & referenced)) and np.array_equal(f, w[active])
    assert not np.isin(np.flatnonzero(~referenced), support_region(m, 5, 100.0, "cubic", None)[0]).any()


def test_surface_distances_follow_the_tube_and_bound_the_straight_line():
    m, h = _tube()
    t, P = m.topology, m.vertices
    ids, dist = surface_distances(P, t.arrays, h, 0.5)
    assert ids[0] == h and dist[0] == 0.0 and np.all(dist < 0.5)
    # the exact distance on the unrolled tube
    phi = np.arctan2(P[ids, 1], P[ids, 0]) - np.arctan2(P[h, 1], P[h, 0])
    phi = (phi + np.pi) % (2 * np.pi) - np.pi
    exact = np.hypot(0.1 * phi, P[ids, 2] - P[h, 2])
    chord = np.linalg.norm(P[ids] - P[h], axis=1)
    assert np.all(dist >= chord * (1 - 1e-12))
    far = exact > 0.05
    assert np.abs(dist[far] / exact[far] - 1).max() < 0.05


def test_the_surface_region_leaves_out_the_far_side_the_ball_takes_in():
    m, h = _tube()
    ball, _ = support_region(m, h, 0.25, "cubic", None, "ball")
    surface, f = support_region(m, h, 0.25, "cubic", None, "surface")
    far_side = np.flatnonzero(m.vertices[:, 0] < -0.09)
    assert np.isin(far_side, ball).any() and not np.isin(far_side, surface).any()
    assert np.isin(surface, ball).all() and np.all(np.diff(surface) > 0)
    assert np.all((f > 0) & (f <= 1)) and f[np.searchsorted(surface, h)] == 1.0


@pytest.mark.parametrize("kwargs, words", [
    ({"radius": None}, "give a radius"),
    ({"radius": -1.0}, "finite number > 0"),
    ({"radius": "wide"}, "must be a number"),
    ({"region": "cube"}, f"expected one of {list(REGIONS)}"),
    ({"falloff": "wobbly"}, "unknown falloff 'wobbly'"),
    ({"weights": np.full(3, 0.5)}, "one value per vertex"),
])
def test_bad_regions_are_refused_with_what_is_wrong(kwargs, words):
    m = ms.Mesh(*Z.icosphere(1))
    args = {"radius": 0.5, "falloff": "cubic", "weights": None, "region": "ball"} | kwargs
    with pytest.raises(SlideError, match=re.escape(words)):
        support_region(m, 0, args["radius"], args["falloff"], args["weights"], args["region"])


def test_a_registered_falloff_is_taken_by_name_and_its_slope_measured_when_not_given():
    from meshslide.core.falloff import SLOPES, check_falloff, falloff_slope, register_falloff

    m = ms.Mesh(*Z.icosphere(3))
    try:
        register_falloff("quartic", lambda x: (1.0 - x**2) ** 2)
        assert check_falloff("quartic") == "quartic" and "quartic" not in SLOPES
        active, f = support_region(m, 17, 0.7, "quartic", None)
        dist = np.linalg.norm(m.vertices[active] - m.vertices[17], axis=1)
        assert np.array_equal(f, (1.0 - (dist / 0.7) ** 2) ** 2)
        assert abs(falloff_slope("quartic") - 8.0 / (3.0 * np.sqrt(3.0))) < 1e-3  # max |f'| at x = 1/sqrt(3)
        register_falloff("quartic", lambda x: (1.0 - x**2) ** 2, slope=8.0 / (3.0 * np.sqrt(3.0)))
        assert SLOPES["quartic"] == falloff_slope("quartic")
    finally:
        FALLOFFS.pop("quartic", None)
        SLOPES.pop("quartic", None)
    with pytest.raises(SlideError, match="unknown falloff 'quartic'"):
        check_falloff("quartic")
    with pytest.raises(SlideError, match="must be a callable"):
        register_falloff("bad", 3.0)
