#!/usr/bin/env python3
"""CI check that the committed references come from Mitsuba: regenerates one of them
with the pinned Mitsuba (3.9.1, scalar_rgb) and compares it with the committed EXR.

The instance channel must be identical and depth equal up to float rounding (Mitsuba's
scalar build rounds the last bit differently on different CPUs: one ulp on about 3 % of
the pixels between an Intel and an AMD machine); radiance may differ only by Monte Carlo
noise (Mitsuba's sampler is seeded, so in practice it is identical too).
"""
import os
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import mitsuba_reference as ref  # noqa: E402

SCENE = "glass_sphere"
# Must match the Makefile's REF_* values.
W, H, SPP, BG = 160, 120, 1024, [0.3, 0.4, 0.5]


def channels(path):
    import mitsuba as mi
    bmp = mi.Bitmap(path)
    names = [bmp.struct_()[i].name for i in range(bmp.channel_count())]
    data = np.array(bmp)
    return {n: data[..., i] for i, n in enumerate(names)}


def main():
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    with tempfile.TemporaryDirectory() as tmp:
        fresh = os.path.join(tmp, f"{SCENE}.exr")
        ref.render_reference(os.path.join(ROOT, "scenes", f"{SCENE}.gltf"), fresh, W, H, SPP, BG)
        a = channels(fresh)
        b = channels(os.path.join(HERE, f"{SCENE}.exr"))
    assert sorted(a) == sorted(b), (sorted(a), sorted(b))
    assert np.array_equal(a["I"], b["I"]), "channel I differs from the committed reference"
    z_err = float(np.max(np.abs(a["Z"] - b["Z"]) / np.maximum(np.abs(b["Z"]), 1e-6)))
    assert z_err <= 1e-6, f"channel Z differs from the committed reference by {z_err:.1e} (relative)"
    rgb_err = float(np.mean([np.abs(a[c] - b[c]).mean() for c in "RGB"]))
    assert rgb_err < 2e-3, f"radiance differs from the committed reference by {rgb_err}"
    print(f"reference/{SCENE}.exr regenerated with mitsuba {mi.__version__}: ids identical, depth within {z_err:.1e} (relative), "
          f"radiance mean abs difference {rgb_err:.2e}")
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
