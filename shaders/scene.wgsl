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
    // The root's box is the instance's, which the ray has entered: start at its first
    // child (a lone leaf is its own root).
    var i = select(0u, 1u, mesh.node_count > 1u);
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

// Closest hit among the view's visible instances through its threaded top-level BVH
// (leaves of one instance, near child first for the view's eye); skip_dielectrics
// serves shadow rays. Each lane goes on to the next instance whose box it enters, no
// farther than its closest hit so far; the lanes that found one wait for the others,
// and then all walk their meshes together: a SIMD driver that masks lanes instead of
// branching would otherwise run a mesh walk in every top-level step.
fn intersect_view(view: View, ray: Ray, t_max: f32, skip_dielectrics: bool) -> Hit {
    var best = Hit(t_max, 0.0, 0.0, NO_HIT, 0u);
    let inv_dir = safe_inverse(ray.dir);
    var i = 0u;
    loop {
        var found = false;
        var inst = 0u;
        loop {
            if i >= view.tlas_count {
                break;
            }
            let node = texel_node(tlas_texels, view.tlas_offset + i);
            let enter = intersect_aabb(ray.origin, inv_dir, node.lo, node.hi, best.t) >= 0.0;
            i = select(i + 1u, node.first_index, !enter && node.prim_count == 0u);
            if enter && node.prim_count > 0u {
                inst = view.instance_offset + node.first_index;
                // Only shadow rays read the flags: every instance of a view is visible
                // (`pack_scenes` leaves the others out).
                if !(skip_dielectrics && (instance_texel(inst, 5u).y & INSTANCE_DIELECTRIC) != 0u) {
                    found = true;
                    break;
                }
            }
        }
        if !found {
            break;
        }
        traverse_mesh(object_ray(instance_rows(inst), ray), mesh_record(instance_texel(inst, 3u).w), inst, &best);
    }
    return best;
}

fn geometric_normal(h: Hit) -> vec3f {
    let tri = library_triangle(h.triangle);
    return world_normal(instance_rows(h.instance), cross(tri.e1, tri.e2));
}
