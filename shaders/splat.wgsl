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
@group(0) @binding(13) var moved_texels: texture_storage_2d<rgba32uint, read>;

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

// The inverse of an affine map.
fn inverse_rows(m: Rows) -> Rows {
    let c0 = vec3f(m.r0.x, m.r1.x, m.r2.x);
    let c1 = vec3f(m.r0.y, m.r1.y, m.r2.y);
    let c2 = vec3f(m.r0.z, m.r1.z, m.r2.z);
    let t = vec3f(m.r0.w, m.r1.w, m.r2.w);
    let x = cross(c1, c2);
    let inv_det = 1.0 / dot(c0, x);
    let i0 = x * inv_det;
    let i1 = cross(c2, c0) * inv_det;
    let i2 = cross(c0, c1) * inv_det;
    return Rows(vec4f(i0, -dot(i0, t)), vec4f(i1, -dot(i1, t)), vec4f(i2, -dot(i2, t)));
}

// a * b for affine maps by rows.
fn compose_rows(a: Rows, b: Rows) -> Rows {
    let c0 = vec4f(b.r0.x, b.r1.x, b.r2.x, 0.0);
    let c1 = vec4f(b.r0.y, b.r1.y, b.r2.y, 0.0);
    let c2 = vec4f(b.r0.z, b.r1.z, b.r2.z, 0.0);
    let c3 = vec4f(b.r0.w, b.r1.w, b.r2.w, 1.0);
    return Rows(
        vec4f(dot(a.r0, c0), dot(a.r0, c1), dot(a.r0, c2), dot(a.r0, c3)),
        vec4f(dot(a.r1, c0), dot(a.r1, c1), dot(a.r1, c2), dot(a.r1, c3)),
        vec4f(dot(a.r2, c0), dot(a.r2, c1), dot(a.r2, c2), dot(a.r2, c3)));
}


// A triangle's vertices projected to image pixel coordinates (pixel (x, y) has its
// centre at x + 0.5), and whether all three lie in front of the camera (otherwise the
// projection says nothing and every target pixel is a candidate).
struct Projected {
    p0: vec2f,
    p1: vec2f,
    p2: vec2f,
    in_front: bool,
}

fn project_point(k: vec4f, camera_from_object: Rows, v: vec3f) -> vec3f {
    let c = apply_rows(camera_from_object, v);
    return vec3f(k.x * c.x / c.z + k.z, k.y * c.y / c.z + k.w, c.z);
}

fn project_triangle(view: View, camera_from_object: Rows, tri: Triangle) -> Projected {
    let a = project_point(view.intrinsics, camera_from_object, tri.v0);
    let b = project_point(view.intrinsics, camera_from_object, tri.v0 + tri.e1);
    let c = project_point(view.intrinsics, camera_from_object, tri.v0 + tri.e2);
    return Projected(a.xy, b.xy, c.xy, min(a.z, min(b.z, c.z)) > 1e-6);
}

// Target pixel range (inclusive, may be empty) whose centres the projected triangle may
// cover; everything when a vertex is at or behind the camera.
fn covered_range(t: Projected) -> vec4i {
    if !t.in_front {
        return vec4i(0, 0, i32(frame.roi_width) - 1, i32(frame.roi_height) - 1);
    }
    let lo = min(t.p0, min(t.p1, t.p2));
    let hi = max(t.p0, max(t.p1, t.p2));
    // Target pixel i shows the centre of image pixel roi_x + i step + step / 2.
    let origin = vec2f(f32(frame.roi_x + frame.step / 2u), f32(frame.roi_y + frame.step / 2u)) + 0.5;
    let s = f32(frame.step);
    // A hundredth of a pixel of slack: projection and ray test round differently.
    let a = ceil((lo - origin) / s - 0.01);
    let b = floor((hi - origin) / s + 0.01);
    let size = vec2f(f32(frame.roi_width), f32(frame.roi_height));
    let a_c = clamp(a, vec2f(0.0), size);
    let b_c = clamp(b, vec2f(-1.0), size - 1.0);
    return vec4i(vec2i(a_c), vec2i(b_c));
}

// Signed distance (pixels) of q from the line a -> b, positive on its left.
fn edge_distance(a: vec2f, b: vec2f, q: vec2f) -> f32 {
    let e = b - a;
    let d = q - a;
    return (e.x * d.y - e.y * d.x) / max(length(e), 1e-12);
}

// Whether the pixel centre q may be covered: inside, or within a hundredth of a pixel
// of the outline, in either winding, so that only the ray test decides on an edge.
fn may_cover(t: Projected, q: vec2f) -> bool {
    if !t.in_front {
        return true;
    }
    let d = vec3f(edge_distance(t.p0, t.p1, q), edge_distance(t.p1, t.p2, q), edge_distance(t.p2, t.p0, q));
    return all(d >= vec3f(-0.01)) || all(d <= vec3f(0.01));
}

// Splats triangle x of every moved instance of hypothesis first_image + wid.y; pass 0
// writes depths, pass 1 the id of the triangle whose depth won.
fn splat(x: u32, n: u32, id_pass: bool) {
    let view = scene_view(0);
    let camera_from_world = inverse_rows(Rows(view.world_from_camera_0, view.world_from_camera_1, view.world_from_camera_2));
    let first = (frame.first_image + n) * frame.moved_count;
    for (var m = 0u; m < frame.moved_count; m++) {
        let k = first + m;
        let mesh = mesh_record(record_texel(moved_texels, k, 3u).w);
        if x >= mesh.tri_count || (record_texel(moved_texels, k, 5u).y & INSTANCE_VISIBLE) == 0u {
            continue;
        }
        let tri = library_triangle(mesh.tri_offset + x);
        let object_from_world = record_rows(moved_texels, k);
        let world_from_object = inverse_rows(object_from_world);
        let camera_from_object = compose_rows(camera_from_world, world_from_object);
        let projected = project_triangle(view, camera_from_object, tri);
        let range = covered_range(projected);
        let id = (m << TRIANGLE_BITS) | x;
        for (var j = range.y; j <= range.w; j++) {
            for (var i = range.x; i <= range.z; i++) {
                let px = image_pixel(frame, u32(i), u32(j));
                if !may_cover(projected, vec2f(px) + 0.5) {
                    continue;
                }
                let ray = camera_ray(view, vec2f(px) + 0.5);
                let local = object_ray(object_from_world, ray);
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
        let k = (frame.first_image + t.z) * frame.moved_count + (id >> TRIANGLE_BITS);
        let tri = library_triangle(mesh_record(record_texel(moved_texels, k, 3u).w).tri_offset + (id & ((1u << TRIANGLE_BITS) - 1u)));
        atomicStore(&hit_id[out], record_texel(moved_texels, k, 5u).x);
        let object_from_world = record_rows(moved_texels, k);
        normal_out[out] = pack_normal(world_normal(object_from_world, cross(tri.e1, tri.e2)));
    }
}
