"""``python -m meshslide.deform bake RIG --in ANIM.usd --out SLID.usd``: the same as
``meshslide bake ...`` (this entry module is the only part of the package that imports
the command line, so no import of :mod:`meshslide.deform` leads back to it)."""

import sys

from ..cli import main

sys.exit(main())
