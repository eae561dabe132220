//! The hypothesis stage's throughput, each figure next to its CPU baseline in the same
//! run (writes `target/bench-hypotheses.md`):
//! (a) geometry-only primary rays/s on the kitchen scene at 160x120 and 640x480 against
//!     obvhs' own CPU traversal of the same BVHs on all cores (rayon);
//! (b) hypotheses rendered and scored per second at 160x120, full frame and with the
//!     region of interest, K = 64 .. 4096, against Open3D's RaycastingScene + numpy on
//!     the same hypotheses (`benches/open3d_hypotheses.py`, in `make bench`'s Python
//!     environment);
//! (c) the cost per ray of 1, 8, 64 and 512 instances through the top-level BVH;
//! (d) the colour of glass hypotheses (the tracer, refraction included) inside their ROI
//!     against the same hypotheses full frame through `Tracer::render`.
//! `NAIVPHYS_BENCH_PARTS` (default `abcd`) picks the parts, `NAIVPHYS_BENCH_KS`
//! (comma-separated) narrows the K of (b).

use glam::{Affine3A, Vec3};
use naivphys::imagination::demo_scenes::{kitchen_tabletop, lab_bench};
use naivphys::render::cpu_trace::CpuLibrary;
use naivphys::render::hypotheses::HypothesisRender;
use naivphys::render::hypothesis_bench::perturbed_poses;
use naivphys::render::hypothesis_bench::{HypothesisBenchParams, run_hypothesis_bench};
use naivphys::render::mesh_library::MeshLibrary;
use naivphys::render::{
    GeometryBatch, GeometryKernels, GpuContext, HypothesisStage, ParticleScene, RenderSettings,
    Roi, SceneRenderer, Shading,
};
use naivphys::scene::{Instance, Material, Mesh, Scene};
use std::path::PathBuf;
use std::time::Instant;

fn median_seconds(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[runs / 2]
}

fn bounds(scene: &Scene) -> Vec<(Vec3, Vec3)> {
    scene.meshes.iter().map(|m| m.bounds()).collect()
}

/// Geometry-only first hits of `views` copies of `particle` (the scene over `library`):
/// one submission, waited for.
fn geometry_render<'a>(
    gpu: &'a GpuContext,
    kernels: &'a GeometryKernels,
    (scene, library, particle): (&Scene, &MeshLibrary, &ParticleScene),
    views: usize,
    (w, h): (u32, u32),
) -> impl Fn() + use<'a> {
    let gpu_library = library.upload(gpu).unwrap();
    let batch = GeometryBatch::new(
        gpu,
        kernels,
        &gpu_library,
        &bounds(scene),
        &vec![particle.clone(); views],
        (w, h),
        Roi::full(w, h),
    )
    .unwrap();
    move || {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        batch.record(kernels, &mut enc);
        gpu.queue.submit([enc.finish()]);
        gpu.device
            .poll(wgpu::PollType::wait_indefinitely())
            .unwrap();
    }
}

/// Median seconds of each of `runs`, run round by round (each round runs every one
/// once), so that all see the same phases of this machine, whose speed drifts by up to
/// 2x within a minute.
fn interleaved_medians(rounds: usize, runs: &[&dyn Fn()]) -> Vec<f64> {
    let mut times = vec![Vec::new(); runs.len()];
    for _ in 0..rounds {
        for (run, t) in runs.iter().zip(&mut times) {
            t.push(median_seconds(1, run));
        }
    }
    times
        .into_iter()
        .map(|mut v| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        })
        .collect()
}

/// (GPU rays/s, CPU rays/s) of geometry-only first hits of `views` copies of the scene.
fn geometry_rays(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
    scene: &Scene,
    views: usize,
    (w, h): (u32, u32),
) -> (f64, f64) {
    let particle = ParticleScene::from_scene(scene, &scene.cameras[0]);
    let library = MeshLibrary::build(&scene.meshes, &scene.textures);
    let render = geometry_render(gpu, kernels, (scene, &library, &particle), views, (w, h));
    let cpu = CpuLibrary::new(&library);
    let view = cpu.view(&particle, &bounds(scene), w, h);
    let trace_cpu = || {
        for _ in 0..views {
            std::hint::black_box(cpu.trace_geometry(&view, w, h));
        }
    };
    render();
    let t = interleaved_medians(7, &[&render, &trace_cpu]);
    let rays = (views as u64 * w as u64 * h as u64) as f64;
    (rays / t[0], rays / t[1])
}

/// Part (d): K = 64 hypotheses of the lab's glass beaker (within 2 cm and 10 degrees),
/// their colour (Lambert, 160x120) inside the ROI through the stage's tracer batch
/// against the same scenes full frame through `Tracer::render`, interleaved.
fn colour_of_glass(gpu: &GpuContext, kernels: &GeometryKernels) -> String {
    let scene = lab_bench();
    let (w, h, k) = (160, 120, 64);
    let beaker = scene
        .instances
        .iter()
        .position(|i| i.name == "beaker")
        .unwrap();
    let inst = &scene.instances[beaker];
    let (lo, hi) = scene.meshes[inst.mesh].bounds();
    let centre = inst.world_from_object.transform_point3(0.5 * (lo + hi));
    let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
    let renderer = SceneRenderer::new(gpu, &scene).unwrap();
    let b = bounds(&scene);
    let mut stage = HypothesisStage::new(
        gpu,
        kernels,
        (&renderer.library, &b),
        &particle,
        &[beaker],
        (w, h),
        0.01,
    )
    .unwrap();
    let (poses, _) = perturbed_poses(
        &[inst.world_from_object],
        centre,
        k,
        0.02,
        10f32.to_radians(),
        0,
    );
    let roi = stage.fitted_roi(&poses, 4, 1);
    stage
        .set_hypotheses(gpu, kernels, &poses, None, roi)
        .unwrap();
    let scenes = stage.hypothesis_scenes();
    let settings = RenderSettings {
        width: w,
        height: h,
        shading: Shading::Lambert,
        ..Default::default()
    };
    let stage = std::cell::RefCell::new(stage);
    let in_roi = || {
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let out = stage
            .borrow_mut()
            .record_colour(
                gpu,
                &renderer.tracer,
                &renderer.library,
                &settings,
                &mut enc,
            )
            .unwrap();
        gpu.queue.submit([enc.finish()]);
        out.wait(gpu).unwrap();
    };
    let full = || {
        let out = renderer.render_batch(gpu, &scenes, &settings).unwrap();
        out.wait(gpu).unwrap();
    };
    in_roi();
    let t = interleaved_medians(5, &[&in_roi, &full]);
    format!(
        "\n(d) Colour of {k} hypotheses of the lab's glass beaker (the tracer, refraction included, Lambert), 160x120:\n\n| region | pixels | hypotheses/s | ROI / full frame |\n|---|---|---|---|\n| ROI | {}x{} | {:.0} | {:.2} |\n| full frame | 160x120 | {:.0} | 1.00 |\n",
        roi.width,
        roi.height,
        k as f64 / t[0],
        t[1] / t[0],
        k as f64 / t[1],
    )
}

/// A ground plane and N boxes tiling the same screen area, seen from above.
fn instance_grid(n: usize) -> Scene {
    let mut scene = kitchen_tabletop();
    let cube = naivphys::imagination::shapes::cuboid(Vec3::splat(1.0));
    scene.meshes.push(cube);
    let mesh = scene.meshes.len() - 1;
    scene
        .materials
        .push(Material::opaque(Vec3::new(0.8, 0.3, 0.2)));
    let material = scene.materials.len() - 1;
    scene.instances.clear();
    let side = (n as f64).sqrt().ceil() as usize;
    let cell = 0.8 / side as f32;
    for i in 0..n {
        let (x, z) = ((i % side) as f32, (i / side) as f32);
        scene.instances.push(Instance {
            name: format!("box_{i}"),
            node: i as u32,
            mesh,
            material,
            world_from_object: Affine3A::from_scale_rotation_translation(
                Vec3::new(cell * 0.8, 0.05, cell * 0.8),
                glam::Quat::IDENTITY,
                Vec3::new(-0.4 + (x + 0.5) * cell, 0.85, -0.4 + (z + 0.5) * cell),
            ),
        });
    }
    scene
}

/// The job for the Open3D script: world triangles of the fixed scene, the mug in its
/// object frame, the camera, and each run's hypotheses and ROI.
fn open3d_job(
    scene: &Scene,
    node: &str,
    w: u32,
    h: u32,
    runs: &[(Vec<Affine3A>, Roi)],
) -> serde_json::Value {
    let (mut sv, mut st, mut mv, mut mt) = (vec![], vec![], vec![], vec![]);
    for inst in &scene.instances {
        let mesh: &Mesh = &scene.meshes[inst.mesh];
        let moving = inst.name == node;
        let (v, t) = if moving {
            (&mut mv, &mut mt)
        } else {
            (&mut sv, &mut st)
        };
        let base = (v.len() / 3) as u32;
        for p in &mesh.positions {
            let q = if moving {
                *p
            } else {
                inst.world_from_object.transform_point3(*p)
            };
            v.extend([q.x, q.y, q.z]);
        }
        for tri in &mesh.triangles {
            t.extend(tri.map(|i| i + base));
        }
    }
    let cam = &scene.cameras[0];
    let k = cam.projection.intrinsics(w, h);
    let m4 = |a: Affine3A| glam::Mat4::from(a).transpose().to_cols_array().to_vec();
    serde_json::json!({
        "width": w, "height": h,
        "intrinsics": [k.fx, k.fy, k.cx, k.cy],
        "world_from_camera": m4(cam.world_from_camera),
        "static_vertices": sv, "static_triangles": st,
        "moving_vertices": mv, "moving_triangles": mt,
        "tolerance": 0.01,
        "repeats": 3,
        "runs": runs.iter().map(|(poses, roi)| serde_json::json!({
            "world_from_object": poses.iter().flat_map(|p| m4(*p)).collect::<Vec<f32>>(),
            "roi": [roi.x, roi.y, roi.width, roi.height],
        })).collect::<Vec<_>>(),
    })
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let gpu = GpuContext::new().unwrap_or_else(|e| panic!("{e}"));
    let kernels = GeometryKernels::new(&gpu);
    let scene = kitchen_tabletop();
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut report = format!(
        "Machine: {cores} cores, adapter {}.\n\n(a) Geometry-only first hits, kitchen scene:\n\n| image | views | GPU rays/s | obvhs CPU rays/s ({cores} threads) | GPU / CPU |\n|---|---|---|---|---|\n",
        gpu.describe()
    );
    // NAIVPHYS_BENCH_PARTS picks parts of the bench (default "abcd": all four).
    let parts = std::env::var("NAIVPHYS_BENCH_PARTS").unwrap_or("abcd".into());
    let sizes: &[((u32, u32), usize)] = if parts.contains('a') {
        &[((160, 120), 64), ((640, 480), 4)]
    } else {
        &[]
    };
    for &(size, views) in sizes {
        let (g, c) = geometry_rays(&gpu, &kernels, &scene, views, size);
        report += &format!(
            "| {}x{} | {views} | {:.2} M | {:.2} M | {:.2} |\n",
            size.0,
            size.1,
            g / 1e6,
            c / 1e6,
            g / c
        );
        println!("{report}");
    }

    let ks: Vec<usize> = std::env::var("NAIVPHYS_BENCH_KS")
        .ok()
        .map(|s| s.split(',').filter_map(|k| k.trim().parse().ok()).collect())
        .unwrap_or(vec![64, 256, 1024, 4096]);
    let ks = if parts.contains('b') { ks } else { Vec::new() };
    let (w, h) = (160, 120);
    let mut ours = Vec::new();
    let mut runs = Vec::new();
    for &roi in &[false, true] {
        for &k in &ks {
            let r = run_hypothesis_bench(
                &gpu,
                &scene,
                &HypothesisBenchParams {
                    node: "mug".into(),
                    k,
                    width: w,
                    height: h,
                    roi,
                    repeats: 3,
                    ..Default::default()
                },
            )
            .unwrap();
            assert_eq!(
                r.ranked[0].score.score,
                r.ranked.iter().find(|x| x.index == 0).unwrap().score.score
            );
            let inst = scene.instances.iter().find(|i| i.name == "mug").unwrap();
            let (lo, hi) = scene.meshes[inst.mesh].bounds();
            let (lo, hi) = naivphys::render::batch::world_bounds(inst.world_from_object, lo, hi);
            let centre = 0.5 * (lo + hi);
            let (poses, _) = perturbed_poses(
                &[inst.world_from_object],
                centre,
                k,
                0.02,
                10f32.to_radians(),
                0,
            );
            runs.push((poses, r.roi));
            // The same hypotheses walked through the BVH and splatted, for the ratios.
            let drawn_by = |method| {
                let params = HypothesisBenchParams {
                    method,
                    ..r.params.clone()
                };
                run_hypothesis_bench(&gpu, &scene, &params)
                    .unwrap()
                    .hypotheses_per_second
            };
            let (walk, splat) = (
                drawn_by(HypothesisRender::Walk),
                drawn_by(HypothesisRender::Splat),
            );
            ours.push((r, walk, splat));
        }
    }
    if !runs.is_empty() {
        let job = open3d_job(&scene, "mug", w, h, &runs);
        let job_path = root.join("target/bench-open3d-job.json");
        naivphys::io::write_atomic(&job_path, job.to_string().as_bytes()).unwrap();
        let python = std::env::var("NAIVPHYS_PYTHON").unwrap_or_else(|_| "python3".into());
        let out = std::process::Command::new(&python)
            .arg(root.join("benches/open3d_hypotheses.py"))
            .arg(&job_path)
            .output()
            .expect("python with open3d (make bench installs it)");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let o3d: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        report += &format!(
            "\n(b) Hypotheses of the mug rendered and scored per second, 160x120, against Open3D {} RaycastingScene + numpy (same hypotheses, same ROI); naivphys rasterising (the default), walking the BVH (rendered and scored in one kernel where the device has subgroup operations: {}) and splatting:\n\n| K | region | pixels | raster hyp/s | walk hyp/s | splat hyp/s | Open3D hyp/s | raster / Open3D | walk / Open3D | splat / Open3D | best is hypothesis 0 (ours, Open3D) |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
            o3d["open3d"].as_str().unwrap_or("?"),
            if gpu.device.features().contains(wgpu::Features::SUBGROUP) {
                "yes"
            } else {
                "no"
            }
        );
        for ((r, walk, splat), o) in ours.iter().zip(o3d["runs"].as_array().unwrap()) {
            let o_hps = r.params.k as f64 / o["seconds"].as_f64().unwrap();
            report += &format!(
                "| {} | {} | {}x{} | {:.0} | {:.0} | {:.0} | {:.0} | {:.2} | {:.2} | {:.2} | {}, {} |\n",
                r.params.k,
                if r.params.roi { "ROI" } else { "full" },
                r.roi.width,
                r.roi.height,
                r.hypotheses_per_second,
                walk,
                splat,
                o_hps,
                r.hypotheses_per_second / o_hps,
                walk / o_hps,
                splat / o_hps,
                r.ranked[0].index == 0,
                o["best"] == 0
            );
        }
        println!("{report}");
    }

    if parts.contains('c') {
        report += "\n(c) Instance scaling through the top-level BVH (boxes tiling the same screen area, 160x120, 16 views):\n\n| instances | GPU rays/s | cost per ray / 1 instance |\n|---|---|---|\n";
        let counts = [1usize, 8, 64, 512];
        let renders: Vec<_> = counts
            .iter()
            .map(|&n| {
                let scene = instance_grid(n);
                let library = MeshLibrary::build(&scene.meshes, &scene.textures);
                let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
                geometry_render(
                    &gpu,
                    &kernels,
                    (&scene, &library, &particle),
                    16,
                    (160, 120),
                )
            })
            .collect();
        renders.iter().for_each(|r| r());
        let runs: Vec<&dyn Fn()> = renders.iter().map(|r| r as &dyn Fn()).collect();
        let t = interleaved_medians(15, &runs);
        for (n, tn) in counts.iter().zip(&t) {
            let rays = 16.0 * 160.0 * 120.0 / tn;
            report += &format!("| {n} | {:.2} M | {:.2} |\n", rays / 1e6, tn / t[0]);
        }
        println!("\n{report}");
    }
    if parts.contains('d') {
        report += &colour_of_glass(&gpu, &kernels);
        println!("\n{report}");
    }
    let path = root.join("target/bench-hypotheses.md");
    naivphys::io::write_atomic(&path, report.as_bytes()).unwrap();
    println!("written to {}", path.display());
}
