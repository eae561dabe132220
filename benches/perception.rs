//! Perception's inner loop and its cost per image (writes `target/bench-perception.md`):
//! pose hypotheses of the cup of the test set's first image rendered and scored per
//! second with the fit's full score (sensor mixture, colour, outline on edges) on the GPU
//! and, alternating run by run, the same score on the CPU from the read-back targets, at
//! 320x240 and 160x120 for K = 64 .. 4096, next to Open3D's RaycastingScene + numpy
//! scoring depth agreement on the same hypotheses (`benches/open3d_hypotheses.py`, the
//! hypothesis stage's baseline) in the same run. Seconds per image of the whole fit come
//! from `naivphys eval` (`make bench` runs it on all 60 images: `target/eval`).
//! `NAIVPHYS_BENCH_KS` (comma-separated) narrows K.

use glam::{Affine3A, Vec3};
use naivphys::context::Knowledge;
use naivphys::perception::PerceptionKernels;
use naivphys::perception::bop_frames::world_from_model;
use naivphys::perception::dataset::{load_dataset, load_models};
use naivphys::perception::evidence::figure_ground;
use naivphys::perception::fit::{PoseScorer, Scoring};
use naivphys::perception::observation::Observation;
use naivphys::perception::targets::load_object_models;
use naivphys::render::GpuContext;
use naivphys::render::hypothesis_bench::perturbed_poses;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let gpu = GpuContext::new().unwrap_or_else(|e| panic!("{e}"));
    let kernels = PerceptionKernels::new(&gpu);
    let data = load_dataset(&root.join("reference/bop_naivphys")).unwrap();
    let k =
        naivphys::ontology::WorldOntology::load(&root.join("ontology/naivphys.ofn"), &[]).unwrap();
    let kb = Knowledge::new(&k);
    let eval = load_models(&data.root.join("models")).unwrap();
    let models = load_object_models(
        &data.root.join("models"),
        &eval,
        &kb,
        naivphys::perception::fit::Rests::FromMesh,
    )
    .unwrap();
    let im = &data.images[0];
    let cup = im
        .gt
        .iter()
        .position(|g| {
            models
                .iter()
                .any(|m| m.obj_id == g.obj_id && m.class == "cup")
        })
        .expect("a cup in the first image");
    let model = models
        .iter()
        .find(|m| m.obj_id == im.gt[cup].obj_id)
        .unwrap();
    let full = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
    let ks: Vec<usize> = std::env::var("NAIVPHYS_BENCH_KS")
        .ok()
        .map(|s| s.split(',').filter_map(|k| k.trim().parse().ok()).collect())
        .unwrap_or(vec![64, 256, 1024, 4096]);
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut report = format!(
        "Machine: {cores} cores, adapter {}.\n\nCup of test image 0/0, hypotheses within 2 cm and 10 degrees of the true pose.\n\n| image | K | full score on the GPU hyp/s | full score on the CPU (read back) hyp/s | Open3D + numpy (depth agreement) hyp/s | GPU score / Open3D |\n|---|---|---|---|---|---|\n",
        gpu.describe()
    );
    for obs in [full.clone(), full.half()] {
        let ev = figure_ground(&obs);
        let truth = world_from_model(&obs.camera, &im.gt[cup].pose);
        let centre = truth.transform_point3(Vec3::new(0.0, 0.5 * model.height, 0.0));
        let mut scorer =
            PoseScorer::new(&gpu, &kernels, &obs, ev.support_height, &[], model).unwrap();
        let mut runs = Vec::new();
        let mut ours = Vec::new();
        for &kk in &ks {
            let (poses, _) = perturbed_poses(&[truth], centre, kk, 0.02, 10f32.to_radians(), 7);
            scorer
                .score(&obs, &ev, Scoring::Full, &poses[..8.min(poses.len())])
                .unwrap();
            let repeats = if kk >= 4096 { 1 } else { 3 };
            let mut gpu_runs = Vec::new();
            let mut cpu_runs = Vec::new();
            // GPU and CPU scoring alternate run by run: this machine's speed drifts.
            for _ in 0..repeats {
                let s = Instant::now();
                let scores = scorer.score(&obs, &ev, Scoring::Full, &poses).unwrap();
                assert!(scores[0].visible > 0, "the true pose is seen");
                gpu_runs.push(s.elapsed().as_secs_f64());
                let s = Instant::now();
                let reference = scorer
                    .score_on_cpu(&obs, &ev, Scoring::Full, &poses)
                    .unwrap();
                cpu_runs.push(s.elapsed().as_secs_f64());
                assert_eq!(
                    reference[0].visible, scores[0].visible,
                    "GPU and CPU see the same pixels"
                );
            }
            let median = |mut t: Vec<f64>| {
                t.sort_by(f64::total_cmp);
                t[t.len() / 2]
            };
            ours.push((kk as f64 / median(gpu_runs), kk as f64 / median(cpu_runs)));
            runs.push(poses);
        }
        let o3d = open3d(&root, &obs, ev.support_height.unwrap_or(0.0), model, &runs);
        for ((kk, (ours, cpu)), theirs) in ks.iter().zip(&ours).zip(&o3d) {
            report += &format!(
                "| {}x{} | {kk} | {ours:.0} | {cpu:.0} | {theirs:.0} | {:.2} |\n",
                obs.width,
                obs.height,
                ours / theirs
            );
        }
        println!("{report}");
    }
    std::fs::write(root.join("target/bench-perception.md"), &report).unwrap();
}

/// Open3D's hypotheses/s on the same poses: the support as a large box, the cup moving.
fn open3d(
    root: &std::path::Path,
    obs: &Observation,
    support: f32,
    model: &naivphys::perception::fit::ObjectModel,
    runs: &[Vec<Affine3A>],
) -> Vec<f64> {
    let m4 = |a: Affine3A| glam::Mat4::from(a).transpose().to_cols_array().to_vec();
    let eye = Vec3::from(obs.camera.world_from_camera.translation);
    let (lo, hi) = (
        Vec3::new(eye.x - 4.0, support - 0.02, eye.z - 4.0),
        Vec3::new(eye.x + 4.0, support, eye.z + 4.0),
    );
    let corners: Vec<f32> = (0..8)
        .flat_map(|c| {
            [
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            ]
        })
        .collect();
    let quads = [
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 5, 7, 3],
    ];
    let tris: Vec<u32> = quads
        .iter()
        .flat_map(|q| [q[0], q[1], q[2], q[0], q[2], q[3]])
        .collect();
    let naivphys::scene::Projection::OpenCv { intrinsics: i, .. } = obs.camera.projection else {
        panic!("a BOP camera")
    };
    let job = serde_json::json!({
        "width": obs.width, "height": obs.height,
        "intrinsics": [i.fx, i.fy, i.cx, i.cy],
        "world_from_camera": m4(obs.camera.world_from_camera),
        "static_vertices": corners, "static_triangles": tris,
        "moving_vertices": model.mesh.positions.iter().flat_map(|p| [p.x, p.y, p.z]).collect::<Vec<f32>>(),
        "moving_triangles": model.mesh.triangles.iter().flatten().copied().collect::<Vec<u32>>(),
        "tolerance": 0.01,
        "repeats": 3,
        "runs": runs.iter().map(|poses| {
            let roi = roi_of(obs, model, poses);
            serde_json::json!({
                "world_from_object": poses.iter().flat_map(|p| m4(*p)).collect::<Vec<f32>>(),
                "roi": roi,
            })
        }).collect::<Vec<_>>(),
    });
    let path = root.join("target/bench-perception-open3d-job.json");
    std::fs::write(&path, job.to_string()).unwrap();
    let python = std::env::var("NAIVPHYS_PYTHON")
        .unwrap_or_else(|_| root.join("out/pyenv/bin/python").display().to_string());
    let out = std::process::Command::new(python)
        .arg(root.join("benches/open3d_hypotheses.py"))
        .arg(&path)
        .output()
        .expect("python with open3d (make bench installs it)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["k"].as_f64().unwrap() / r["seconds"].as_f64().unwrap())
        .collect()
}

/// The projected bounds of every pose of the model, plus 2 pixels (the fit's ROI).
fn roi_of(
    obs: &Observation,
    model: &naivphys::perception::fit::ObjectModel,
    poses: &[Affine3A],
) -> [u32; 4] {
    let (lo, hi) = model.mesh.bounds();
    let (mut a, mut b) = (glam::Vec2::splat(f32::MAX), glam::Vec2::splat(f32::MIN));
    for p in poses {
        for c in 0..8 {
            let q = Vec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            );
            if let Some(px) = obs.project(p.transform_point3(q)) {
                a = a.min(px);
                b = b.max(px);
            }
        }
    }
    let x0 = (a.x - 2.0).floor().max(0.0) as u32;
    let y0 = (a.y - 2.0).floor().max(0.0) as u32;
    let x1 = ((b.x + 2.0).ceil() as u32).min(obs.width as u32 - 1);
    let y1 = ((b.y + 2.0).ceil() as u32).min(obs.height as u32 - 1);
    [x0, y0, x1 - x0 + 1, y1 - y0 + 1]
}
