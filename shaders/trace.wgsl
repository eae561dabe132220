// The batch ray tracer: one invocation per pixel of every particle scene of a chunk.
// Concatenated after geometry.wgsl, scene.wgsl (frames, bindings 1..6, the two-level
// BVH walk) and optics.wgsl by the host. Glass is a deterministic tree of specular
// branches (reflection and refraction both followed, weighted by exact Fresnel), which
// is the expectation of Mitsuba's stochastic choice, without its noise.

struct Frame {
    width: u32,
    height: u32,
    spp_side: u32,
    max_bounces: u32,
    shading: u32,          // 0 unlit, 1 lambert
    scene_count: u32,      // scenes in this chunk
    pixels_per_scene: u32,
    groups_x: u32,         // workgroups along x of the 2-D dispatch
    sample_index: u32,     // which stratum this pass traces, 0 .. spp_side^2 - 1
    // Target pixel (i, j) shows image pixel (roi_x + i roi_step + roi_step / 2, and so
    // in y), as targets.wgsl's image_pixel; width and height count target pixels.
    roi_x: u32,
    roi_y: u32,
    roi_step: u32,
    background: vec4f,
    light_dir: vec4f,      // world direction towards the light, w = irradiance
    ambient: vec4f,
}

struct Material {
    base_color: vec4f,
    absorption: vec4f,     // xyz: sigma_a per metre, w: ior
    kind: u32,             // 0 opaque, 1 dielectric volume, 2 thin dielectric
    texture: u32,          // 0xffffffff: none
    pad0: u32,
    pad1: u32,
}

struct PixelOut {
    rgb_depth: vec4f,      // linear radiance, camera z in metres (0: miss)
    normal_id: vec4f,      // world normal of the first hit, bitcast instance id in w
}

@group(0) @binding(0) var<uniform> frame: Frame;
// Bindings 1..6 (library, instances, top-level BVHs, views) are declared in scene.wgsl.
// Texture t's header is texels[4t .. 4t+3] = (first texel, width, height, 0).
@group(0) @binding(7) var<storage, read> texels: array<u32>;
@group(0) @binding(8) var<storage, read> materials: array<Material>;
@group(0) @binding(9) var<storage, read_write> pixels: array<PixelOut>;
// [0] primary rays, [1] secondary rays (specular branches and shadow rays); written only
// when the pipeline overrides COUNT_RAYS, since two global atomics per pixel cost time.
@group(0) @binding(10) var<storage, read_write> ray_counts: array<atomic<u32>, 2>;
override COUNT_RAYS: bool = false;

const WORKGROUP: u32 = 64u;
const BRANCH_STACK: u32 = 16u;
const SEGMENT_BUDGET: u32 = 256u;
// Branches are dropped below this throughput, measured as it will be once the path is
// back in air (the 1/eta^2 radiance factor of being inside glass undone): this keeps the
// second-order inter-reflections of a glass slab.
const MIN_THROUGHPUT: f32 = 1e-3;

var<private> secondary_rays: u32;

fn unpack_uv(h: Hit) -> vec2f {
    let tri = library_triangle(h.triangle);
    let w = 1.0 - h.u - h.v;
    return unpack2x16float(tri.uv0) * w + unpack2x16float(tri.uv1) * h.u + unpack2x16float(tri.uv2) * h.v;
}

// Nearest texel, repeat wrapping, sRGB decoded.
fn sample_texture(texture: u32, uv: vec2f) -> vec3f {
    let first = texels[4u * texture];
    let w = texels[4u * texture + 1u];
    let h = texels[4u * texture + 2u];
    let x = min(u32(fract(uv.x) * f32(w)), w - 1u);
    let y = min(u32(fract(uv.y) * f32(h)), h - 1u);
    let c = unpack4x8unorm(texels[first + y * w + x]);
    return srgb_to_linear(c.rgb);
}

fn base_color(mat: Material, h: Hit) -> vec3f {
    if mat.texture == NO_HIT {
        return mat.base_color.rgb;
    }
    return mat.base_color.rgb * sample_texture(mat.texture, unpack_uv(h));
}

// Offset that keeps a spawned ray off the surface it leaves (metres, scale-relative).
fn spawn_offset(p: vec3f) -> f32 {
    return 2e-5 * max(1.0, max(abs(p.x), max(abs(p.y), abs(p.z))));
}

fn opaque_radiance(view: View, mat: Material, h: Hit, p: vec3f, d: vec3f) -> vec3f {
    let albedo = base_color(mat, h);
    if frame.shading == 0u {
        return albedo;
    }
    var n = geometric_normal(h);
    if dot(n, d) > 0.0 {
        n = -n;
    }
    let l = normalize(frame.light_dir.xyz);
    var direct: f32;
    direct = 0.0;
    let cos_l = dot(n, l);
    if cos_l > 0.0 {
        secondary_rays++;
        let shadow = intersect_view(view, Ray(p + n * spawn_offset(p), l), 3.4e38, true);
        if shadow.instance == NO_HIT {
            direct = cos_l * frame.light_dir.w;
        }
    }
    return albedo * (frame.ambient.rgb + vec3f(direct));
}

struct Branch {
    origin: vec3f,
    depth: u32,
    dir: vec3f,
    regain: f32,           // factor the radiance regains on leaving the current medium
    throughput: vec3f,
}

// Radiance along a camera ray whose first hit is already known. One call per
// invocation: samples are separate passes (see render_batch).
fn radiance(view: View, ray: Ray, first: Hit) -> vec3f {
    var stack: array<Branch, BRANCH_STACK>;
    var sp: u32;
    var l: vec3f;
    sp = 0u;
    l = vec3f(0.0);
    var cur = Branch(ray.origin, 0u, ray.dir, 1.0, vec3f(1.0));
    var h = first;
    var segments: u32;
    segments = 0u;
    loop {
        segments++;
        var followed = false;
        if h.instance == NO_HIT {
            l += cur.throughput * frame.background.rgb;
        } else {
            let inst = scene_instance(h.instance);
            let mat = materials[inst.material];
            let p = cur.origin + cur.dir * h.t;
            let d = normalize(cur.dir);
            if mat.kind == 0u {
                l += cur.throughput * opaque_radiance(view, mat, h, p, d);
            } else if cur.depth < frame.max_bounces {
                var n = geometric_normal(h);
                var cos_i = -dot(d, n);
                var tp = cur.throughput;
                let entering = cos_i > 0.0;
                if !entering {
                    n = -n;
                    cos_i = -cos_i;
                    tp *= beer_lambert(mat.absorption.xyz, h.t * length(cur.dir));
                }
                let ior = mat.absorption.w;
                let eta = select(1.0 / ior, ior, entering);
                let off = spawn_offset(p);
                var reflect_w = 0.0;
                var through_w = 0.0;
                var through_dir = d;
                if mat.kind == 2u {
                    reflect_w = thin_slab_reflectance(cos_i, ior);
                    through_w = 1.0 - reflect_w;
                } else {
                    reflect_w = fresnel_dielectric(cos_i, eta);
                    if reflect_w < 1.0 {
                        through_dir = refract_dir(d, n, cos_i, eta);
                        // Radiance scales by (n_i / n_t)^2 across the interface (Mitsuba's convention).
                        through_w = (1.0 - reflect_w) / (eta * eta);
                    }
                }
                let through_regain = select(cur.regain * eta * eta, cur.regain, mat.kind == 2u);
                let refl = Branch(p + n * off, cur.depth + 1u, reflect(d, n), cur.regain, tp * reflect_w);
                let through = Branch(p - n * off, cur.depth + 1u, through_dir, through_regain, tp * through_w);
                let keep_refl = max(refl.throughput.x, max(refl.throughput.y, refl.throughput.z)) * refl.regain > MIN_THROUGHPUT;
                let keep_through = max(through.throughput.x, max(through.throughput.y, through.throughput.z)) * through.regain > MIN_THROUGHPUT;
                // Follow the stronger branch now; defer the weaker one.
                if keep_refl && keep_through {
                    var strong = refl;
                    var weak = through;
                    if through_w >= reflect_w {
                        strong = through;
                        weak = refl;
                    }
                    if sp < BRANCH_STACK {
                        stack[sp] = weak;
                        sp++;
                    }
                    cur = strong;
                } else if keep_refl {
                    cur = refl;
                } else if keep_through {
                    cur = through;
                } else {
                    cur.throughput = vec3f(0.0);
                }
                followed = keep_refl || keep_through;
            }
        }
        if segments >= SEGMENT_BUDGET || (!followed && sp == 0u) {
            break;
        }
        if !followed {
            sp--;
            cur = stack[sp];
        }
        secondary_rays++;
        h = intersect_view(view, Ray(cur.origin, cur.dir), 3.4e38, false);
    }
    return l;
}

// One pass traces one stratum of every pixel of every scene and accumulates in place.
// Samples are passes rather than a loop inside the invocation: on lavapipe (Mesa 22.3)
// an invocation that called radiance() many times returned wrong values in later calls
// (measured: 8x8 spp vs the same rays at 8x resolution), one call per invocation is exact.
@compute @workgroup_size(64)
fn render_batch(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_index) lid: u32) {
    let index = (wid.y * frame.groups_x + wid.x) * WORKGROUP + lid;
    if index < frame.scene_count * frame.pixels_per_scene {
        secondary_rays = 0u;
        let scene = index / frame.pixels_per_scene;
        let pixel = index % frame.pixels_per_scene;
        let half = frame.roi_step / 2u;
        let x = frame.roi_x + (pixel % frame.width) * frame.roi_step + half;
        let y = frame.roi_y + (pixel / frame.width) * frame.roi_step + half;
        let view = scene_view(scene);
        let n = frame.spp_side;
        let s = frame.sample_index;
        var primaries = 1u;
        var l: vec3f;
        var depth: f32;
        if s == 0u {
            // The first pass also writes the pixel-centre AOVs (depth, normal, id).
            let centre = camera_ray(view, vec2f(f32(x) + 0.5, f32(y) + 0.5));
            let aov = intersect_view(view, centre, 3.4e38, false);
            depth = 0.0;
            pixels[index].normal_id = vec4f(0.0, 0.0, 0.0, bitcast<f32>(0u));
            if aov.instance != NO_HIT {
                depth = aov.t;
                pixels[index].normal_id = vec4f(geometric_normal(aov), bitcast<f32>(instance_output_id(aov.instance)));
            }
            if n == 1u {
                l = radiance(view, centre, aov);
            }
        } else {
            depth = pixels[index].rgb_depth.w;
        }
        if n > 1u {
            let offset = (vec2f(f32(s % n), f32(s / n)) + 0.5) / f32(n);
            let ray = camera_ray(view, vec2f(f32(x), f32(y)) + offset);
            l = radiance(view, ray, intersect_view(view, ray, 3.4e38, false));
            primaries = select(1u, 2u, s == 0u);
        }
        var sum = l;
        if s > 0u {
            sum += pixels[index].rgb_depth.xyz;
        }
        if s + 1u == n * n {
            sum /= f32(n * n);
        }
        pixels[index].rgb_depth = vec4f(sum, depth);
        if COUNT_RAYS {
            atomicAdd(&ray_counts[0], primaries);
            atomicAdd(&ray_counts[1], secondary_rays);
        }
    }
}
