"""The rig file: what a rigger sets up and an animator drives (§4, the sliding deformer).

A rig is a small TOML or JSON file that points into a USD stage.  Every field is
checked when the file is read, and every error names the field that is wrong
(``slider[1].end.keys[2]: ...``), so a rig is fixed from the message alone.  Checks
that need the stage (the handle is in range, a prim or primvar exists) are made by
:class:`meshslide.deform.Deformer` and name the field in the same way.

The format (``docs/deformer.md`` has it with examples)::

    version = 1                       # optional; the only version is 1
    stage = "anim.usdc"               # optional: the default input (relative to the rig file)
    mesh = "/World/face"              # optional: the Mesh prim (default: the stage's first Mesh)
    mode = "per-frame"                # or "rest"
    rest = "default"                  # rest mode: "default" (the points' default value) or a time code
    fold_free = true                  # optional: slide by the fold-free flow (default false: the paper's map)

    [space]                           # optional: DeformationSpace options
    chart = "geodesic"                # "geodesic" | "paper"
    transport = "geodesic"            # "geodesic" | "fan" | "normal-curve" | "upwind" | "paper"
    region = "ball"                   # "ball" | "surface"
    boundary = "stop"                 # "stop" | "slide"

    [[slider]]                        # one or more; their fields add in each vertex's chart
    name = "brow_left"                # optional
    handle = 4234                     # the handle vertex P0
    weights = { primvar = "slideWeightsL" }   # or { file = "brow_l.npy" }; or radius (+ falloff)
    start = "/World/head/brow_l_start"        # a prim path (a USD Xform), a point [x, y, z],
    end = { keys = [[1, 0, 0, 0], [24, 0, 1.2, 0]] }  # or keyframes [time, x, y, z] (linear, held)
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.charts import CHARTS
from ..core.checks import check_radius
from ..core.falloff import check_falloff
from ..core.region import REGIONS
from ..core.space import BOUNDARY_MODES
from ..core.transports import TRANSPORTS
from ..errors import FormatError, SlideError

__all__ = ["Rig", "Slider", "Locator", "RigError", "load_rig", "parse_rig", "MODES"]

MODES = ("per-frame", "rest")
_TOP = ("version", "stage", "mesh", "mode", "rest", "space", "fold_free", "slider")
_SPACE = {"chart": CHARTS, "transport": TRANSPORTS, "region": REGIONS, "boundary": BOUNDARY_MODES}
_SLIDER = ("name", "handle", "weights", "radius", "falloff", "start", "end")


class RigError(FormatError):
    """A rig file is wrong; ``field`` names the field (``"slider[0].handle"``), ``path`` the file."""

    def __init__(self, field: str, message: str, path: str | None = None):
        self.field = field
        self.path = path
        self.message = message
        where = f"{path}: " if path else ""
        super().__init__(f"{where}{field}: {message}" if field else f"{where}{message}")


def _kind(value) -> str:
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return f"a table with {', '.join(sorted(value)) or 'no fields'}"
    return type(value).__name__


def _number(value, where, *, positive=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RigError(where, f"expected a finite number; got {_kind(value)}")
    if positive and value <= 0:
        raise RigError(where, f"expected a number > 0; got {value!r}")
    return float(value)


def _prim_path(value, where) -> str:
    if not isinstance(value, str) or not value.startswith("/") or value.rstrip("/") == "" or "//" in value:
        raise RigError(where, f"expected an absolute prim path like '/World/face'; got {_kind(value)}")
    return value.rstrip("/")


def _unknown(table: dict, allowed, where) -> None:
    extra = sorted(set(table) - set(allowed))
    if extra:
        raise RigError(f"{where}.{extra[0]}" if where else extra[0],
                       f"unknown field; expected one of {', '.join(allowed)}")


@dataclass(frozen=True)
class Locator:
    """One end of a slider's displacement: a USD prim, a fixed point, or keyframes.

    Exactly one of ``prim`` (an Xform prim path; its world-space origin, brought into
    the mesh's space), ``keys`` ((K, 4) ``[time, x, y, z]`` rows in the mesh's space,
    times increasing; linear between keys, held before the first and after the last)
    is set; a fixed point is a single key.
    """

    prim: str | None = None
    keys: np.ndarray | None = field(default=None, compare=False)

    def at(self, time: float) -> np.ndarray:
        """The keyed point at ``time``, (3,) (only for keyframe locators)."""
        k = self.keys
        return np.array([np.interp(time, k[:, 0], k[:, j]) for j in (1, 2, 3)])

    def to_json(self):
        return self.prim if self.prim is not None else {"keys": self.keys.tolist()}


@dataclass(frozen=True)
class Slider:
    """One slider: a handle, its envelope (weights or radius + falloff) and two locators."""

    name: str
    handle: int
    start: Locator
    end: Locator
    weights_primvar: str | None = None
    weights_file: str | None = None  # absolute
    radius: float | None = None
    falloff: str = "cubic"

    def to_json(self) -> dict:
        out = {"name": self.name, "handle": self.handle, "start": self.start.to_json(), "end": self.end.to_json()}
        if self.weights_primvar is not None:
            out["weights"] = {"primvar": self.weights_primvar}
        if self.weights_file is not None:
            out["weights"] = {"file": self.weights_file}
        if self.radius is not None:
            out["radius"] = self.radius
            out["falloff"] = self.falloff
        return out


@dataclass(frozen=True)
class Rig:
    """A parsed, checked rig (see the module docstring for the fields).

    Attributes
    ----------
    path : str or None
        The rig file, when read from one (relative paths in it are relative to its folder).
    stage : str or None
        The default input stage, absolute.
    mesh : str or None
        The Mesh prim path; ``None``: the stage's first Mesh.
    mode : {"per-frame", "rest"}
    rest : "default" or float
        Rest mode's rest pose: the points' default value, or the points at a time code.
    space : dict
        ``chart``, ``transport``, ``region``, ``boundary`` for the deformation space.
    fold_free : bool
        Slide each frame by the fold-free flow (``DeformationSpace.displace(..., fold_free=True)``)
        instead of the paper's one-jump map (the default).
    sliders : tuple of Slider
    """

    sliders: tuple
    mode: str = "per-frame"
    rest: Any = "default"
    mesh: str | None = None
    stage: str | None = None
    space: dict = field(default_factory=dict)
    path: str | None = None
    fold_free: bool = False

    def to_json(self) -> dict:
        """A canonical, JSON-able form: what a bake hashes and sends to its workers."""
        out = {"version": 1, "stage": self.stage, "mesh": self.mesh, "mode": self.mode, "rest": self.rest,
               "space": dict(sorted(self.space.items())), "slider": [s.to_json() for s in self.sliders]}
        if self.fold_free:  # only when set: the rigs without it keep their hashes (and their resumable bakes)
            out["fold_free"] = True
        return out

    @classmethod
    def from_json(cls, data: dict) -> "Rig":
        """The inverse of :meth:`to_json` (paths in it are already absolute)."""
        return parse_rig(data)


def _locator(value, where) -> Locator:
    if isinstance(value, str):
        return Locator(prim=_prim_path(value, where))
    if isinstance(value, list):
        if len(value) != 3:
            raise RigError(where, f"a fixed point must be [x, y, z]; got {_kind(value)}")
        p = [_number(v, f"{where}[{j}]") for j, v in enumerate(value)]
        return Locator(keys=np.array([[0.0] + p]))
    if isinstance(value, dict):
        _unknown(value, ("keys",), where)
        if "keys" not in value:
            raise RigError(f"{where}.keys", "missing: keyframes are a list of [time, x, y, z]")
        keys = value["keys"]
        if not isinstance(keys, list) or not keys:
            raise RigError(f"{where}.keys", f"expected a non-empty list of [time, x, y, z]; got {_kind(keys)}")
        rows = []
        for i, k in enumerate(keys):
            w = f"{where}.keys[{i}]"
            if not isinstance(k, list) or len(k) != 4:
                raise RigError(w, f"expected [time, x, y, z]; got {_kind(k)}")
            rows.append([_number(v, f"{w}[{j}]") for j, v in enumerate(k)])
        arr = np.array(rows)
        back = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
        if back.size:
            i = int(back[0]) + 1
            raise RigError(f"{where}.keys[{i}]", f"key times must increase; time {arr[i, 0]:g} follows {arr[i - 1, 0]:g}")
        return Locator(keys=arr)
    raise RigError(where, "expected a prim path ('/World/loc'), a point [x, y, z] or a table {keys = [[time, x, y, z], ...]}; "
                          f"got {_kind(value)}")


def _resolve(base: str | None, value: str) -> str:
    """An absolute path: relative ones are taken from the rig file's folder (or the working folder)."""
    p = Path(os.path.expanduser(value))
    if not p.is_absolute():
        p = Path(base) / p if base is not None else Path.cwd() / p
    return os.path.normpath(str(p))


def _slider(value, k, base) -> Slider:
    where = f"slider[{k}]"
    if not isinstance(value, dict):
        raise RigError(where, f"expected a table of slider fields; got {_kind(value)}")
    _unknown(value, _SLIDER, where)
    name = value.get("name", f"slider{k}")
    if not isinstance(name, str) or not name:
        raise RigError(f"{where}.name", f"expected a non-empty string; got {_kind(name)}")
    if "handle" not in value:
        raise RigError(f"{where}.handle", "missing: the handle vertex index")
    handle = value["handle"]
    if isinstance(handle, bool) or not isinstance(handle, int) or handle < 0:
        raise RigError(f"{where}.handle", f"expected a vertex index (an integer >= 0); got {_kind(handle)}")
    for end in ("start", "end"):
        if end not in value:
            raise RigError(f"{where}.{end}", "missing: a locator (prim path, point or keyframes)")
    start, stop = _locator(value["start"], f"{where}.start"), _locator(value["end"], f"{where}.end")
    primvar = wfile = radius = None
    if "weights" in value and "radius" in value:
        raise RigError(f"{where}.radius", "give weights or radius, not both (weights set the region themselves)")
    if "weights" in value:
        w = value["weights"]
        if not isinstance(w, dict) or len(w) != 1 or not set(w) <= {"primvar", "file"}:
            raise RigError(f"{where}.weights", f"expected {{primvar = NAME}} or {{file = PATH}}; got {_kind(w)}")
        key, val = next(iter(w.items()))
        if not isinstance(val, str) or not val:
            raise RigError(f"{where}.weights.{key}", f"expected a non-empty string; got {_kind(val)}")
        if key == "primvar":
            primvar = val[len("primvars:"):] if val.startswith("primvars:") else val
        else:
            wfile = _resolve(base, val)
        if "falloff" in value:
            raise RigError(f"{where}.falloff", "weights replace the falloff; give one or the other")
    elif "radius" in value:
        radius = _number(value["radius"], f"{where}.radius", positive=True)
    else:
        try:
            check_radius(None, None, names=("a radius", "weights ({primvar = NAME} or {file = PATH})"))
        except SlideError as exc:
            raise RigError(f"{where}.weights", f"missing: {exc}") from None
    falloff = value.get("falloff", "cubic")
    try:
        check_falloff(falloff, callable_ok=False)
    except SlideError as exc:
        raise RigError(f"{where}.falloff", str(exc)) from None
    return Slider(name, int(handle), start, stop, primvar, wfile, radius, falloff)


def parse_rig(data: dict, path: str | os.PathLike | None = None) -> Rig:
    """Check a rig given as a dict (a parsed TOML or JSON file).

    Parameters
    ----------
    data : dict
    path : str, optional
        The file it came from: relative paths are taken from its folder, and errors
        name it.

    Raises
    ------
    RigError
        Naming the wrong field.
    """
    src = os.fspath(path) if path is not None else None
    base = str(Path(src).resolve().parent) if src is not None else None
    try:
        if not isinstance(data, dict):
            raise RigError("", f"a rig is a table of fields; got {_kind(data)}")
        _unknown(data, _TOP, "")
        if "version" in data and (isinstance(data["version"], bool) or data["version"] != 1):
            raise RigError("version", f"the only rig version is 1; got {_kind(data['version'])}")
        stage = data.get("stage")
        if stage is not None:
            if not isinstance(stage, str) or not stage:
                raise RigError("stage", f"expected a USD file path; got {_kind(stage)}")
            stage = _resolve(base, stage)
        mesh = data.get("mesh")
        if mesh is not None:
            mesh = _prim_path(mesh, "mesh")
        mode = data.get("mode", "per-frame")
        if mode not in MODES:
            raise RigError("mode", f"expected 'per-frame' or 'rest'; got {_kind(mode)}")
        rest = data.get("rest", "default")
        if rest != "default":
            if mode != "rest":
                raise RigError("rest", "is only used with mode = 'rest'")
            rest = _number(rest, "rest")
        space = data.get("space", {})
        if not isinstance(space, dict):
            raise RigError("space", f"expected a table ({', '.join(_SPACE)}); got {_kind(space)}")
        _unknown(space, tuple(_SPACE), "space")
        for key, value in space.items():
            if value not in _SPACE[key]:
                raise RigError(f"space.{key}", f"expected one of {', '.join(map(repr, _SPACE[key]))}; got {_kind(value)}")
        fold_free = data.get("fold_free", False)
        if not isinstance(fold_free, bool):
            raise RigError("fold_free", f"expected true or false; got {_kind(fold_free)}")
        if "slider" not in data:
            raise RigError("slider", "missing: a rig needs at least one [[slider]]")
        sliders = data["slider"]
        if isinstance(sliders, dict):
            sliders = [sliders]
        if not isinstance(sliders, list) or not sliders:
            raise RigError("slider", f"expected a list of slider tables; got {_kind(sliders)}")
        parsed = tuple(_slider(s, k, base) for k, s in enumerate(sliders))
        names = [s.name for s in parsed]
        for k, n in enumerate(names):
            if n in names[:k]:
                raise RigError(f"slider[{k}].name", f"{n!r} is already the name of slider[{names.index(n)}]")
    except RigError as exc:
        if src is not None and exc.path is None:
            raise RigError(exc.field, exc.message, src) from None
        raise
    return Rig(parsed, mode, rest, mesh, stage, dict(space), src, fold_free)


def load_rig(path) -> Rig:
    """Read a rig file: ``.toml`` or ``.json``.

    Raises
    ------
    RigError
        The file is missing or malformed (with the line where the parser says), or a
        field is wrong (named).
    """
    p = Path(path)
    src = os.fspath(path)
    if not p.exists():
        raise RigError("", "no such rig file", src)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RigError("", f"cannot read the rig file: {exc}", src) from None
    suffix = p.suffix.lower()
    if suffix == ".toml":
        try:
            import tomllib
        except ImportError:  # Python 3.10
            try:
                import tomli as tomllib
            except ImportError:
                raise RigError("", "reading a TOML rig on Python 3.10 needs tomli (pip install tomli); or write the rig as JSON",
                               src) from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise RigError("", f"not valid TOML: {exc}", src) from None
    elif suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise RigError("", f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}", src) from None
    else:
        raise RigError("", f"a rig file is .toml or .json; got {p.suffix or 'no suffix'!r}", src)
    return parse_rig(data, src)
