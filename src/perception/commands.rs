//! `naivphys perceive` and `naivphys eval`: files in, files out (each written whole:
//! temporary file, then rename).

use super::PerceptionError;
use super::bop::{Estimate, results_csv};
use super::dataset::{BopDataset, load_dataset_within, load_models_within};
use super::declared::with_declared_classes;
use super::emulations::{emulations_from_narrative, explain_emulations};
use super::evaluate::Recalls;
use super::evidence::figure_ground_on_gpu;
use super::fit::{FitParams, ObjectModel, Rests, evidence_map};
use super::models::ExportedModel;
use super::observation::Observation;
use super::perceive::{read_camera, recalls_by_condition};
use super::reports::{evidence_image, explanation_json, explanation_markdown, overlay};
use super::targets::load_object_models;
use crate::context::Knowledge;
use crate::ontology::WorldOntology;
use crate::perception::kernels::PerceptionKernels;
use crate::render::GpuContext;
use std::path::Path;

fn write(path: &Path, bytes: &[u8]) -> Result<(), PerceptionError> {
    Ok(crate::io::write(path, bytes)?)
}

fn png(img: image::RgbImage) -> Result<Vec<u8>, PerceptionError> {
    Ok(crate::render::image_files::png_bytes(img)?)
}

/// What a command fits: its models, the project's exported models when it uses them,
/// and K with the classes the models folder declares ([`super::declared`]).
struct CommandModels {
    fit: Vec<ObjectModel>,
    project: Option<Vec<ExportedModel>>,
    k: WorldOntology,
}

/// The models to fit: `models` when given, else the project's own models of K's classes
/// exported into the staging folder's scratch (never moved into the output), which are
/// returned too; with K and the classes the folder declares.
fn command_models(
    (models, max_triangles): (Option<&Path>, usize),
    scratch: &Path,
    k: &WorldOntology,
    rests: Rests,
) -> Result<CommandModels, PerceptionError> {
    let kb = Knowledge::new(k);
    let (dir, project) = match models {
        Some(d) => (d.to_path_buf(), None),
        None => {
            let d = scratch.join(crate::io::SCRATCH).join("models");
            let project = super::models::project_models(&kb);
            super::models::export_models(&project, &d)?;
            (d, Some(project))
        }
    };
    let eval = load_models_within(&dir, max_triangles)?;
    let k = with_declared_classes(k, &dir, &eval)?;
    let fit = load_object_models(&dir, &eval, &Knowledge::new(&k), rests)?;
    Ok(CommandModels { fit, project, k })
}

/// The models an evaluation fits: `--models`, else the dataset's own when they say which
/// class each is, else the project's, which must then be the dataset's.
fn eval_models(
    k: &WorldOntology,
    d: &BopDataset,
    input: &EvalInput,
    out: &Path,
    rests: Rests,
) -> Result<CommandModels, PerceptionError> {
    let own = input.dataset.join("models");
    let dir = match input.models {
        Some(m) => Some(m.to_path_buf()),
        None if own.join("models_classes.json").exists() => Some(own.clone()),
        None => None,
    };
    let models = command_models((dir.as_deref(), input.max_model_triangles), out, k, rests)?;
    if let Some(project) = &models.project {
        check_same_models(project, d, &own)?;
    }
    Ok(models)
}

/// The project's models used for a dataset whose `models/` does not say which class each
/// is must be the dataset's models: same obj_ids, same sizes.
fn check_same_models(
    project: &[ExportedModel],
    d: &BopDataset,
    models_dir: &Path,
) -> Result<(), PerceptionError> {
    for (id, m) in &d.models {
        let ours = project.iter().find(|f| f.obj_id == *id);
        let diameter = ours.map(|o| o.info.diameter);
        let same = diameter.is_some_and(|dm| (dm - m.diameter).abs() <= 0.01 * m.diameter + 0.5);
        if !same {
            return Err(PerceptionError::Input(format!(
                "{}: there is no models_classes.json, and obj_id {id} (diameter {:.1} mm) is not the project's obj_id {id} ({}): say which class each model is in models_classes.json, or give --models",
                models_dir.display(),
                m.diameter,
                match (ours, diameter) {
                    (Some(o), Some(dm)) => format!("{}, diameter {dm:.1} mm", o.label),
                    _ => "no such model".to_string(),
                }
            )));
        }
    }
    Ok(())
}

/// The image's ground-truth instances at least [`super::evaluate::MIN_VISIBLE_FRACTION`]
/// visible (an instance without a visibility counts as visible).
fn targets_of_image(im: &super::dataset::DatasetImage) -> usize {
    (0..im.gt.len())
        .filter(|&i| {
            im.visible_fraction.get(i).copied().unwrap_or(1.0)
                >= super::evaluate::MIN_VISIBLE_FRACTION
        })
        .count()
}

/// What `naivphys perceive` is given.
pub struct PerceiveInput<'a> {
    /// The narrative's text and its name for messages.
    pub narrative: (&'a str, &'a str),
    /// RGB PNG.
    pub rgb: &'a Path,
    /// 16-bit depth PNG.
    pub depth: Option<&'a Path>,
    /// The image's `scene_camera.json` entry, or a whole `scene_camera.json`.
    pub camera: &'a Path,
    /// Which entry of a whole `scene_camera.json` is this image's.
    pub image_id: Option<u32>,
    /// BOP models folder with `models_classes.json`.
    pub models: Option<&'a Path>,
    /// Output folder.
    pub out: &'a Path,
    /// Write into `out` although it holds other files (replacing files of the same name).
    pub force: bool,
    /// The most triangles a model may have.
    pub max_model_triangles: usize,
}

impl PerceiveInput<'_> {
    /// What may be written where: none of the inputs inside the output.
    fn policy(&self) -> crate::io::OutputPolicy {
        let mut p = crate::io::OutputPolicy::out(self.force)
            .input("--narrative", Path::new(self.narrative.0))
            .input("--rgb", self.rgb)
            .input("--camera", self.camera);
        if let Some(d) = self.depth {
            p = p.input("--depth", d);
        }
        if let Some(m) = self.models {
            p = p.input("--models", m);
        }
        p
    }
}

/// Perceives one image: `estimates.csv`, `explanation.json`, `explanation.md`,
/// `overlay.png` and `evidence.png` in the output folder. Returns the Markdown
/// explanation.
pub fn perceive_command(
    gpu: &GpuContext,
    k: &WorldOntology,
    input: &PerceiveInput,
    params: &FitParams,
) -> Result<String, PerceptionError> {
    // Staged: a failure leaves the output folder as it was.
    crate::io::write_folder(input.out, &input.policy(), |out| {
        perceive_into(gpu, k, input, params, out)
    })
}

fn perceive_into(
    gpu: &GpuContext,
    k: &WorldOntology,
    input: &PerceiveInput,
    params: &FitParams,
    out: &Path,
) -> Result<String, PerceptionError> {
    // The images and camera first: a wrong one is refused before any work.
    let cam = read_camera(input.camera, input.image_id)?;
    let obs = Observation::load(input.rgb, input.depth, &cam)?;
    let CommandModels { fit: models, k, .. } = command_models(
        (input.models, input.max_model_triangles),
        out,
        k,
        params.rests,
    )?;
    let emulations = emulations_from_narrative(input.narrative.1, &k, &models, params.seed)
        .map_err(|e| PerceptionError::Input(format!("{}: {e}", input.narrative.0)))?;
    let kernels = PerceptionKernels::new(gpu);
    let (ex, estimates) =
        explain_emulations((gpu, &kernels), &obs, &emulations, &models, params, (0, 0))?;
    let md = explanation_markdown(&ex, &models);
    let json = serde_json::to_string_pretty(&explanation_json(&ex, &models, &obs))?;
    write(
        &out.join("estimates.csv"),
        results_csv(&estimates).as_bytes(),
    )?;
    write(&out.join("explanation.json"), json.as_bytes())?;
    write(&out.join("explanation.md"), md.as_bytes())?;
    write(&out.join("overlay.png"), &png(overlay(&obs, &ex, &models))?)?;
    let ev = figure_ground_on_gpu(gpu, &kernels, &obs)?;
    let map = evidence_map(gpu, &kernels, &obs, &ev, &ex, &models, params)?;
    write(&out.join("evidence.png"), &png(evidence_image(&obs, &map))?)?;
    Ok(md)
}

/// What `naivphys eval` measured.
#[derive(Clone, Debug)]
pub struct EvalSummary {
    /// Recalls over all images.
    pub overall: Recalls,
    /// Per condition (when the dataset has `conditions.json`).
    pub by_condition: std::collections::BTreeMap<String, Recalls>,
    /// Mean seconds per image.
    pub seconds_per_image: f64,
    /// Images perceived.
    pub images: usize,
    /// The estimates.
    pub estimates: Vec<Estimate>,
}

fn recalls_json(r: &Recalls) -> serde_json::Value {
    serde_json::json!({"AR": r.ar, "AR_VSD": r.ar_vsd, "AR_MSSD": r.ar_mssd, "AR_MSPD": r.ar_mspd,
        "recognition_accuracy": r.recognition, "targets": r.targets})
}

/// What `naivphys eval` is given.
pub struct EvalInput<'a> {
    /// The BOP dataset's root.
    pub dataset: &'a Path,
    /// A BOP models folder with `models_classes.json` (default: the dataset's own when it
    /// has one, else the project's models, which must then be the dataset's).
    pub models: Option<&'a Path>,
    /// BOP targets (`test_targets_bop19.json` form) that replace the dataset's own.
    pub targets: Option<&'a Path>,
    /// Output folder.
    pub out: &'a Path,
    /// Only the first this many images of each scene.
    pub images_per_scene: Option<usize>,
    /// Write into `out` although it holds other files (replacing files of the same name).
    pub force: bool,
    /// The most triangles a model may have.
    pub max_model_triangles: usize,
}

/// Runs perception on every image of the dataset (the first `images_per_scene` of each
/// scene when given) and writes `results.csv`, `metrics.json`, `report.html`, and one
/// overlay and one explanation (`explanations/<scene>_<image>.json`, as `perceive`
/// writes it) per image into the output folder.
pub fn eval_command(
    gpu: &GpuContext,
    k: &WorldOntology,
    input: &EvalInput,
    params: &FitParams,
) -> Result<EvalSummary, PerceptionError> {
    let mut policy = crate::io::OutputPolicy::out(input.force).input("DATASET", input.dataset);
    if let Some(m) = input.models {
        policy = policy.input("--models", m);
    }
    if let Some(t) = input.targets {
        policy = policy.input("--targets", t);
    }
    policy.check_inputs(input.out)?;
    let mut d: BopDataset = load_dataset_within(input.dataset, input.max_model_triangles)?;
    if let Some(t) = input.targets {
        d.targets = Some(super::bop::read_test_targets(t)?);
    }
    // Staged: an interrupted or failed evaluation leaves the output folder as it was.
    crate::io::write_folder(input.out, &policy, |out| {
        eval_into(gpu, k, &d, input, out, params)
    })
}

fn eval_into(
    gpu: &GpuContext,
    k: &WorldOntology,
    d: &BopDataset,
    input: &EvalInput,
    out: &Path,
    params: &FitParams,
) -> Result<EvalSummary, PerceptionError> {
    let dataset = input.dataset;
    for folder in ["overlays", "explanations"] {
        std::fs::create_dir_all(out.join(folder))
            .map_err(crate::io::FileError::io("create", &out.join(folder)))?;
    }
    let CommandModels { fit, k, .. } = eval_models(k, d, input, out, params.rests)?;
    let k = &k;
    // The first N of each scene in id order (BOP's ids need not start at 0: LM-O's
    // scene 2 starts at 3).
    let mut seen: std::collections::BTreeMap<u32, usize> = Default::default();
    let images: Vec<_> = d
        .images
        .iter()
        .filter(|im| {
            let n = seen.entry(im.scene_id).or_insert(0);
            *n += 1;
            input.images_per_scene.is_none_or(|l| *n <= l)
        })
        .collect();
    if images.iter().map(|im| targets_of_image(im)).sum::<usize>() == 0 {
        return Err(PerceptionError::Input(format!(
            "{}: nothing to evaluate: {} images with no ground-truth instance at least {:.0} % visible (scene_gt.json, scene_gt_info.json)",
            dataset.display(),
            images.len(),
            100.0 * super::evaluate::MIN_VISIBLE_FRACTION
        )));
    }
    let kernels = PerceptionKernels::new(gpu);
    let bar = indicatif::ProgressBar::new(images.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} images, {elapsed} ({eta} left) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut estimates = Vec::new();
    let mut eval_images = Vec::new();
    let mut rows = String::new();
    let mut seconds = 0.0;
    let mut emulations = std::collections::BTreeMap::new();
    for im in &images {
        let (est, row) = eval_image(
            gpu,
            (k, &kernels, &fit),
            d,
            im,
            &mut emulations,
            params,
            out,
        )?;
        seconds += est.first().map(|e| e.time).unwrap_or(0.0);
        rows += &row;
        estimates.extend(est);
        eval_images.push((im.to_eval()?, d.conditions.get(&im.scene_id).cloned()));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let (overall, by_condition) = recalls_by_condition(&eval_images, &estimates, &d.models);
    let summary = EvalSummary {
        overall,
        by_condition,
        seconds_per_image: seconds / images.len().max(1) as f64,
        images: images.len(),
        estimates,
    };
    write_eval_files(out, dataset, &summary, &rows, params)?;
    Ok(summary)
}

/// One image of an evaluation perceived: its estimates and its row of the report (the
/// overlay written into `out/overlays/`). The emulations of each scene's narrative are
/// made once, at its first image.
fn eval_image(
    gpu: &GpuContext,
    (k, kernels, fit): (&WorldOntology, &PerceptionKernels, &[ObjectModel]),
    d: &BopDataset,
    im: &super::dataset::DatasetImage,
    emulations: &mut std::collections::BTreeMap<u32, Vec<super::emulations::Emulation>>,
    params: &FitParams,
    out: &Path,
) -> Result<(Vec<Estimate>, String), PerceptionError> {
    let dataset = &d.root;
    let bop_targets = d
        .targets
        .as_ref()
        .and_then(|t| t.get(&(im.scene_id, im.im_id)));
    let emulations_here = match (d.narratives.get(&im.scene_id), bop_targets) {
        (Some(text), _) => {
            if let std::collections::btree_map::Entry::Vacant(slot) = emulations.entry(im.scene_id)
            {
                let t = emulations_from_narrative(text, k, fit, params.seed).map_err(|e| {
                    PerceptionError::Input(format!(
                        "{}/test/{:06}/narrative.acdl: {e}",
                        dataset.display(),
                        im.scene_id
                    ))
                })?;
                slot.insert(t);
            }
            emulations[&im.scene_id].clone()
        }
        // BOP's task: what to find is given, nothing of the context.
        (None, Some(objects)) => vec![super::emulations::Emulation {
            prior: 1.0,
            targets: super::targets::targets_of_bop(objects, fit),
            summary: "BOP's targets (test_targets_bop19.json)".into(),
        }],
        (None, None) => {
            return Err(PerceptionError::Input(format!(
                "{}: scene {} has no narrative.acdl, and test_targets_bop19.json names nothing to find in image {} (give either, or `eval --targets FILE`)",
                dataset.display(),
                im.scene_id,
                im.im_id
            )));
        }
    };
    let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera)?;
    let (ex, est) = explain_emulations(
        (gpu, kernels),
        &obs,
        &emulations_here,
        fit,
        params,
        (im.scene_id, im.im_id),
    )?;
    let name = format!("{:06}_{:06}.png", im.scene_id, im.im_id);
    write(
        &out.join("overlays").join(&name),
        &png(overlay(&obs, &ex, fit))?,
    )?;
    let json = serde_json::to_string_pretty(&explanation_json(&ex, fit, &obs))?;
    write(
        &out.join("explanations")
            .join(format!("{:06}_{:06}.json", im.scene_id, im.im_id)),
        json.as_bytes(),
    )?;
    let row = format!(
        "<tr><td>{}</td><td>{}</td><td>{}</td><td><img src=\"overlays/{name}\"></td><td><pre>{}</pre></td></tr>\n",
        im.scene_id,
        im.im_id,
        d.conditions
            .get(&im.scene_id)
            .map(String::as_str)
            .unwrap_or(""),
        html_escape(&explanation_markdown(&ex, fit))
    );
    Ok((est, row))
}

/// `results.csv`, `metrics.json` and `report.html` (the recalls table, then one row per
/// image: `rows`) of an evaluation.
fn write_eval_files(
    out: &Path,
    dataset: &Path,
    summary: &EvalSummary,
    rows: &str,
    params: &FitParams,
) -> Result<(), PerceptionError> {
    let metrics = serde_json::json!({
        "overall": recalls_json(&summary.overall),
        "by_condition": summary.by_condition.iter().map(|(c, r)| (c.clone(), recalls_json(r))).collect::<serde_json::Map<_, _>>(),
        "seconds_per_image": summary.seconds_per_image,
        "images": summary.images,
        "scoring": format!("{:?}", params.scoring),
        "attention": params.attention,
    });
    write(
        &out.join("results.csv"),
        results_csv(&summary.estimates).as_bytes(),
    )?;
    write(
        &out.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)?.as_bytes(),
    )?;
    let table: String = std::iter::once(("overall".to_string(), summary.overall.clone()))
        .chain(summary.by_condition.clone())
        .map(|(c, r)| {
            format!(
                "<tr><td>{c}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td></tr>\n",
                r.ar, r.ar_vsd, r.ar_mssd, r.ar_mspd, r.recognition, r.targets
            )
        })
        .collect();
    let html = format!(
        "<!doctype html><meta charset=utf-8><title>naivphys eval</title>\n<h1>{}</h1>\n<p>{} images, {:.2} s per image.</p>\n<table border=1><tr><th>condition</th><th>AR</th><th>AR_VSD</th><th>AR_MSSD</th><th>AR_MSPD</th><th>recognition</th><th>targets</th></tr>\n{table}</table>\n<table border=1><tr><th>scene</th><th>image</th><th>condition</th><th>overlay</th><th>explanation</th></tr>\n{rows}</table>\n",
        html_escape(&dataset.display().to_string()),
        summary.images,
        summary.seconds_per_image
    );
    write(&out.join("report.html"), html.as_bytes())
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
