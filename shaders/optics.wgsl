// Specular optics, the same definitions as Mitsuba 3 (render/fresnel.h) so that the two
// renderers agree: eta is the relative IOR n_t / n_i across the interface, cos_i is
// measured on the incident side (>= 0).

// Exact unpolarised Fresnel reflectance; 1 under total internal reflection.
fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = sqrt(1.0 - sin2_t);
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    return 0.5 * (rs * rs + rp * rp);
}

// Refracted unit direction for unit d hitting a surface with unit normal n on the
// incident side (dot(d, n) = -cos_i); call only when there is no total internal reflection.
fn refract_dir(d: vec3f, n: vec3f, cos_i: f32, eta: f32) -> vec3f {
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    let cos_t = sqrt(max(0.0, 1.0 - sin2_t));
    return normalize(d / eta + (cos_i / eta - cos_t) * n);
}

// Total reflectance of a thin slab with both inter-reflections summed (Mitsuba's
// thindielectric): R + T^2 R / (1 - R^2) = 2R / (1 + R).
fn thin_slab_reflectance(cos_i: f32, eta: f32) -> f32 {
    let r = fresnel_dielectric(cos_i, eta);
    if r >= 1.0 {
        return 1.0;
    }
    return 2.0 * r / (1.0 + r);
}

// Beer-Lambert transmittance over `distance` metres.
fn beer_lambert(sigma_a: vec3f, distance: f32) -> vec3f {
    return exp(-sigma_a * distance);
}

fn srgb_to_linear(c: vec3f) -> vec3f {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3f(2.4));
    return select(hi, lo, c <= vec3f(0.04045));
}
