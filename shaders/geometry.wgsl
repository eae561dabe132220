// Ray-primitive intersection. Directions need not be unit length: t is in units of
// the direction, which keeps t meaningful after affine instance transforms.

struct Ray {
    origin: vec3f,
    dir: vec3f,
}

// Entry distance (>= 0) of the ray into the box within [0, t_max], or -1 when it misses.
fn intersect_aabb(origin: vec3f, inv_dir: vec3f, lo: vec3f, hi: vec3f, t_max: f32) -> f32 {
    let t0 = (lo - origin) * inv_dir;
    let t1 = (hi - origin) * inv_dir;
    let first = t0 < t1;
    let a = select(t1, t0, first);
    let b = select(t0, t1, first);
    let near = later(later(a.x, a.y), later(a.z, 0.0));
    let far = sooner(sooner(b.x, b.y), sooner(b.z, t_max));
    return select(-1.0, near, near <= far);
}

// max and min by select: a SIMD driver's min and max also handle NaN, which a slab
// test never makes (safe_inverse keeps directions finite).
fn later(a: f32, b: f32) -> f32 {
    return select(b, a, a > b);
}

fn sooner(a: f32, b: f32) -> f32 {
    return select(b, a, a < b);
}

// Moller-Trumbore; returns (t, u, v) with t < 0 for a miss. Both faces are hit. No
// early exits: on a SIMD driver each is a branch on whether any lane left, and the
// arithmetic they skip is cheaper than that (the values of a hit are the same).
fn intersect_triangle(ray: Ray, v0: vec3f, e1: vec3f, e2: vec3f, t_max: f32) -> vec3f {
    let p = cross(ray.dir, e2);
    let det = dot(e1, p);
    let inv = 1.0 / det;
    let s = ray.origin - v0;
    let u = dot(s, p) * inv;
    let q = cross(s, e1);
    let v = dot(ray.dir, q) * inv;
    let t = dot(e2, q) * inv;
    let hit = det != 0.0 && u >= 0.0 && u <= 1.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < t_max;
    return select(vec3f(-1.0), vec3f(t, u, v), hit);
}
