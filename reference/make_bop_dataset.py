#!/usr/bin/env python3
"""Makes the project's perception test set in BOP format, path traced with Mitsuba 3
(pinned: mitsuba==3.9.1, variant scalar_rgb), an independent renderer.

Scenes are tabletops seen by a robot's head camera: a table of unknown height (0.70 to
0.90 m) in a room, objects from `naivphys models export` (PLY in mm, +Y up) resting on it
or held in a gripper, opaque ones diffuse in their class colour and glass ones a smooth
dielectric (int_ior 1.5, ext_ior 1.0), lit by an area light and the sky. Five conditions,
one per scene group (conditions.json): opaque clutter, transparent objects, heavy
occlusion (a target 30-70 % visible), RGB only (no depth/ folder), and an object held in
the robot's gripper.

Per image: rgb/NNNNNN.png (sRGB, 8 bit), depth/NNNNNN.png (16 bit, mm x depth_scale)
made by `naivphys sensor depth` from Mitsuba's geometry (glass: no return, or the depth
of what lies behind it; noise growing with range; holes at grazing angles and depth
edges), scene_gt.json (cam_R_m2c, cam_t_m2c in mm), scene_camera.json (cam_K,
depth_scale, and the camera's known pose cam_R_w2c, cam_t_w2c in a world frame with z up
and gravity along -z, REP 103; the table's height is not given), scene_gt_info.json
(visib_fract, px_count_all, px_count_visib, bbox_obj, bbox_visib). Each scene folder also
holds narrative.acdl, what the robot is told about it, in everyday words.

Usage: make_bop_dataset.py MODELS_DIR OUT_DIR --naivphys BINARY [--scenes-per-condition 3]
       [--images-per-scene 4] [--width 320 --height 240] [--spp 64] [--seed 0]
       [--table plain|checkerboard]
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

MITSUBA_VERSION = "3.9.1"
CONDITIONS = ["opaque_clutter", "transparent", "occlusion", "rgb_only", "in_gripper"]
# Class colours for models K gives none (linear RGB).
PALETTE = {
    "mug": [0.55, 0.08, 0.06], "bowl": [0.6, 0.04, 0.03], "plate": [0.8, 0.8, 0.75],
    "cup": [0.1, 0.25, 0.6], "carton": [0.75, 0.72, 0.6], "box": [0.45, 0.3, 0.15],
    "canister": [0.1, 0.4, 0.15], "tray": [0.2, 0.2, 0.22], "drain tray": [0.25, 0.25, 0.3],
    "pump": [0.3, 0.3, 0.35],
}
OPAQUE_POOL = ["mug", "bowl", "cup", "carton", "canister", "plate"]
# Occlusion: a short target behind a tall occluder (a camera looking down sees over
# anything lower).
OCCLUSION_TARGETS = ["mug", "bowl", "cup"]
OCCLUDERS = ["carton", "canister"]
GLASS_POOL = ["large rinse fluid bottle", "medium rinse fluid bottle", "beaker", "glass", "flask"]
TABLE_HALF = (0.55, 0.4)


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# Models are +Y up; the world is z up: the model's +Y goes to +Z.
WORLD_FROM_MODEL_UP = rot_x(math.pi / 2)


def look_at_cv(eye, target):
    """world_from_camera (OpenCV: x right, y down, z forward) looking from eye at target."""
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


class Models:
    def __init__(self, folder):
        import trimesh
        self.info = json.load(open(os.path.join(folder, "models_info.json")))
        self.classes = json.load(open(os.path.join(folder, "models_classes.json")))
        self.by_class = {v["class"]: int(k) for k, v in self.classes.items()}
        self.folder = folder
        self.mesh = {}
        for k in self.info:
            m = trimesh.load(os.path.join(folder, f"obj_{int(k):06d}.ply"), process=False)
            self.mesh[int(k)] = (np.asarray(m.vertices, dtype=np.float64) / 1000.0, np.asarray(m.faces))

    def radius(self, obj):
        i = self.info[str(obj)]
        return 0.5 * max(i["size_x"], i["size_z"]) / 1000.0

    def height(self, obj):
        return self.info[str(obj)]["size_y"] / 1000.0

    def is_glass(self, obj):
        return self.classes[str(obj)]["material"] == "glass"

    def color(self, obj):
        c = self.classes[str(obj)]
        return c["color"] or PALETTE.get(c["class"], [0.5, 0.5, 0.5])


def placed(obj, world_from_model):
    return {"obj": obj, "world_from_model": world_from_model}


def on_table(models, obj, xy, yaw, h):
    m = np.eye(4)
    m[:3, :3] = rot_z(yaw) @ WORLD_FROM_MODEL_UP
    m[:3, 3] = [xy[0], xy[1], h]
    return placed(obj, m)


def free_spot(rng, models, obj, taken, near=None):
    r = models.radius(obj)
    for _ in range(500):
        if near is None:
            xy = rng.uniform([-TABLE_HALF[0] + r + 0.02, -TABLE_HALF[1] + r + 0.02],
                             [TABLE_HALF[0] - r - 0.02, TABLE_HALF[1] - r - 0.02])
        else:
            xy = near + rng.normal(0.0, 0.05, 2)
            if np.any(np.abs(xy) > np.array(TABLE_HALF) - r - 0.01):
                continue
        if all(np.linalg.norm(xy - t[0]) > r + t[1] + 0.015 for t in taken):
            taken.append((xy, r))
            return xy
    return None


def layout(rng, models, condition, h, eye, objects):
    """Poses of `objects` (obj ids) for one image, or None when they do not fit."""
    taken, out = [], []
    if condition == "occlusion":
        # The first object is the target; the second stands between it and the camera,
        # shifted sideways so that part of the target shows.
        target, occluder = objects[0], objects[1]
        xy_t = free_spot(rng, models, target, taken)
        if xy_t is None:
            return None
        to_eye = eye[:2] - xy_t
        to_eye /= np.linalg.norm(to_eye)
        side = np.array([-to_eye[1], to_eye[0]])
        d = models.radius(target) + models.radius(occluder) + rng.uniform(0.02, 0.05)
        xy_o = xy_t + to_eye * d + side * rng.uniform(-1.2, 1.2) * models.radius(target)
        taken.append((xy_o, models.radius(occluder)))
        out += [on_table(models, target, xy_t, rng.uniform(0, 2 * np.pi), h),
                on_table(models, occluder, xy_o, rng.uniform(0, 2 * np.pi), h)]
        objects = objects[2:]
    for obj in objects:
        xy = free_spot(rng, models, obj, taken)
        if xy is None:
            return None
        out.append(on_table(models, obj, xy, rng.uniform(0, 2 * np.pi), h))
    return out


def gripper_hold(rng, models, obj, world_from_camera):
    """An object held 0.4-0.55 m in front of the camera, upright with some tilt, and the
    gripper's fingers and palm (boxes) around it."""
    cam_from_obj = np.eye(4)
    cam_from_obj[:3, :3] = world_from_camera[:3, :3].T @ rot_z(rng.uniform(0, 2 * np.pi)) @ rot_x(rng.uniform(-0.15, 0.15)) @ WORLD_FROM_MODEL_UP
    height = models.height(obj)
    cam_from_obj[:3, 3] = [rng.uniform(-0.06, 0.06), rng.uniform(0.02, 0.08), rng.uniform(0.4, 0.55)]
    world_from_obj = world_from_camera @ cam_from_obj
    r = models.radius(obj)
    centre = world_from_obj[:3, 3] + world_from_obj[:3, :3] @ np.array([0, 0.5 * height, 0])
    side = world_from_camera[:3, 0]
    boxes = []
    # Boxes are given by centre and half extents (world axes).
    for s in (-1, 1):
        boxes.append((centre + side * s * (r + 0.006), np.array([0.005, 0.01, 0.03])))
    boxes.append((centre + np.array([0, 0, 0.04]) + world_from_camera[:3, 2] * (r + 0.03), np.array([r + 0.012, 0.015, 0.012])))
    return placed(obj, world_from_obj), boxes


def mesh_file(work, obj, models):
    path = os.path.join(work, f"obj_{obj}.ply")
    if not os.path.exists(path):
        import trimesh
        v, f = models.mesh[obj]
        trimesh.Trimesh(v, f, process=False).export(path)
    return path


def table_bsdf(mi, pattern):
    """The table top's BSDF: the project's uniform wood, or a checkerboard of wood and
    cream squares 5 cm wide (the cube's faces each map [0,1]^2, and Mitsuba's checkerboard
    has two squares per unit of uv)."""
    wood = {"type": "rgb", "value": [0.55, 0.42, 0.3]}
    if pattern == "plain":
        return {"type": "diffuse", "reflectance": wood}
    squares = [2 * TABLE_HALF[0] / 0.05, 2 * TABLE_HALF[1] / 0.05]
    return {"type": "diffuse", "reflectance": {
        "type": "checkerboard", "color0": wood, "color1": {"type": "rgb", "value": [0.85, 0.82, 0.74]},
        "to_uv": mi.ScalarTransform4f().scale([squares[0] / 2, squares[1] / 2, 1.0])}}


def scene_dict(mi, models, work, objects, boxes, world_from_camera, k, size, spp, seed, h, with_glass=True, aov=False,
               table="plain"):
    w, hgt = size
    to_world = world_from_camera @ np.diag([-1.0, -1.0, 1.0, 1.0])
    fov = math.degrees(2 * math.atan(w / (2 * k[0])))
    d = {
        "type": "scene",
        "sensor": {
            "type": "perspective", "fov": fov, "fov_axis": "x", "near_clip": 1e-4, "far_clip": 100.0,
            "to_world": mi.ScalarTransform4f(to_world.tolist()),
            "film": {"type": "hdrfilm", "width": w, "height": hgt, "rfilter": {"type": "box"},
                     "pixel_format": "rgb", "component_format": "float32"},
            "sampler": ({"type": "stratified", "sample_count": 1, "jitter": False} if aov
                        else {"type": "independent", "sample_count": spp, "seed": seed}),
        },
        "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [0.35, 0.38, 0.42]}},
        "light": {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().translate([0.2, 0.3, 2.4]) @ mi.ScalarTransform4f().scale([0.6, 0.6, 1.0]) @ mi.ScalarTransform4f().rotate([1, 0, 0], 180),
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [9.0, 8.6, 8.0]}},
        },
        "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale([4, 4, 1]),
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.28, 0.25]}}},
        "table": {"type": "cube",
                  "to_world": mi.ScalarTransform4f().translate([0, 0, h - 0.02]) @ mi.ScalarTransform4f().scale([TABLE_HALF[0], TABLE_HALF[1], 0.02]),
                  "bsdf": table_bsdf(mi, table)},
        "wall": {"type": "rectangle",
                 "to_world": mi.ScalarTransform4f().translate([1.6, 0, 1.5]) @ mi.ScalarTransform4f().rotate([0, 1, 0], -90) @ mi.ScalarTransform4f().scale([3, 2, 1]),
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.7, 0.7, 0.68]}}},
    }
    for i, p in enumerate(objects):
        glass = models.is_glass(p["obj"])
        if glass and not with_glass:
            continue
        bsdf = ({"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0} if glass
                else {"type": "diffuse", "reflectance": {"type": "rgb", "value": models.color(p["obj"])}})
        d[f"object{i}"] = {"type": "ply", "filename": mesh_file(work, p["obj"], models), "face_normals": True,
                           "to_world": mi.ScalarTransform4f(p["world_from_model"].tolist()), "bsdf": bsdf}
    for j, (c, half) in enumerate(boxes):
        d[f"gripper{j}"] = {"type": "cube", "to_world": mi.ScalarTransform4f().translate(c.tolist()) @ mi.ScalarTransform4f().scale((half / 1.0).tolist()),
                            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.15, 0.15, 0.17]}}}
    return d


def render_geometry(mi, desc, world_from_camera):
    """Camera z (m, 0 = miss), the shape id of the first hit, |cos incidence|."""
    desc = dict(desc)
    desc["integrator"] = {"type": "aov", "aovs": "dd:depth,pp:position,nn:sh_normal,si:shape_index"}
    scene = mi.load_dict(desc, optimize=False)
    a = np.array(mi.render(scene))
    dist, pos, nrm, si = a[:, :, 0], a[:, :, 1:4], a[:, :, 4:7], a[:, :, 7]
    eye, fwd = world_from_camera[:3, 3], world_from_camera[:3, 2]
    hit = dist > 0
    z = np.where(hit, (pos - eye) @ fwd, 0.0)
    ray = pos - eye
    ray /= np.maximum(np.linalg.norm(ray, axis=-1, keepdims=True), 1e-9)
    cos = np.abs(np.sum(ray * nrm, axis=-1))
    ids = [str(s.id()) for s in scene.shapes()]
    slot = np.clip(np.rint(si).astype(np.int64) - 1, 0, len(ids) - 1)
    names = np.where(hit, np.array(ids, dtype=object)[slot], "")
    return z, names, cos


def bbox(mask):
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return [-1, -1, 0, 0]
    return [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]


def narrative(models, condition, objects):
    names = [models.classes[str(o)]["class"] for o in objects]
    lab = any(models.is_glass(o) for o in objects) and condition in ("transparent", "in_gripper")
    lines = ["A robot is in the laboratory and this robot observes the table." if lab
             else "The robot looks at the table."]
    held = objects[0] if condition == "in_gripper" else None
    for o, n in zip(objects, names):
        if o == held:
            lines.append(f"The robot holds the {n}.")
        else:
            art = "An" if n[0] in "aeiou" else "A"
            lines.append(f"{art} {n} is on the table.")
    return " ".join(lines) + "\n"


def write_json(path, value):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(value, f, indent=1)
    os.replace(tmp, path)


def make_scene(mi, models, out, work, scene_id, condition, rng, a):
    pool = GLASS_POOL if condition == "transparent" else OPAQUE_POOL
    n = {"opaque_clutter": 4, "transparent": 3, "occlusion": 3, "rgb_only": 3, "in_gripper": 2}[condition]
    names = list(rng.choice(pool, size=n, replace=False))
    if condition == "occlusion":
        target, occluder = str(rng.choice(OCCLUSION_TARGETS)), str(rng.choice(OCCLUDERS))
        rest = [c for c in OPAQUE_POOL if c not in (target, occluder)]
        names = [target, occluder, str(rng.choice(rest))]
    if condition == "in_gripper":
        names[0] = str(rng.choice(["medium rinse fluid bottle", "beaker", "mug", "carton"]))
    if condition == "transparent":
        names.append(str(rng.choice(OPAQUE_POOL)))
    objects = [models.by_class[c] for c in names]
    folder = os.path.join(out, f"{scene_id:06d}")
    for sub in ("rgb", "depth"):
        os.makedirs(os.path.join(folder, sub), exist_ok=True)
    gt, cams, infos = {}, {}, {}
    w, hgt = a.width, a.height
    f = 0.5 * w / math.tan(math.radians(29.0))
    k = [f, 0.0, (w - 1) / 2.0, 0.0, f, (hgt - 1) / 2.0, 0.0, 0.0, 1.0]
    for im in range(a.images_per_scene):
        for _ in range(200):
            h = rng.uniform(0.70, 0.90)
            eye = np.array([-0.85 + rng.uniform(-0.1, 0.1), rng.uniform(-0.15, 0.15), h + rng.uniform(0.5, 0.7)])
            target = np.array([rng.uniform(-0.05, 0.15), rng.uniform(-0.1, 0.1), h])
            wfc = look_at_cv(eye, target)
            boxes = []
            if condition == "in_gripper":
                held, boxes = gripper_hold(rng, models, objects[0], wfc)
                rest = layout(rng, models, "opaque_clutter", h, eye, objects[1:])
                placed_objs = None if rest is None else [held] + rest
            else:
                placed_objs = layout(rng, models, condition, h, eye, objects)
            if placed_objs is None:
                continue
            desc = scene_dict(mi, models, work, placed_objs, boxes, wfc, k, (w, hgt), a.spp, a.seed * 1000 + scene_id * 10 + im, h, aov=True)
            z, names_hit, cos = render_geometry(mi, desc, wfc)
            masks = []
            for i, p in enumerate(placed_objs):
                alone = scene_dict(mi, models, work, [p], [], wfc, k, (w, hgt), 1, 0, h, aov=True)
                for key in ("table", "floor", "wall"):
                    alone.pop(key)
                za, na, _ = render_geometry(mi, alone, wfc)
                full = na != ""
                visible = names_hit == f"object{i}"
                masks.append((full, visible))
            fractions = [v.sum() / max(fm.sum(), 1) for fm, v in masks]
            if condition == "occlusion" and not (0.3 <= fractions[0] <= 0.7):
                continue
            if all(fm.sum() > 50 for fm, _ in masks):
                break
        else:
            raise SystemExit(f"scene {scene_id} ({condition}): no layout fits after 200 tries")
        # Depth behind glass: the same view without the glass objects.
        no_glass = scene_dict(mi, models, work, placed_objs, boxes, wfc, k, (w, hgt), 1, 0, h, with_glass=False, aov=True)
        z_behind, _, _ = render_geometry(mi, no_glass, wfc)
        glass_hit = np.zeros_like(z, dtype=bool)
        for i, p in enumerate(placed_objs):
            if models.is_glass(p["obj"]):
                glass_hit |= names_hit == f"object{i}"
        # RGB: the path tracer.
        desc = scene_dict(mi, models, work, placed_objs, boxes, wfc, k, (w, hgt), a.spp, a.seed * 1000 + scene_id * 10 + im, h, table=a.table)
        desc["integrator"] = {"type": "path", "max_depth": 16}
        rgb = mi.render(mi.load_dict(desc, optimize=False))
        png = mi.Bitmap(rgb, mi.Bitmap.PixelFormat.RGB).convert(
            mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True)
        rgb_path = os.path.join(folder, "rgb", f"{im:06d}.png")
        png.write(rgb_path + ".tmp.png")
        os.replace(rgb_path + ".tmp.png", rgb_path)
        if condition != "rgb_only":
            raw = os.path.join(work, "sensor.exr")
            bmp = mi.Bitmap(np.stack([cos, z_behind, glass_hit.astype(np.float64), z], -1).astype(np.float32),
                            mi.Bitmap.PixelFormat.MultiChannel, ["C", "B", "T", "Z"])
            bmp.write(raw)
            subprocess.run([a.naivphys, "sensor", "depth", "--input", raw, "--out",
                            os.path.join(folder, "depth", f"{im:06d}.png"), "--seed",
                            str(a.seed * 1000 + scene_id * 10 + im), "--depth-scale", "1.0"], check=True)
        cfw = np.linalg.inv(wfc)
        # World frame of the files: z up, mm.
        cams[str(im)] = {"cam_K": k, "depth_scale": 1.0,
                         "cam_R_w2c": cfw[:3, :3].flatten().tolist(),
                         "cam_t_w2c": (cfw[:3, 3] * 1000.0).tolist()}
        gt[str(im)], infos[str(im)] = [], []
        for p, (full, vis), frac in zip(placed_objs, masks, fractions):
            cfm = cfw @ p["world_from_model"]
            gt[str(im)].append({"obj_id": p["obj"], "cam_R_m2c": cfm[:3, :3].flatten().tolist(),
                                "cam_t_m2c": (cfm[:3, 3] * 1000.0).tolist()})
            infos[str(im)].append({"visib_fract": float(frac), "px_count_all": int(full.sum()),
                                   "px_count_visib": int(vis.sum()), "bbox_obj": bbox(full), "bbox_visib": bbox(vis)})
    if condition == "rgb_only":
        shutil.rmtree(os.path.join(folder, "depth"))
    write_json(os.path.join(folder, "scene_gt.json"), gt)
    write_json(os.path.join(folder, "scene_camera.json"), cams)
    write_json(os.path.join(folder, "scene_gt_info.json"), infos)
    with open(os.path.join(folder, "narrative.acdl"), "w") as fh:
        fh.write(narrative(models, condition, objects))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models")
    ap.add_argument("out")
    ap.add_argument("--naivphys", required=True, help="the naivphys binary (for its sensor model)")
    ap.add_argument("--scenes-per-condition", type=int, default=3)
    ap.add_argument("--images-per-scene", type=int, default=4)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--table", choices=["plain", "checkerboard"], default="plain",
                    help="the table top: uniform wood, or a checkerboard of 5 cm wood and cream squares "
                         "(the layouts, cameras and ground truth stay those of the same seed)")
    a = ap.parse_args()
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    assert mi.__version__ == MITSUBA_VERSION, f"pinned to mitsuba {MITSUBA_VERSION}, found {mi.__version__}"
    rng = np.random.default_rng(a.seed)
    models = Models(a.models)
    test = os.path.join(a.out, "test")
    os.makedirs(test, exist_ok=True)
    conditions = {}
    with tempfile.TemporaryDirectory() as work:
        scene_id = 0
        for c in CONDITIONS:
            for _ in range(a.scenes_per_condition):
                print(f"scene {scene_id} ({c})", file=sys.stderr, flush=True)
                make_scene(mi, models, test, work, scene_id, c, rng, a)
                conditions[str(scene_id)] = c
                scene_id += 1
    write_json(os.path.join(a.out, "conditions.json"), conditions)
    models_out = os.path.join(a.out, "models")
    os.makedirs(models_out, exist_ok=True)
    for name in os.listdir(a.models):
        shutil.copy(os.path.join(a.models, name), os.path.join(models_out, name))


if __name__ == "__main__":
    main()
