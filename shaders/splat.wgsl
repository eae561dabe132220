// Hypotheses by splatting: the same targets as render_hypotheses, but the moved
// instances' triangles go to the pixels instead of every pixel's ray walking their BVH.
// One invocation per (triangle, hypothesis) bounds the triangle's projection, and for
// every target pixel inside runs the pixel's own ray through intersect_triangle, so
// coverage and depth are exactly the ray tracer's. Depth bits order as u32 (positive
// floats), so atomicMin finds the first hit; a second pass takes the smallest
// (moved instance, triangle) id among equal depths, which keeps the result independent
// of scheduling. Concatenated after geometry.wgsl, scene.wgsl and targets.wgsl; same
// bindings as hypotheses.wgsl, with the depth and instance targets as atomics while
// splatting.

@group(0) @binding(0) var<uniform> frame: TargetFrame;
@group(0) @binding(7) var<storage, read_write> depth_bits: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read_write> hit_id: array<atomic<u32>>;
@group(0) @binding(9) var<storage, read_write> normal_out: array<u32>;
@group(0) @binding(10) var<storage, read> static_depth: array<f32>;
@group(0) @binding(11) var<storage, read> static_instance: array<u32>;
@group(0) @binding(12) var<storage, read> static_normal: array<u32>;
@group(0) @binding(13) var<storage, read> moved: array<Instance>;

const FAR: f32 = 3.4e38;
// Triangle ids carry the moved instance in their top byte.
const TRIANGLE_BITS: u32 = 24u;

// The closest hit allowed at image pixel s: no farther than the fixed scene.
fn depth_limit(s: u32) -> f32 {
    let d = static_depth[s];
    return select(FAR, d, d > 0.0);
}

@compute @workgroup_size(8, 8)
fn clear_splat(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid: vec3u) {
    let t = tile_pixel(frame, wid, lid);
    if t.x >= frame.roi_width || t.y >= frame.roi_height || t.z >= frame.image_count {
        return;
    }
    let px = image_pixel(frame, t.x, t.y);
    let out = target_index(frame, t.z, t.x, t.y);
    atomicStore(&depth_bits[out], bitcast<u32>(depth_limit(px.y * frame.width + px.x)));
    atomicStore(&hit_id[out], NO_HIT);
}

// Rows of the inverse of an affine map given by its rows.
fn inverse_rows(r0: vec4f, r1: vec4f, r2: vec4f) -> array<vec4f, 3> {
    let c0 = vec3f(r0.x, r1.x, r2.x);
    let c1 = vec3f(r0.y, r1.y, r2.y);
    let c2 = vec3f(r0.z, r1.z, r2.z);
    let t = vec3f(r0.w, r1.w, r2.w);
    let x = cross(c1, c2);
    let inv_det = 1.0 / dot(c0, x);
    let i0 = x * inv_det;
    let i1 = cross(c2, c0) * inv_det;
    let i2 = cross(c0, c1) * inv_det;
    return array<vec4f, 3>(vec4f(i0, -dot(i0, t)), vec4f(i1, -dot(i1, t)), vec4f(i2, -dot(i2, t)));
}

fn apply_rows(m: array<vec4f, 3>, p: vec3f) -> vec3f {
    let q = vec4f(p, 1.0);
    return vec3f(dot(m[0], q), dot(m[1], q), dot(m[2], q));
}

// Target pixel range (inclusive, may be empty) whose centres the triangle may cover;
// everything when a vertex is at or behind the camera.
fn covered_range(view: View, camera_from_object: array<vec4f, 3>, tri: Triangle) -> vec4i {
    let k = view.intrinsics;
    var lo = vec2f(3.4e38);
    var hi = vec2f(-3.4e38);
    let verts = array<vec3f, 3>(tri.v0, tri.v0 + tri.e1, tri.v0 + tri.e2);
    for (var v = 0u; v < 3u; v++) {
        let c = apply_rows(camera_from_object, verts[v]);
        if c.z <= 1e-6 {
            return vec4i(0, 0, i32(frame.roi_width) - 1, i32(frame.roi_height) - 1);
        }
        let p = vec2f(k.x * c.x / c.z + k.z, k.y * c.y / c.z + k.w);
        lo = min(lo, p);
        hi = max(hi, p);
    }
    // Pixel (x, y) has its centre at x + 0.5; target pixel i shows x = roi_x + i step + step / 2.
    let origin = vec2f(f32(frame.roi_x + frame.step / 2u), f32(frame.roi_y + frame.step / 2u)) + 0.5;
    let s = f32(frame.step);
    // One pixel of slack each side: projection and ray test round differently.
    let a = floor((lo - origin) / s) - 1.0;
    let b = ceil((hi - origin) / s) + 1.0;
    let size = vec2f(f32(frame.roi_width), f32(frame.roi_height));
    let a_c = clamp(a, vec2f(0.0), size);
    let b_c = clamp(b, vec2f(-1.0), size - 1.0);
    return vec4i(vec2i(a_c), vec2i(b_c));
}

// Splats triangle x of every moved instance of hypothesis first_image + wid.y; pass 0
// writes depths, pass 1 the id of the triangle whose depth won.
fn splat(x: u32, n: u32, id_pass: bool) {
    let view = views[0];
    let camera_from_world = inverse_rows(view.world_from_camera_0, view.world_from_camera_1, view.world_from_camera_2);
    let first = (frame.first_image + n) * frame.moved_count;
    for (var m = 0u; m < frame.moved_count; m++) {
        let inst = moved[first + m];
        let mesh = meshes[inst.mesh];
        if x >= mesh.tri_count || (inst.flags & INSTANCE_VISIBLE) == 0u {
            continue;
        }
        let tri = triangles[mesh.tri_offset + x];
        let world_from_object = inverse_rows(inst.object_from_world_0, inst.object_from_world_1, inst.object_from_world_2);
        // camera_from_object = camera_from_world * world_from_object, row by row.
        var camera_from_object: array<vec4f, 3>;
        for (var r = 0u; r < 3u; r++) {
            let c = camera_from_world[r];
            camera_from_object[r] = vec4f(
                c.x * world_from_object[0].xyz.x + c.y * world_from_object[1].xyz.x + c.z * world_from_object[2].xyz.x,
                c.x * world_from_object[0].xyz.y + c.y * world_from_object[1].xyz.y + c.z * world_from_object[2].xyz.y,
                c.x * world_from_object[0].xyz.z + c.y * world_from_object[1].xyz.z + c.z * world_from_object[2].xyz.z,
                c.x * world_from_object[0].w + c.y * world_from_object[1].w + c.z * world_from_object[2].w + c.w);
        }
        let range = covered_range(view, camera_from_object, tri);
        let id = (m << TRIANGLE_BITS) | x;
        for (var j = range.y; j <= range.w; j++) {
            for (var i = range.x; i <= range.z; i++) {
                let px = image_pixel(frame, u32(i), u32(j));
                let ray = camera_ray(view, vec2f(px) + 0.5);
                let local = Ray(object_point(inst, ray.origin), object_vector(inst, ray.dir));
                let h = intersect_triangle(local, tri.v0, tri.e1, tri.e2, depth_limit(px.y * frame.width + px.x));
                if h.x > 0.0 {
                    let out = target_index(frame, n, u32(i), u32(j));
                    if id_pass {
                        if bitcast<u32>(h.x) == atomicLoad(&depth_bits[out]) {
                            atomicMin(&hit_id[out], id);
                        }
                    } else {
                        atomicMin(&depth_bits[out], bitcast<u32>(h.x));
                    }
                }
            }
        }
    }
}

// Dispatched as (triangles of the largest moved mesh / 64, hypotheses).
@compute @workgroup_size(64)
fn splat_depth(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_index) li: u32) {
    if wid.y < frame.image_count {
        splat(wid.x * 64u + li, wid.y, false);
    }
}

@compute @workgroup_size(64)
fn splat_id(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_index) li: u32) {
    if wid.y < frame.image_count {
        splat(wid.x * 64u + li, wid.y, true);
    }
}

// Turns the splat buffers into the targets: depth, instance and normal of the winning
// triangle, or the static layer where no moved triangle is nearer.
@compute @workgroup_size(8, 8)
fn compose_splat(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid: vec3u) {
    let t = tile_pixel(frame, wid, lid);
    if t.x >= frame.roi_width || t.y >= frame.roi_height || t.z >= frame.image_count {
        return;
    }
    let px = image_pixel(frame, t.x, t.y);
    let s = px.y * frame.width + px.x;
    let out = target_index(frame, t.z, t.x, t.y);
    let id = atomicLoad(&hit_id[out]);
    if id == NO_HIT {
        atomicStore(&depth_bits[out], bitcast<u32>(static_depth[s]));
        atomicStore(&hit_id[out], static_instance[s]);
        normal_out[out] = static_normal[s];
    } else {
        let inst = moved[(frame.first_image + t.z) * frame.moved_count + (id >> TRIANGLE_BITS)];
        let tri = triangles[meshes[inst.mesh].tri_offset + (id & ((1u << TRIANGLE_BITS) - 1u))];
        atomicStore(&hit_id[out], inst.output_id);
        normal_out[out] = pack_normal(world_normal(inst, cross(tri.e1, tri.e2)));
    }
}
