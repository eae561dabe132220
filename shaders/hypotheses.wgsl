// render_hypotheses: pose hypotheses of a few moved instances over one view whose other
// instances are fixed. The fixed part is rendered once (the static layer, a full-frame
// render_geometry image of the view without the moved instances); a hypothesis pixel
// traces only its moved instances, no farther than the static layer's depth there.
// Concatenated after geometry.wgsl, scene.wgsl and targets.wgsl. Image n of a dispatch
// is hypothesis first_image + n; its moved instances are
// records (first_image + n) * moved_count .. + moved_count of moved_texels.

@group(0) @binding(0) var<uniform> frame: TargetFrame;
@group(0) @binding(7) var<storage, read_write> depth_out: array<f32>;
@group(0) @binding(8) var<storage, read_write> instance_out: array<u32>;
@group(0) @binding(9) var<storage, read_write> normal_out: array<u32>;
@group(0) @binding(10) var<storage, read> static_depth: array<f32>;
@group(0) @binding(11) var<storage, read> static_instance: array<u32>;
@group(0) @binding(12) var<storage, read> static_normal: array<u32>;
@group(0) @binding(13) var moved_texels: texture_storage_2d<rgba32uint, read>;

// Ray against one moved instance (same walk as intersect_instance, other records), its
// box first: a box culls most of the ROI's rays.
fn intersect_moved(ray: Ray, inv_dir: vec3f, i: u32, best: ptr<function, Hit>) {
    let lo = record_texel(moved_texels, i, 3u);
    let visible = (record_texel(moved_texels, i, 5u).y & INSTANCE_VISIBLE) != 0u;
    if visible && intersect_aabb(ray.origin, inv_dir, bitcast<vec3f>(lo.xyz), bitcast<vec3f>(record_texel(moved_texels, i, 4u).xyz), (*best).t) >= 0.0 {
        traverse_mesh(object_ray(record_rows(moved_texels, i), ray), mesh_record(lo.w), i, best);
    }
}

fn moved_normal(h: Hit) -> vec3f {
    let tri = library_triangle(h.triangle);
    return world_normal(record_rows(moved_texels, h.instance), cross(tri.e1, tri.e2));
}

// Closest hit of image n's moved instances through image pixel px, no farther than the
// static layer's depth there (0: nothing); instance NO_HIT where none is nearer.
fn moved_hit(px: vec2u, n: u32, fixed_depth: f32) -> Hit {
    let ray = camera_ray(scene_view(0), vec2f(px) + 0.5);
    let inv_dir = safe_inverse(ray.dir);
    var best = Hit(select(3.4e38, fixed_depth, fixed_depth > 0.0), 0.0, 0.0, NO_HIT, 0u);
    let first = (frame.first_image + n) * frame.moved_count;
    for (var m = 0u; m < frame.moved_count; m++) {
        intersect_moved(ray, inv_dir, first + m, &best);
    }
    return best;
}

@compute @workgroup_size(8, 8)
fn render_hypotheses(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid: vec3u) {
    let t = tile_pixel(frame, wid, lid);
    if t.x >= frame.roi_width || t.y >= frame.roi_height || t.z >= frame.image_count {
        return;
    }
    let px = image_pixel(frame, t.x, t.y);
    let s = px.y * frame.width + px.x;
    let fixed_depth = static_depth[s];
    let best = moved_hit(px, t.z, fixed_depth);
    let out = target_index(frame, t.z, t.x, t.y);
    if best.instance == NO_HIT {
        depth_out[out] = fixed_depth;
        instance_out[out] = static_instance[s];
        normal_out[out] = static_normal[s];
    } else {
        depth_out[out] = best.t;
        instance_out[out] = record_texel(moved_texels, best.instance, 5u).x;
        normal_out[out] = pack_normal(moved_normal(best));
    }
}
