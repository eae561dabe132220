//! Renders the test scenes on the GPU (lavapipe in CI) and compares them with the
//! committed Mitsuba 3.9.1 references in `reference/` (see reference/mitsuba_reference.py).
//!
//! Two kinds of bound: the image-wide ones (depth and ids on 99% of pixels, RGB
//! mean absolute error), and a stricter one over the pixels whose first hit is glass,
//! derived from Mitsuba's own noise: each reference exists with two sampler seeds, the
//! mean |difference| of the two over the glass pixels is sqrt(2) times Mitsuba's noise,
//! and our noise-free image may differ from one reference by that noise times a factor.
//! (The image-wide bounds alone let a renderer with IOR 1.33 or without Fresnel
//! reflection pass: glass covers few pixels.)

mod common;

use glam::Vec3;
use naivphys::render::image_files::read_exr_channel;
use naivphys::render::{RenderSettings, SceneImages, Shading};
use naivphys::scene::Material;
use naivphys::scene::gltf_load::load_gltf;

/// Must match the Makefile's REF_* values the references were made with.
const WIDTH: u32 = 160;
const HEIGHT: u32 = 120;
const BACKGROUND: Vec3 = Vec3::new(0.3, 0.4, 0.5);

struct Reference {
    rgb: Vec<[f32; 3]>,
    depth: Vec<f32>,
    instance: Vec<u32>,
}

fn reference(file: &str) -> Reference {
    let path = common::root().join("reference").join(format!("{file}.exr"));
    let ch = |c: &str| {
        let (w, h, v) = read_exr_channel(&path, c).unwrap();
        assert_eq!((w, h), (WIDTH, HEIGHT), "{file}: reference size");
        v
    };
    let (r, g, b) = (ch("R"), ch("G"), ch("B"));
    Reference {
        rgb: (0..r.len()).map(|i| [r[i], g[i], b[i]]).collect(),
        depth: ch("Z"),
        instance: ch("I").iter().map(|&x| x.round() as u32).collect(),
    }
}

fn ours(name: &str, spp: u32) -> SceneImages {
    let scene = load_gltf(&common::root().join("scenes").join(format!("{name}.gltf"))).unwrap();
    let settings = RenderSettings {
        width: WIDTH,
        height: HEIGHT,
        spp,
        shading: Shading::Unlit,
        background: BACKGROUND,
        max_bounces: 32,
        ..Default::default()
    };
    common::render_one(&scene, &settings)
}

/// Fractions of pixels whose depth (relative 1e-3, or both empty) and instance id agree.
fn aov_agreement(a: &SceneImages, r: &Reference) -> (f32, f32) {
    let n = a.depth.len() as f32;
    let depth_ok = a
        .depth
        .iter()
        .zip(&r.depth)
        .filter(|(x, y)| {
            (**x == 0.0 && **y == 0.0) || ((*x - *y).abs() <= 1e-3 * y.abs().max(1e-6))
        })
        .count() as f32;
    let id_ok = a
        .instance
        .iter()
        .zip(&r.instance)
        .filter(|(x, y)| x == y)
        .count() as f32;
    (depth_ok / n, id_ok / n)
}

/// Instance ids (node + 1) of the scene's dielectric parts.
fn glass_ids(name: &str) -> Vec<u32> {
    let scene = load_gltf(&common::root().join("scenes").join(format!("{name}.gltf"))).unwrap();
    scene
        .instances
        .iter()
        .filter(|i| !matches!(scene.materials[i.material], Material::Opaque { .. }))
        .map(|i| i.node + 1)
        .collect()
}

fn masked(v: &[[f32; 3]], mask: &[usize]) -> Vec<[f32; 3]> {
    mask.iter().map(|&i| v[i]).collect()
}

/// What a scene's comparison asserts.
struct Bounds {
    /// Our samples per pixel (1024 puts them on Mitsuba's 32 x 32 stratum centres).
    spp: u32,
    /// Image-wide RGB mean absolute error.
    mae: f32,
    /// Fraction of pixels within 0.05 on every channel (glass scenes).
    within: Option<f32>,
    /// Glass-pixel error bound in units of Mitsuba's glass-pixel noise.
    noise_factor: Option<f32>,
}

fn check(name: &str, bounds: Bounds) {
    let a = ours(name, bounds.spp);
    let r = reference(name);
    let (depth_ok, id_ok) = aov_agreement(&a, &r);
    let (mae, within) = common::rgb_errors(&a.rgb, &r.rgb, 0.05);
    println!(
        "{name}: depth agree {depth_ok:.4}, instance agree {id_ok:.4}, rgb MAE {mae:.5}, within 0.05: {within:.4}"
    );
    assert!(depth_ok >= 0.99, "{name}: depth agrees on only {depth_ok}");
    assert!(id_ok >= 0.99, "{name}: instance ids agree on only {id_ok}");
    assert!(
        mae < bounds.mae,
        "{name}: RGB mean absolute error {mae} >= {}",
        bounds.mae
    );
    if let Some(w) = bounds.within {
        assert!(within >= w, "{name}: only {within} of pixels within 0.05");
    }
    if let Some(k) = bounds.noise_factor {
        let ids = glass_ids(name);
        let mask: Vec<usize> = (0..r.instance.len())
            .filter(|&i| ids.contains(&r.instance[i]))
            .collect();
        assert!(mask.len() > 300, "{name}: only {} glass pixels", mask.len());
        let r2 = reference(&format!("{name}_seed1"));
        let (ref_spread, _) =
            common::rgb_errors(&masked(&r.rgb, &mask), &masked(&r2.rgb, &mask), 0.05);
        let noise = ref_spread / std::f32::consts::SQRT_2;
        let (glass_mae, _) =
            common::rgb_errors(&masked(&a.rgb, &mask), &masked(&r.rgb, &mask), 0.05);
        println!(
            "{name}: {} glass pixels, MAE {glass_mae:.5}, Mitsuba noise {noise:.5}, ratio {:.2}",
            mask.len(),
            glass_mae / noise
        );
        assert!(
            glass_mae < k * noise,
            "{name}: glass pixels differ by {glass_mae}, over {k} x Mitsuba's noise {noise}"
        );
    }
}

#[test]
fn opaque_tabletop_matches_mitsuba() {
    check(
        "tabletop_opaque",
        Bounds {
            spp: 16,
            mae: 0.005,
            within: None,
            noise_factor: None,
        },
    );
}

#[test]
fn kitchen_tabletop_with_glass_bottle_matches_mitsuba() {
    // Measured: glass error 1.8 x noise; without Fresnel reflection 4.1 x (IOR 1.33: 2.5 x,
    // thin walls hardly bend light, so IOR is checked by the other two scenes).
    check(
        "kitchen_tabletop",
        Bounds {
            spp: 64,
            mae: 0.02,
            within: Some(0.95),
            noise_factor: Some(3.0),
        },
    );
}

#[test]
fn lab_bench_glassware_matches_mitsuba() {
    // Measured: glass error 2.3 x noise; IOR 1.33 gives 3.3 x, no Fresnel reflection 5.9 x.
    // Part of the 2.3 is Mitsuba's: it loses light under bottle floors 1 mm over the bench.
    check(
        "lab_bench",
        Bounds {
            spp: 64,
            mae: 0.02,
            within: Some(0.95),
            noise_factor: Some(3.0),
        },
    );
}

#[test]
fn glass_sphere_over_checkerboard_matches_mitsuba() {
    // Same sample positions as the reference: the difference is Mitsuba's noise alone
    // (measured 1.2 x); IOR 1.33 gives 75 x, no Fresnel reflection 19 x.
    check(
        "glass_sphere",
        Bounds {
            spp: 1024,
            mae: 0.02,
            within: Some(0.95),
            noise_factor: Some(1.6),
        },
    );
}
