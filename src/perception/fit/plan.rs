//! The fit planned before it runs: how many scorers and hypotheses it will score, and
//! its time and memory estimates against the user's bounds ([`crate::budget`]).

use super::order::explanation_order;
use super::params::FitParams;
use super::proposals::start_hypotheses;
use super::refinement::DISTINCT_PLACES;
use super::scorer::PoseScorer;
use crate::budget::Estimate;
use crate::budget::LinearCost;
use crate::perception::PerceptionError;
use crate::perception::evidence::Evidence;
use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use crate::perception::model::Target;
use crate::perception::observation::Observation;
use glam::Affine3A;
use glam::Vec3;

/// The price of one scoring submission on this device, from `scorer` timed on a batch
/// of one and of up to 64 of its model's start hypotheses, each the faster of two runs
/// (after one untimed scoring that prepares the scorer's inputs, as the fit's first
/// would). Scoring is pure: the
/// fit's results do not change.
pub(super) fn measure_scoring(
    scorer: &mut PoseScorer,
    obs: &Observation,
    ev: &Evidence,
    t: &Target,
    m: &ObjectModel,
    params: &FitParams,
) -> Result<LinearCost, PerceptionError> {
    let support = planning_support(obs, ev, std::slice::from_ref(&t));
    let poses: Vec<Affine3A> = start_hypotheses(obs, ev, m, t.placement, support)
        .iter()
        .take(64)
        .map(|h| h.pose(m, t.placement, support))
        .collect();
    let Some(first) = poses.first() else {
        return Ok(LinearCost {
            fixed: 0.0,
            per_item: 0.0,
        });
    };
    // The faster of two runs: a 2-core machine's other work only ever slows one down.
    let mut timed = |poses: &[Affine3A]| -> Result<(usize, f64), PerceptionError> {
        let mut best = f64::INFINITY;
        for _ in 0..2 {
            let started = std::time::Instant::now();
            scorer.score(obs, ev, params.scoring, poses)?;
            best = best.min(started.elapsed().as_secs_f64());
        }
        Ok((poses.len(), best))
    };
    timed(std::slice::from_ref(first))?;
    let one = timed(std::slice::from_ref(first))?;
    let many = timed(&poses)?;
    Ok(LinearCost::from_runs(one, many))
}

/// The support height hypotheses are counted at before it is known: the depth's plane,
/// else the middle of the range searched without depth.
pub(super) fn planning_support(obs: &Observation, ev: &Evidence, order: &[&Target]) -> f32 {
    ev.support_height.unwrap_or_else(|| {
        let (lo, hi) = support_range(obs, order);
        0.5 * (lo + hi)
    })
}

/// The heights the support is searched within without depth: the range K gives the
/// support's class, else 0.3 to 1.1 m below the camera.
pub(super) fn support_range(obs: &Observation, order: &[&Target]) -> (f32, f32) {
    let eye_y = obs.camera.world_from_camera.translation.y;
    order
        .iter()
        .find_map(|t| t.support_heights)
        .filter(|(lo, hi)| lo <= hi && *hi < eye_y)
        .unwrap_or((eye_y - 1.1, eye_y - 0.3))
}

/// The coarse heights, 5 cm apart, the support search tries first.
pub(super) fn coarse_support_heights((lo, hi): (f32, f32)) -> Vec<f32> {
    let coarse = ((hi - lo) / 0.05).ceil().max(1.0) as usize;
    (0..=coarse)
        .map(|i| lo + (hi - lo) * i as f32 / coarse as f32)
        .collect()
}

/// The work the fit of an image plans, at most: the scorers it builds and the size of
/// every scoring submission (first round, the support search without depth, attention,
/// second round, the sliver check), as [`super::explain_observation`] runs them.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedFit {
    /// Scorers built (each uploads its world and renders its background).
    pub scorers: usize,
    /// Hypotheses of each submission (scorings and silhouettes).
    pub batches: Vec<usize>,
    /// Hypotheses scored, what [`super::Explanation::hypotheses`] counts.
    pub scored: usize,
}

/// The most work [`super::explain_observation`] of `targets` in `obs` does; the time estimate
/// counts it.
pub fn planned_fit(
    obs: &Observation,
    ev: &Evidence,
    targets: &[Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> PlannedFit {
    plan_in_order(obs, ev, &explanation_order(targets, models), models, params)
}

pub(super) fn plan_in_order(
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> PlannedFit {
    let k = params.refine_hypotheses;
    let mut plan = PlannedFit {
        scorers: 0,
        batches: Vec::new(),
        scored: 0,
    };
    for t in order {
        for &c in &t.candidates {
            let m = &models[c];
            let start = |y: f32| start_hypotheses(obs, ev, m, t.placement, y).len();
            let scored = [
                start_batches(obs, ev, order, start),
                vec![k; DISTINCT_PLACES * params.refine_steps],
                vec![if m.symmetric_about_up { 1 } else { 12 }],
                vec![k; params.refine_steps.min(2)],
            ]
            .concat();
            plan.scored += scored.iter().sum::<usize>();
            plan.batches.extend(scored);
            // The attention's silhouettes of the target's places.
            plan.batches.push(DISTINCT_PLACES);
            plan.scorers += 2;
        }
        // The sliver check's silhouette.
        plan.scorers += 1;
        plan.batches.push(1);
    }
    plan
}

/// The start hypotheses' submissions of one model, `start(y)` of them at support height
/// `y`: once at the depth's plane; without depth, at every height the support search
/// tries ([`support_from_objects`]: its coarse heights, then four more about the best,
/// counted at the largest coarse count) and once more at the height it chose.
pub(super) fn start_batches(
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    start: impl Fn(f32) -> usize,
) -> Vec<usize> {
    let searched =
        ev.support_height.is_none() && order.iter().any(|t| t.placement == Placement::Resting);
    if !searched {
        return vec![start(planning_support(obs, ev, order))];
    }
    let mut out: Vec<usize> = coarse_support_heights(support_range(obs, order))
        .into_iter()
        .map(start)
        .collect();
    let most = out.iter().copied().max().unwrap_or(0);
    out.extend([most; 5]);
    out
}

/// The fit's time (from the first scorer's build seconds and the measured submission
/// cost) and memory (the observation and evidence, every first-round scorer's full-frame
/// layers alive at once, and one more).
pub(super) fn fit_estimate(
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
    (build, cost): (f64, LinearCost),
) -> Estimate {
    let plan = plan_in_order(obs, ev, order, models, params);
    let hypotheses: usize = plan.batches.iter().sum();
    Estimate {
        seconds: plan.scorers as f64 * build + cost.seconds(&plan.batches),
        bytes: fit_bytes(obs.width * obs.height, order),
        basis: format!(
            "at most {hypotheses} hypotheses in {} submissions and {} scorers; measured here, a scorer takes {build:.2} s to build and a submission {:.3} s + {:.2} ms per hypothesis",
            plan.batches.len(),
            plan.scorers,
            cost.fixed,
            cost.per_item * 1e3
        ),
    }
}

/// Bytes a pixel of the observation and its evidence takes (colour, depth, the
/// figure-ground maps and the edge and region kernels' intermediates).
pub(super) const OBSERVATION_BYTES_PER_PIXEL: usize =
    size_of::<Vec3>() * 3 + size_of::<f32>() * 8 + 4;

/// The memory the fit of an image of `pixels` takes for the targets of `order`: the
/// observation and evidence, and every first-round scorer alive at once with one more.
pub(crate) fn fit_bytes(pixels: usize, order: &[&Target]) -> u64 {
    let scorers: usize = order.iter().map(|t| t.candidates.len()).sum::<usize>() + 1;
    (pixels * (OBSERVATION_BYTES_PER_PIXEL + scorers * PoseScorer::BYTES_PER_PIXEL)) as u64
}

/// Refuses the fit of an image of `pixels` for `targets` whose memory estimate is past
/// `params.bounds`, before the evidence is computed.
pub fn check_fit_memory(
    pixels: usize,
    targets: &[Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<(), PerceptionError> {
    let order = explanation_order(targets, models);
    let scorers: usize = order.iter().map(|t| t.candidates.len()).sum();
    let estimate = Estimate {
        seconds: 0.0,
        bytes: fit_bytes(pixels, &order),
        basis: format!(
            "{pixels} pixels, {scorers} first-round scorers at {} bytes a pixel each",
            PoseScorer::BYTES_PER_PIXEL
        ),
    };
    Ok(crate::budget::check(
        "the fit of this image",
        &estimate,
        &params.bounds,
    )?)
}
