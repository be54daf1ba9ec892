"""``python -m meshslide.deform bake RIG --in ANIM.usd --out SLID.usd``."""

import sys

from .command import main

sys.exit(main())
