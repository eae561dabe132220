//! The shader's Fresnel, refraction and thin-slab functions, run on the GPU, against
//! closed forms written independently (Hecht's angle form of the Fresnel equations).

mod common;

use naivphys::render::evaluate_optics;

/// Unpolarised Fresnel reflectance from the angles (Hecht, Optics, eq. 4.42/4.43).
fn fresnel_hecht(theta_i: f64, eta: f64) -> f64 {
    let sin_t = theta_i.sin() / eta;
    if sin_t >= 1.0 {
        return 1.0;
    }
    if theta_i == 0.0 {
        return ((eta - 1.0) / (eta + 1.0)).powi(2);
    }
    let theta_t = sin_t.asin();
    let rs = -(theta_i - theta_t).sin() / (theta_i + theta_t).sin();
    let rp = (theta_i - theta_t).tan() / (theta_i + theta_t).tan();
    0.5 * (rs * rs + rp * rp)
}

fn cases() -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    for &eta in &[1.5, 1.0 / 1.5, 1.33, 1.0 / 1.33] {
        for k in 0..=40 {
            let theta = (k as f64 / 40.0) * 89.0f64.to_radians();
            v.push((theta, eta));
        }
    }
    v
}

#[test]
fn fresnel_refraction_and_thin_slab_match_closed_forms() {
    let cases = cases();
    let input: Vec<[f32; 2]> = cases
        .iter()
        .map(|&(t, e)| [t.cos() as f32, e as f32])
        .collect();
    let out = evaluate_optics(common::gpu(), &input).unwrap();
    for (&(theta, eta), r) in cases.iter().zip(&out) {
        let f = fresnel_hecht(theta, eta);
        assert!(
            (r[0] as f64 - f).abs() < 2e-5,
            "Fresnel at {:.1} deg, eta {eta}: {} vs {f}",
            theta.to_degrees(),
            r[0]
        );
        let slab = if f >= 1.0 {
            1.0
        } else {
            f + (1.0 - f).powi(2) * f / (1.0 - f * f)
        };
        assert!(
            (r[1] as f64 - slab).abs() < 2e-5,
            "thin slab at {:.1} deg: {} vs {slab}",
            theta.to_degrees(),
            r[1]
        );
        let sin_t = theta.sin() / eta;
        if sin_t < 1.0 {
            assert!(
                (r[3] as f64 - sin_t).abs() < 1e-5,
                "Snell's law at {:.1} deg, eta {eta}: sin_t {} vs {sin_t}",
                theta.to_degrees(),
                r[3]
            );
            assert!((r[2] as f64 - (1.0 - sin_t * sin_t).sqrt()).abs() < 1e-5);
        }
    }
}

#[test]
fn normal_incidence_on_glass_reflects_four_percent_and_brewster_angle_is_p_free() {
    let brewster = 1.5f64.atan();
    let out = evaluate_optics(
        common::gpu(),
        &[[1.0, 1.5], [brewster.cos() as f32, 1.5], [0.5, 1.0 / 1.5]],
    )
    .unwrap();
    assert!((out[0][0] - 0.04).abs() < 1e-6, "{}", out[0][0]);
    // At Brewster's angle only the s-polarised half reflects: R = rs^2 / 2 = cos^2(2 theta_B)^2 / 2.
    let rs = (2.0 * brewster).cos();
    assert!(
        (out[1][0] as f64 - 0.5 * rs * rs).abs() < 1e-5,
        "{}",
        out[1][0]
    );
    // 60 degrees inside glass is beyond the critical angle (41.8 degrees): total internal reflection.
    assert_eq!(out[2][0], 1.0);
}
