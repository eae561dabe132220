//! `imagine` and `anticipate` as library functions: the narrative's last step understood
//! into K graphs (C(t)), each imagined and settled as a particle world (X), optionally
//! run under the robot's program for a horizon (X(t+1) given U(t)) with the anticipated
//! events; then the particles, the report and the camera views written as files.

use super::error::EmulatorError;
use crate::context::{Knowledge, Plausibility, UnderstandingParams, understand_context};
use crate::imagination::actions::{self, Program};
use crate::ontology::WorldOntology;
use crate::physics::events::{self, Anticipation, PhysicalEvent};
use crate::physics::particles::{self, Particle};
use crate::render::{GpuContext, RenderSettings, SceneRenderer, image_files};
use crate::scene::Scene;
use serde_json::{Value, json};
use std::path::Path;

/// Seconds a particle may take to come to rest after it is imagined.
const SETTLE_S: f32 = 3.0;

/// What to anticipate: the robot's program (`None`: it waits) run for `horizon_s`.
#[derive(Clone, Debug)]
pub struct AnticipationRequest {
    /// Simulated seconds.
    pub horizon_s: f32,
    /// The program's text ([`actions::parse_program`]).
    pub program: Option<String>,
}

/// What imagining (and anticipating) one narrative produced.
pub struct ImaginationReport {
    /// The last step's narrative text.
    pub narrative: String,
    /// Its plausibility.
    pub plausibility: Plausibility,
    /// The settled (or, anticipated, the run) particle worlds.
    pub particles: Vec<Particle>,
    /// Per particle, the physical events of the run (empty when not anticipated).
    pub events: Vec<Vec<PhysicalEvent>>,
    /// The events anticipated across particles, with their probabilities.
    pub anticipations: Vec<Anticipation>,
    /// The program run and the horizon, when anticipated.
    pub anticipated: Option<(Option<Program>, f32)>,
}

/// C(t) ~ P(C(t) | N(t), K) then X ~ P(X | C(t)): the last step of `text` (named `source`
/// in errors) understood into `count` graphs, each imagined and settled; with `anticipate`,
/// X(t+1) ~ P(X(t+1) | U(t), X): every particle run under the program for the horizon and
/// the events anticipated. `progress` hears what is being done (for a progress bar).
pub fn imagine_particles_for(
    source: &str,
    text: &str,
    k: &WorldOntology,
    count: usize,
    seed: u64,
    anticipate: Option<&AnticipationRequest>,
    progress: &dyn Fn(String),
) -> Result<ImaginationReport, EmulatorError> {
    let program = match anticipate.and_then(|a| a.program.as_deref()) {
        Some(p) => Some(actions::parse_program(p)?),
        None => None,
    };
    let params = UnderstandingParams {
        samples: count,
        seed,
        ..Default::default()
    };
    let cu = understand_context(text, k, params)
        .map_err(|d| EmulatorError::Narrative(crate::narrative::describe(&d, Some(source))))?;
    let kb = Knowledge::new(cu.ontology());
    let step = cu
        .steps
        .last()
        .ok_or_else(|| EmulatorError::Input(format!("{source}: the narrative is empty")))?;
    if let Some(p) = &program {
        check_program(p, &step.graphs, &kb)?;
    }
    progress(format!("imagining and settling {count} particles"));
    let mut ps = particles::imagine_particles(&step.graphs, &kb, seed, SETTLE_S);
    let mut report = ImaginationReport {
        narrative: step.narrative.clone(),
        plausibility: step.plausibility.clone(),
        particles: Vec::new(),
        events: Vec::new(),
        anticipations: Vec::new(),
        anticipated: None,
    };
    if let Some(a) = anticipate {
        progress(format!(
            "simulating {} s in {} particles",
            a.horizon_s,
            ps.len()
        ));
        report.events = particles::run_particles(&mut ps, &kb, program.as_ref(), a.horizon_s);
        report.anticipations = anticipate_observation(&ps, &report.events);
        report.anticipated = Some((program, a.horizon_s));
    }
    report.particles = ps;
    Ok(report)
}

/// Every entity the program acts on is one of the narrative's, and one the gripper can
/// act on.
fn check_program(
    p: &Program,
    graphs: &[crate::context::SceneGraph],
    kb: &Knowledge,
) -> Result<(), EmulatorError> {
    let unknown = p.steps.iter().find_map(|s| {
        let e = s.schema.entity()?;
        (!graphs.iter().any(|g| g.entity(e).is_some())).then_some(e)
    });
    if let Some(id) = unknown {
        let ids: Vec<&str> = graphs
            .first()
            .map(|g| g.entities.iter().map(|e| e.id.as_str()).collect())
            .unwrap_or_default();
        return Err(EmulatorError::Input(format!(
            "--action names '{id}', which is no entity of the narrative; entities: {}",
            ids.join(", ")
        )));
    }
    if let Some(g) = graphs.first() {
        for s in &p.steps {
            actions::check_holdable(&s.schema, g, kb)
                .map_err(|e| EmulatorError::Input(format!("--action: {e}")))?;
        }
    }
    Ok(())
}

/// The events anticipated across the particles' runs, each with the weight of the
/// particles in which it happened.
pub fn anticipate_observation(
    ps: &[Particle],
    per_particle: &[Vec<PhysicalEvent>],
) -> Vec<Anticipation> {
    let weighted: Vec<(f64, Vec<PhysicalEvent>)> = ps
        .iter()
        .map(|p| p.weight)
        .zip(per_particle.iter().cloned())
        .collect();
    events::anticipate(&weighted)
}

impl ImaginationReport {
    /// The report's JSON, with `particles` (the entries `write_imagination` writes for the particles).
    pub fn to_json(&self, particles: Vec<Value>) -> Value {
        let mut v = json!({"narrative": self.narrative,
            "plausibility": {"verdict": self.plausibility.verdict.name(), "reasons": self.plausibility.reasons}});
        if let Some((program, horizon)) = &self.anticipated {
            v["horizon_s"] = json!(horizon);
            v["program"] = json!(program.as_ref().map(|p| format!("{:?}", p.steps)));
            v["anticipations"] = self.anticipations.iter().map(|x| x.to_json()).collect();
        }
        v["particles"] = particles.into();
        v
    }
}

/// Writes the report into `out` (staged: all of it or nothing; `policy` says whether `out`
/// may hold other files): `particles/` (one glTF
/// per particle), `report_name` (the JSON) and, with `render`, the camera view of every
/// particle (`views/`) and the belief view.
pub fn write_imagination(
    report: &ImaginationReport,
    out: &Path,
    policy: &crate::io::OutputPolicy,
    report_name: &str,
    render: Option<&RenderSettings>,
) -> Result<(), EmulatorError> {
    let scenes: Vec<Scene> = report
        .particles
        .iter()
        .map(|p| p.world.scene.to_scene())
        .collect();
    crate::io::write_folder(out, policy, |out| {
        let entries = write_particles(&out.join("particles"), report, &scenes)?;
        let text = serde_json::to_string_pretty(&report.to_json(entries))?;
        crate::io::write(&out.join(report_name), text.as_bytes())?;
        if let Some(settings) = render {
            render_particle_views(out, &report.particles, &scenes, settings)?;
        }
        Ok(())
    })
}

/// Writes every particle as glTF into `dir`; returns their entries for the report.
fn write_particles(
    dir: &Path,
    report: &ImaginationReport,
    scenes: &[Scene],
) -> Result<Vec<Value>, EmulatorError> {
    std::fs::create_dir_all(dir).map_err(crate::io::FileError::io("create", dir))?;
    let mut summary = Vec::new();
    for (i, (p, s)) in report.particles.iter().zip(scenes).enumerate() {
        let path = dir.join(format!("particle_{i:03}.gltf"));
        crate::scene::gltf_write::write_gltf(s, &path)?;
        let bodies: Vec<Value> = p.world.scene.bodies.iter().map(|b| {
            let (_, r, t) = b.world_from_object.to_scale_rotation_translation();
            json!({"id": b.id, "translation_m": [t.x, t.y, t.z], "rotation_xyzw": [r.x, r.y, r.z, r.w],
                "parameters": p.world.parameters.get(&b.id).map(|x| json!({"mass_kg": x.mass_kg, "friction": x.friction, "restitution": x.restitution}))})
        }).collect();
        let mut entry = json!({"particle": i, "gltf": path.file_name().and_then(|n| n.to_str()), "weight": p.weight, "graph_weight": p.graph.weight,
            "settle_s": p.settle_seconds, "bodies": bodies});
        if let Some(ev) = report.events.get(i) {
            entry["events"] = ev.iter().map(|e| json!({"event": e.kind.name(), "subject": e.subject, "object": e.object, "time_s": e.time})).collect();
        }
        summary.push(entry);
    }
    Ok(summary)
}

/// Renders every particle's camera view in one batch into `out/views/` and writes the
/// belief view into `out`.
fn render_particle_views(
    out: &Path,
    ps: &[Particle],
    scenes: &[Scene],
    settings: &RenderSettings,
) -> Result<(), EmulatorError> {
    let gpu = GpuContext::new().map_err(crate::render::RenderError::from)?;
    let (library, batch) = crate::render::particles::merge_scenes(scenes)?;
    let images = gpu.catching_errors::<_, crate::render::RenderError>(
        "render the particles' views",
        || {
            let renderer = SceneRenderer::new(&gpu, &library)?;
            renderer
                .render_batch(&gpu, &batch, settings)?
                .read_all(&gpu)
        },
    )?;
    for (i, img) in images.iter().enumerate() {
        let d = out.join("views").join(format!("particle_{i:03}"));
        std::fs::create_dir_all(&d).map_err(crate::io::FileError::io("create", &d))?;
        image_files::write_scene_images(&d, img)?;
    }
    let counted: Vec<Vec<bool>> = ps.iter().map(|p| p.world.scene.movable_nodes()).collect();
    let weights: Vec<f64> = ps.iter().map(|p| p.weight).collect();
    let (prob, rgb) = crate::render::particles::belief_view(&images, &weights, &counted)?;
    Ok(image_files::write_belief(
        out,
        settings.width,
        settings.height,
        &prob,
        &rgb,
    )?)
}
