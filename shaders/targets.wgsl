// Typed render targets of the geometry kernels: per target pixel a camera depth (f32,
// metres, 0 where nothing is hit), an instance id (u32, glTF node + 1, 0 background)
// and a world normal (u32, octahedral, two snorm16), each in its own buffer so a later
// kernel binds only what it reads. Images are stored one after another, row-major
// within a region of interest (ROI): target pixel (i, j) shows image pixel
// (roi_x + i step + step / 2, roi_y + j step + step / 2), so step > 1 renders a reduced
// resolution and a full-frame image is the ROI (0, 0, width, height) at step 1.

struct TargetFrame {
    width: u32,            // full image
    height: u32,
    roi_x: u32,            // ROI origin in image pixels
    roi_y: u32,
    roi_width: u32,        // target image size in target pixels
    roi_height: u32,
    step: u32,             // image pixels per target pixel along each axis
    image_count: u32,      // target images in this dispatch
    first_image: u32,      // index of the dispatch's first image among all (views, hypotheses)
    moved_count: u32,      // instances each hypothesis moves
    tolerance: f32,        // depth agreement, metres
    tiles_x: u32,          // 8 x 8 tiles per ROI row
}

const TILE: u32 = 8u;

// A work list's padding entry (`render/tile_list.rs`).
const NO_ENTRY: u32 = 0xffffffffu;

// Entry k of a work list of (u32, u32) entries stored two per texel: a texel texture,
// not a storage buffer, which lavapipe loads lane by lane, storing each lane's word and
// reloading the vector (8 % of a geometry render).
fn work_entry(list: texture_storage_2d<rgba32uint, read>, k: u32) -> vec2u {
    let pair = library_texel(list, k >> 1u);
    return select(pair.xy, pair.zw, (k & 1u) == 1u);
}

// Image pixel shown by target pixel (i, j).
fn image_pixel(f: TargetFrame, i: u32, j: u32) -> vec2u {
    let half = f.step / 2u;
    return vec2u(min(f.roi_x + i * f.step + half, f.width - 1u), min(f.roi_y + j * f.step + half, f.height - 1u));
}

// (target pixel, image n in this dispatch) of an invocation of an 8 x 8 tile grid
// dispatched as (tiles of one ROI, images); x >= roi_width marks a helper lane.
fn tile_pixel(f: TargetFrame, wid: vec3u, lid: vec3u) -> vec3u {
    let tile = wid.x;
    let i = (tile % f.tiles_x) * TILE + lid.x;
    let j = (tile / f.tiles_x) * TILE + lid.y;
    return vec3u(i, j, wid.y);
}

// Position in its 8 x 8 tile of invocation l of a workgroup of 64: each eight
// consecutive invocations (a SIMD driver's lanes) cover a 4 x 2 block, not a row, so
// their rays are closer and walk more of the same nodes.
fn block_lane(l: u32) -> vec3u {
    let block = l >> 3u;
    return vec3u((block & 1u) * 4u + (l & 3u), (block >> 1u) * 2u + ((l >> 2u) & 1u), 0u);
}

fn target_index(f: TargetFrame, n: u32, i: u32, j: u32) -> u32 {
    return (n * f.roi_height + j) * f.roi_width + i;
}

fn oct_wrap(v: vec2f) -> vec2f {
    return (1.0 - abs(v.yx)) * select(vec2f(-1.0), vec2f(1.0), v >= vec2f(0.0));
}

fn pack_normal(n: vec3f) -> u32 {
    let p = n.xy / (abs(n.x) + abs(n.y) + abs(n.z));
    return pack2x16snorm(select(oct_wrap(p), p, n.z >= 0.0));
}

fn unpack_normal(bits: u32) -> vec3f {
    let e = unpack2x16snorm(bits);
    var n = vec3f(e, 1.0 - abs(e.x) - abs(e.y));
    let t = max(-n.z, 0.0);
    n.x += select(t, -t, n.x >= 0.0);
    n.y += select(t, -t, n.y >= 0.0);
    return normalize(n);
}

// A hypothesis pixel's score counts (see score.wgsl) from its depth d, the observed depth
// o and the static layer's depth there: agree, free space and the hypothesis and
// observed masks as 8-bit fields of x (a workgroup sums at most 64 pixels), both masks
// in y.
fn score_fields(d: f32, o: f32, fixed_depth: f32, tol: f32) -> vec2u {
    let agree = d > 0.0 && o > 0.0 && abs(d - o) <= tol;
    let free_space = d > 0.0 && o > 0.0 && d < o - tol;
    let hyp = d > 0.0 && (fixed_depth == 0.0 || d < fixed_depth - tol);
    let obs = o > 0.0 && (fixed_depth == 0.0 || o < fixed_depth - tol);
    return vec2u(u32(agree) | (u32(free_space) << 8u) | (u32(hyp) << 16u) | (u32(obs) << 24u), u32(hyp && obs));
}
