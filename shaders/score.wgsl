// score_hypotheses and finish_scores: each hypothesis's depth target against an
// observed depth image (uploaded once, full frame, 0 = no return), reduced on the GPU to
// one record per hypothesis. Concatenated after targets.wgsl. Counts are integers, so
// the reduction (workgroup atomics, then one global atomic per workgroup and counter) is
// exact and the same in any order.
//
// A target pixel counts as
// - agree: both depths present and within frame.tolerance;
// - free space: the hypothesis puts a surface more than the tolerance in front of an
//   observed one (the sensor saw through where the hypothesis says something stands);
// - hypothesis and observed masks: the hypothesis's or the observation's depth is nearer
//   than the static layer's by more than the tolerance (something that is not the fixed
//   scene stands there); the same test on both sides, so a perfect fit has IoU 1.

struct HypothesisScore {
    score: f32,            // iou + agree - FREE_SPACE_WEIGHT * free_space; higher is better
    agree: f32,            // fraction of ROI pixels
    free_space: f32,       // fraction of ROI pixels
    iou: f32,              // of the hypothesis and observed masks
}

const COUNTS: u32 = 8u;    // agree, free space, hypothesis mask, observed mask, both masks, unused
const FREE_SPACE_WEIGHT: f32 = 2.0;

@group(0) @binding(0) var<uniform> frame: TargetFrame;
@group(0) @binding(7) var<storage, read> depth_in: array<f32>;
@group(0) @binding(10) var<storage, read> static_depth: array<f32>;
@group(0) @binding(14) var<storage, read> observed_depth: array<f32>;
@group(0) @binding(15) var<storage, read_write> counts: array<atomic<u32>>;
@group(0) @binding(16) var<storage, read_write> scores: array<HypothesisScore>;

// A workgroup's counts as score_fields packs them: lavapipe runs a workgroup atomic
// lane by lane, so a pixel costs two of them instead of five.
var<workgroup> tile_counts: array<atomic<u32>, 2>;

@compute @workgroup_size(8, 8)
fn score_hypotheses(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid: vec3u, @builtin(local_invocation_index) li: u32) {
    if li < 2u {
        atomicStore(&tile_counts[li], 0u);
    }
    workgroupBarrier();
    let t = tile_pixel(frame, wid, lid);
    let inside = t.x < frame.roi_width && t.y < frame.roi_height && t.z < frame.image_count;
    if inside {
        let px = image_pixel(frame, t.x, t.y);
        let s = px.y * frame.width + px.x;
        let d = depth_in[target_index(frame, t.z, t.x, t.y)];
        let o = observed_depth[s];
        let fixed_depth = static_depth[s];
        let fields = score_fields(d, o, fixed_depth, frame.tolerance);
        if fields.x != 0u { atomicAdd(&tile_counts[0], fields.x); }
        if fields.y != 0u { atomicAdd(&tile_counts[1], 1u); }
    }
    workgroupBarrier();
    if li < 5u && wid.y < frame.image_count {
        let c = select((atomicLoad(&tile_counts[0]) >> (8u * li)) & 0xffu, atomicLoad(&tile_counts[1]), li == 4u);
        if c > 0u {
            atomicAdd(&counts[(frame.first_image + wid.y) * COUNTS + li], c);
        }
    }
}

// One invocation per hypothesis of the whole batch (image_count = all of them).
@compute @workgroup_size(64)
fn finish_scores(@builtin(global_invocation_id) gid: vec3u) {
    let k = gid.x;
    if k >= frame.image_count {
        return;
    }
    let n = f32(max(frame.roi_width * frame.roi_height, 1u));
    let agree = f32(atomicLoad(&counts[k * COUNTS])) / n;
    let free_space = f32(atomicLoad(&counts[k * COUNTS + 1u])) / n;
    let hyp = f32(atomicLoad(&counts[k * COUNTS + 2u]));
    let obs = f32(atomicLoad(&counts[k * COUNTS + 3u]));
    let both = f32(atomicLoad(&counts[k * COUNTS + 4u]));
    let union_ = hyp + obs - both;
    let iou = select(0.0, both / union_, union_ > 0.0);
    scores[k] = HypothesisScore(iou + agree - FREE_SPACE_WEIGHT * free_space, agree, free_space, iou);
}
