// render_and_score: render_hypotheses and score_hypotheses in one kernel, for devices
// with subgroup operations. Why: lavapipe runs storage-buffer loads, stores and
// workgroup atomics lane by lane, and a workgroup barrier splits its kernel into
// coroutines; the separate kernels paid six of those loads and stores per pixel and two
// barriers per tile. Concatenated after hypotheses.wgsl.
//
// A hypothesis's counters start at what its ROI counts where it moves nothing (its depth
// the static layer's; the host writes that, `write_background_counts`). A pixel adds
// only how its counts change where a moved instance is nearer than the static layer, so
// tiles outside the hypothesis's screen rectangle (texel 5 zw of its moved records) do
// nothing. A subgroup sums the changes in registers and one lane adds them; u32
// arithmetic wraps, so the negative changes sum correctly.

// Texel s holds the static layer's depth (x) and the observed depth (y) of image pixel
// s, as f32 bits (`HypothesisStage::set_observation`).
@group(0) @binding(18) var background_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(15) var<storage, read_write> counts: array<atomic<u32>>;

const COUNTS: u32 = 8u;    // per hypothesis, as score.wgsl's

fn unpack_fields(x: u32) -> vec4u {
    return (vec4u(x) >> vec4u(0u, 8u, 16u, 24u)) & vec4u(0xffu);
}

// One-dimensional workgroups of a tile's 64 pixels, row by row: naga allows
// subgroup_invocation_id only there.
@compute @workgroup_size(64)
fn render_and_score(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_index) li: u32, @builtin(subgroup_invocation_id) lane: u32) {
    if wid.y >= frame.image_count {
        return;
    }
    let first = (frame.first_image + wid.y) * frame.moved_count;
    let rect = record_texel(moved_texels, first, 5u).zw;
    let rect_lo = vec2u(rect.x & 0xffffu, rect.x >> 16u);
    let rect_hi = vec2u(rect.y & 0xffffu, rect.y >> 16u);
    let tile = vec2u(wid.x % frame.tiles_x, wid.x / frame.tiles_x) * TILE;
    // The whole workgroup leaves together.
    if any(tile >= rect_hi) || any(tile + TILE <= rect_lo) {
        return;
    }
    let t = tile_pixel(frame, wid, vec3u(li % TILE, li / TILE, 0u));
    var change = vec4u(0u);
    var change_both = 0u;
    if t.x < frame.roi_width && t.y < frame.roi_height && all(t.xy >= rect_lo) && all(t.xy < rect_hi) {
        let px = image_pixel(frame, t.x, t.y);
        let depths = bitcast<vec2f>(library_texel(background_texels, px.y * frame.width + px.x).xy);
        let best = moved_hit(px, wid.y, depths.x);
        if best.instance != NO_HIT {
            let now = score_fields(best.t, depths.y, depths.x, frame.tolerance);
            let before = score_fields(depths.x, depths.y, depths.x, frame.tolerance);
            change = unpack_fields(now.x) - unpack_fields(before.x);
            change_both = now.y - before.y;
        }
    }
    // Every lane of the workgroup, helper lanes too, reaches the subgroup operations.
    let sum = subgroupAdd(change);
    let sum_both = subgroupAdd(change_both);
    if lane == 0u {
        let base = (frame.first_image + wid.y) * COUNTS;
        for (var c = 0u; c < 4u; c++) {
            if sum[c] != 0u {
                atomicAdd(&counts[base + c], sum[c]);
            }
        }
        if sum_both != 0u {
            atomicAdd(&counts[base + 4u], sum_both);
        }
    }
}
