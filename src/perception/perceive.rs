//! One image perceived into BOP estimates and an explanation; a BOP camera read; a
//! dataset's recalls by condition.

use super::PerceptionError;
use super::bop::{BopCamera, Estimate, read_json};
use super::bop_frames::bop_pose;
use super::evaluate::{EvalModel, Recalls, average_recall};
use super::evidence::figure_ground_on_gpu;
use super::fit::{Explanation, FitParams, ObjectModel, Target, explain_observation};
use super::observation::Observation;
use crate::perception::kernels::PerceptionKernels;
use crate::render::GpuContext;
use std::collections::BTreeMap;
use std::path::Path;

/// One image perceived: its explanation and BOP estimates (score: the fit's
/// log-likelihood ratio per visible pixel, squashed into (0, 1)).
pub fn perceive_image(
    (gpu, kernels): (&GpuContext, &PerceptionKernels),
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
