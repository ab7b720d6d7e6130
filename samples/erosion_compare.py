"""Side by side hillshades of two islandkit heightmaps and where the second is lower (the erosion pair).

    python samples/erosion_compare.py BEFORE.height.png AFTER.height.png OUT.png

Left: the first heightmap, hillshaded (light from the north-west); middle: the second; right: how
much lower the second is, black = unchanged, white = the deepest cut (square-root scale,
so shallow cuts show).
"""
import sys

import numpy as np
from PIL import Image


def hillshade(z):
    gy, gx = np.gradient(z * 60.0)
    nx, ny, nz = -gx, -gy, np.ones_like(z)
    norm = np.sqrt(nx**2 + ny**2 + nz**2)
    light = np.array([-1.0, -1.0, 1.5]) / np.sqrt(4.25)
    return np.clip((nx * light[0] + ny * light[1] + nz * light[2]) / norm, 0, 1)


before, after, out = sys.argv[1:4]
def metres(path):
    """The heightmap in metres, from its own mapping (the islandkit:* text chunks)."""
    im = Image.open(path)
    return np.asarray(im, dtype=np.float64) * float(im.text["islandkit:metres_per_value"]) + float(
        im.text["islandkit:height_min_m"])


a, b = metres(before), metres(after)
cut = np.clip(a - b, 0, None)
print(f"lowered by up to {cut.max():.1f} m, {np.mean(cut > 0.5):.1%} of the pixels by more than 0.5 m")
top = max(a.max(), b.max())
a, b = a / top, b / top
panels = [hillshade(a), hillshade(b), np.sqrt(cut / (cut.max() or 1.0))]
Image.fromarray((np.hstack(panels) * 255).astype(np.uint8)).save(out)
