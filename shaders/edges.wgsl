// The observation's Gestalt edges and their distance map, run once per image before any
// hypothesis is scored: a colour gradient (Sobel on the blurred image, its strongest
// channel), thinned to its ridge (non-maximum suppression across the edge), kept where
// it is sure or continues a sure edge (hysteresis: good continuation through faint
// stretches such as a glass outline), joined by depth steps and the figure's outline;
// then the distance of every pixel to the nearest edge by jump flooding. Concatenated
// after targets.wgsl; the host twin of each kernel is in `perception/edges.rs`.

struct EdgeParams {
    width: u32,
    height: u32,
    jump: u32,         // jump flooding's step this pass, pixels
    by_similarity: u32, // regions: 1 joins alike neighbours only, 0 any neighbours
    high: f32,         // colour gradient of a sure edge
    low: f32,          // colour gradient a sure edge continues through
    depth_step: f32,   // a depth step between neighbours that is an edge, metres
    cap: f32,          // distances are cut here, pixels
}

const EDGE_NONE: u32 = 0u;
const EDGE_WEAK: u32 = 1u;
const EDGE_SURE: u32 = 2u;
const NO_SEED: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> edge: EdgeParams;
@group(0) @binding(25) var<storage, read> edge_colour: array<vec4f>;   // w: 1 on figure
@group(0) @binding(26) var<storage, read> edge_depth: array<f32>;      // 0: no return
@group(0) @binding(27) var<storage, read_write> edge_gradient: array<vec2f>;
@group(0) @binding(28) var<storage, read> edge_src: array<u32>;
@group(0) @binding(29) var<storage, read_write> edge_dst: array<u32>;
@group(0) @binding(30) var<storage, read_write> edge_distance: array<f32>;

fn edge_inside(x: i32, y: i32) -> bool {
    return x >= 0 && y >= 0 && x < i32(edge.width) && y < i32(edge.height);
}

fn edge_at(x: i32, y: i32) -> u32 {
    return u32(y) * edge.width + u32(x);
}

fn blurred(x: i32, y: i32) -> vec3f {
    return edge_colour[edge_at(x, y)].xyz;
}

@compute @workgroup_size(8, 8)
fn colour_gradient(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let x = i32(gid.x);
    let y = i32(gid.y);
    var g = vec2f(0.0);
    if x >= 1 && y >= 1 && x + 1 < i32(edge.width) && y + 1 < i32(edge.height) {
        let gx = (blurred(x + 1, y - 1) + blurred(x + 1, y) * 2.0 + blurred(x + 1, y + 1))
            - (blurred(x - 1, y - 1) + blurred(x - 1, y) * 2.0 + blurred(x - 1, y + 1));
        let gy = (blurred(x - 1, y + 1) + blurred(x, y + 1) * 2.0 + blurred(x + 1, y + 1))
            - (blurred(x - 1, y - 1) + blurred(x, y - 1) * 2.0 + blurred(x + 1, y - 1));
        let m = gx * gx + gy * gy;
        g = vec2f(gx.x, gy.x);
        var best = m.x;
        if m.y > best {
            g = vec2f(gx.y, gy.y);
            best = m.y;
        }
        if m.z > best {
            g = vec2f(gx.z, gy.z);
        }
    }
    edge_gradient[edge_at(x, y)] = g;
}

fn magnitude(x: i32, y: i32) -> f32 {
    if !edge_inside(x, y) {
        return 0.0;
    }
    let g = edge_gradient[edge_at(x, y)];
    return sqrt(g.x * g.x + g.y * g.y);
}

// A step to the right or lower neighbour: the figure's outline or a depth step.
fn is_step(x: i32, y: i32) -> bool {
    let i = edge_at(x, y);
    let here = edge_colour[i].w;
    let d = edge_depth[i];
    for (var k = 0; k < 2; k++) {
        let nx = x + 1 - k;
        let ny = y + k;
        if !edge_inside(nx, ny) {
            continue;
        }
        let j = edge_at(nx, ny);
        let e = edge_depth[j];
        if edge_colour[j].w != here || (d > 0.0 && e > 0.0 && abs(d - e) > edge.depth_step) {
            return true;
        }
    }
    return false;
}

@compute @workgroup_size(8, 8)
fn classify_edges(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let x = i32(gid.x);
    let y = i32(gid.y);
    let g = edge_gradient[edge_at(x, y)];
    let m = magnitude(x, y);
    // Across the edge: the gradient's direction to the nearest of 0, 45, 90, 135 degrees.
    let ax = abs(g.x);
    let ay = abs(g.y);
    var d = vec2i(1, -1);
    if ay > 2.4142135 * ax {
        d = vec2i(0, 1);
    } else if ax > 2.4142135 * ay {
        d = vec2i(1, 0);
    } else if g.x * g.y > 0.0 {
        d = vec2i(1, 1);
    }
    let ridge = m > 0.0 && m >= magnitude(x + d.x, y + d.y) && m > magnitude(x - d.x, y - d.y);
    var state = EDGE_NONE;
    if is_step(x, y) || (ridge && m > edge.high) {
        state = EDGE_SURE;
    } else if ridge && m > edge.low {
        state = EDGE_WEAK;
    }
    edge_dst[edge_at(x, y)] = state;
}

// One pass of hysteresis: a weak ridge pixel next to a sure one becomes sure.
@compute @workgroup_size(8, 8)
fn grow_edges(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let x = i32(gid.x);
    let y = i32(gid.y);
    var s = edge_src[edge_at(x, y)];
    if s == EDGE_WEAK {
        for (var k = 0; k < 9; k++) {
            let nx = x + k % 3 - 1;
            let ny = y + k / 3 - 1;
            if edge_inside(nx, ny) && edge_src[edge_at(nx, ny)] == EDGE_SURE {
                s = EDGE_SURE;
                break;
            }
        }
    }
    edge_dst[edge_at(x, y)] = s;
}

fn seed_distance2(seed: u32, x: i32, y: i32) -> i32 {
    let dx = i32(seed & 0xffffu) - x;
    let dy = i32(seed >> 16u) - y;
    return dx * dx + dy * dy;
}

@compute @workgroup_size(8, 8)
fn seed_edges(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let i = edge_at(i32(gid.x), i32(gid.y));
    edge_dst[i] = select(NO_SEED, gid.x | (gid.y << 16u), edge_src[i] == EDGE_SURE);
}

// One jump flooding pass: the nearest edge pixel known to this pixel or to the eight
// `jump` away.
@compute @workgroup_size(8, 8)
fn jump_flood(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let x = i32(gid.x);
    let y = i32(gid.y);
    let jump = i32(edge.jump);
    var best = edge_src[edge_at(x, y)];
    var best_d = 0x7fffffff;
    if best != NO_SEED {
        best_d = seed_distance2(best, x, y);
    }
    for (var k = 0; k < 9; k++) {
        let nx = x + (k % 3 - 1) * jump;
        let ny = y + (k / 3 - 1) * jump;
        if !edge_inside(nx, ny) {
            continue;
        }
        let s = edge_src[edge_at(nx, ny)];
        if s != NO_SEED {
            let d = seed_distance2(s, x, y);
            if d < best_d {
                best = s;
                best_d = d;
            }
        }
    }
    edge_dst[edge_at(x, y)] = best;
}

@compute @workgroup_size(8, 8)
fn distance_to_edge(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let x = i32(gid.x);
    let y = i32(gid.y);
    let s = edge_src[edge_at(x, y)];
    var d = edge.cap;
    if s != NO_SEED {
        d = min(sqrt(f32(seed_distance2(s, x, y))), edge.cap);
    }
    edge_distance[edge_at(x, y)] = d;
}
