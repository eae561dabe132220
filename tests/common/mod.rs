//! Shared test helpers: one GPU context per test binary, scene rendering, image metrics.
#![allow(dead_code)]

use naivphys::render::{GpuContext, ParticleScene, RenderSettings, SceneImages, SceneRenderer};
use naivphys::scene::Scene;
use std::path::PathBuf;
use std::sync::OnceLock;

/// The test device (lavapipe in CI). Tests fail, not skip, without one.
pub fn gpu() -> &'static GpuContext {
    static GPU: OnceLock<GpuContext> = OnceLock::new();
    GPU.get_or_init(|| GpuContext::new().unwrap_or_else(|e| panic!("{e}")))
}

/// Project root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Renders one view of `scene` through its first camera.
pub fn render_one(scene: &Scene, settings: &RenderSettings) -> SceneImages {
    let gpu = gpu();
    let renderer = SceneRenderer::new(gpu, scene).unwrap();
    let particle = ParticleScene::from_scene(scene, &scene.cameras[0]);
    let out = renderer
        .render_batch(gpu, &[particle], settings)
        .expect("render");
    out.read_all(gpu).expect("readback").remove(0)
}

/// Mean absolute error over all channels, and the fraction of pixels whose every channel is within `tol`.
pub fn rgb_errors(ours: &[[f32; 3]], reference: &[[f32; 3]], tol: f32) -> (f32, f32) {
    assert_eq!(ours.len(), reference.len());
    let mut sum = 0.0f64;
    let mut within = 0usize;
    for (a, b) in ours.iter().zip(reference) {
        let d = [0, 1, 2].map(|k| (a[k] - b[k]).abs());
        sum += (d[0] + d[1] + d[2]) as f64;
        if d.iter().all(|&x| x <= tol) {
            within += 1;
        }
    }
    (
        (sum / (3.0 * ours.len() as f64)) as f32,
        within as f32 / ours.len() as f32,
    )
}

/// The element of JSON array `array` whose `key` is `value`.
pub fn json_find<'a>(
    array: &'a serde_json::Value,
    key: &str,
    value: &str,
) -> &'a serde_json::Value {
    array
        .as_array()
        .expect("a JSON array")
        .iter()
        .find(|e| e[key] == value)
        .unwrap_or_else(|| panic!("no element with {key} = {value}"))
}

/// Copies the files (not the folders) of `from` into `to`, created when missing.
pub fn copy_files(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}
