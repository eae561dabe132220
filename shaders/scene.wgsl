// The scene a ray is cast into, shared by every kernel that traces: the mesh library
// (obvhs BVH2 per mesh, triangles in leaf order), instances, and per view a top-level
// BVH over its instances. Concatenated after geometry.wgsl by the host; the bindings
// 1..6 of group 0 are the same in every pipeline that includes it.
//
// Frames: world is glTF's (+Y up, metres); cameras are OpenCV (x right, y down, z
// forward); a primary ray's direction has camera z = 1, so its hit t is camera depth.

struct BvhNode {
    lo: vec3f,
    prim_count: u32,       // 0: inner node, children at first_index and first_index + 1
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

@group(0) @binding(1) var<storage, read> nodes: array<BvhNode>;
@group(0) @binding(2) var<storage, read> triangles: array<Triangle>;
@group(0) @binding(3) var<storage, read> meshes: array<MeshRecord>;
@group(0) @binding(4) var<storage, read> instances: array<Instance>;
@group(0) @binding(5) var<storage, read> tlas_nodes: array<BvhNode>;
@group(0) @binding(6) var<storage, read> views: array<View>;

const NO_HIT: u32 = 0xffffffffu;
const INSTANCE_VISIBLE: u32 = 1u;
const INSTANCE_DIELECTRIC: u32 = 2u;
// Both levels are built so that this suffices: obvhs BLAS (checked on the host) and a
// median-split TLAS of depth log2(instances).
const STACK_SIZE: u32 = 32u;

struct Hit {
    t: f32,
    u: f32,
    v: f32,
    instance: u32,
    triangle: u32,
}

fn object_point(inst: Instance, p: vec3f) -> vec3f {
    let q = vec4f(p, 1.0);
    return vec3f(dot(inst.object_from_world_0, q), dot(inst.object_from_world_1, q), dot(inst.object_from_world_2, q));
}

fn object_vector(inst: Instance, d: vec3f) -> vec3f {
    return vec3f(dot(inst.object_from_world_0.xyz, d), dot(inst.object_from_world_1.xyz, d), dot(inst.object_from_world_2.xyz, d));
}

// Normals map by the transpose of object_from_world's linear part.
fn world_normal(inst: Instance, n: vec3f) -> vec3f {
    return normalize(inst.object_from_world_0.xyz * n.x + inst.object_from_world_1.xyz * n.y + inst.object_from_world_2.xyz * n.z);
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

// Closest hit inside one mesh BVH, object-space ray; updates best when closer. Children
// are visited nearer first; a deferred child remembers its entry distance and is
// dropped when popped behind a hit found since.
fn traverse_mesh(ray: Ray, mesh: MeshRecord, instance: u32, best: ptr<function, Hit>) {
    let inv_dir = safe_inverse(ray.dir);
    var stack: array<u32, STACK_SIZE>;
    var stack_t: array<f32, STACK_SIZE>;
    var sp = 0u;
    var node_index = 0u;
    loop {
        let node = nodes[mesh.node_offset + node_index];
        var descend = false;
        if node.prim_count > 0u {
            for (var k = 0u; k < node.prim_count; k++) {
                let tri_index = mesh.tri_offset + node.first_index + k;
                let tri = triangles[tri_index];
                let h = intersect_triangle(ray, tri.v0, tri.e1, tri.e2, (*best).t);
                if h.x > 0.0 {
                    *best = Hit(h.x, h.y, h.z, instance, tri_index);
                }
            }
        } else {
            let a = node.first_index;
            let na = nodes[mesh.node_offset + a];
            let nb = nodes[mesh.node_offset + a + 1u];
            let ta = intersect_aabb(ray.origin, inv_dir, na.lo, na.hi, (*best).t);
            let tb = intersect_aabb(ray.origin, inv_dir, nb.lo, nb.hi, (*best).t);
            let hit_a = ta >= 0.0;
            let hit_b = tb >= 0.0;
            if hit_a && hit_b {
                let near_first = ta <= tb;
                if sp < STACK_SIZE {
                    stack[sp] = select(a, a + 1u, near_first);
                    stack_t[sp] = max(ta, tb);
                    sp++;
                }
                node_index = select(a + 1u, a, near_first);
                descend = true;
            } else if hit_a || hit_b {
                node_index = select(a + 1u, a, hit_a);
                descend = true;
            }
        }
        while !descend && sp > 0u {
            sp--;
            if stack_t[sp] < (*best).t {
                node_index = stack[sp];
                descend = true;
            }
        }
        if !descend {
            break;
        }
    }
}

// Ray against one instance: world box cull, then its mesh in object space.
fn intersect_instance(ray: Ray, inv_dir: vec3f, i: u32, skip_dielectrics: bool, best: ptr<function, Hit>) {
    let inst = instances[i];
    let skipped = (inst.flags & INSTANCE_VISIBLE) == 0u || (skip_dielectrics && (inst.flags & INSTANCE_DIELECTRIC) != 0u);
    if !skipped && intersect_aabb(ray.origin, inv_dir, inst.world_lo, inst.world_hi, (*best).t) >= 0.0 {
        let local = Ray(object_point(inst, ray.origin), object_vector(inst, ray.dir));
        traverse_mesh(local, meshes[inst.mesh], i, best);
    }
}

// Closest hit among the view's visible instances through its top-level BVH;
// skip_dielectrics serves shadow rays.
fn intersect_view(view: View, ray: Ray, t_max: f32, skip_dielectrics: bool) -> Hit {
    var best = Hit(t_max, 0.0, 0.0, NO_HIT, 0u);
    if view.tlas_count == 0u {
        return best;
    }
    let inv_dir = safe_inverse(ray.dir);
    var stack: array<u32, STACK_SIZE>;
    var stack_t: array<f32, STACK_SIZE>;
    var sp = 0u;
    var node_index = 0u;
    let root = tlas_nodes[view.tlas_offset];
    if intersect_aabb(ray.origin, inv_dir, root.lo, root.hi, t_max) < 0.0 {
        return best;
    }
    loop {
        let node = tlas_nodes[view.tlas_offset + node_index];
        var descend = false;
        if node.prim_count > 0u {
            for (var k = 0u; k < node.prim_count; k++) {
                intersect_instance(ray, inv_dir, view.instance_offset + node.first_index + k, skip_dielectrics, &best);
            }
        } else {
            let a = node.first_index;
            let na = tlas_nodes[view.tlas_offset + a];
            let nb = tlas_nodes[view.tlas_offset + a + 1u];
            let ta = intersect_aabb(ray.origin, inv_dir, na.lo, na.hi, best.t);
            let tb = intersect_aabb(ray.origin, inv_dir, nb.lo, nb.hi, best.t);
            let hit_a = ta >= 0.0;
            let hit_b = tb >= 0.0;
            if hit_a && hit_b {
                let near_first = ta <= tb;
                if sp < STACK_SIZE {
                    stack[sp] = select(a, a + 1u, near_first);
                    stack_t[sp] = max(ta, tb);
                    sp++;
                }
                node_index = select(a + 1u, a, near_first);
                descend = true;
            } else if hit_a || hit_b {
                node_index = select(a + 1u, a, hit_a);
                descend = true;
            }
        }
        while !descend && sp > 0u {
            sp--;
            if stack_t[sp] < best.t {
                node_index = stack[sp];
                descend = true;
            }
        }
        if !descend {
            break;
        }
    }
    return best;
}

fn geometric_normal(h: Hit) -> vec3f {
    let tri = triangles[h.triangle];
    return world_normal(instances[h.instance], cross(tri.e1, tri.e2));
}
