"""The file formats :func:`meshslide.load` and :func:`meshslide.save` know, by suffix.

Each format is one module of this package that defines ``FORMAT``, a :class:`Format`
naming its suffixes, its reader and writer and the options each takes; the list below
names the modules.  Adding a format is writing its module and adding its name to
:data:`BUILTIN` (see ``docs/formats.md``); a program can also add one of its own at run
time with :func:`register_format`.  The modules are imported on the first look-up, so
importing :mod:`meshslide` pays for none of them.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass, field
from typing import Callable

from ..errors import FormatError

__all__ = ["Format", "BUILTIN", "formats", "format_for", "register_format", "unregister_format", "suffixes"]

#: The modules of :mod:`meshslide.io` that each define a ``FORMAT``, in the order the
#: help texts list them.
BUILTIN = ("obj", "ply", "off", "usd")


@dataclass(frozen=True)
class Format:
    """One file format.

    Attributes
    ----------
    name : str
        The lower-case name ``format=`` takes (``"obj"``).
    suffixes : tuple of str
        The file suffixes, lower case with the dot (``(".obj",)``).
    read : callable
        ``read(path, **read_options) -> Mesh``.
    write : callable
        ``write(path, mesh, **write_options)``, atomically (:mod:`meshslide.io.atomic`).
    read_options, write_options : tuple of str
        The keyword options the reader / writer takes from :func:`~meshslide.load` /
        :func:`~meshslide.save` (``"prim_path"``, ``"time"``; ``"ascii"``, ``"byte_order"``).
    binary : bool
        Whether the format has a binary form (``save(..., ascii=False)`` is refused for
        a text-only format).
    title : str
        What a message calls it (``"OBJ"``).
    """

    name: str
    suffixes: tuple[str, ...]
    read: Callable
    write: Callable
    read_options: tuple[str, ...] = ()
    write_options: tuple[str, ...] = ()
    binary: bool = False
    title: str = field(default="")

    def __post_init__(self):
        if not self.title:
            object.__setattr__(self, "title", self.name.upper())


_FORMATS: dict[str, Format] = {}


def register_format(fmt: Format) -> Format:
    """Add ``fmt`` to the formats :func:`~meshslide.load` and :func:`~meshslide.save` know.

    Raises
    ------
    FormatError
        ``fmt`` is not a :class:`Format`, or its name or a suffix is taken by another.
    """
    if not isinstance(fmt, Format):
        raise FormatError(f"register_format needs a meshslide.io.registry.Format; got {type(fmt).__name__}")
    _load_builtin()
    for other in _FORMATS.values():
        if other.name == fmt.name and other is not fmt:
            raise FormatError(f"a format named {fmt.name!r} is registered already")
        taken = set(other.suffixes) & set(fmt.suffixes)
        if taken and other is not fmt:
            raise FormatError(f"the suffixes {sorted(taken)} are {other.name}'s already")
    _FORMATS[fmt.name] = fmt
    return fmt


def unregister_format(name: str) -> Format:
    """Remove the format named ``name`` (one :func:`register_format` added); returns it.

    Raises
    ------
    FormatError
        No such format, or a built-in one.
    """
    _load_builtin()
    if name in BUILTIN:
        raise FormatError(f"{name!r} is a built-in format; it cannot be removed")
    try:
        return _FORMATS.pop(name)
    except KeyError:
        raise FormatError(f"no format named {name!r} is registered") from None


def _load_builtin() -> None:
    if not _FORMATS:
        for name in BUILTIN:
            fmt = importlib.import_module(f"{__package__}.{name}").FORMAT
            _FORMATS[fmt.name] = fmt


def formats() -> tuple[Format, ...]:
    """Every known format, the built-in ones first."""
    _load_builtin()
    return tuple(_FORMATS.values())


def suffixes() -> tuple[str, ...]:
    """Every suffix :func:`format_for` knows (``(".obj", ".ply", ...)``)."""
    return tuple(s for f in formats() for s in f.suffixes)


def format_for(path, format: str | None = None) -> Format:
    """The format of ``path`` by its suffix (any case), or the one named ``format``.

    Raises
    ------
    FormatError
        An unknown suffix or format name (the message lists the known ones).
    """
    known = formats()
    if format is not None:
        key = str(format).lower().lstrip(".")
        for f in known:
            if key == f.name or "." + key in f.suffixes:
                return f
        raise FormatError(f"unknown format {format!r}; supported: {', '.join(sorted(f.name for f in known))}")
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    for f in known:
        if suffix in f.suffixes:
            return f
    got = f"suffix {suffix!r}" if suffix else "no suffix"
    raise FormatError(f"{path}: unknown mesh format ({got}); supported suffixes: {', '.join(suffixes())}")
