// The observation's Gestalt grouping, run once per image before its edges: the parts of
// the ground (what is not figure) by proximity, whose small enclosed ones the host fills
// (closure: a pinhole or crack inside an outline, where glass shows the support through
// it, is figure), then the closed figure's parts by proximity and its regions by
// proximity and similarity (8-neighbours of like colour and, where both return one, like
// depth belong together). Each labelling gives every pixel the smallest pixel index of
// its part, by label propagation with pointer jumping. Concatenated after edges.wgsl,
// whose bindings it shares; the host twins are in `perception/regions.rs`.

const NO_REGION: u32 = 0xffffffffu;

fn is_figure(x: i32, y: i32) -> bool {
    return edge_colour[edge_at(x, y)].w > 0.5;
}

// Every pixel off the figure starts as its own part of the ground: its parts, joined by
// proximity, give the holes that closure fills.
@compute @workgroup_size(8, 8)
fn seed_ground(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let i = edge_at(i32(gid.x), i32(gid.y));
    edge_dst[i] = select(i, NO_REGION, is_figure(i32(gid.x), i32(gid.y)));
}

// Neighbours joined by similarity (with by_similarity 0, by proximity alone): colour
// within a quarter of the faint-edge gradient per channel (a Sobel ridge of `low` is a
// step of low / 8 between neighbours, so two pixels this alike lie on no edge), depth
// within the depth step where both have it.
fn alike(i: u32, j: u32) -> bool {
    if edge.by_similarity == 0u {
        return true;
    }
    let c = abs(edge_colour[i].xyz - edge_colour[j].xyz);
    let d = edge_depth[i];
    let e = edge_depth[j];
    let tolerance = 0.25 * edge.low;
    return max(c.x, max(c.y, c.z)) <= tolerance && !(d > 0.0 && e > 0.0 && abs(d - e) > edge.depth_step);
}

// Every pixel of the closed figure (src: 1, written by the host) starts as its own region.
@compute @workgroup_size(8, 8)
fn seed_regions(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    let i = edge_at(i32(gid.x), i32(gid.y));
    edge_dst[i] = select(NO_REGION, i, edge_src[i] == 1u);
}

// A pixel's label after one step: the smallest label of its alike 8-neighbours and of
// the pixels its label chain names (pointer jumping). Labels only fall and name a pixel
// of the same region, so the passes reach one fixed point, each region's smallest index.
fn joined(x: i32, y: i32) -> u32 {
    let i = edge_at(x, y);
    var best = edge_src[i];
    if best == NO_REGION {
        return best;
    }
    // A label never exceeds its pixel's index, so following labels only falls and
    // stays in the region: a few hops shortcut long chains.
    for (var hop = 0; hop < 8; hop++) {
        best = edge_src[best];
    }
    for (var k = 0; k < 9; k++) {
        let nx = x + k % 3 - 1;
        let ny = y + k / 3 - 1;
        if !edge_inside(nx, ny) {
            continue;
        }
        let j = edge_at(nx, ny);
        let l = edge_src[j];
        if l != NO_REGION && alike(i, j) {
            best = min(best, l);
        }
    }
    return best;
}

@compute @workgroup_size(8, 8)
fn join_regions(@builtin(global_invocation_id) gid: vec3u) {
    if gid.x >= edge.width || gid.y >= edge.height {
        return;
    }
    edge_dst[edge_at(i32(gid.x), i32(gid.y))] = joined(i32(gid.x), i32(gid.y));
}
