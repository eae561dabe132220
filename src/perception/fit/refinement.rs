//! Refinement: from the best distinct starts, random moves whose radius halves each
//! step, one batched score per step; the spread of the near-best moves says how well the
//! data pins the pose down.

use super::assignment::overlaps_placed;
use super::params::FitParams;
use super::params::MIN_PIXELS;
use super::proposals::start_hypotheses;
use super::scorer::PoseScorer;
use super::search_pose::{FitOption, SearchPose};
use super::world::ExplainedWorld;
use crate::perception::PerceptionError;
use crate::perception::explanation::Score;
use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use crate::random::unit_f32_of_u32;
use glam::Affine3A;
use glam::Vec3;
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

/// A model's fit in one explained world: its options and the hypotheses it cost.
pub(super) struct ModelFit {
    pub(super) options: Vec<FitOption>,
    pub(super) hypotheses: usize,
}

/// How many distinct places of a model (and of a target, over its models) the fit keeps
/// to refine: each a different explanation.
pub(super) const DISTINCT_PLACES: usize = 6;

/// The first [`DISTINCT_PLACES`] of `best_first` (best first) whose place lies farther
/// than its own radius (at least 2 cm) from every one kept before it: each a different
/// explanation. `place` gives an item's position and radius.
pub(super) fn distinct_places<T>(
    best_first: impl IntoIterator<Item = T>,
    place: impl Fn(&T) -> (Vec3, f32),
) -> Vec<T> {
    let mut picked: Vec<T> = Vec::new();
    for h in best_first {
        if picked.len() >= DISTINCT_PLACES {
            break;
        }
        let (at, radius) = place(&h);
        if picked
            .iter()
            .all(|q| (place(q).0 - at).length() > radius.max(0.02))
        {
            picked.push(h);
        }
    }
    picked
}

/// Fits one model into the observation: coarse hypotheses at every candidate position
/// and a few headings (or the given `starts`), then from the best distinct ones
/// `refine_steps` steps of random moves with a radius that halves each step. Returns
/// the refined options, best first.
pub(super) fn fit_model(
    stage: &mut PoseScorer,
    world: &ExplainedWorld,
    (m, placement): (&ObjectModel, Placement),
    starts: Option<&[SearchPose]>,
    params: &FitParams,
    seed: u64,
) -> Result<ModelFit, PerceptionError> {
    let ExplainedWorld {
        obs,
        ev,
        support,
        placed,
        ..
    } = *world;
    let collides = |p: &SearchPose| overlaps_placed(m, p, placement, placed);
    let mut rendered = 0;
    let mut evaluate = |hyps: &[SearchPose]| -> Result<Vec<Score>, PerceptionError> {
        let poses: Vec<Affine3A> = hyps.iter().map(|h| h.pose(m, placement, support)).collect();
        rendered += poses.len();
        let mut s = stage.score(obs, ev, params.scoring, &poses)?;
        for (x, h) in s.iter_mut().zip(hyps) {
            if collides(h) || x.visible < MIN_PIXELS {
                x.llr = f64::NEG_INFINITY;
            }
        }
        Ok(s)
    };
    let seeds: Vec<(SearchPose, Score)> = match starts {
        Some(st) => {
            // Given starts are alternatives of one explanation: refine the best.
            let s = evaluate(st)?;
            let best = (0..st.len()).max_by(|&a, &b| s[a].llr.total_cmp(&s[b].llr));
            best.map(|b| vec![(st[b], s[b])]).unwrap_or_default()
        }
        None => {
            let hyps = start_hypotheses(obs, ev, m, placement, support);
            let s = evaluate(&hyps)?;
            let mut all: Vec<(SearchPose, Score)> = hyps.into_iter().zip(s).collect();
            all.sort_by(|a, b| b.1.llr.total_cmp(&a.1.llr));
            let finite = all.into_iter().filter(|h| h.1.llr.is_finite());
            distinct_places(finite, |h| (h.0.position, m.radius))
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut options = Vec::new();
    for seed in seeds.into_iter().filter(|(_, s)| s.llr.is_finite()) {
        options.push(refine_from(
            seed,
            (m, placement),
            &mut rng,
            params,
            &mut evaluate,
        )?);
    }
    options.sort_by(|a, b| b.llr.total_cmp(&a.llr));
    Ok(ModelFit {
        options,
        hypotheses: rendered,
    })
}

/// `start` refined by `params.refine_steps` steps of random moves (each scored by
/// `evaluate`), each step moving to its best move when that scores no worse.
fn refine_from(
    (start, start_score): (SearchPose, Score),
    (m, placement): (&ObjectModel, Placement),
    rng: &mut ChaCha8Rng,
    params: &FitParams,
    evaluate: &mut impl FnMut(&[SearchPose]) -> Result<Vec<Score>, PerceptionError>,
) -> Result<FitOption, PerceptionError> {
    let (mut cur, mut cur_score, mut effort) = (start, start_score, 0);
    let mut spread = (0.0, 0.0);
    for step in 0..params.refine_steps {
        let moves = refine_moves(rng, cur, m, placement, step, params.refine_hypotheses);
        let s = evaluate(&moves)?;
        let top = (0..moves.len())
            .max_by(|&a, &b| s[a].llr.total_cmp(&s[b].llr))
            .unwrap_or(0);
        spread = near_best_spread(&moves, &s, top);
        if s[top].llr > cur_score.llr + 1.0 {
            effort += 1;
        }
        if s[top].llr >= cur_score.llr {
            cur = moves[top];
            cur_score = s[top];
        }
    }
    Ok(FitOption {
        pose: cur,
        llr: cur_score.llr,
        visible: cur_score.visible,
        effort,
        spread,
    })
}

/// `k` random moves around `cur` (itself first) for refinement step `step`: within a
/// disc of 2 cm / 2^step on the support (and as much up or down when held), turned by up
/// to 34 degrees / 2^step; the first step also tries the heading turned half way round
/// (a mug's handle may hide behind it).
pub(super) fn refine_moves(
    rng: &mut ChaCha8Rng,
    cur: SearchPose,
    m: &ObjectModel,
    placement: Placement,
    step: usize,
    k: usize,
) -> Vec<SearchPose> {
    let radius = 0.02 / (1 << step) as f32;
    let turn = if m.symmetric_about_up {
        0.0
    } else {
        0.6 / (1 << step) as f32
    };
    let mut moves = vec![cur];
    while moves.len() < k {
        let (a, r) = (
            unit_f32_of_u32(rng) * std::f32::consts::TAU,
            radius * unit_f32_of_u32(rng).sqrt(),
        );
        let mut p = cur;
        p.position.x += r * a.cos();
        p.position.z += r * a.sin();
        if placement == Placement::Held {
            p.position.y += radius * (2.0 * unit_f32_of_u32(rng) - 1.0);
        }
        p.yaw += turn * (2.0 * unit_f32_of_u32(rng) - 1.0);
        if step == 0 && !m.symmetric_about_up && moves.len() % 4 == 0 {
            p.yaw += std::f32::consts::PI;
        }
        moves.push(p);
    }
    moves
}

/// Standard deviation of position (m) and yaw (degrees) of the moves within 3 log units
/// of the best one (`top`): how well the data pins the pose down.
pub(super) fn near_best_spread(moves: &[SearchPose], s: &[Score], top: usize) -> (f32, f32) {
    let good: Vec<&SearchPose> = (0..moves.len())
        .filter(|&i| s[i].llr > s[top].llr - 3.0)
        .map(|i| &moves[i])
        .collect();
    let n = good.len().max(1) as f32;
    let mean = good.iter().map(|p| p.position).sum::<Vec3>() / n;
    let sd = (good
        .iter()
        .map(|p| (p.position - mean).length_squared())
        .sum::<f32>()
        / n)
        .sqrt();
    let yaw_sd = (good
        .iter()
        .map(|p| (p.yaw - moves[top].yaw).powi(2))
        .sum::<f32>()
        / n)
        .sqrt();
    (sd, yaw_sd.to_degrees())
}
