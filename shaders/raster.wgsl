// Hypotheses by rasterisation: the same targets as render_hypotheses, with the moved
// instances drawn by the device's rasteriser instead of traced. Per moved instance and
// run of hypotheses sharing its mesh, one instanced, indexed draw from the library's
// raster buffers; each hypothesis has its own tile of an atlas, and its pose record
// carries the projection into that tile. A fragment's sample point is the centre of the
// ray tracer's pixel, so coverage differs from the walk only on triangle edges. The
// fragment writes camera depth, the moved instance and the face normal (from the
// derivatives of the world position: exact for a flat triangle, and no triangle id
// needed); compose_raster merges the atlas with the static layer into the targets.
// Concatenated after geometry.wgsl, scene.wgsl and targets.wgsl.

// Per (hypothesis, moved instance): camera projection into its atlas tile, its pose,
// the tile and the eye.
struct RasterPose {
    clip_from_object: mat4x4f,
    world_from_object_0: vec4f,
    world_from_object_1: vec4f,
    world_from_object_2: vec4f,
    tile: vec4f,           // x0, y0, x1, y1 in atlas pixels
    eye: vec4f,            // camera centre, world
}

@group(0) @binding(0) var<uniform> frame: TargetFrame;
@group(0) @binding(7) var<storage, read_write> depth_out: array<f32>;
@group(0) @binding(8) var<storage, read_write> instance_out: array<u32>;
@group(0) @binding(9) var<storage, read_write> normal_out: array<u32>;
@group(0) @binding(10) var<storage, read> static_depth: array<f32>;
@group(0) @binding(11) var<storage, read> static_instance: array<u32>;
@group(0) @binding(12) var<storage, read> static_normal: array<u32>;
@group(0) @binding(13) var moved_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(17) var raster_pose_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(18) var atlas_depth: texture_2d<f32>;
@group(0) @binding(19) var atlas_moved: texture_2d<u32>;
@group(0) @binding(20) var atlas_normal: texture_2d<u32>;

// Texel k of pose record g, a RasterPose in a texel texture like the scene's records (for
// the same reason): 0..3 the columns of clip_from_object, 4..6 the rows of
// world_from_object, then the tile and the eye. Each stage fetches only the texels it uses.
fn pose_texel(g: u32, k: u32) -> vec4f {
    return bitcast<vec4f>(library_texel(raster_pose_texels, 9u * g + k));
}

const POSE_TILE: u32 = 7u;
const POSE_EYE: u32 = 8u;

// Few varyings: lavapipe sets up every one per triangle, on one thread. The fragment
// reads its tile and the eye from the pose record `pose`.
struct RasterVertex {
    @builtin(position) clip: vec4f,
    @location(0) depth: f32,
    @location(1) world: vec3f,
    @location(2) @interpolate(flat) pose: u32,
}

struct RasterTargets {
    @location(0) depth: f32,
    @location(1) moved_index: u32,
    @location(2) normal: u32,
}

// Instance k of a draw over the chunk's image_count hypotheses is moved instance
// k / image_count of hypothesis k % image_count.
@vertex
fn raster_vertex(@location(0) p: vec3f, @builtin(instance_index) k: u32) -> RasterVertex {
    let m = k / frame.image_count;
    let g = (frame.first_image + k % frame.image_count) * frame.moved_count + m;
    var out: RasterVertex;
    out.pose = g;
    if (record_texel(moved_texels, g, 5u).y & INSTANCE_VISIBLE) == 0u {
        // Behind the camera: clipped.
        out.clip = vec4f(0.0, 0.0, -1.0, 1.0);
        return out;
    }
    let q = vec4f(p, 1.0);
    out.clip = mat4x4f(pose_texel(g, 0u), pose_texel(g, 1u), pose_texel(g, 2u), pose_texel(g, 3u)) * q;
    // clip.w is the camera depth by construction; interpolated perspective-correctly.
    out.depth = out.clip.w;
    out.world = vec3f(dot(pose_texel(g, 4u), q), dot(pose_texel(g, 5u), q), dot(pose_texel(g, 6u), q));
    return out;
}

@fragment
fn raster_fragment(in: RasterVertex, @builtin(front_facing) front: bool) -> RasterTargets {
    // The walk's normal is the winding's (cross(e1, e2)): towards the eye on a front face.
    var n = normalize(cross(dpdx(in.world), dpdy(in.world)));
    n = select(-n, n, dot(n, pose_texel(in.pose, POSE_EYE).xyz - in.world) > 0.0);
    n = select(-n, n, front);
    // A triangle reaching past its tile would draw into a neighbour's.
    let tile = pose_texel(in.pose, POSE_TILE);
    if any(in.clip.xy < tile.xy) || any(in.clip.xy >= tile.zw) {
        discard;
    }
    return RasterTargets(in.depth, in.pose % frame.moved_count, pack_normal(n));
}

// Turns the atlas into the targets: what was drawn where it is nearer than the fixed
// scene, the static layer elsewhere.
@compute @workgroup_size(8, 8)
fn compose_raster(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid: vec3u) {
    let t = tile_pixel(frame, wid, lid);
    if t.x >= frame.roi_width || t.y >= frame.roi_height || t.z >= frame.image_count {
        return;
    }
    let px = image_pixel(frame, t.x, t.y);
    let s = px.y * frame.width + px.x;
    let out = target_index(frame, t.z, t.x, t.y);
    let first = (frame.first_image + t.z) * frame.moved_count;
    let at = vec2u(pose_texel(first, POSE_TILE).xy) + t.xy;
    let d = textureLoad(atlas_depth, at, 0).x;
    let fixed = static_depth[s];
    if d > 0.0 && (fixed <= 0.0 || d < fixed) {
        depth_out[out] = d;
        instance_out[out] = record_texel(moved_texels, first + textureLoad(atlas_moved, at, 0).x, 5u).x;
        normal_out[out] = textureLoad(atlas_normal, at, 0).x;
    } else {
        depth_out[out] = fixed;
        instance_out[out] = static_instance[s];
        normal_out[out] = static_normal[s];
    }
}
