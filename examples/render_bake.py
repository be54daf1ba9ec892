"""Render one frame of the sample bake, before and after the slide (-> examples/sample/bake.png).

    python examples/make_sample.py
    meshslide bake examples/brow_slide.toml --out examples/sample/face_slid.usdc
    python examples/render_bake.py [--frame 36] [--out docs/images/bake.png]
"""

import argparse
import pathlib
import sys

import meshslide as ms
from meshslide.deform.sample import SAMPLE_HANDLES
from meshslide.render import render_before_after

HERE = pathlib.Path(__file__).resolve().parent

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frame", type=float, default=36.0)
    p.add_argument("--anim", default=str(HERE / "sample" / "face_anim.usdc"))
    p.add_argument("--baked", default=str(HERE / "sample" / "face_slid.usdc"))
    p.add_argument("--out", default=str(HERE / "sample" / "bake.png"),
                   help="the picture (default examples/sample/bake.png; docs/images/bake.png is the README's)")
    args = p.parse_args()
    try:
        before = ms.load(args.anim, prim_path="/World/face", time=args.frame)
        after = ms.load(args.baked, prim_path="/World/face", time=args.frame)
    except ms.MeshslideError as exc:
        sys.exit(f"render_bake: {exc} (run examples/make_sample.py and the bake first; USD needs the usd extra)")
    P = before.vertices
    centre = 0.5 * (P[SAMPLE_HANDLES["brow_left"]] + P[SAMPLE_HANDLES["brow_right"]])
    render_before_after(args.out, before, after, focus=(centre, 9.0), view=(15, 5),
                        title=f"meshslide bake, frame {args.frame:g}: the brow skin slides up over the nodding face; "
                              "the shape stays")
    print(f"wrote {args.out}")
