// Test kernel: evaluates the optics of optics.wgsl on a list of (cos_i, eta) pairs so
// that tests compare the shader's own math with closed forms.

@group(0) @binding(0) var<storage, read> cases: array<vec2f>;
@group(0) @binding(1) var<storage, read_write> results: array<vec4f>;

@compute @workgroup_size(64)
fn evaluate_optics(@builtin(global_invocation_id) gid: vec3u) {
    let i = gid.x;
    if i >= arrayLength(&cases) {
        return;
    }
    let cos_i = cases[i].x;
    let eta = cases[i].y;
    let n = vec3f(0.0, 0.0, 1.0);
    let d = vec3f(sqrt(max(0.0, 1.0 - cos_i * cos_i)), 0.0, -cos_i);
    let f = fresnel_dielectric(cos_i, eta);
    var cos_t = 0.0;
    var sin_t = 0.0;
    if f < 1.0 {
        let t = refract_dir(d, n, cos_i, eta);
        cos_t = -t.z;
        sin_t = t.x;
    }
    results[i] = vec4f(f, thin_slab_reflectance(cos_i, eta), cos_t, sin_t);
}
