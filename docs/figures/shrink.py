#!/usr/bin/env python3
"""Copy a sweep's heat map into docs/figures/ as a 64-colour palette PNG
(the sweep writes 1100x800 RGB, up to ~330 KB; this keeps each < 50 KB).

usage: python3 docs/figures/shrink.py SRC.png DST.png   (needs Pillow)
"""
import sys

from PIL import Image

src, dst = sys.argv[1], sys.argv[2]
img = Image.open(src).convert("RGB")
img.quantize(colors=64, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
    dst, optimize=True
)
