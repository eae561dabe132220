//! The perception commands' work: a narrative's entities to look for, a BOP models
//! folder as the fit's models, one image perceived into BOP estimates and an
//! explanation, and a whole dataset evaluated.

use super::PerceptionError;
use super::attention::Attended;
use super::bop::{BopCamera, Estimate, read_json};
use super::bop_frames::{bop_pose, mesh_from_model};
use super::evaluate::{EvalModel, Recalls, average_recall};
use super::evidence::figure_ground_on_gpu;
use super::fit::{Explanation, FitParams, ObjectModel, Placement, Target, explain_observation};
use super::observation::Observation;
use crate::context::{Knowledge, SceneGraph, UnderstandingParams, understand_context};
use crate::ontology::WorldOntology;
use crate::render::GpuContext;
use crate::render::geometry::GeometryKernels;
use std::collections::BTreeMap;
use std::path::Path;

/// The fit's models from a BOP models folder (`models_info.json`, PLY in mm) and its
/// `models_classes.json` (obj_id to class, IRI, material); a class given by label only
/// is grounded in K.
pub fn load_object_models(
    dir: &Path,
    models: &BTreeMap<u32, EvalModel>,
    kb: &Knowledge,
) -> Result<Vec<ObjectModel>, PerceptionError> {
    let path = dir.join("models_classes.json");
    let classes = read_json(&path).map_err(|e| {
        PerceptionError::Input(format!("{e}; perception needs it to know what each model is (obj_id to {{\"class\", \"material\"}})"))
    })?;
    let mut out = Vec::new();
    for (&id, m) in models {
        let entry = classes.get(id.to_string()).ok_or_else(|| {
            PerceptionError::Input(format!(
                "{}: obj_id {id} has a model but no entry (expected \"{id}\": {{\"class\": ..., \"material\": ...}})",
                path.display()
            ))
        })?;
        let class = entry.get("class").and_then(|c| c.as_str()).ok_or_else(|| {
            PerceptionError::Input(format!(
                "{}: obj_id {id}: expected a \"class\" string",
                path.display()
            ))
        })?;
        let iri = match entry.get("iri").and_then(|c| c.as_str()) {
            Some(i) if !kb.k.classes().any(|c| c == i) => {
                return Err(PerceptionError::Input(format!(
                    "{}: obj_id {id}: the \"iri\" <{i}> is no class of K{}",
                    path.display(),
                    kb.class_named(class)
                        .map(|known| format!(" (its \"class\" '{class}' is <{known}>: give that IRI, or leave \"iri\" out)"))
                        .unwrap_or_else(|| ": give an IRI of K's classes, or a \"class\" label K knows".into())
                )));
            }
            Some(i) => i.to_string(),
            None => kb.class_named(class).ok_or_else(|| {
                PerceptionError::Input(format!(
                    "{}: obj_id {id}: the class '{class}' is no class of K (give its \"iri\" or a label K knows)",
                    path.display()
                ))
            })?,
        };
        let glass = entry.get("material").and_then(|c| c.as_str()) == Some("glass");
        // More than a handful of symmetries about the up axis: a body of revolution.
        let symmetric = m.symmetries.len() > 8;
        out.push(ObjectModel::new(
            id,
            class,
            &iri,
            glass,
            mesh_from_model(&m.points, &m.triangles),
            symmetric,
        ));
    }
    Ok(out)
}

/// The movable entities of the narrative's most probable scene graph with the models
/// their classes admit (the class's own, else its subclasses'); supports, agents, rooms
/// and parts are not looked for. (All the graphs the narrative leaves open:
/// [`super::emulations::emulations_from_narrative`].)
pub fn targets_from_narrative(
    text: &str,
    k: &WorldOntology,
    models: &[ObjectModel],
    seed: u64,
) -> Result<Vec<Target>, PerceptionError> {
    let cu = understand_for_perception(text, k, seed)?;
    let kb = Knowledge::new(cu.ontology());
    let step = cu
        .steps
        .last()
        .ok_or(PerceptionError::Input("the narrative is empty".into()))?;
    let g = step
        .graphs
        .iter()
        .max_by(|a, b| a.weight.total_cmp(&b.weight))
        .ok_or(PerceptionError::Input(
            "the narrative gives no scene graph".into(),
        ))?;
    Ok(targets_of_graph(&kb, g, models))
}

/// The narrative understood as perception reads it (M = 4, `seed`).
pub fn understand_for_perception(
    text: &str,
    k: &WorldOntology,
    seed: u64,
) -> Result<crate::context::ContextUnderstanding, PerceptionError> {
    let params = UnderstandingParams {
        samples: 4,
        seed,
        ..Default::default()
    };
    understand_context(text, k, params)
        .map_err(|d| PerceptionError::Narrative(crate::narrative::describe(&d, None)))
}

/// The entities of one scene graph to look for: the movable ones the narrative states,
/// and the vessels imagined for its fluids (the data may show which); supports, agents,
/// rooms, parts and fluids in a vessel are not looked for.
pub fn targets_of_graph(kb: &Knowledge, g: &SceneGraph, models: &[ObjectModel]) -> Vec<Target> {
    let np = crate::context::knowledge::np;
    let mut out = Vec::new();
    // Classes the narrative names: one entity's vaguer word does not stand for a class
    // another entity is named by ("a cup and a mug": the cup is not the mug).
    let named: Vec<&str> = g
        .entities
        .iter()
        .filter(|e| !e.inferred)
        .map(|e| e.class_iri.as_str())
        .collect();
    let attended = attended_entities(kb, g);
    for e in &g.entities {
        let vessel_of = e.inferred_for.as_ref().filter(|_| e.inferred);
        // A fluid is seen through its vessel.
        let in_vessel = kb.entity_facts(e).fluid && g.placement(&e.id).is_some();
        let skip = (e.inferred && vessel_of.is_none())
            || in_vessel
            || e.part_of.is_some()
            || kb.is_a(&e.class_iri, &np("Agent"))
            || kb.is_a(&e.class_iri, &np("Room"))
            || g.relations
                .iter()
                .any(|r| r.object == e.id && r.predicate == crate::context::Predicate::On);
        if skip {
            continue;
        }
        // The narrative's word is the most specific name the speaker used: its own
        // class's models when there are any, else those of its subclasses that no other
        // entity is named by (a "rinse fluid bottle" without a model of its own may be
        // the large or the medium one; the data decides).
        let own: Vec<usize> = (0..models.len())
            .filter(|&i| models[i].iri == e.class_iri)
            .collect();
        let candidates = if own.is_empty() {
            (0..models.len())
                .filter(|&i| {
                    kb.is_a(&models[i].iri, &e.class_iri)
                        && !named.contains(&models[i].iri.as_str())
                })
                .collect()
        } else {
            own
        };
        let placement = if crate::context::spatial::held_by(kb, g, &e.id).is_some() {
            Placement::Held
        } else {
            Placement::Resting
        };
        let support_heights = g.placement(&e.id).and_then(|r| {
            let class = g.class_of(&r.object);
            let lo = kb.triple(class, "sizeMinMetres")?.0[1];
            let hi = kb.triple(class, "sizeMaxMetres")?.0[1];
            (r.predicate == crate::context::Predicate::On).then_some((lo as f32, hi as f32))
        });
        out.push(Target {
            entity: e.id.clone(),
            class: kb.label(&e.class_iri),
            candidates,
            placement,
            support_heights,
            stands_for: vessel_of.map(|f| format!("the vessel of {f}")),
            attended: match &attended {
                None => Attended::Unstated,
                Some(a) if a.contains(&e.id) => Attended::Looked,
                Some(a) if g.ancestors(&e.id).iter().any(|p| a.contains(p)) => Attended::OnLooked,
                Some(_) => Attended::Elsewhere,
            },
        });
    }
    out
}

/// What the robot looks at: the objects of the narrative's observing events and what
/// their agents hold; None when it says nothing of looking.
fn attended_entities(kb: &Knowledge, g: &SceneGraph) -> Option<Vec<String>> {
    let np = crate::context::knowledge::np;
    let looking: Vec<_> = g
        .events
        .iter()
        .filter(|ev| kb.is_a(&ev.class_iri, &np("Observing")))
        .collect();
    if looking.is_empty() {
        return None;
    }
    let agents: Vec<&String> = looking
        .iter()
        .filter_map(|ev| ev.participants.get("agent"))
        .collect();
    let mut out: Vec<String> = looking
        .iter()
        .filter_map(|ev| ev.participants.get("object").cloned())
        .collect();
    out.extend(g.entities.iter().filter_map(|e| {
        let holder = crate::context::spatial::held_by(kb, g, &e.id)?;
        agents
            .iter()
            .any(|a| a.as_str() == holder)
            .then(|| e.id.clone())
    }));
    Some(out)
}

/// One image perceived: its explanation and BOP estimates (score: the fit's
/// log-likelihood ratio per visible pixel, squashed into (0, 1)).
pub fn perceive_image(
    (gpu, kernels): (&GpuContext, &GeometryKernels),
    obs: &Observation,
    targets: &[Target],
    models: &[ObjectModel],
    params: &FitParams,
    (scene_id, im_id): (u32, u32),
) -> Result<(Explanation, Vec<Estimate>), PerceptionError> {
    super::fit::check_fit_memory(obs.width * obs.height, targets, models, params)?;
    super::preflight::check_evidence_time(gpu, kernels, obs, &params.bounds)?;
    let started = std::time::Instant::now();
    let ev = figure_ground_on_gpu(gpu, kernels, obs)?;
    let ex = explain_observation(gpu, kernels, obs, &ev, targets, models, params)?;
    let time = started.elapsed().as_secs_f64();
    let estimates = ex
        .found
        .iter()
        .map(|f| Estimate {
            scene_id,
            im_id,
            obj_id: models[f.model].obj_id,
            score: 1.0 / (1.0 + (-f.llr / f.visible_pixels.max(1) as f64).exp()),
            pose: bop_pose(&obs.camera, f.world_from_object),
            time,
        })
        .collect();
    Ok((ex, estimates))
}

/// The explanation as JSON: the support, each entity found with its class, pose,
/// evidence and runner-up, and what was not found and why.
pub fn explanation_json(
    ex: &Explanation,
    models: &[ObjectModel],
    obs: &Observation,
) -> serde_json::Value {
    let found: Vec<serde_json::Value> = ex
        .found
        .iter()
        .map(|f| {
            let m = &models[f.model];
            let pose = bop_pose(&obs.camera, f.world_from_object);
            serde_json::json!({
                "entity": f.entity,
                "class": m.class,
                "obj_id": m.obj_id,
                "cam_R_m2c": pose.r.transpose().to_cols_array(),
                "cam_t_m2c": pose.t.to_array(),
                "log_likelihood_ratio": f.llr,
                "visible_pixels": f.visible_pixels,
                "refinement_steps_that_improved": f.effort,
                "spread": {"position_m": f.spread.0, "yaw_deg": f.spread.1},
                "hypotheses": f.hypotheses,
                "why": why(f, models),
                "runner_up": f.runner_up.map(|(c, llr)| serde_json::json!({
                    "class": models[c].class, "obj_id": models[c].obj_id, "log_likelihood_ratio": llr})),
                "class_posterior": f.class_posterior.iter().map(|&(c, p)| serde_json::json!({
                    "class": models[c].class, "obj_id": models[c].obj_id, "p": p})).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::json!({
        "support": {"height_m": ex.support.0, "from": ex.support.1},
        "found": found,
        "not_found": ex.not_found.iter().map(|n| serde_json::json!({"entity": n.entity, "reason": n.reason})).collect::<Vec<_>>(),
        "hypotheses": ex.hypotheses,
        "emulations": ex.emulations.iter().map(|e| serde_json::json!({
            "summary": e.summary, "prior": e.prior, "log_likelihood_ratio": e.llr,
            "refinement_steps_that_improved": e.effort, "posterior": e.posterior,
            "draws": e.draws})).collect::<Vec<_>>(),
    })
}

/// One sentence of evidence for a found entity.
fn why(f: &super::fit::Fitted, models: &[ObjectModel]) -> String {
    let m = &models[f.model];
    let what = if m.glass {
        "depth holes and refraction where glass would stand"
    } else {
        "depth and colour of its surface"
    };
    let mut s = format!(
        "{} pixels of the {} explain the data ({what}): log-likelihood ratio {:.0} ({:.2} per pixel) against the world without it",
        f.visible_pixels,
        m.class,
        f.llr,
        f.llr / f.visible_pixels.max(1) as f64
    );
    if let Some((c, llr)) = f.runner_up {
        let p = f.class_posterior.first().map(|x| x.1).unwrap_or(1.0);
        s += &format!(
            "; the {} rather than the {} fitted at the same place: {:.0} against {:.0} (p = {p:.2})",
            m.class, models[c].class, f.llr, llr
        );
    }
    s
}

/// The explanation in Markdown.
pub fn explanation_markdown(ex: &Explanation, models: &[ObjectModel]) -> String {
    let mut s = format!(
        "# What the robot sees\n\nSupport surface at {:.3} m (from {}).\n\n",
        ex.support.0, ex.support.1
    );
    for f in &ex.found {
        s += &format!(
            "- **{}** ({}): {}.\n",
            f.entity,
            models[f.model].class,
            why(f, models)
        );
    }
    for n in &ex.not_found {
        s += &format!("- **{}** not found: {}.\n", n.entity, n.reason);
    }
    if ex.emulations.len() > 1 {
        let mut by: Vec<_> = ex.emulations.iter().collect();
        by.sort_by(|a, b| b.posterior.total_cmp(&a.posterior));
        s += "\n## The emulations the narrative leaves open\n\n| emulation | prior | log-likelihood ratio | effort | posterior | draws |\n|---|---|---|---|---|---|\n";
        for e in &by {
            s += &format!(
                "| {} | {:.3} | {:.0} | {} | {:.3} | {} |\n",
                e.summary, e.prior, e.llr, e.effort, e.posterior, e.draws
            );
        }
        if let [a, b, ..] = by[..] {
            s += &format!(
                "\n{} rather than {}: the data earns it a log-likelihood ratio of {:.0} against {:.0} (priors {:.3} and {:.3}).\n",
                a.summary, b.summary, a.llr, b.llr, a.prior, b.prior
            );
        }
    }
    s + &format!("\n{} hypotheses rendered and scored.\n", ex.hypotheses)
}

/// The RGB image with each found entity's silhouette outline drawn in (CPU z-buffer of
/// the fitted models).
pub fn overlay(obs: &Observation, ex: &Explanation, models: &[ObjectModel]) -> image::RgbImage {
    let (w, h) = (obs.width, obs.height);
    let mut img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let c = obs.rgb[y as usize * w + x as usize] * 255.0;
        image::Rgb([c.x as u8, c.y as u8, c.z as u8])
    });
    let colours = [
        [255, 40, 40],
        [40, 220, 40],
        [60, 120, 255],
        [255, 200, 0],
        [255, 0, 255],
        [0, 220, 220],
    ];
    for (n, f) in ex.found.iter().enumerate() {
        let m = &models[f.model];
        let pose = bop_pose(&obs.camera, f.world_from_object);
        let points: Vec<glam::DVec3> = m
            .mesh
            .positions
            .iter()
            .map(|p| p.as_dvec3() * 1000.0)
            .collect();
        let depth = super::metrics::render_depth(&points, &m.mesh.triangles, &pose, &obs.k, (w, h));
        for y in 0..h {
            for x in 0..w {
                let inside = |x: usize, y: usize| depth[y * w + x] > 0.0;
                if !inside(x, y) {
                    continue;
                }
                let edge = x == 0
                    || y == 0
                    || x + 1 == w
                    || y + 1 == h
                    || !inside(x - 1, y)
                    || !inside(x + 1, y)
                    || !inside(x, y - 1)
                    || !inside(x, y + 1);
                if edge {
                    img.put_pixel(x as u32, y as u32, image::Rgb(colours[n % colours.len()]));
                }
            }
        }
    }
    img
}

/// The evidence of an explanation drawn on the image (`fit::evidence_map`): the RGB image
/// dimmed, and where a fitted object is seen, green as far as the data is better
/// explained with it than without it, red as far as worse (full at 4 log units a pixel).
pub fn evidence_image(obs: &Observation, map: &[f32]) -> image::RgbImage {
    let w = obs.width;
    image::RgbImage::from_fn(w as u32, obs.height as u32, |x, y| {
        let s = y as usize * w + x as usize;
        let grey = obs.rgb[s].dot(glam::Vec3::splat(1.0 / 3.0)) * 0.35 * 255.0;
        let v = (map[s] / 4.0).clamp(-1.0, 1.0);
        let strong = 80.0 + 175.0 * v.abs();
        let c = match map[s] {
            0.0 => [grey, grey, grey],
            x if x > 0.0 => [grey * 0.5, strong, grey * 0.5],
            _ => [strong, grey * 0.5, grey * 0.5],
        };
        image::Rgb(c.map(|v| v as u8))
    })
}

/// The camera of one image from `path`: either one `scene_camera.json` entry (an object
/// with `cam_K`) or a whole `scene_camera.json`, whose entry `image_id` is taken (a file of
/// one entry needs none; one of several refuses to guess).
pub fn read_camera(path: &Path, image_id: Option<u32>) -> Result<BopCamera, PerceptionError> {
    let v = read_json(path)?;
    if v.get("cam_K").is_some() {
        let wrapped = serde_json::json!({"0": v});
        let cams = super::bop::parse_scene_camera(&wrapped, path)?;
        return cams
            .into_values()
            .next()
            .ok_or_else(|| PerceptionError::Input(format!("{}: no camera", path.display())));
    }
    let mut cams = super::bop::parse_scene_camera(&v, path)?;
    let ids = || {
        let all: Vec<String> = cams.keys().take(8).map(u32::to_string).collect();
        format!(
            "{}{}",
            all.join(", "),
            if cams.len() > 8 { ", ..." } else { "" }
        )
    };
    match (image_id, cams.len()) {
        (_, 0) => Err(PerceptionError::Input(format!(
            "{}: no camera entry (expected {{\"<image id>\": {{\"cam_K\": [...], \"depth_scale\": ...}}}})",
            path.display()
        ))),
        (Some(id), _) => {
            let listed = ids();
            cams.remove(&id).ok_or_else(|| {
                PerceptionError::Input(format!(
                    "{}: no entry for --image-id {id} (its images: {listed})",
                    path.display()
                ))
            })
        }
        (None, 1) => Ok(cams.into_values().next().expect("one entry")),
        (None, n) => Err(PerceptionError::Input(format!(
            "{}: a scene_camera.json of {n} images ({}): give --image-id to say which image's camera this is, or pass that one entry",
            path.display(),
            ids()
        ))),
    }
}

/// Recalls overall and per condition of a dataset's estimates.
pub fn recalls_by_condition(
    images: &[(super::evaluate::EvalImage, Option<String>)],
    estimates: &[Estimate],
    models: &BTreeMap<u32, EvalModel>,
) -> (Recalls, BTreeMap<String, Recalls>) {
    let all: Vec<_> = images.iter().map(|(i, _)| i.clone()).collect();
    let overall = average_recall(&all, estimates, models);
    let mut by = BTreeMap::new();
    let names: std::collections::BTreeSet<String> =
        images.iter().filter_map(|(_, c)| c.clone()).collect();
    for c in names {
        let subset: Vec<_> = images
            .iter()
            .filter(|(_, x)| x.as_deref() == Some(c.as_str()))
            .map(|(i, _)| i.clone())
            .collect();
        by.insert(c, average_recall(&subset, estimates, models));
    }
    (overall, by)
}
