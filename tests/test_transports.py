"""The transport registry: a transport is one function and one line in TRANSPORTS, and
the worked example of docs/algorithm.md ("Adding a transport") runs and slides."""

import pathlib
import re

import numpy as np
import pytest

import meshslide as ms
from meshslide.core import transports as R

DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "algorithm.md"


def _example() -> str:
    text = DOC.read_text()
    section = text[text.index("### Adding a transport"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_registry_names_the_transports_everyone_offers():
    from meshslide.cli import _parser
    from meshslide.deform.rig import _SPACE

    assert list(R.TRANSPORTS) == ["geodesic", "fan", "normal-curve", "upwind", "paper"]
    assert R.DEFAULT_TRANSPORT in R.TRANSPORTS
    sub = next(a for a in _parser()._actions if a.dest == "command").choices["slide"]
    opt = next(a for a in sub._actions if a.dest == "transport")
    assert opt.choices == list(R.TRANSPORTS) and opt.default == R.DEFAULT_TRANSPORT
    assert _SPACE["transport"] is R.TRANSPORTS


def test_the_documented_transport_registers_and_slides(monkeypatch):
    monkeypatch.setitem(R.TRANSPORTS, "projected", None)  # so that the example's line is undone after the test
    names = {}
    exec(compile(_example(), str(DOC), "exec"), names)
    assert "projected" in R.TRANSPORTS
    slid, plane = names["slid"], names["plane"]
    space = ms.DeformationSpace(plane, 220, 0.5, transport="projected")
    assert space.transport == "projected" and not space.frames_settled.any()
    # On a plane every frame is the handle's basis: the same slide as the default transport, to the bit.
    assert np.array_equal(space.frames, np.broadcast_to(space.region_basis, space.frames.shape))
    default = ms.DeformationSpace(plane, 220, 0.5).displace([0.1, 0.0, 0.0])
    assert np.array_equal(slid.positions, default.positions)
    assert np.array_equal(slid.face, default.face) and np.array_equal(slid.face_coords, default.face_coords)
    assert slid.positions[220, 0] == pytest.approx(0.1)


def test_an_unknown_transport_names_the_registered_ones(monkeypatch):
    monkeypatch.setitem(R.TRANSPORTS, "mine", R.TRANSPORTS["paper"])
    with pytest.raises(ms.SlideError, match=r"unknown transport 'none'.*'mine'"):
        ms.DeformationSpace(ms.load(pathlib.Path(__file__).parent / "data" / "spot_control_mesh.obj"), 0, 0.3,
                            transport="none")
