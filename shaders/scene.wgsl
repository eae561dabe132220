// The scene a ray is cast into, shared by every kernel that traces: the mesh library
// (obvhs BVH2 per mesh, triangles in leaf order), instances, and per view a top-level
// BVH over its instances. Concatenated after geometry.wgsl by the host; the bindings
// 1..6 of group 0 are the same in every pipeline that includes it.
//
// Frames: world is glTF's (+Y up, metres); cameras are OpenCV (x right, y down, z
// forward); a primary ray's direction has camera z = 1, so its hit t is camera depth.

// A node of a threaded BVH (depth-first order). Leaf: prim_count > 0 primitives from
// first_index. Inner: prim_count 0, its first child is the next node, first_index is the
// node after its subtree.
struct BvhNode {
    lo: vec3f,
    prim_count: u32,
    hi: vec3f,
    first_index: u32,
}

// Triangle in object space; texture coordinates packed as two f16 in the w slots.
struct Triangle {
    v0: vec3f,
    uv0: u32,
    e1: vec3f,
    uv1: u32,
    e2: vec3f,
    uv2: u32,
}

struct MeshRecord {
    node_offset: u32,
    tri_offset: u32,
    node_count: u32,
    tri_count: u32,
}

struct Instance {
    object_from_world_0: vec4f,
    object_from_world_1: vec4f,
    object_from_world_2: vec4f,
    world_lo: vec3f,
    mesh: u32,
    world_hi: vec3f,
    material: u32,
    output_id: u32,        // glTF node + 1
    flags: u32,            // INSTANCE_VISIBLE | INSTANCE_DIELECTRIC
    pad0: u32,
    pad1: u32,
}

// One camera's view of one scene: its instances (in its top-level BVH's leaf order) and
// that BVH's nodes. Leaves index instances relative to instance_offset.
struct View {
    world_from_camera_0: vec4f,
    world_from_camera_1: vec4f,
    world_from_camera_2: vec4f,
    intrinsics: vec4f,     // fx, fy, cx, cy
    instance_offset: u32,
    instance_count: u32,
    tlas_offset: u32,
    tlas_count: u32,       // 0: nothing visible
}

// Nodes (2 texels each), triangles (3), mesh records (1), instances (6), top-level nodes
// (2) and views (5) are texel textures 4096 wide (`render/mesh_library.rs`, TexelTexture): lavapipe gathers a texel
// for all lanes at once but loads a storage buffer lane by lane. Storage textures, not
// sampled ones: a sampled load's mip level costs lavapipe a level, size and offset per lane.
@group(0) @binding(1) var node_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(2) var triangle_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(3) var mesh_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(4) var instance_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(5) var tlas_texels: texture_storage_2d<rgba32uint, read>;
@group(0) @binding(6) var view_texels: texture_storage_2d<rgba32uint, read>;

fn library_texel(t: texture_storage_2d<rgba32uint, read>, i: u32) -> vec4u {
    return textureLoad(t, vec2u(i & 4095u, i >> 12u));
}

fn texel_node(t: texture_storage_2d<rgba32uint, read>, i: u32) -> BvhNode {
    let a = library_texel(t, 2u * i);
    let b = library_texel(t, 2u * i + 1u);
    return BvhNode(bitcast<vec3f>(a.xyz), a.w, bitcast<vec3f>(b.xyz), b.w);
}

fn bvh_node(i: u32) -> BvhNode {
    return texel_node(node_texels, i);
}

// Texel k of instance record i of `t`: 0..2 the rows of object_from_world, 3 (world_lo,
// mesh), 4 (world_hi, material), 5 (output_id, flags, pad, pad).
fn record_texel(t: texture_storage_2d<rgba32uint, read>, i: u32, k: u32) -> vec4u {
    return library_texel(t, 6u * i + k);
}

fn record_rows(t: texture_storage_2d<rgba32uint, read>, i: u32) -> Rows {
    return Rows(bitcast<vec4f>(record_texel(t, i, 0u)), bitcast<vec4f>(record_texel(t, i, 1u)), bitcast<vec4f>(record_texel(t, i, 2u)));
}

fn instance_texel(i: u32, k: u32) -> vec4u {
    return record_texel(instance_texels, i, k);
}

fn scene_instance(i: u32) -> Instance {
    let lo = instance_texel(i, 3u);
    let hi = instance_texel(i, 4u);
    let ids = instance_texel(i, 5u);
    return Instance(bitcast<vec4f>(instance_texel(i, 0u)), bitcast<vec4f>(instance_texel(i, 1u)), bitcast<vec4f>(instance_texel(i, 2u)),
        bitcast<vec3f>(lo.xyz), lo.w, bitcast<vec3f>(hi.xyz), hi.w, ids.x, ids.y, ids.z, ids.w);
}

fn mesh_record(m: u32) -> MeshRecord {
    let r = library_texel(mesh_texels, m);
    return MeshRecord(r.x, r.y, r.z, r.w);
}

fn scene_view(i: u32) -> View {
    let ids = library_texel(view_texels, 5u * i + 4u);
    return View(bitcast<vec4f>(library_texel(view_texels, 5u * i)), bitcast<vec4f>(library_texel(view_texels, 5u * i + 1u)),
        bitcast<vec4f>(library_texel(view_texels, 5u * i + 2u)), bitcast<vec4f>(library_texel(view_texels, 5u * i + 3u)),
        ids.x, ids.y, ids.z, ids.w);
}

fn instance_output_id(i: u32) -> u32 {
    return instance_texel(i, 5u).x;
}

fn library_triangle(i: u32) -> Triangle {
    let a = library_texel(triangle_texels, 3u * i);
    let b = library_texel(triangle_texels, 3u * i + 1u);
    let c = library_texel(triangle_texels, 3u * i + 2u);
    return Triangle(bitcast<vec3f>(a.xyz), a.w, bitcast<vec3f>(b.xyz), b.w, bitcast<vec3f>(c.xyz), c.w);
}

const NO_HIT: u32 = 0xffffffffu;
const INSTANCE_VISIBLE: u32 = 1u;
const INSTANCE_DIELECTRIC: u32 = 2u;

struct Hit {
    t: f32,
    u: f32,
    v: f32,
    instance: u32,
    triangle: u32,
}

// An affine map by its rows (an instance's object_from_world). A struct, not an array:
// private arrays become per-lane gathers and scatters on SIMD drivers.
struct Rows {
    r0: vec4f,
    r1: vec4f,
    r2: vec4f,
}

fn apply_rows(m: Rows, p: vec3f) -> vec3f {
    let q = vec4f(p, 1.0);
    return vec3f(dot(m.r0, q), dot(m.r1, q), dot(m.r2, q));
}

fn object_ray(object_from_world: Rows, ray: Ray) -> Ray {
    let m = object_from_world;
    return Ray(apply_rows(m, ray.origin), vec3f(dot(m.r0.xyz, ray.dir), dot(m.r1.xyz, ray.dir), dot(m.r2.xyz, ray.dir)));
}

// Normals map by the transpose of object_from_world's linear part.
fn world_normal(object_from_world: Rows, n: vec3f) -> vec3f {
    let m = object_from_world;
    return normalize(m.r0.xyz * n.x + m.r1.xyz * n.y + m.r2.xyz * n.z);
}

fn instance_rows(i: u32) -> Rows {
    return record_rows(instance_texels, i);
}

fn safe_inverse(d: vec3f) -> vec3f {
    let tiny = vec3f(1e-30);
    return 1.0 / select(d, select(tiny, -tiny, d < vec3f(0.0)), abs(d) < tiny);
}

fn camera_ray(view: View, px: vec2f) -> Ray {
    let k = view.intrinsics;
    let d_cam = vec3f((px.x - k.z) / k.x, (px.y - k.w) / k.y, 1.0);
    let r0 = view.world_from_camera_0;
    let r1 = view.world_from_camera_1;
    let r2 = view.world_from_camera_2;
    let dir = vec3f(dot(r0.xyz, d_cam), dot(r1.xyz, d_cam), dot(r2.xyz, d_cam));
    return Ray(vec3f(r0.w, r1.w, r2.w), dir);
}

// Closest hit inside one mesh BVH, object-space ray; updates best when closer. The BVH
// is threaded (see `render/threaded.rs`): nodes in depth-first order, an inner node's
// first child right after it and first_index its skip link past its subtree, so the walk
// needs no stack: private arrays become per-lane gathers and scatters on SIMD drivers.
fn traverse_mesh(ray: Ray, mesh: MeshRecord, instance: u32, best: ptr<function, Hit>) {
    let inv_dir = safe_inverse(ray.dir);
    var i = 0u;
    loop {
        // On to the next entered leaf, or past the last node. The lanes that find one
        // wait for the others, and then test their leaves' triangles together: a SIMD
        // driver that masks lanes instead of branching runs the triangle loop once for
        // every node iteration that holds it, whether or not a lane is at a leaf.
        var first = 0u;
        var count = 0u;
        loop {
            if i >= mesh.node_count {
                break;
            }
            let node = bvh_node(mesh.node_offset + i);
            let enter = intersect_aabb(ray.origin, inv_dir, node.lo, node.hi, (*best).t) >= 0.0;
            // Entered or a leaf: the next node in depth-first order; a missed inner node
            // skips its subtree.
            i = select(i + 1u, node.first_index, !enter && node.prim_count == 0u);
            if enter && node.prim_count > 0u {
                first = node.first_index;
                count = node.prim_count;
                break;
            }
        }
        if count == 0u {
            break;
        }
        for (var k = 0u; k < count; k++) {
            let tri_index = mesh.tri_offset + first + k;
            let tri = library_triangle(tri_index);
            let h = intersect_triangle(ray, tri.v0, tri.e1, tri.e2, (*best).t);
            if h.x > 0.0 {
                *best = Hit(h.x, h.y, h.z, instance, tri_index);
            }
        }
    }
}

// Entry distance of the ray into instance i's box (`leaf_entry` when the box is its
// leaf's, just entered), or -1 when it misses or a shadow ray skips the instance.
fn instance_entry(ray: Ray, inv_dir: vec3f, i: u32, leaf_entry: f32, boxed: bool, skip_dielectrics: bool, t_max: f32) -> f32 {
    // Every instance of a view is visible (`pack_scenes` leaves the others out), so only
    // shadow rays read the flags.
    if skip_dielectrics && (instance_texel(i, 5u).y & INSTANCE_DIELECTRIC) != 0u {
        return -1.0;
    }
    if !boxed {
        return leaf_entry;
    }
    return intersect_aabb(ray.origin, inv_dir, bitcast<vec3f>(instance_texel(i, 3u).xyz), bitcast<vec3f>(instance_texel(i, 4u).xyz), t_max);
}

// Instances whose boxes a ray entered, kept for after the top-level walk: the eight lanes
// of a SIMD driver then walk their meshes together, where walking each when found ran
// the mesh walk once per top-level step in which any lane found one. Slots, not an array
// (private arrays become per-lane gathers); an empty slot has entry EMPTY.
const PENDING: u32 = 4u;
const EMPTY: f32 = 3.4e38;

struct Pending {
    t: vec4f,
    i: vec4u,
    count: u32,
}

fn pend(p: ptr<function, Pending>, t: f32, i: u32) {
    let slot = vec4u(0u, 1u, 2u, 3u) == vec4u((*p).count);
    (*p).t = select((*p).t, vec4f(t), slot);
    (*p).i = select((*p).i, vec4u(i), slot);
    (*p).count += 1u;
}

// Walks the pending instances' meshes nearest first, none whose box starts behind the
// closest hit so far, and empties the slots.
fn walk_pending(ray: Ray, p: ptr<function, Pending>, best: ptr<function, Hit>) {
    for (var c = 0u; c < PENDING; c++) {
        let t = (*p).t;
        let near = min(min(t.x, t.y), min(t.z, t.w));
        if near >= EMPTY || near >= (*best).t {
            break;
        }
        // The first slot holding the nearest.
        let x = t.x == near;
        let y = !x && t.y == near;
        let z = !x && !y && t.z == near;
        let slot = vec4<bool>(x, y, z, !x && !y && !z);
        let i = dot(select(vec4u(0u), (*p).i, slot), vec4u(1u));
        (*p).t = select(t, vec4f(EMPTY), slot);
        traverse_mesh(object_ray(instance_rows(i), ray), mesh_record(instance_texel(i, 3u).w), i, best);
    }
    (*p).t = vec4f(EMPTY);
    (*p).count = 0u;
}

// Closest hit among the view's visible instances through its threaded top-level BVH;
// skip_dielectrics serves shadow rays. The walk stops at a leaf that finds the pending
// slots full, walks the pending meshes, and goes on from that leaf.
fn intersect_view(view: View, ray: Ray, t_max: f32, skip_dielectrics: bool) -> Hit {
    var best = Hit(t_max, 0.0, 0.0, NO_HIT, 0u);
    let inv_dir = safe_inverse(ray.dir);
    var pending = Pending(vec4f(EMPTY), vec4u(0u), 0u);
    var i = 0u;
    loop {
        var full = false;
        loop {
            if i >= view.tlas_count || full {
                break;
            }
            let node = texel_node(tlas_texels, view.tlas_offset + i);
            let entry = intersect_aabb(ray.origin, inv_dir, node.lo, node.hi, best.t);
            let enter = entry >= 0.0;
            // A leaf that might not fit waits for the pending meshes.
            full = enter && node.prim_count > 0u && pending.count + node.prim_count > PENDING;
            if enter && node.prim_count > 0u && !full {
                // A lone instance's box is the leaf's, just entered.
                let boxed = node.prim_count > 1u;
                for (var k = 0u; k < node.prim_count; k++) {
                    let inst = view.instance_offset + node.first_index + k;
                    let e = instance_entry(ray, inv_dir, inst, entry, boxed, skip_dielectrics, best.t);
                    if e >= 0.0 {
                        pend(&pending, e, inst);
                    }
                }
            }
            if !full {
                i = select(i + 1u, node.first_index, !enter && node.prim_count == 0u);
            }
        }
        walk_pending(ray, &pending, &best);
        if !full {
            break;
        }
    }
    return best;
}

fn geometric_normal(h: Hit) -> vec3f {
    let tri = library_triangle(h.triangle);
    return world_normal(instance_rows(h.instance), cross(tri.e1, tri.e2));
}
