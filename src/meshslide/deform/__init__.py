"""The animation deformer (§4): skin sliding over an animation, baked to USD.

The paper's second tool is a sliding deformer that a rigger sets up and an animator
drives: a handle vertex, a painted weight map (the falloff) and two locators, start
and end, whose difference is the displacement.  Here:

* :mod:`~meshslide.deform.rig` — the rig file (TOML or JSON) that points into a USD
  stage; :func:`load_rig`, :class:`Rig`, :class:`RigError` (naming the wrong field).
* :mod:`~meshslide.deform.stage` — :class:`Animation`: the stage's time-sampled mesh,
  locators, weight primvars.
* :mod:`~meshslide.deform.deformer` — :class:`Deformer`: one frame, per-frame or on
  the rest pose.
* :mod:`~meshslide.deform.baker` — :func:`bake`, :func:`bake_shots`: resumable,
  atomic, deterministic bakes, on Dask when it is installed.
* :mod:`~meshslide.deform.command` — ``meshslide bake`` (:func:`add_bake_command`).
* :mod:`~meshslide.deform.sample` — :func:`make_sample`: the sample shot of the ICT face.

Importing this package pulls in neither ``pxr`` nor ``dask``.
"""

from .baker import BakeError, BakeJob, BakeReport, bake, bake_shots, parse_frames
from .command import add_bake_command, cmd_bake
from .deformer import Deformer, FrameResult
from .rig import Locator, Rig, RigError, Slider, load_rig, parse_rig
from .sample import make_sample
from .stage import Animation

__all__ = ["Rig", "Slider", "Locator", "RigError", "load_rig", "parse_rig", "Animation", "Deformer", "FrameResult",
           "bake", "bake_shots", "BakeJob", "BakeReport", "BakeError", "parse_frames", "add_bake_command", "cmd_bake",
           "make_sample"]
