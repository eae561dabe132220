//! `naivphys demo`: the two scenarios a newcomer runs first, each through the
//! [`Emulator`]'s inference tasks, with everything the report shows recorded as it runs.
//!
//! (a) Breakfast: the narrative understood into weighted graphs, an implausible and an
//! absurd narrative caught, imagined, simulated under a tilt of the bowl, a synthetic
//! observation explained, what made the spoon leave the bowl explained, and a second
//! step whose observation decides which vessel holds the milk and so moves K's
//! probabilities (learning). (b) The sterility-testing lab: glass bottles recognised and
//! their 6D poses estimated from a synthetic observation with no depth on glass.
//!
//! A synthetic observation is the camera's view of one more world imagined from the
//! step's graphs with a seed of its own (the "real" world, whose truth the run knows),
//! through the sensor model; the camera is the robot's, aimed at the narrative's objects.

use super::ground_truth::{
    FoundRecord, found_records, glass_pixels, observation_camera, real_world,
};
use super::learning::ProbabilityUpdate;
use super::state::{ObservedChange, StateExplanation, changes_between};
use super::{Emulator, EmulatorConfig, EmulatorError, ObservationInput};
use crate::context::{
    Knowledge, Plausibility, SceneGraph, StepUnderstanding, UnderstandingParams, understand_context,
};
use crate::imagination::compiler::Motion;
use crate::ontology::WorldOntology;
use crate::perception::emulations::EmulationWeight;
use crate::perception::fit::{Explanation, FitParams, NotFound, ObjectModel};
use crate::perception::kernels::PerceptionKernels;
use crate::perception::models::{project_models, searchable_models};
use crate::perception::observation::Observation;
use crate::perception::sensor::DepthSensor;
use crate::perception::synthetic::{is_transparent, observe_scene};
use crate::physics::events::Anticipation;
use crate::physics::particles::{self, Particle};
use crate::render::image_files::{linear_to_srgb, png_bytes};
use crate::render::particles::{belief_view, merge_scenes};
use crate::render::{GpuContext, RenderSettings, SceneRenderer, Shading};
use crate::scene::{Camera, Scene};
use glam::Vec3;
use std::path::Path;
use std::time::Instant;

/// Seed offset of the "real" world of a synthetic observation.
const TRUTH_SEED: u64 = 1000;
/// The breakfast's narrative (the words).
pub const BREAKFAST: &str = "The spoon is in the red plastic bowl. The machine looks at the bowl.";
/// The breakfast's second step: the milk's vessel is left open (K: bottle, carton, cup).
pub const BREAKFAST_MILK: &str = "The milk is on the table.";
/// A narrative K finds implausible.
pub const IMPLAUSIBLE: &str = "The robot is in the fridge.";
/// A narrative K finds absurd.
pub const ABSURD: &str = "The bottle is left to the bottle.";
/// The robot's program whose consequences the breakfast anticipates.
pub const TILT: &str = "tilt bowl_1 55 for 1 s; wait 1";
/// The candidates state explanation weighs.
pub const STATE_CANDIDATES: [&str; 3] = [
    "wait 2",
    "tilt bowl_1 10 for 1 s; wait 1",
    "tilt bowl_1 120 for 1 s; wait 1",
];
/// What really happens to the breakfast's world between two observations (the emulator
/// is not told; it infers it among [`STATE_CANDIDATES`]).
pub const WHAT_HAPPENED: &str = "tilt bowl_1 120 for 1 s; wait 1";
/// The lab's narrative (the words).
pub const LABORATORY: &str = "A robot is in the laboratory and this robot observes the table. A yellow fluid is right to the large rinse fluid bottle.";
/// Particle views drawn per imagination in the report.
const VIEWS_SHOWN: usize = 4;
/// Graphs drawn per understood narrative.
const GRAPHS_SHOWN: usize = 3;

/// How the demo runs.
#[derive(Clone, Debug)]
pub struct DemoConfig {
    /// Particles of each belief.
    pub particles: usize,
    /// Image width of the views and observations.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Samples per pixel of the views (a square).
    pub spp: u32,
    /// Seed of every draw.
    pub seed: u64,
    /// The fit's settings.
    pub fit: FitParams,
}

impl Default for DemoConfig {
    fn default() -> DemoConfig {
        DemoConfig {
            particles: 16,
            width: 320,
            height: 240,
            spp: 4,
            seed: 1,
            fit: FitParams::default(),
        }
    }
}

/// A narrative understood (context understanding).
#[derive(Clone, Debug)]
pub struct UnderstandingRecord {
    /// t.
    pub t: usize,
    /// The narrative.
    pub narrative: String,
    /// Its plausibility.
    pub plausibility: Plausibility,
    /// Leaves of the sampling tree.
    pub leaves: usize,
    /// The most probable distinct graphs, most probable first.
    pub graphs: Vec<SceneGraph>,
    /// Seconds.
    pub seconds: f64,
}

/// A belief imagined, or run ahead (the views the report shows).
#[derive(Clone, Debug)]
pub struct ViewsRecord {
    /// Particle views (paths relative to the output folder).
    pub views: Vec<String>,
    /// Belief view: probability that a movable object is seen at a pixel.
    pub belief: String,
    /// Belief view: the weighted mean colour.
    pub belief_rgb: String,
}

/// Imagination of one step.
#[derive(Clone, Debug)]
pub struct ImaginationRecord {
    /// t.
    pub t: usize,
    /// Particles imagined.
    pub particles: usize,
    /// Mean simulated seconds they took to come to rest.
    pub mean_settle_s: f32,
    /// Their views.
    pub views: ViewsRecord,
    /// Seconds (imagining and settling; rendering not counted).
    pub seconds: f64,
}

/// Anticipation under a program.
#[derive(Clone, Debug)]
pub struct AnticipationRecord {
    /// The program.
    pub program: String,
    /// Simulated seconds.
    pub horizon_s: f32,
    /// The events the particles agree on.
    pub anticipations: Vec<Anticipation>,
    /// The views after the run.
    pub views: ViewsRecord,
    /// Seconds.
    pub seconds: f64,
}

/// An observation explained.
#[derive(Clone, Debug)]
pub struct ObservationRecord {
    /// t.
    pub t: usize,
    /// The real world's movable entities: (id, class label, transparent).
    pub truth: Vec<(String, String, bool)>,
    /// Pixels showing glass, and of them those with a depth return.
    pub glass_pixels: (usize, usize),
    /// What was found.
    pub found: Vec<FoundRecord>,
    /// What was not, with the reason.
    pub not_found: Vec<NotFound>,
    /// The emulations weighed by the data.
    pub emulations: Vec<EmulationWeight>,
    /// Hypotheses rendered and scored.
    pub hypotheses: usize,
    /// The observation's colour, depth and the fitted poses overlaid (paths).
    pub images: [String; 3],
    /// Seconds (explanation only).
    pub seconds: f64,
}

/// State explanation from two observations.
#[derive(Clone, Debug)]
pub struct StateRecord {
    /// What really happened to the real world (the emulator is not told).
    pub happened: String,
    /// The observation after, explained.
    pub after: ObservationRecord,
    /// The changes the two explanations show.
    pub observed: Vec<ObservedChange>,
    /// What explains them (`None` when the data shows no change).
    pub explanation: Option<StateExplanation>,
    /// Seconds.
    pub seconds: f64,
}

/// Learning from an observation.
#[derive(Clone, Debug)]
pub struct LearningRecord {
    /// What the outcomes came from.
    pub source: String,
    /// The probabilities K changed.
    pub updates: Vec<ProbabilityUpdate>,
    /// What could not be learnt, and why.
    pub notes: Vec<String>,
    /// The learnt ontology (path), when saved.
    pub saved: Option<String>,
    /// Seconds.
    pub seconds: f64,
}

/// One scenario, task by task.
#[derive(Clone, Debug, Default)]
pub struct ScenarioRun {
    /// Short name (`breakfast`).
    pub name: String,
    /// Title.
    pub title: String,
    /// Context understanding, per step.
    pub understanding: Vec<UnderstandingRecord>,
    /// Narratives checked for plausibility on their own.
    pub checks: Vec<UnderstandingRecord>,
    /// Imagination, per step.
    pub imagination: Vec<ImaginationRecord>,
    /// Anticipation.
    pub anticipation: Vec<AnticipationRecord>,
    /// Observation explanation, per observation.
    pub observation: Vec<ObservationRecord>,
    /// State explanation.
    pub state: Vec<StateRecord>,
    /// Learning.
    pub learning: Vec<LearningRecord>,
}

/// What the demo did.
#[derive(Clone, Debug)]
pub struct DemoRun {
    /// Its configuration.
    pub config: DemoConfig,
    /// The adapter that rendered.
    pub adapter: String,
    /// The scenarios.
    pub scenarios: Vec<ScenarioRun>,
    /// Seconds in all.
    pub seconds: f64,
}

/// Everything a scenario needs that does not change.
struct Stage<'a> {
    gpu: &'a GpuContext,
    kernels: PerceptionKernels,
    config: &'a DemoConfig,
    out: &'a Path,
    progress: &'a dyn Fn(&str),
}

/// Runs both scenarios, writing their images under `out/images/`.
pub fn run_demo(
    gpu: &GpuContext,
    k: &WorldOntology,
    config: &DemoConfig,
    out: &Path,
    progress: &dyn Fn(&str),
) -> Result<DemoRun, EmulatorError> {
    let started = Instant::now();
    let dir = out.join("images");
    std::fs::create_dir_all(&dir).map_err(crate::io::FileError::io("create", &dir))?;
    let stage = Stage {
        gpu,
        kernels: PerceptionKernels::new(gpu),
        config,
        out,
        progress,
    };
    let scenarios = vec![breakfast(&stage, k)?, laboratory(&stage, k)?];
    Ok(DemoRun {
        config: config.clone(),
        adapter: gpu.describe(),
        scenarios,
        seconds: started.elapsed().as_secs_f64(),
    })
}

fn emulator(k: &WorldOntology, config: &DemoConfig) -> Emulator {
    Emulator::new(
        k,
        EmulatorConfig {
            particles: config.particles,
            seed: config.seed,
            ..Default::default()
        },
    )
}

fn breakfast(s: &Stage, k: &WorldOntology) -> Result<ScenarioRun, EmulatorError> {
    let mut run = scenario("breakfast", "Breakfast: the spoon in the red plastic bowl");
    let mut e = emulator(k, s.config);
    (s.progress)("breakfast: understanding and imagining");
    run.understanding.push(understand(&mut e, BREAKFAST)?);
    for text in [IMPLAUSIBLE, ABSURD] {
        run.checks.push(check(k, text, s.config)?);
    }
    run.imagination.push(imagine(s, &mut e, "breakfast_t0")?);
    (s.progress)("breakfast: explaining an observation");
    let before = observe_explained(s, &e, None, "breakfast_t0", &DepthSensor::default())?;
    run.observation.push(before.record.clone());
    (s.progress)("breakfast: anticipating the tilt");
    let started = Instant::now();
    let horizon = 2.0;
    let anticipations = e.anticipate(Some(TILT), horizon)?.to_vec();
    let seconds = started.elapsed().as_secs_f64();
    run.anticipation.push(AnticipationRecord {
        program: TILT.into(),
        horizon_s: horizon,
        anticipations,
        views: views(s, e.belief(), "breakfast_tilted")?,
        seconds,
    });
    (s.progress)("breakfast: explaining what happened");
    run.state
        .push(explain_what_happened(s, &e, before, horizon)?);
    (s.progress)("breakfast: the milk's vessel, seen and learnt");
    run.understanding.push(understand(&mut e, BREAKFAST_MILK)?);
    run.imagination.push(imagine(s, &mut e, "breakfast_t1")?);
    let milk = observe_explained(
        s,
        &e,
        Some("MilkCarton"),
        "breakfast_t1",
        &DepthSensor::default(),
    )?;
    run.observation.push(milk.record);
    run.learning.push(learn(
        s,
        &mut e,
        (&milk.explanation, &milk.models),
        "the vessel the observation of t = 1 found holding the milk",
        Some("learnt.ofn"),
    )?);
    Ok(run)
}

fn laboratory(s: &Stage, k: &WorldOntology) -> Result<ScenarioRun, EmulatorError> {
    let mut run = scenario(
        "laboratory",
        "Sterility-testing lab: transparent bottles with no depth on glass",
    );
    let mut e = emulator(k, s.config);
    (s.progress)("laboratory: understanding and imagining");
    run.understanding.push(understand(&mut e, LABORATORY)?);
    run.imagination.push(imagine(s, &mut e, "laboratory_t0")?);
    (s.progress)("laboratory: recognising the glass");
    let no_depth_on_glass = DepthSensor {
        glass_dropout: 1.0,
        ..Default::default()
    };
    let seen = observe_explained(s, &e, None, "laboratory_t0", &no_depth_on_glass)?;
    run.observation.push(seen.record);
    run.learning.push(learn(
        s,
        &mut e,
        (&seen.explanation, &seen.models),
        "the vessel the observation found holding the yellow fluid",
        None,
    )?);
    Ok(run)
}

/// State explanation from images: the real world of the first observation is run under
/// [`WHAT_HAPPENED`] (which the emulator is not told), seen again by the same camera and
/// explained; the changes between the two explanations ([`changes_between`]) are what
/// the candidates must explain.
fn explain_what_happened(
    s: &Stage,
    e: &Emulator,
    before: Seen,
    horizon_s: f32,
) -> Result<StateRecord, EmulatorError> {
    let Seen {
        explanation: first,
        models,
        mut real,
        camera,
        ..
    } = before;
    let kb = Knowledge::new(e.context().ontology());
    let program = crate::imagination::actions::parse_program(WHAT_HAPPENED)?;
    particles::run_particles(
        std::slice::from_mut(&mut real),
        &kb,
        Some(&program),
        horizon_s,
    );
    let seed = s.config.seed + TRUTH_SEED + 500;
    let after = observe_world(
        s,
        e,
        real,
        camera,
        ("breakfast_after", seed),
        &DepthSensor::default(),
    )?;
    let started = Instant::now();
    let graph = most_probable(e.context().leaves()).into_iter().next();
    let observed = graph
        .map(|g| changes_between(&g, &first, &after.explanation, &models))
        .unwrap_or_default();
    let explanation = if observed.is_empty() {
        None
    } else {
        Some(e.explain_state(&observed, &STATE_CANDIDATES, horizon_s)?)
    };
    Ok(StateRecord {
        happened: WHAT_HAPPENED.into(),
        after: after.record,
        observed,
        explanation,
        seconds: started.elapsed().as_secs_f64(),
    })
}

fn scenario(name: &str, title: &str) -> ScenarioRun {
    ScenarioRun {
        name: name.into(),
        title: title.into(),
        ..Default::default()
    }
}

/// Learning from an explanation's outcomes; with `saved`, the learnt K written there.
fn learn(
    s: &Stage,
    e: &mut Emulator,
    (ex, models): (&Explanation, &[ObjectModel]),
    source: &str,
    saved: Option<&str>,
) -> Result<LearningRecord, EmulatorError> {
    let started = Instant::now();
    let (updates, notes) = e.learn_from_explanation(ex, models);
    if let Some(name) = saved {
        e.save_ontology(&s.out.join(name), "http://www.naivphys.org/ont/learnt.owl")?;
    }
    Ok(LearningRecord {
        source: source.into(),
        updates,
        notes,
        saved: saved.map(str::to_string),
        seconds: started.elapsed().as_secs_f64(),
    })
}

fn understand(e: &mut Emulator, text: &str) -> Result<UnderstandingRecord, EmulatorError> {
    let started = Instant::now();
    let step = e.understand_context(text)?;
    Ok(understanding_record(step, started))
}

/// A narrative understood on its own, for its plausibility.
fn check(
    k: &WorldOntology,
    text: &str,
    config: &DemoConfig,
) -> Result<UnderstandingRecord, EmulatorError> {
    let started = Instant::now();
    let params = UnderstandingParams {
        samples: config.particles.max(1),
        seed: config.seed,
        ..Default::default()
    };
    let cu = understand_context(text, k, params)
        .map_err(|d| EmulatorError::Narrative(crate::narrative::describe(&d, None)))?;
    let step = cu
        .steps
        .last()
        .ok_or_else(|| EmulatorError::Input("the narrative is empty".into()))?;
    Ok(understanding_record(step, started))
}

fn understanding_record(step: &StepUnderstanding, started: Instant) -> UnderstandingRecord {
    UnderstandingRecord {
        t: step.t,
        narrative: step.narrative.clone(),
        plausibility: step.plausibility.clone(),
        leaves: step.leaves,
        graphs: most_probable(&step.graphs),
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// The sampled graphs' distinct contents, most probable first.
fn most_probable(graphs: &[SceneGraph]) -> Vec<SceneGraph> {
    let mut out: Vec<SceneGraph> = Vec::new();
    let mut sorted: Vec<&SceneGraph> = graphs.iter().collect();
    sorted.sort_by(|a, b| b.weight.total_cmp(&a.weight));
    for g in sorted {
        let key = crate::context::content_key::graph_content_key(g);
        if !out
            .iter()
            .any(|o| crate::context::content_key::graph_content_key(o) == key)
        {
            out.push(g.clone());
        }
        if out.len() == GRAPHS_SHOWN {
            break;
        }
    }
    out
}

fn imagine(s: &Stage, e: &mut Emulator, name: &str) -> Result<ImaginationRecord, EmulatorError> {
    let started = Instant::now();
    e.imagine();
    let seconds = started.elapsed().as_secs_f64();
    let ps = e.belief();
    let mean_settle_s = ps.iter().map(|p| p.settle_seconds).sum::<f32>() / ps.len().max(1) as f32;
    Ok(ImaginationRecord {
        t: e.context().steps.len().saturating_sub(1),
        particles: ps.len(),
        mean_settle_s,
        views: views(s, e.belief(), name)?,
        seconds,
    })
}

fn settings(config: &DemoConfig) -> RenderSettings {
    RenderSettings {
        width: config.width,
        height: config.height,
        spp: config.spp,
        shading: Shading::Lambert,
        background: Vec3::new(0.55, 0.65, 0.8),
        ..Default::default()
    }
}

/// The particles' views (the first few) and their belief view, written as PNG.
fn views(s: &Stage, ps: &[Particle], name: &str) -> Result<ViewsRecord, EmulatorError> {
    let settings = settings(s.config);
    let scenes: Vec<Scene> = ps.iter().map(|p| p.world.scene.to_scene()).collect();
    check_views_estimate(s, &scenes, &settings)?;
    let (library, batch) = merge_scenes(&scenes)?;
    let images = SceneRenderer::new(s.gpu, &library)?
        .render_batch(s.gpu, &batch, &settings)?
        .read_all(s.gpu)?;
    let mut record = ViewsRecord {
        views: Vec::new(),
        belief: format!("images/{name}_belief.png"),
        belief_rgb: format!("images/{name}_belief_rgb.png"),
    };
    let (w, h) = (settings.width, settings.height);
    for (i, img) in images.iter().take(VIEWS_SHOWN).enumerate() {
        let path = format!("images/{name}_particle_{i}.png");
        write_rgb(&s.out.join(&path), w, h, &img.rgb)?;
        record.views.push(path);
    }
    let counted: Vec<Vec<bool>> = ps.iter().map(|p| p.world.scene.movable_nodes()).collect();
    let weights: Vec<f64> = ps.iter().map(|p| p.weight).collect();
    let (prob, rgb) = belief_view(&images, &weights, &counted)?;
    write_rgb(&s.out.join(&record.belief_rgb), w, h, &rgb)?;
    let grey: Vec<[f32; 3]> = prob.iter().map(|p| [1.0 - p.clamp(0.0, 1.0); 3]).collect();
    write_srgb(&s.out.join(&record.belief), w, h, &grey)?;
    Ok(record)
}

/// Refuses to render the views of `scenes` when their estimate, from the first scene
/// rendered alone at one sample a pixel (timed after one untimed run that builds the
/// pipelines), is past the demo's bound: the views' rays grow with particles, pixels and
/// samples, and at 1280x960 with 64 samples they take hours on a CPU.
fn check_views_estimate(
    s: &Stage,
    scenes: &[Scene],
    settings: &RenderSettings,
) -> Result<(), EmulatorError> {
    let bounds = s.config.fit.bounds;
    if !bounds.max_seconds.is_finite() || scenes.is_empty() {
        return Ok(());
    }
    let one = RenderSettings {
        spp: 1,
        ..settings.clone()
    };
    let (library, batch) = merge_scenes(&scenes[..1])?;
    let renderer = SceneRenderer::new(s.gpu, &library)?;
    renderer
        .render_batch(s.gpu, &batch, &one)?
        .read_all(s.gpu)?;
    let started = Instant::now();
    renderer
        .render_batch(s.gpu, &batch, &one)?
        .read_all(s.gpu)?;
    let per_view_sample = started.elapsed().as_secs_f64();
    let samples = scenes.len() as f64 * settings.spp as f64;
    let estimate = crate::budget::Estimate {
        seconds: per_view_sample * samples,
        bytes: 0,
        basis: format!(
            "{} views of {}x{} at {} samples a pixel; one view at one sample took {per_view_sample:.2} s here",
            scenes.len(),
            settings.width,
            settings.height,
            settings.spp
        ),
    };
    let what = "rendering the particles' views";
    crate::budget::check(what, &estimate, &bounds)
        .map_err(crate::perception::PerceptionError::from)?;
    Ok(())
}

/// Linear colour written as an sRGB PNG.
fn write_rgb(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), EmulatorError> {
    let srgb: Vec<[f32; 3]> = rgb.iter().map(|c| c.map(linear_to_srgb)).collect();
    write_srgb(path, w, h, &srgb)
}

fn write_srgb(path: &Path, w: u32, h: u32, srgb: &[[f32; 3]]) -> Result<(), EmulatorError> {
    let bytes: Vec<u8> = srgb
        .iter()
        .flat_map(|c| c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8))
        .collect();
    let img = image::RgbImage::from_raw(w, h, bytes).ok_or_else(|| {
        EmulatorError::Input(format!(
            "{}: image size {w} x {h} does not match its pixels",
            path.display()
        ))
    })?;
    Ok(crate::io::write(path, &png_bytes(img)?)?)
}

/// A synthetic observation of a real world made, explained by the emulator, and the
/// explanation compared with that world.
fn observe_explained(
    s: &Stage,
    e: &Emulator,
    prefer: Option<&str>,
    name: &str,
    sensor: &DepthSensor,
) -> Result<Seen, EmulatorError> {
    let seed = s.config.seed + TRUTH_SEED + e.context().steps.len() as u64;
    let real = real_world(e, prefer, seed)?;
    let camera = observation_camera(&real.world.scene.to_scene(), &real.world.scene.bodies)?;
    observe_world(s, e, real, camera, (name, seed), sensor)
}

/// An observation explained, with what it needs to be read further.
struct Seen {
    record: ObservationRecord,
    explanation: Explanation,
    models: Vec<ObjectModel>,
    /// The world it was made of, and the camera that saw it.
    real: Particle,
    camera: Camera,
}

/// `camera`'s synthetic observation of `real` (written as `name`'s images, the sensor
/// drawing with `seed`) explained by the emulator and compared with `real`.
fn observe_world(
    s: &Stage,
    e: &Emulator,
    real: Particle,
    camera: Camera,
    (name, seed): (&str, u64),
    sensor: &DepthSensor,
) -> Result<Seen, EmulatorError> {
    let scene = real.world.scene.to_scene();
    let settings = settings(s.config);
    let synthetic = observe_scene(s.gpu, &scene, &camera, &settings, sensor, seed)?;
    let obs = &synthetic.observation;
    let kb = Knowledge::new(e.context().ontology());
    let models = searchable_models(&project_models(&kb));
    let started = Instant::now();
    let ex = e.explain_observation(&ObservationInput {
        gpu: s.gpu,
        kernels: &s.kernels,
        observation: obs,
        models: &models,
        fit: s.config.fit,
    })?;
    let seconds = started.elapsed().as_secs_f64();
    let images = [
        format!("images/{name}_observed_rgb.png"),
        format!("images/{name}_observed_depth.png"),
        format!("images/{name}_fitted.png"),
    ];
    let (w, h) = (settings.width, settings.height);
    let rgb: Vec<[f32; 3]> = obs.rgb.iter().map(|c| c.to_array()).collect();
    write_srgb(&s.out.join(&images[0]), w, h, &rgb)?;
    write_srgb(&s.out.join(&images[1]), w, h, &depth_picture(obs))?;
    let overlay = crate::perception::reports::overlay(obs, &ex, &models);
    crate::io::write(&s.out.join(&images[2]), &png_bytes(overlay)?)?;
    let record = ObservationRecord {
        t: e.context().steps.len().saturating_sub(1),
        truth: real
            .world
            .scene
            .bodies
            .iter()
            .filter(|b| !matches!(b.motion, Motion::Fixed))
            .map(|b| {
                (
                    b.id.clone(),
                    kb.label(&b.class_iri),
                    is_transparent(&b.material),
                )
            })
            .collect(),
        glass_pixels: glass_pixels(&synthetic),
        found: found_records(&ex, &models, &real.world.scene.bodies, &kb),
        not_found: ex.not_found.clone(),
        emulations: ex.emulations.clone(),
        hypotheses: ex.hypotheses,
        images,
        seconds,
    };
    Ok(Seen {
        record,
        explanation: ex,
        models,
        real,
        camera,
    })
}

/// Depth as grey (near bright), black where the sensor had no return.
fn depth_picture(obs: &Observation) -> Vec<[f32; 3]> {
    let depth = obs.depth.clone().unwrap_or_default();
    let seen: Vec<f32> = depth.iter().copied().filter(|z| *z > 0.0).collect();
    let lo = seen.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = seen.iter().copied().fold(0.0f32, f32::max);
    depth
        .iter()
        .map(|&z| {
            if z <= 0.0 {
                [0.0; 3]
            } else {
                [1.0 - 0.8 * (z - lo) / (hi - lo).max(1e-6); 3]
            }
        })
        .collect()
}
