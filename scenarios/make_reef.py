"""Make ``scenarios/reef.png``, the example height map: a 65 x 65 gray reef (2^6 + 1 pixels).

Run ``.venv/bin/python scenarios/make_reef.py`` to regenerate it; the output is the same bit for
bit every time (analytic shapes plus noise from ``shoal.rng.stream(2007, "reef")``). With the
DISCOVERY mapping (height = gray * 0.2 - 48 m) the floor lies near -32 m, a reef crest runs
south-west to north-east up to about -4 m, a channel cuts through it, and a few coral heads
(bommies) stand on the floor. 65 pixels is 2^6 + 1, so the map also serves as a smoothed
height map (``kind = "smoothed"``). The top row of the image is the north edge.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PIL import Image

from shoal.rng import stream

SIDE = 65
OUTPUT = Path(__file__).with_name("reef.png")


def reef_gray() -> np.ndarray:
    """The reef as ``(65, 65)`` uint8 gray values, row 0 north."""
    v, u = np.mgrid[0:SIDE, 0:SIDE] / (SIDE - 1)  # u east, v south (image rows)
    x, y = u, 1.0 - v  # y north
    depth = -32.0 + 4.0 * x  # floor shoaling gently to the east
    # Reef crest along the diagonal y = 0.8 x + 0.15, about 15 % of the width across.
    across = (y - 0.8 * x - 0.15) / np.hypot(1.0, 0.8)
    depth = np.maximum(depth, -4.0 - 900.0 * across**2)
    # A channel through the crest near its middle.
    along = (x + 0.8 * y) / np.hypot(1.0, 0.8)
    depth -= 14.0 * np.exp(-(((along - 0.62) / 0.05) ** 2)) * np.exp(-((across / 0.08) ** 2))
    # Bommies on the floor.
    for cx, cy, height, radius in ((0.75, 0.2, 14.0, 0.05), (0.2, 0.75, 11.0, 0.04),
                                   (0.55, 0.1, 9.0, 0.035)):  # fmt: skip
        depth = np.maximum(depth, -32.0 + height * np.exp(-((x - cx) ** 2 + (y - cy) ** 2)
                                                         / radius**2))  # fmt: skip
    depth += stream(2007, "reef").normal(0.0, 0.4, depth.shape)
    gray = np.clip(np.rint((depth + 48.0) / 0.2), 0, 239)  # stay below sea level (240)
    return gray.astype(np.uint8)


def main(argv: list[str]) -> int:
    """Write the map (or, with ``--check``, verify the committed one matches)."""
    gray = reef_gray()
    if "--check" in argv:
        same = np.array_equal(np.asarray(Image.open(OUTPUT)), gray)
        print(f"{OUTPUT}: {'up to date' if same else 'differs from make_reef.py'}")
        return 0 if same else 1
    Image.fromarray(gray).save(OUTPUT, optimize=True)
    print(f"wrote {OUTPUT} ({OUTPUT.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
