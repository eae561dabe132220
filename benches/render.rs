//! Batched rendering throughput on the kitchen scene at 160x120, and Mitsuba 3
//! `scalar_rgb` on the same scene in the same run, compared at equal image quality.
//!
//! Criterion times `render_batch` (dispatches and GPU completion, no readback) for K = 1,
//! 64, 1024 particle scenes. The summary after it reports primary and secondary rays per
//! second from the tracer's own ray counters, and the equal-quality ratio: both renderers'
//! mean absolute error against a 4096-spp Mitsuba image, our time for one image against
//! the time Mitsuba needs to reach no more error. It writes `target/bench-render.md`.

use criterion::{BenchmarkId, Criterion, Throughput};
use naivphys::imagination::demo_scenes::kitchen_tabletop;
use naivphys::render::{
    GpuContext, ParticleScene, RenderOutput, RenderSettings, SceneRenderer, Shading,
};
use std::path::PathBuf;
use std::time::{Duration, Instant};

const W: u32 = 160;
const H: u32 = 120;

fn settings(spp: u32) -> RenderSettings {
    RenderSettings {
        width: W,
        height: H,
        spp,
        shading: Shading::Unlit,
        background: glam::Vec3::new(0.3, 0.4, 0.5),
        ..Default::default()
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Renders and waits for the GPU (reading the ray counters is the wait).
fn render_and_wait(
    renderer: &SceneRenderer,
    gpu: &GpuContext,
    scenes: &[ParticleScene],
    s: &RenderSettings,
) -> RenderOutput {
    let out = renderer.render_batch(gpu, scenes, s).unwrap();
    out.ray_counts(gpu).unwrap();
    out
}

/// Median seconds of `runs` calls of `f`.
fn median_seconds(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    t[runs / 2]
}

fn mae(a: &[[f32; 3]], b: &[f32]) -> f64 {
    a.iter()
        .flatten()
        .zip(b)
        .map(|(x, y)| (*x - *y).abs() as f64)
        .sum::<f64>()
        / b.len() as f64
}

fn main() {
    let gpu = GpuContext::new().unwrap_or_else(|e| panic!("{e}"));
    let scene = kitchen_tabletop();
    let renderer = SceneRenderer::with_ray_counters(&gpu, &scene).unwrap();
    let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
    let batch = |k: usize| vec![particle.clone(); k];
    // Warm-up: the first dispatch of a pipeline compiles the shader on lavapipe.
    render_and_wait(&renderer, &gpu, &batch(1), &settings(1));

    let mut c = Criterion::default()
        .configure_from_args()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(200))
        .measurement_time(Duration::from_secs(2));
    {
        let mut group = c.benchmark_group("render_kitchen_160x120_spp1");
        for k in [1usize, 64, 1024] {
            let scenes = batch(k);
            group.throughput(Throughput::Elements(k as u64));
            group.bench_with_input(BenchmarkId::from_parameter(k), &scenes, |b, s| {
                b.iter(|| render_and_wait(&renderer, &gpu, s, &settings(1)))
            });
        }
        group.finish();
    }
    c.final_summary();

    let mut report = format!(
        "Machine: {} cores, adapter {}.\n\n",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        gpu.describe()
    );
    report += "| K scenes | time per batch | scenes/s | primary rays/s | secondary rays/s |\n|---|---|---|---|---|\n";
    for k in [1usize, 64, 1024] {
        let scenes = batch(k);
        let mut out = None;
        let t = median_seconds(3, || {
            out = Some(render_and_wait(&renderer, &gpu, &scenes, &settings(1)))
        });
        let (primary, secondary) = out.unwrap().ray_counts(&gpu).unwrap();
        report += &format!(
            "| {k} | {:.3} s | {:.1} | {:.2} M | {:.2} M |\n",
            t,
            k as f64 / t,
            primary as f64 / t / 1e6,
            secondary as f64 / t / 1e6
        );
    }

    // Equal quality against Mitsuba, one image each, errors against a 4096-spp Mitsuba image.
    let gt = root().join("target/bench-kitchen-gt4096.exr");
    let python = std::env::var("NAIVPHYS_PYTHON").unwrap_or_else(|_| "python3".into());
    let scene_file = root().join("scenes/kitchen_tabletop.gltf");
    let out = std::process::Command::new(&python)
        .arg(root().join("reference/bench_mitsuba.py"))
        .args([scene_file.to_str().unwrap(), gt.to_str().unwrap()])
        .output()
        .expect("python with mitsuba (make bench installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mitsuba: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let read = |c: &str| {
        naivphys::render::image_files::read_exr_channel(&gt, c)
            .unwrap()
            .2
    };
    let (r, g, b) = (read("R"), read("G"), read("B"));
    let gt_rgb: Vec<f32> = (0..r.len()).flat_map(|i| [r[i], g[i], b[i]]).collect();
    report += "\nEqual quality (one 160x120 image, error = mean absolute difference to a 4096-spp Mitsuba image):\n\n";
    report += "| naivphys spp | error | time | Mitsuba spp reaching it | Mitsuba time | Mitsuba / naivphys |\n|---|---|---|---|---|---|\n";
    let runs = mitsuba["runs"].as_array().unwrap();
    for spp in [1u32, 4, 16, 64] {
        let mut img = None;
        let t = median_seconds(3, || {
            img = Some(render_and_wait(&renderer, &gpu, &batch(1), &settings(spp)))
        });
        let images = img.unwrap().read_all(&gpu).unwrap();
        let e = mae(&images[0].rgb, &gt_rgb);
        let hit = runs.iter().find(|m| m["mae"].as_f64().unwrap() <= e);
        let (ms, mt) = match hit {
            Some(m) => (
                m["spp"].to_string(),
                format!("{:.3} s", m["seconds"].as_f64().unwrap()),
            ),
            None => (format!("> {}", runs.last().unwrap()["spp"]), "-".into()),
        };
        let ratio = hit
            .map(|m| format!("{:.2}", m["seconds"].as_f64().unwrap() / t))
            .unwrap_or("-".into());
        report += &format!("| {spp} | {e:.5} | {t:.3} s | {ms} | {mt} | {ratio} |\n");
    }
    report += "\nMitsuba runs: ";
    report += &runs
        .iter()
        .map(|m| {
            format!(
                "{} spp {:.3} s error {:.5}",
                m["spp"],
                m["seconds"].as_f64().unwrap(),
                m["mae"].as_f64().unwrap()
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    report += "\n";
    println!("\n{report}");
    let path = root().join("target/bench-render.md");
    naivphys::io::write_atomic(&path, report.as_bytes()).unwrap();
    println!("written to {}", path.display());
}
