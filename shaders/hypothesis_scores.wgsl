// render_and_score: render_hypotheses and score_hypotheses in one kernel, for devices
// with subgroup operations. Why: lavapipe runs storage-buffer loads, stores and
// workgroup atomics lane by lane, and a workgroup barrier splits its kernel into
// coroutines; the separate kernels paid six of those loads and stores per pixel and two
// barriers per tile. Concatenated after hypotheses.wgsl.
//
// A hypothesis's counters start at what its ROI counts where it moves nothing (its depth
// the static layer's; the host writes that, `write_background_counts`). A pixel adds
// only how its counts change where a moved instance is nearer than the static layer, so
// only the 4 x 2 blocks of pixels that the hypothesis's screen rectangle (texel 5 zw of
// its moved records) overlaps are dispatched, one workgroup per entry of the host's work
// list (`render/tile_list.rs`), for all hypotheses at once. A subgroup sums the changes
// in registers and one lane adds them; u32 arithmetic wraps, so the negative changes sum
// correctly.

// Texel s holds the static layer's depth (x) and the observed depth (y) of image pixel
// s, as f32 bits (`HypothesisStage::set_observation`).
@group(0) @binding(18) var background_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(15) var<storage, read_write> counts: array<atomic<u32>>;
// (hypothesis, block column | block row << 16) per workgroup, row-major over the
// dispatch grid, two per texel (`work_entry`); NO_ENTRY pads the grid's last row.
@group(0) @binding(31) var tile_texels: texture_storage_2d<rgba32uint, read>;

const COUNTS: u32 = 8u;    // per hypothesis, as score.wgsl's

fn unpack_fields(x: u32) -> vec4u {
    return (vec4u(x) >> vec4u(0u, 8u, 16u, 24u)) & vec4u(0xffu);
}

// One-dimensional workgroups of a block's 8 pixels: naga allows subgroup_invocation_id
// only there. A workgroup of 64 dispatched for every tile cost more: a SIMD driver that
// masks lanes instead of branching runs all of it even where no lane has work.
@compute @workgroup_size(8)
fn render_and_score(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) groups: vec3u,
    @builtin(local_invocation_index) li: u32, @builtin(subgroup_invocation_id) lane: u32) {
    let entry = work_entry(tile_texels, wid.y * groups.x + wid.x);
    if entry.x == NO_ENTRY {
        return;
    }
    let hypothesis = entry.x;
    let first = hypothesis * frame.moved_count;
    let rect = record_texel(moved_texels, first, 5u).zw;
    let rect_lo = vec2u(rect.x & 0xffffu, rect.x >> 16u);
    let rect_hi = vec2u(rect.y & 0xffffu, rect.y >> 16u);
    let t = vec2u((entry.y & 0xffffu) * 4u + (li & 3u), (entry.y >> 16u) * 2u + (li >> 2u));
    var change = vec4u(0u);
    var change_both = 0u;
    if t.x < frame.roi_width && t.y < frame.roi_height && all(t.xy >= rect_lo) && all(t.xy < rect_hi) {
        let px = image_pixel(frame, t.x, t.y);
        let depths = bitcast<vec2f>(library_texel(background_texels, px.y * frame.width + px.x).xy);
        let best = moved_hit(px, hypothesis - frame.first_image, depths.x);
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
        let base = hypothesis * COUNTS;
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
