// score_fit and finish_fit: perception's score of pose hypotheses, the log-likelihood
// ratio of the observation with the moving object against the explained world without
// it, summed over the object's visible pixels on the GPU so that only two numbers per
// hypothesis come back. Concatenated after targets.wgsl. What does not depend on the
// hypothesis (the background's likelihood, the colour and edge evidence) is prepared
// once per image and world (`FitPixel`); per pixel the kernel adds the sensor mixture
// of the hypothesis's depth and, on its outline, the edge term. Sums run along each row,
// then over the rows, in order: the same bits in every run.

struct FitPixel {
    observed: f32,       // observed depth, metres; 0: no return; < 0: no depth image
    background_ll: f32,  // log P(observed | the explained world without the object)
    behind: f32,         // depth of what a transparent object would show through
    glass_front: f32,    // depth of explained glass the hypotheses see through; 0: none
    colour: f32,         // colour evidence where the explained world shows the support
    outline: f32,        // edge evidence for an outline pixel here
    attention: f32,      // the weight of this pixel's evidence (perception::attention)
}

struct FitConstants {
    moved_node: u32,     // instance id of the moving object (glTF node + 1)
    moved_glass: u32,    // 1: the sensor sees through it
    depth_only: u32,     // 1: the ablation, +-1 by depth agreement and nothing else
    pad: u32,
    sigma0: f32,         // sensor noise sigma0 + sigma2 z^2, metres
    sigma2: f32,
    range_lo: f32,       // the sensor's range with a return, metres
    range_hi: f32,
    glass_dropout: f32,  // P(no return) on glass, on an opaque surface
    opaque_dropout: f32,
    occluded: f32,       // P(an occluder in front), P(an outlier anywhere)
    outlier: f32,
    llr_clamp: f32,      // one pixel never decides a fit
    pad1: f32,
    pad2: f32,
    pad3: f32,
}

@group(0) @binding(0) var<uniform> frame: TargetFrame;
@group(0) @binding(7) var<storage, read> depth_in: array<f32>;
@group(0) @binding(8) var<storage, read> instance_in: array<u32>;
@group(0) @binding(21) var<storage, read> pixels: array<FitPixel>;
@group(0) @binding(22) var<storage, read> fit: FitConstants;
@group(0) @binding(23) var<storage, read_write> row_sums: array<vec2f>;
@group(0) @binding(24) var<storage, read_write> fit_scores: array<vec2f>;

// log P(observed | a surface at `depth`), the perception module's PixelModel.
fn pixel_log_likelihood(observed: f32, depth: f32, transparent: bool, behind: f32) -> f32 {
    var drop = fit.opaque_dropout;
    if depth <= 0.0 {
        drop = 1.0 - fit.outlier;
    } else if transparent {
        drop = fit.glass_dropout;
    }
    if observed <= 0.0 {
        return log(drop);
    }
    let uniform_density = 1.0 / (fit.range_hi - fit.range_lo);
    let surface = select(depth, behind, transparent);
    if surface <= 0.0 {
        return log((1.0 - drop) * uniform_density);
    }
    let s = fit.sigma0 + fit.sigma2 * surface * surface;
    let z = (observed - surface) / s;
    let inlier = exp(-0.5 * z * z) / (s * 2.5066283);
    // An occluder stands anywhere between the sensor and the predicted surface.
    let occluder = select(0.0, 1.0 / max(surface - fit.range_lo, 1e-3), observed < surface - 3.0 * s);
    let valid = (1.0 - fit.occluded - fit.outlier) * inlier + fit.occluded * occluder + fit.outlier * uniform_density;
    return log((1.0 - drop) * valid);
}

fn is_moved(n: u32, i: i32, j: i32) -> bool {
    if i < 0 || j < 0 || i >= i32(frame.roi_width) || j >= i32(frame.roi_height) {
        return false;
    }
    return instance_in[target_index(frame, n, u32(i), u32(j))] == fit.moved_node;
}

// (log-likelihood ratio, 1) of a pixel the moving object covers, (0, 0) elsewhere.
fn pixel_score(t: vec3u) -> vec2f {
    let index = target_index(frame, t.z, t.x, t.y);
    if instance_in[index] != fit.moved_node {
        return vec2f(0.0);
    }
    let px = image_pixel(frame, t.x, t.y);
    let p = pixels[px.y * frame.width + px.x];
    let d = depth_in[index];
    var llr = 0.0;
    if p.observed >= 0.0 {
        if fit.depth_only != 0u {
            let s = fit.sigma0 + fit.sigma2 * d * d;
            let agree = p.observed > 0.0 && abs(p.observed - d) < 3.0 * s + 0.005;
            return vec2f(select(-1.0, 1.0, agree), 1.0);
        }
        var ll = pixel_log_likelihood(p.observed, d, fit.moved_glass != 0u, p.behind);
        if p.glass_front > 0.0 && d > p.glass_front {
            // Behind explained glass: the sensor sees the glass, or through it.
            ll = pixel_log_likelihood(p.observed, p.glass_front, true, select(d, p.behind, fit.moved_glass != 0u));
        }
        llr = clamp(ll - p.background_ll, -fit.llr_clamp, fit.llr_clamp);
    } else if fit.depth_only != 0u {
        return vec2f(0.0, 1.0);
    }
    llr += p.colour;
    let i = i32(t.x);
    let j = i32(t.y);
    let inner = is_moved(t.z, i - 1, j) && is_moved(t.z, i + 1, j) && is_moved(t.z, i, j - 1) && is_moved(t.z, i, j + 1);
    if !inner {
        // Behind explained glass the edges are the glass's: explained, they support no
        // other outline (their absence still counts against it).
        let behind_glass = p.glass_front > 0.0 && d > p.glass_front;
        llr += select(p.outline, min(p.outline, 0.0), behind_glass);
    }
    return vec2f(llr * p.attention, 1.0);
}

// One invocation per target row (of all images of the dispatch): a serial sum along the
// row needs no workgroup barrier, which lavapipe runs as a costly coroutine switch.
@compute @workgroup_size(64)
fn score_fit(@builtin(global_invocation_id) gid: vec3u) {
    let n = gid.x / frame.roi_height;
    let j = gid.x % frame.roi_height;
    if n >= frame.image_count {
        return;
    }
    var sum = vec2f(0.0);
    for (var i = 0u; i < frame.roi_width; i++) {
        sum += pixel_score(vec3u(i, j, n));
    }
    row_sums[(frame.first_image + n) * frame.roi_height + j] = sum;
}

// One invocation per hypothesis of the whole batch (image_count = all of them).
@compute @workgroup_size(64)
fn finish_fit(@builtin(global_invocation_id) gid: vec3u) {
    let k = gid.x;
    if k >= frame.image_count {
        return;
    }
    var sum = vec2f(0.0);
    for (var j = 0u; j < frame.roi_height; j++) {
        sum += row_sums[k * frame.roi_height + j];
    }
    fit_scores[k] = sum;
}
