//! The per-pixel evidence of an explanation, as the fit scored it (the report's
//! `evidence.png`).

use super::params::FitParams;
use super::scorer::PoseScorer;
use crate::perception::PerceptionError;
use crate::perception::evidence::Evidence;
use crate::perception::explanation::Explanation;
use crate::perception::kernels::PerceptionKernels;
use crate::perception::model::ObjectModel;
use crate::perception::observation::Observation;
use crate::render::GpuContext;
use glam::Affine3A;

/// Per image pixel, the log-likelihood ratio the explanation's objects earn there, each
/// in the world of those explained before it (as the fit scored it): positive where the
/// data is better explained with the object than without it. 0 where none is seen.
pub fn evidence_map(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    obs: &Observation,
    ev: &Evidence,
    ex: &Explanation,
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<Vec<f32>, PerceptionError> {
    let mut map = vec![0.0f32; obs.width * obs.height];
    let mut placed: Vec<(&ObjectModel, Affine3A)> = Vec::new();
    for f in &ex.found {
        let m = &models[f.model];
        let mut scorer = PoseScorer::new(gpu, kernels, obs, ev.support_height, &placed, m)?;
        scorer.set_attention(&ex.attention);
        scorer.set_pixel_model(params.pixel_model);
        let pixels = scorer.pixel_evidence(obs, ev, params.scoring, f.world_from_object)?;
        for (a, b) in map.iter_mut().zip(pixels) {
            if b != 0.0 {
                *a = b;
            }
        }
        placed.push((m, f.world_from_object));
    }
    Ok(map)
}
