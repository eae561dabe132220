"""Writes a GLB with trimesh (not with naivphys): a red box and a sphere, one camera
(with --group after the path: the sphere and a block beside it under a group node
without a mesh, and a block out of view).

Prints JSON with what an independent renderer must see: per node, the pixel that the
centre of its geometry projects to and that centre's camera depth (trimesh's own camera
model), so the test compares against trimesh's maths, not ours.
"""
import json
import sys

import numpy as np
import trimesh

out = sys.argv[1]
width, height = 320, 240
scene = trimesh.Scene()
box = trimesh.creation.box(extents=[0.2, 0.2, 0.2])
box.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(baseColorFactor=[200, 30, 30, 255]))
scene.add_geometry(box, node_name="red_box")
ball = trimesh.creation.icosphere(radius=0.1, subdivisions=3)
ball.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(baseColorFactor=[30, 200, 30, 255]))
ball_at = trimesh.transformations.translation_matrix([0.35, 0.05, 0.0])
if "--group" in sys.argv[2:]:
    # The sphere and a block beside it under a group node that holds no mesh (as
    # Blender's empties): the same world placement of the sphere.
    scene.graph.update(frame_from=scene.graph.base_frame, frame_to="ball_group", matrix=ball_at)
    scene.add_geometry(ball, node_name="sphere", parent_node_name="ball_group")
    cap = trimesh.creation.box(extents=[0.06, 0.03, 0.06])
    scene.add_geometry(cap, node_name="ball_cap", parent_node_name="ball_group", transform=trimesh.transformations.translation_matrix([0.13, 0.0, 0.0]))
    # And a block far outside the camera's view.
    far = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    scene.add_geometry(far, node_name="far_block", transform=trimesh.transformations.translation_matrix([5.0, 0.0, 0.0]))
else:
    scene.add_geometry(ball, node_name="sphere", transform=ball_at)
scene.set_camera(angles=[0.3, 0.2, 0.0], distance=1.5, center=[0.15, 0.0, 0.0], resolution=[width, height], fov=[60.0, 45.0])
with open(out, "wb") as f:
    f.write(scene.export(file_type="glb"))

cam = scene.camera
world_from_cam = scene.camera_transform  # OpenGL convention: looks down -Z, +Y up
cam_from_world = np.linalg.inv(world_from_cam)
fy = (height / 2.0) / np.tan(np.radians(cam.fov[1]) / 2.0)
fx = (width / 2.0) / np.tan(np.radians(cam.fov[0]) / 2.0)
result = {}
for name, centre in [("red_box", [0.0, 0.0, 0.0]), ("sphere", [0.35, 0.05, 0.0])]:
    p = cam_from_world @ np.array(centre + [1.0])
    z = -p[2]
    result[name] = {"u": width / 2.0 + fx * p[0] / z, "v": height / 2.0 - fy * p[1] / z, "depth_centre": z}
print(json.dumps(result))
