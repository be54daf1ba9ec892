"""Write the sample shot for examples/brow_slide.toml: 48 frames of the ICT face nodding.

    python examples/make_sample.py                 # -> examples/sample/face_anim.usdc
    meshslide bake examples/brow_slide.toml --out examples/sample/face_slid.usdc
    python examples/render_bake.py                 # -> examples/sample/bake.png

It needs usd-core: pip install "meshslide[usd]".

The stage is generated from the bundled mesh (meshslide.data.ict_face), so nothing big
is committed; meshslide.deform.sample says what is in it.
"""

import argparse
import pathlib
import sys

from meshslide.deform import make_sample
from meshslide.errors import MeshslideError

HERE = pathlib.Path(__file__).resolve().parent

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=48, help="frames 1..N (default 48)")
    p.add_argument("--folder", default=str(HERE / "sample"), help="where to write (default examples/sample)")
    args = p.parse_args()
    try:
        stage, _ = make_sample(args.folder, args.frames, rig_name=None)
    except MeshslideError as exc:
        sys.exit(f"make_sample: {exc}")
    print(f"wrote {stage} ({args.frames} frames); its rig is {HERE / 'brow_slide.toml'}")
