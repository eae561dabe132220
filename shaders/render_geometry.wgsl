// render_geometry: first hit only (depth, instance, normal) of every view's ROI, no
// shading. Concatenated after geometry.wgsl, scene.wgsl and targets.wgsl. Image n of
// a dispatch is scene_view(first_image + n).

@group(0) @binding(0) var<uniform> frame: TargetFrame;
@group(0) @binding(7) var<storage, read_write> depth_out: array<f32>;
@group(0) @binding(8) var<storage, read_write> instance_out: array<u32>;
@group(0) @binding(9) var<storage, read_write> normal_out: array<u32>;

// One entry (image n of the dispatch, tile column | row << 16) per 8 x 8 tile that some
// instance may cover (`covered_tiles`), two per texel (`work_entry`); the host clears the
// other tiles. Indexed by the workgroup's place in the 2-D dispatch grid; NO_ENTRY pads
// the grid's last row.
@group(0) @binding(31) var tile_texels: texture_storage_2d<rgba32uint, read>;

@compute @workgroup_size(8, 8)
fn render_geometry(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) groups: vec3u,
    @builtin(local_invocation_index) l: u32) {
    let entry = work_entry(tile_texels, wid.y * groups.x + wid.x);
    let lane = block_lane(l);
    let t = vec3u((entry.y & 0xffffu) * TILE + lane.x, (entry.y >> 16u) * TILE + lane.y, entry.x);
    if entry.x == NO_ENTRY || t.x >= frame.roi_width || t.y >= frame.roi_height || t.z >= frame.image_count {
        return;
    }
    let view = scene_view(frame.first_image + t.z);
    let px = image_pixel(frame, t.x, t.y);
    let ray = camera_ray(view, vec2f(px) + 0.5);
    let h = intersect_view(view, ray, 3.4e38, false);
    let out = target_index(frame, t.z, t.x, t.y);
    // One store per target, not one per branch: a SIMD driver stores lane by lane, and
    // runs both branches of an if.
    let hit = h.instance != NO_HIT;
    depth_out[out] = select(0.0, h.t, hit);
    instance_out[out] = select(0u, instance_output_id(h.instance), hit);
    normal_out[out] = select(0u, pack_normal(geometric_normal(h)), hit);
}
