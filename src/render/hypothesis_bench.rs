//! `naivphys bench hypotheses`: the hypothesis stage on a glTF scene. The observation
//! is the geometry-only render of the scene as it is, through its first camera; the K
//! hypotheses perturb one node's pose around its true pose (hypothesis 0 is the true
//! pose) and are rendered and scored in one submission.

use super::RenderError;
use super::batch::ParticleScene;
use super::geometry::{GeometryBatch, GeometryKernels, Roi};
use super::gpu::GpuContext;
use super::hypotheses::{HypothesisRender, HypothesisStage};
use super::layout::GpuHypothesisScore;
use super::mesh_library::MeshLibrary;
use crate::scene::Scene;
use glam::{Affine3A, Vec3};
use std::time::Instant;

/// The most hypotheses one bench renders (before its memory is checked).
pub const MAX_BENCH_K: usize = 1 << 24;

/// The most timed repetitions of one bench.
pub const MAX_BENCH_REPEATS: usize = 1000;

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct HypothesisBenchParams {
    /// The node whose pose the hypotheses perturb (every instance of it moves).
    pub node: String,
    /// The glTF node indices that move with `node`, its subtree where it groups other
    /// nodes (`scene::nodes_under`); empty: the instances named `node`.
    pub subtree: Vec<u32>,
    /// Hypotheses.
    pub k: usize,
    /// Image size.
    pub width: u32,
    /// Image size.
    pub height: u32,
    /// Render only the region of interest of the moved object.
    pub roi: bool,
    /// Seed of the perturbations.
    pub seed: u64,
    /// Largest translation, metres.
    pub max_translation: f32,
    /// Largest rotation, degrees.
    pub max_rotation_deg: f32,
    /// Timed repetitions (the median is reported).
    pub repeats: usize,
    /// How the moved instances are rendered.
    pub method: HypothesisRender,
    /// The most memory the bench may plan to use, bytes (`None`: the device's
    /// [`GpuContext::memory_budget`]); a K that needs more is refused before allocating.
    pub max_memory_bytes: Option<u64>,
}

impl Default for HypothesisBenchParams {
    fn default() -> Self {
        HypothesisBenchParams {
            node: String::new(),
            subtree: Vec::new(),
            k: 256,
            width: 160,
            height: 120,
            roi: false,
            seed: 0,
            max_translation: 0.02,
            max_rotation_deg: 10.0,
            repeats: 5,
            method: HypothesisRender::default(),
            max_memory_bytes: None,
        }
    }
}

/// One ranked hypothesis.
#[derive(Clone, Debug, PartialEq)]
pub struct RankedHypothesis {
    /// Hypothesis index (0: the true pose).
    pub index: usize,
    /// Its score record.
    pub score: GpuHypothesisScore,
    /// Rotation error, degrees.
    pub rotation_error_deg: f32,
    /// Translation error of the object's centre, metres.
    pub translation_error_m: f32,
}

/// What the bench measured.
#[derive(Clone, Debug, PartialEq)]
pub struct HypothesisBenchReport {
    /// The parameters.
    pub params: HypothesisBenchParams,
    /// The adapter.
    pub adapter: String,
    /// The region every hypothesis rendered.
    pub roi: Roi,
    /// Hypotheses rendered and scored per second (upload, one submission, readback).
    pub hypotheses_per_second: f64,
    /// Primary rays (target pixels) per second over the same time.
    pub rays_per_second: f64,
    /// Median seconds of one step: upload, then render, score and readback together.
    pub seconds: f64,
    /// Split of a step run as separate submissions: upload, render, score, readback;
    /// where render and score are one kernel (`fused`), render holds both and score
    /// only the counts' finish.
    pub split: [f64; 4],
    /// Whether one kernel rendered and scored (the walk on a device with subgroups).
    pub fused: bool,
    /// Every hypothesis ranked by score, best first.
    pub ranked: Vec<RankedHypothesis>,
    /// Names of the instances each hypothesis moves (one per primitive).
    pub moved: Vec<String>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The instances of node `node` (a node may hold several primitives), or those of the
/// nodes in `subtree` where it is given.
fn instances_of(scene: &Scene, node: &str, subtree: &[u32]) -> Result<Vec<usize>, RenderError> {
    let moved: Vec<usize> = scene
        .instances
        .iter()
        .enumerate()
        .filter(|(_, i)| match subtree {
            [] => i.name == node,
            nodes => nodes.binary_search(&i.node).is_ok(),
        })
        .map(|(n, _)| n)
        .collect();
    if moved.is_empty() {
        let mut names: Vec<&str> = scene.instances.iter().map(|i| i.name.as_str()).collect();
        names.dedup();
        let what = match subtree {
            [] => format!("the scene has no node named '{node}'"),
            _ => format!("no mesh is placed by node '{node}' or any node below it"),
        };
        return Err(RenderError::Input(format!(
            "{what}; its nodes with meshes are: {}",
            names.join(", ")
        )));
    }
    Ok(moved)
}

/// Centre of the world box of `instances`.
fn world_centre(scene: &Scene, instances: &[usize], bounds: &[(Vec3, Vec3)]) -> Vec3 {
    let (lo, hi) = instances.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(lo, hi), &i| {
            let inst = &scene.instances[i];
            let (a, b) = super::batch::world_bounds(
                inst.world_from_object,
                bounds[inst.mesh].0,
                bounds[inst.mesh].1,
            );
            (lo.min(a), hi.max(b))
        },
    );
    0.5 * (lo + hi)
}

/// The hypotheses best first with their pose errors; equal scores keep index order, so
/// a tie with hypothesis 0 lists it first.
fn rank(
    scores: &[GpuHypothesisScore],
    motions: &[Affine3A],
    centre: Vec3,
) -> Vec<RankedHypothesis> {
    let mut ranked: Vec<RankedHypothesis> = scores
        .iter()
        .zip(motions)
        .enumerate()
        .map(|(index, (s, m))| {
            let (r, t) = motion_error(*m, centre);
            RankedHypothesis {
                index,
                score: *s,
                rotation_error_deg: r,
                translation_error_m: t,
            }
        })
        .collect();
    ranked.sort_by(|a, b| {
        b.score
            .score
            .total_cmp(&a.score.score)
            .then(a.index.cmp(&b.index))
    });
    ranked
}

/// A stage of `moved` over `scene` seen through `camera`, observing the scene as it is
/// (its geometry-only render), its walk ordered for the camera and without back faces;
/// with the meshes' object-space bounds.
fn observed_stage(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
    scene: &Scene,
    camera: &crate::scene::Camera,
    moved: &[usize],
    (w, h): (u32, u32),
) -> Result<(HypothesisStage, Vec<(Vec3, Vec3)>), RenderError> {
    let library = MeshLibrary::build(&scene.meshes, &scene.textures);
    let gpu_library = library.upload(gpu)?;
    let bounds: Vec<(Vec3, Vec3)> = scene.meshes.iter().map(|m| m.bounds()).collect();
    let particle = ParticleScene::from_scene(scene, camera);
    let observation = GeometryBatch::new(
        gpu,
        kernels,
        &gpu_library,
        &bounds,
        std::slice::from_ref(&particle),
        (w, h),
        Roi::full(w, h),
    )?
    .render_and_read(gpu, kernels)?;
    // A node out of view gives every hypothesis the same score: nothing to rank.
    let ids: Vec<u32> = moved.iter().map(|&i| scene.instances[i].node + 1).collect();
    if !observation[0].instance.iter().any(|id| ids.contains(id)) {
        return Err(RenderError::Input(format!(
            "'{}' covers no pixel of the observation through the scene's first camera at {w} x {h} (out of view, or hidden behind other objects), so there is nothing of it to fit: pick a node in view",
            scene.instances[moved[0]].name
        )));
    }
    let mut stage = HypothesisStage::new(
        gpu,
        kernels,
        (&gpu_library, &bounds),
        &particle,
        moved,
        (w, h),
        0.01,
    )?;
    stage.set_observation(gpu, &observation[0].depth)?;
    // Culling threads the meshes for the camera as order_for_camera does.
    stage.cull_back_faces(gpu, &library, &scene.meshes)?;
    stage.bound_by_vertices(&scene.meshes);
    Ok((stage, bounds))
}

/// Runs the bench on `scene` (its first camera is the observer).
pub fn run_hypothesis_bench(
    gpu: &GpuContext,
    scene: &Scene,
    params: &HypothesisBenchParams,
) -> Result<HypothesisBenchReport, RenderError> {
    let moved = instances_of(scene, &params.node, &params.subtree)?;
    if !(1..=MAX_BENCH_K).contains(&params.k) {
        return Err(RenderError::Input(format!(
            "--k must be from 1 to {MAX_BENCH_K}, got {}",
            params.k
        )));
    }
    if !(1..=MAX_BENCH_REPEATS).contains(&params.repeats) {
        return Err(RenderError::Input(format!(
            "--repeats must be from 1 to {MAX_BENCH_REPEATS}, got {}",
            params.repeats
        )));
    }
    let camera = scene.cameras.first().ok_or(RenderError::Input(
        "the scene has no camera: the observation is rendered through its first one".into(),
    ))?;
    let (w, h) = (params.width, params.height);
    let kernels = GeometryKernels::new(gpu);
    let (mut stage, bounds) = observed_stage(gpu, &kernels, scene, camera, &moved, (w, h))?;
    stage.set_render(params.method);

    let base: Vec<Affine3A> = moved
        .iter()
        .map(|&i| scene.instances[i].world_from_object)
        .collect();
    let centre = world_centre(scene, &moved, &bounds);
    let budget = params
        .max_memory_bytes
        .unwrap_or_else(|| gpu.memory_budget());
    // The poses and their motions on the host: two transforms per moved instance.
    let host = params.k as u64 * (moved.len() as u64 + 1) * 2 * size_of::<Affine3A>() as u64;
    check_memory("host", host, budget, params)?;
    let (poses, motions) = perturbed_poses(
        &base,
        centre,
        params.k,
        params.max_translation,
        params.max_rotation_deg.to_radians(),
        params.seed,
    );
    let roi = if params.roi {
        stage.fitted_roi(&poses, 4, 1)
    } else {
        Roi::full(w, h)
    };

    let device = params.k as u64 * HypothesisStage::device_bytes_per_hypothesis(&roi, moved.len());
    check_memory("device", device, budget, params)?;
    gpu.catching_errors("render and score the hypotheses", || {
        timed_steps(gpu, &kernels, &mut stage, &poses, roi, params)
    })
    .map(|(seconds, scores, split, fused)| {
        let ranked = rank(&scores, &motions, centre);
        let rays = params.k as f64 * roi.target_pixels() as f64;
        HypothesisBenchReport {
            params: params.clone(),
            adapter: gpu.describe(),
            roi,
            hypotheses_per_second: params.k as f64 / seconds,
            rays_per_second: rays / seconds,
            seconds,
            split,
            fused,
            ranked,
            moved: moved
                .iter()
                .map(|&i| scene.instances[i].name.clone())
                .collect(),
        }
    })
}

/// Refuses a bench whose `what` memory (bytes) is over `budget`, with the numbers.
fn check_memory(
    what: &str,
    bytes: u64,
    budget: u64,
    params: &HypothesisBenchParams,
) -> Result<(), RenderError> {
    if bytes <= budget {
        return Ok(());
    }
    const MIB: u64 = 1 << 20;
    Err(RenderError::Input(format!(
        "--k {} at {} x {} needs about {} MiB of {what} memory, more than the {} MiB allowed (--max-memory-mib): lower --k, --width or --height, add --roi, or raise the bound",
        params.k,
        params.width,
        params.height,
        bytes.div_ceil(MIB),
        budget / MIB
    )))
}

/// The warm-up and the timed repetitions: (median seconds, the last step's scores, the
/// split by stage, whether render and score were fused).
fn timed_steps(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
    stage: &mut HypothesisStage,
    poses: &[Affine3A],
    roi: Roi,
    params: &HypothesisBenchParams,
) -> Result<(f64, Vec<GpuHypothesisScore>, [f64; 4], bool), RenderError> {
    // One step: upload the poses, record render + score + copy, submit, read K scores.
    let step =
        |stage: &mut HypothesisStage| -> Result<(f64, Vec<GpuHypothesisScore>), RenderError> {
            let t = Instant::now();
            stage.set_hypotheses(gpu, kernels, poses, None, roi)?;
            let mut enc = gpu.device.create_command_encoder(&Default::default());
            stage.record_scores(kernels, &mut enc)?;
            gpu.queue.submit([enc.finish()]);
            let scores = stage.read_scores(gpu)?;
            Ok((t.elapsed().as_secs_f64(), scores))
        };
    // Warm-up: allocation and the shaders' first dispatch (lavapipe compiles them then).
    step(stage)?;
    let mut times = Vec::new();
    let mut scores = Vec::new();
    for _ in 0..params.repeats {
        let (t, s) = step(stage)?;
        times.push(t);
        scores = s;
    }
    let seconds = median(times);
    let split = time_split(gpu, kernels, stage, poses, roi)?;
    Ok((
        seconds,
        scores,
        split,
        stage.fuses_render_and_score(kernels),
    ))
}

/// A step run as separate submissions, each waited for: (upload, render, score, readback)
/// seconds.
fn time_split(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
    stage: &mut HypothesisStage,
    poses: &[Affine3A],
    roi: Roi,
) -> Result<[f64; 4], RenderError> {
    let wait = || {
        gpu.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Device(format!("GPU poll failed: {e}")))
    };
    let mut split = [0.0; 4];
    {
        let t = Instant::now();
        stage.set_hypotheses(gpu, kernels, poses, None, roi)?;
        gpu.queue.submit([]);
        wait()?;
        split[0] = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let fused = stage.fuses_render_and_score(kernels);
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        if fused {
            stage.record_fused_counts(kernels, &mut enc)?;
        } else {
            stage.record_render(kernels, &mut enc)?;
        }
        gpu.queue.submit([enc.finish()]);
        wait()?;
        split[1] = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        if fused {
            stage.record_score_finish(kernels, &mut enc)?;
        } else {
            stage.record_score(kernels, &mut enc)?;
        }
        gpu.queue.submit([enc.finish()]);
        wait()?;
        split[2] = t.elapsed().as_secs_f64();
        let t = Instant::now();
        stage.read_scores(gpu)?;
        split[3] = t.elapsed().as_secs_f64();
    }
    Ok(split)
}

impl HypothesisBenchReport {
    /// The report as one JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        let best: Vec<serde_json::Value> = self
            .ranked
            .iter()
            .take(5)
            .map(|r| {
                serde_json::json!({
                    "index": r.index,
                    "score": r.score.score,
                    "agree": r.score.agree,
                    "free_space": r.score.free_space,
                    "iou": r.score.iou,
                    "rotation_error_deg": r.rotation_error_deg,
                    "translation_error_m": r.translation_error_m,
                })
            })
            .collect();
        serde_json::json!({
            "adapter": self.adapter,
            "node": self.params.node,
            "moved": self.moved,
            "k": self.params.k,
            "width": self.params.width,
            "height": self.params.height,
            "seed": self.params.seed,
            "method": self.params.method.name(),
            "roi": {"x": self.roi.x, "y": self.roi.y, "width": self.roi.width, "height": self.roi.height, "step": self.roi.step},
            "hypotheses_per_second": self.hypotheses_per_second,
            "rays_per_second": self.rays_per_second,
            "seconds_per_step": self.seconds,
            "split_seconds": {"upload": self.split[0], "render": self.split[1], "score": self.split[2], "readback": self.split[3]},
            "fused": self.fused,
            "best": best,
        })
    }

    /// The report as text.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "adapter: {}\n{} hypotheses of '{}' at {} x {}, region {} x {} at ({}, {})\n\
             {:.1} hypotheses/s, {:.2} M rays/s ({:.4} s per step: upload, render, score, readback in one submission)\n\
             split (separate submissions): upload {:.4} s, render {:.4} s, score {:.4} s, readback {:.4} s{}\n\
             best hypotheses (0 is the true pose):\n",
            self.adapter,
            self.params.k,
            self.params.node,
            self.params.width,
            self.params.height,
            self.roi.width,
            self.roi.height,
            self.roi.x,
            self.roi.y,
            self.hypotheses_per_second,
            self.rays_per_second / 1e6,
            self.seconds,
            self.split[0],
            self.split[1],
            self.split[2],
            self.split[3],
            if self.fused {
                " (render and score in one kernel: render holds both, score the finish)"
            } else {
                ""
            },
        );
        for r in self.ranked.iter().take(5) {
            s += &format!(
                "  #{:<5} score {:.4} (agree {:.3}, free space {:.3}, IoU {:.3}), rotation error {:.2} deg, translation error {:.4} m\n",
                r.index,
                r.score.score,
                r.score.agree,
                r.score.free_space,
                r.score.iou,
                r.rotation_error_deg,
                r.translation_error_m
            );
        }
        s
    }
}

/// K poses around `base` (M poses of rigidly moving instances): hypothesis 0 is `base`
/// itself, every other one the same rigid motion of all M about `centre` (world), a
/// rotation of at most `max_rotation` radians about a uniform random axis and a
/// translation uniform in the ball of radius `max_translation` metres. Seeded: the same
/// seed gives the same poses. Returns K x M poses, hypothesis-major, and the motions.
pub fn perturbed_poses(
    base: &[Affine3A],
    centre: Vec3,
    k: usize,
    max_translation: f32,
    max_rotation: f32,
    seed: u64,
) -> (Vec<Affine3A>, Vec<Affine3A>) {
    use rand_chacha::ChaCha8Rng;
    use rand_core::SeedableRng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = move || crate::random::unit_f32_of_u32(&mut rng);
    let in_ball = |unit: &mut dyn FnMut() -> f32| loop {
        let v = Vec3::new(unit(), unit(), unit()) * 2.0 - 1.0;
        if v.length_squared() <= 1.0 {
            return v;
        }
    };
    let mut poses = Vec::with_capacity(k * base.len());
    let mut motions = Vec::with_capacity(k);
    for h in 0..k {
        let motion = if h == 0 {
            Affine3A::IDENTITY
        } else {
            let axis = loop {
                let v = in_ball(&mut unit);
                if v.length_squared() > 1e-4 {
                    break v.normalize();
                }
            };
            let angle = unit() * max_rotation;
            let t = in_ball(&mut unit) * max_translation;
            Affine3A::from_translation(centre + t)
                * Affine3A::from_axis_angle(axis, angle)
                * Affine3A::from_translation(-centre)
        };
        poses.extend(base.iter().map(|b| motion * *b));
        motions.push(motion);
    }
    (poses, motions)
}

/// (rotation error in degrees, translation error of `centre` in metres) of the rigid
/// motion `motion` (a pose hypothesis relative to the true pose).
pub fn motion_error(motion: Affine3A, centre: Vec3) -> (f32, f32) {
    let q = glam::Quat::from_mat3a(&motion.matrix3);
    let angle = 2.0 * q.w.abs().min(1.0).acos();
    let moved = motion.transform_point3(centre);
    (angle.to_degrees(), (moved - centre).length())
}
