//! Renders the test scenes on the GPU (lavapipe in CI) and compares them with the
//! committed Mitsuba 3.9.1 references in `reference/` (see reference/mitsuba_reference.py).

mod common;

use glam::Vec3;
use naivphys::render::image_files::read_exr_channel;
use naivphys::render::{RenderSettings, SceneImages, Shading};
use naivphys::scene::gltf_load::load_gltf;

/// Must match the Makefile's REF_* values the references were made with.
const WIDTH: u32 = 160;
const HEIGHT: u32 = 120;
const BACKGROUND: Vec3 = Vec3::new(0.3, 0.4, 0.5);
/// Our stratum centres are a subset of Mitsuba's 32 x 32 (1024 spp) grid.
const SPP: u32 = 64;

struct Reference {
    rgb: Vec<[f32; 3]>,
    depth: Vec<f32>,
    instance: Vec<u32>,
}

fn reference(name: &str) -> Reference {
    let path = common::root().join("reference").join(format!("{name}.exr"));
    let ch = |c: &str| {
        let (w, h, v) = read_exr_channel(&path, c).unwrap();
        assert_eq!((w, h), (WIDTH, HEIGHT), "{name}: reference size");
        v
    };
    let (r, g, b) = (ch("R"), ch("G"), ch("B"));
    Reference {
        rgb: (0..r.len()).map(|i| [r[i], g[i], b[i]]).collect(),
        depth: ch("Z"),
        instance: ch("I").iter().map(|&x| x.round() as u32).collect(),
    }
}

fn ours(name: &str) -> SceneImages {
    let scene = load_gltf(&common::root().join("scenes").join(format!("{name}.gltf"))).unwrap();
    let settings = RenderSettings {
        width: WIDTH,
        height: HEIGHT,
        spp: SPP,
        shading: Shading::Unlit,
        background: BACKGROUND,
        max_bounces: 16,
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

fn check(name: &str, glass: bool) {
    let a = ours(name);
    let r = reference(name);
    let (depth_ok, id_ok) = aov_agreement(&a, &r);
    let (mae, within) = common::rgb_errors(&a.rgb, &r.rgb, 0.05);
    println!(
        "{name}: depth agree {depth_ok:.4}, instance agree {id_ok:.4}, rgb MAE {mae:.5}, within 0.05: {within:.4}"
    );
    assert!(depth_ok >= 0.99, "{name}: depth agrees on only {depth_ok}");
    assert!(id_ok >= 0.99, "{name}: instance ids agree on only {id_ok}");
    if glass {
        assert!(mae < 0.02, "{name}: RGB mean absolute error {mae}");
        assert!(
            within >= 0.95,
            "{name}: only {within} of pixels within 0.05"
        );
    } else {
        assert!(mae < 0.005, "{name}: RGB mean absolute error {mae}");
    }
}

#[test]
fn opaque_tabletop_matches_mitsuba() {
    check("tabletop_opaque", false);
}

#[test]
fn kitchen_tabletop_with_glass_bottle_matches_mitsuba() {
    check("kitchen_tabletop", true);
}

#[test]
fn lab_bench_glassware_matches_mitsuba() {
    check("lab_bench", true);
}

#[test]
fn glass_sphere_over_checkerboard_matches_mitsuba() {
    check("glass_sphere", true);
}
