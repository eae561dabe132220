"""The CPU baseline of the hypothesis benchmark: Open3D's RaycastingScene (Embree, all
cores) renders the same pose hypotheses of the same scene and numpy scores them as the
GPU stage does (depth agreement, free space, mask IoU inside the same region of interest).

The static scene and the moving object are two raycasting scenes; the static one is cast
once per step (every hypothesis shares the camera), the moving one for all hypotheses of
a chunk in one call with the rays moved into each hypothesis's object frame, and the
nearer hit of the two wins. Reads the JSON the Rust benchmark writes; prints JSON.
"""
import json
import sys
import time

import numpy as np
import open3d as o3d

job = json.load(open(sys.argv[1]))
w, h = job["width"], job["height"]
fx, fy, cx, cy = job["intrinsics"]
world_from_camera = np.array(job["world_from_camera"], dtype=np.float64).reshape(4, 4)
static_v = np.array(job["static_vertices"], dtype=np.float32).reshape(-1, 3)
static_t = np.array(job["static_triangles"], dtype=np.uint32).reshape(-1, 3)
moving_v = np.array(job["moving_vertices"], dtype=np.float32).reshape(-1, 3)
moving_t = np.array(job["moving_triangles"], dtype=np.uint32).reshape(-1, 3)
tol = job["tolerance"]

static = o3d.t.geometry.RaycastingScene()
static.add_triangles(o3d.core.Tensor(static_v), o3d.core.Tensor(static_t))
moving = o3d.t.geometry.RaycastingScene()
moving.add_triangles(o3d.core.Tensor(moving_v), o3d.core.Tensor(moving_t))


def camera_rays(roi):
    x0, y0, rw, rh = roi
    xs, ys = np.meshgrid(np.arange(x0, x0 + rw), np.arange(y0, y0 + rh))
    d_cam = np.stack([(xs + 0.5 - cx) / fx, (ys + 0.5 - cy) / fy, np.ones_like(xs, dtype=np.float64)], -1).reshape(-1, 3)
    d = d_cam @ world_from_camera[:3, :3].T
    o = np.broadcast_to(world_from_camera[:3, 3], d.shape)
    return np.ascontiguousarray(o), d


def depth_of(t):
    t = t.numpy()
    return np.where(np.isfinite(t), t, 0.0).astype(np.float32)


def hypothesis_depths(o, d, object_from_world):
    # Rays in each hypothesis's object frame, one call for the chunk: every ray shares
    # the camera's origin, so a hypothesis moves one point and rotates the directions
    # (one float32 matrix product for the chunk).
    k = len(object_from_world)
    r = object_from_world[:, :3, :3].astype(np.float32)
    origin = (object_from_world[:, :3, :3] @ o[0] + object_from_world[:, :3, 3]).astype(np.float32)
    rays = np.empty((k, len(d), 6), dtype=np.float32)
    rays[:, :, :3] = origin[:, None, :]
    rays[:, :, 3:] = np.matmul(d.astype(np.float32)[None, :, :], r.transpose(0, 2, 1))
    return depth_of(moving.cast_rays(o3d.core.Tensor(rays.reshape(-1, 6)))["t_hit"]).reshape(k, -1)


def score(step_poses, roi, observed):
    o, d = camera_rays(roi)
    fixed = depth_of(static.cast_rays(o3d.core.Tensor(np.concatenate([o, d], -1).astype(np.float32)))["t_hit"])
    out = []
    for first in range(0, len(step_poses), 256):
        chunk = step_poses[first:first + 256]
        m = hypothesis_depths(o, d, np.linalg.inv(chunk))
        nearer = (m > 0) & ((fixed == 0) | (m < fixed))
        dh = np.where(nearer, m, fixed)
        ob = observed[None, :]
        agree = ((dh > 0) & (ob > 0) & (np.abs(dh - ob) <= tol)).sum(1)
        free = ((dh > 0) & (ob > 0) & (dh < ob - tol)).sum(1)
        om = (ob > 0) & ((fixed == 0) | (ob < fixed - tol))
        both = (nearer & om).sum(1)
        union = nearer.sum(1) + om.sum(1) - both
        iou = np.where(union > 0, both / np.maximum(union, 1), 0.0)
        n = float(dh.shape[1])
        out.append(iou + agree / n - 2.0 * free / n)
    return np.concatenate(out)


results = []
for run in job["runs"]:
    poses = np.array(run["world_from_object"], dtype=np.float64).reshape(-1, 4, 4)
    roi = run["roi"]
    o, d = camera_rays(roi)
    # The observation: the true pose (hypothesis 0), rendered once, untimed.
    m0 = hypothesis_depths(o, d, np.linalg.inv(poses[:1]))[0]
    fixed = depth_of(static.cast_rays(o3d.core.Tensor(np.concatenate([o, d], -1).astype(np.float32)))["t_hit"])
    observed = np.where((m0 > 0) & ((fixed == 0) | (m0 < fixed)), m0, fixed)
    score(poses[:8], roi, observed)  # warm-up
    times = []
    for _ in range(job["repeats"] if len(poses) < 4096 else 1):
        t = time.perf_counter()
        s = score(poses, roi, observed)
        times.append(time.perf_counter() - t)
    times.sort()
    results.append({"k": len(poses), "roi": roi, "seconds": times[len(times) // 2], "best": int(np.argmax(s))})
print(json.dumps({"open3d": o3d.__version__, "runs": results}))
