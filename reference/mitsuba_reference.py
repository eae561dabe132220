#!/usr/bin/env python3
"""Renders glTF test scenes with Mitsuba 3 (pinned: mitsuba==3.9.1, variant scalar_rgb).

The conversion keeps what naivphys renders: the same camera (pixel centres, box filter,
stratified samples at stratum centres), the same triangles (flat face normals), glass as
`dielectric` (int_ior from KHR_materials_ior, ext_ior 1.0) or `thindielectric`, and each
opaque surface as an `area` emitter of its base colour over a black BSDF, so that the
path tracer's radiance is naivphys' `unlit` mode. A `constant` emitter is the background.

Output: one EXR per scene with channels R, G, B (radiance at --spp samples), Z (camera z
depth of the pixel-centre ray, metres, 0 on a miss) and I (glTF node index + 1 of the
first hit, 0 on a miss), both from a 1-spp AOV pass.

Usage: mitsuba_reference.py SCENE.gltf OUT.exr [--width W --height H --spp N
       --background R,G,B --camera NAME --seed S]
"""
import argparse
import base64
import json
import os
import struct
import sys
import tempfile

import numpy as np

MITSUBA_VERSION = "3.9.1"


def data_of_uri(uri, base_dir):
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    with open(os.path.join(base_dir, uri), "rb") as f:
        return f.read()


def accessor_array(gltf, buffers, index):
    acc = gltf["accessors"][index]
    view = gltf["bufferViews"][acc["bufferView"]]
    comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[acc["componentType"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", 0)
    item = np.dtype(dtype).itemsize * comps
    raw = buffers[view["buffer"]]
    if stride and stride != item:
        rows = [np.frombuffer(raw, dtype, comps, start + i * stride) for i in range(acc["count"])]
        return np.array(rows)
    return np.frombuffer(raw, dtype, acc["count"] * comps, start).reshape(acc["count"], comps)


def node_matrix(node):
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.array(node.get("translation", [0, 0, 0]), dtype=np.float64)
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    s = np.array(node.get("scale", [1, 1, 1]), dtype=np.float64)
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m = np.eye(4)
    m[:3, :3] = r * s
    m[:3, 3] = t
    return m


def walk_nodes(gltf):
    """Yields (node_index, node, world_from_node) over the default scene."""
    scene = gltf["scenes"][gltf.get("scene", 0)]
    stack = [(n, np.eye(4)) for n in reversed(scene["nodes"])]
    while stack:
        i, parent = stack.pop()
        node = gltf["nodes"][i]
        world = parent @ node_matrix(node)
        yield i, node, world
        for c in reversed(node.get("children", [])):
            stack.append((c, world))


def write_ply(path, positions, faces, uvs):
    with open(path, "wb") as f:
        header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(positions)}",
                  "property float x", "property float y", "property float z"]
        if uvs is not None:
            header += ["property float u", "property float v"]
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
        f.write(("\n".join(header) + "\n").encode())
        verts = positions.astype(np.float32)
        if uvs is not None:
            verts = np.hstack([verts, uvs.astype(np.float32)])
        f.write(verts.astype("<f4").tobytes())
        rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
        rec["n"] = 3
        rec["i"] = faces
        f.write(rec.tobytes())


def convert(gltf_path, width, height, spp, background, camera_name, workdir, seed=0):
    """Returns (Mitsuba scene dict without integrator, world camera eye, forward)."""
    import mitsuba as mi
    base_dir = os.path.dirname(os.path.abspath(gltf_path))
    with open(gltf_path) as f:
        gltf = json.load(f)
    buffers = [data_of_uri(b["uri"], base_dir) for b in gltf["buffers"]]
    scene = {"type": "scene"}
    camera = None
    for idx, node, world in walk_nodes(gltf):
        if "camera" in node:
            cam = gltf["cameras"][node["camera"]]
            name = cam.get("name", node.get("name"))
            if camera is None and (camera_name is None or camera_name == name):
                camera = (cam, world)
        if "mesh" not in node:
            continue
        for p, prim in enumerate(gltf["meshes"][node["mesh"]]["primitives"]):
            if prim.get("mode", 4) != 4:
                raise SystemExit(f"{gltf_path}: node {idx}: only triangle primitives are supported")
            pos = accessor_array(gltf, buffers, prim["attributes"]["POSITION"]).astype(np.float64)
            faces = accessor_array(gltf, buffers, prim["indices"]).reshape(-1, 3).astype(np.int32)
            uvs = None
            if "TEXCOORD_0" in prim["attributes"]:
                uvs = accessor_array(gltf, buffers, prim["attributes"]["TEXCOORD_0"]).copy()
                # Mitsuba looks textures up with v pointing up the image; glTF's v points down.
                uvs[:, 1] = 1.0 - uvs[:, 1]
            world_pos = (world[:3, :3] @ pos.T).T + world[:3, 3]
            if np.linalg.det(world[:3, :3]) < 0:
                faces = faces[:, ::-1]
            ply = os.path.join(workdir, f"node{idx}_{p}.ply")
            write_ply(ply, world_pos, faces, uvs)
            mat = gltf["materials"][prim["material"]]
            ext = mat.get("extensions", {})
            shape = {"type": "ply", "filename": ply, "face_normals": True, "id": f"node{idx}"}
            if "KHR_materials_transmission" in ext:
                ior = ext.get("KHR_materials_ior", {}).get("ior", 1.5)
                volume = ext.get("KHR_materials_volume", {})
                if volume.get("thicknessFactor", 0.0) > 0.0:
                    shape["bsdf"] = {"type": "dielectric", "int_ior": ior, "ext_ior": 1.0}
                else:
                    shape["bsdf"] = {"type": "thindielectric", "int_ior": ior, "ext_ior": 1.0}
            else:
                pbr = mat.get("pbrMetallicRoughness", {})
                color = pbr.get("baseColorFactor", [1, 1, 1, 1])[:3]
                radiance = {"type": "rgb", "value": color}
                if "baseColorTexture" in pbr:
                    if any(abs(c - 1.0) > 1e-6 for c in color):
                        raise SystemExit(f"{gltf_path}: textures with a colour factor other than 1 are not converted")
                    tex = gltf["textures"][pbr["baseColorTexture"]["index"]]
                    img = gltf["images"][tex["source"]]
                    png = os.path.join(workdir, f"image{tex['source']}.png")
                    with open(png, "wb") as f:
                        f.write(data_of_uri(img["uri"], base_dir))
                    radiance = {"type": "bitmap", "filename": png, "filter_type": "nearest", "wrap_mode": "repeat"}
                shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}
                shape["emitter"] = {"type": "area", "radiance": radiance}
            scene[f"node{idx}_{p}"] = shape
    if camera is None:
        raise SystemExit(f"{gltf_path}: no camera" + (f" named {camera_name}" if camera_name else ""))
    cam, world = camera
    persp = cam["perspective"]
    yfov = np.degrees(persp["yfov"])
    # glTF cameras look down -Z with +X right; Mitsuba's look down +Z with +X left.
    to_world = world @ np.diag([-1.0, 1.0, -1.0, 1.0])
    scene["sensor"] = {
        "type": "perspective", "fov": float(yfov), "fov_axis": "y", "near_clip": 1e-4, "far_clip": 1e4,
        "to_world": mi.ScalarTransform4f(to_world.tolist()),
        "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
                 "pixel_format": "rgb", "component_format": "float32"},
        "sampler": {"type": "stratified", "sample_count": spp, "jitter": False, "seed": seed},
    }
    if any(c > 0 for c in background):
        scene["background"] = {"type": "constant", "radiance": {"type": "rgb", "value": list(background)}}
    eye = world[:3, 3]
    forward = -world[:3, 2] / np.linalg.norm(world[:3, 2])
    return scene, eye, forward


def render_reference(gltf_path, out_path, width, height, spp, background, camera_name=None, seed=0):
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    assert mi.__version__ == MITSUBA_VERSION, f"references are pinned to mitsuba {MITSUBA_VERSION}, found {mi.__version__}"
    with tempfile.TemporaryDirectory() as work:
        desc, eye, forward = convert(gltf_path, width, height, spp, background, camera_name, work, seed)
        desc["integrator"] = {"type": "path", "max_depth": 64}
        rgb = np.array(mi.render(mi.load_dict(desc, optimize=False)))[:, :, :3]
        desc, eye, forward = convert(gltf_path, width, height, 1, background, camera_name, work)
        desc["integrator"] = {"type": "aov", "aovs": "dd:depth,pp:position,si:shape_index"}
        aov_scene = mi.load_dict(desc, optimize=False)
        bmp = mi.render(aov_scene)
        names = [str(s.id()) for s in aov_scene.shapes()]
        aov = np.array(bmp)
        # mi.render returns the AOVs in the order requested (dd, pp.xyz, si). shape_index is
        # 1 + the shape's position in scene.shapes() of this load (checked: a known pixel).
        dist, pos, shape_index = aov[:, :, 0], aov[:, :, 1:4], aov[:, :, 4]
        hit = dist > 0
        z = np.where(hit, (pos - eye) @ forward, 0.0)
        node_of_shape = np.array([int(n[4:]) + 1 for n in names], dtype=np.float64)
        slot = np.clip(np.rint(shape_index).astype(np.int64) - 1, 0, len(names) - 1)
        ids = np.where(hit, node_of_shape[slot], 0.0)
    channels = {"R": rgb[:, :, 0], "G": rgb[:, :, 1], "B": rgb[:, :, 2], "Z": z, "I": ids}
    write_exr(out_path, channels)


def write_exr(path, channels):
    import mitsuba as mi
    names = sorted(channels)
    stack = np.stack([channels[n].astype(np.float32) for n in names], axis=-1)
    bmp = mi.Bitmap(stack, mi.Bitmap.PixelFormat.MultiChannel, names)
    tmp = path + ".tmp.exr"
    bmp.write(tmp)
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--background", default="0,0,0")
    ap.add_argument("--camera", default=None)
    ap.add_argument("--seed", type=int, default=0, help="sampler seed (the committed references use 0)")
    a = ap.parse_args()
    bg = [float(x) for x in a.background.split(",")]
    render_reference(a.scene, a.out, a.width, a.height, a.spp, bg, a.camera, a.seed)


if __name__ == "__main__":
    sys.exit(main())
