#!/usr/bin/env python3
"""Times Mitsuba 3.9.1 scalar_rgb on a glTF scene at several sample counts and reports
each image's mean absolute error against a high-sample ground truth (also Mitsuba).

Usage: bench_mitsuba.py SCENE.gltf GROUND_TRUTH.exr [--gt-spp 4096] [--spp 1,4,16,64,256]
       [--width 160 --height 120 --background R,G,B]
Writes the ground truth if it does not exist; prints one JSON object.
"""
import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mitsuba_reference as ref  # noqa: E402


def render(desc):
    import mitsuba as mi
    scene = mi.load_dict(desc, optimize=False)
    start = time.perf_counter()
    img = np.array(mi.render(scene))[:, :, :3]
    return img, time.perf_counter() - start


def main():
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("ground_truth")
    ap.add_argument("--gt-spp", type=int, default=4096)
    ap.add_argument("--spp", default="1,4,16,64,256")
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--background", default="0.3,0.4,0.5")
    a = ap.parse_args()
    bg = [float(x) for x in a.background.split(",")]
    with tempfile.TemporaryDirectory() as work:
        if not os.path.exists(a.ground_truth):
            desc, _, _ = ref.convert(a.scene, a.width, a.height, a.gt_spp, bg, None, work, seed=7)
            desc["integrator"] = {"type": "path", "max_depth": 64}
            gt, _ = render(desc)
            ref.write_exr(a.ground_truth, {"R": gt[..., 0], "G": gt[..., 1], "B": gt[..., 2]})
        gt = np.array(mi.Bitmap(a.ground_truth))[:, :, :3]
        runs = []
        for spp in [int(s) for s in a.spp.split(",")]:
            desc, _, _ = ref.convert(a.scene, a.width, a.height, spp, bg, None, work)
            desc["integrator"] = {"type": "path", "max_depth": 64}
            img, seconds = render(desc)
            runs.append({"spp": spp, "seconds": seconds, "mae": float(np.abs(img - gt).mean())})
    print(json.dumps({"mitsuba": mi.__version__, "variant": "scalar_rgb", "threads": os.cpu_count(), "runs": runs}))


if __name__ == "__main__":
    main()
