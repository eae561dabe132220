//! The first round and the whole fit ([`explain_observation`]): every target fitted
//! alone, the support's height found without depth, the attention of the second round.

use super::assignment::TargetOptions;
use super::assignment::best_assignment;
use super::order::explanation_order;
use super::params::FitParams;
use super::plan::check_fit_memory;
use super::plan::coarse_support_heights;
use super::plan::fit_estimate;
use super::plan::measure_scoring;
use super::plan::support_range;
use super::refinement::distinct_places;
use super::refinement::fit_model;
use super::scorer::PoseScorer;
use super::second_round::second_rounds;
use super::slivers::drop_slivers;
use super::world::ExplainedWorld;
use crate::perception::PerceptionError;
use crate::perception::attention::Attended;
use crate::perception::attention::Particle;
use crate::perception::attention::attention_map;
use crate::perception::evidence::Evidence;
use crate::perception::explanation::Explanation;
use crate::perception::explanation::NotFound;
use crate::perception::kernels::PerceptionKernels;
use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use crate::perception::model::Target;
use crate::perception::model::seed_key;
use crate::perception::observation::Observation;
use crate::render::GpuContext;
use glam::Affine3A;

/// Explains the observation `obs` (with its figure-ground `ev`) by the entities
/// `targets`, each one of its candidate `models`: every target is first fitted alone
/// (its best few distinct explanations), the assignment of explanations to targets with
/// the highest joint likelihood ratio and no two objects in one place is chosen, and
/// each chosen pose is then refined in the world of those explained before it, largest
/// first, so that what hides part of it is known.
pub fn explain_observation(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    obs: &Observation,
    ev: &Evidence,
    targets: &[Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<Explanation, PerceptionError> {
    check_fit_memory(obs.width * obs.height, targets, models, params)?;
    let order = explanation_order(targets, models);
    let mut stages = first_round_scorers(gpu, kernels, obs, ev, &order, models, params)?;
    let mut total = 0;
    let (support, how) = match ev.support_height {
        Some(y) => (y, "the depth's dominant horizontal plane".to_string()),
        None => {
            let (y, n) = support_from_objects(&mut stages, obs, ev, &order, models, params)?;
            total += n;
            (y, "the height at which the narrative's objects, standing on it, best explain the image (no depth)".to_string())
        }
    };
    let first = first_round(&mut stages, obs, ev, &order, models, support, params)?;
    total += first.hypotheses;
    let options = first.options;
    let attention = if params.attention {
        first_round_attention(&mut stages, obs, ev, &order, &options, models, support)?
    } else {
        Vec::new()
    };
    let chosen = best_assignment(&order, &options, models, support);
    let mut not_found: Vec<NotFound> = targets
        .iter()
        .filter(|t| t.candidates.is_empty())
        .map(|t| NotFound {
            entity: t.entity.clone(),
            reason: format!("no model of the class '{}' to look for", t.class),
            looked: None,
        })
        .collect();
    let nothing_placed = ExplainedWorld {
        obs,
        ev,
        support,
        placed: &[],
        attention: &attention,
    };
    let (found, hypotheses) = second_rounds(
        (gpu, kernels),
        (&nothing_placed, &mut stages),
        &order,
        (&options, &chosen),
        models,
        params,
        &mut not_found,
    )?;
    let found = drop_slivers(
        (gpu, kernels),
        (obs, ev, support),
        found,
        &order,
        models,
        &mut not_found,
    )?;
    Ok(Explanation {
        support: (support, how),
        found,
        not_found,
        hypotheses: total + hypotheses,
        emulations: Vec::new(),
        attention,
    })
}

/// One scorer per target and model for the first round (nothing explained yet), reused
/// across the support heights tried without depth. Where `params` bounds the fit, the
/// first scorer built measures the device's speed and the whole fit's estimate is
/// checked before the others are built.
pub(super) fn first_round_scorers<'a>(
    gpu: &'a GpuContext,
    kernels: &'a PerceptionKernels,
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<Vec<Vec<PoseScorer<'a>>>, PerceptionError> {
    let mut measured = !params.bounds.max_seconds.is_finite();
    let mut out = Vec::with_capacity(order.len());
    for t in order {
        let mut row = Vec::with_capacity(t.candidates.len());
        for &c in &t.candidates {
            let started = std::time::Instant::now();
            let mut scorer =
                PoseScorer::new(gpu, kernels, obs, ev.support_height, &[], &models[c])?;
            scorer.set_pixel_model(params.pixel_model);
            if !measured {
                let build = started.elapsed().as_secs_f64();
                let cost = measure_scoring(&mut scorer, obs, ev, t, &models[c], params)?;
                let estimate = fit_estimate(obs, ev, order, models, params, (build, cost));
                crate::budget::check("the fit of this image", &estimate, &params.bounds)?;
                measured = true;
            }
            row.push(scorer);
        }
        out.push(row);
    }
    Ok(out)
}

/// The attention of the second round, from the first round's particles (every
/// target's distinct places, their silhouettes rendered by the target's own scorers, one
/// submission per model) and
/// the support's region where the robot looks at it; empty (every pixel alike) when the
/// narrative says nothing of looking.
pub(super) fn first_round_attention(
    stages: &mut [Vec<PoseScorer>],
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    options: &[TargetOptions],
    models: &[ObjectModel],
    support: f32,
) -> Result<Vec<f32>, PerceptionError> {
    if order.iter().all(|t| t.attended == Attended::Unstated) {
        return Ok(Vec::new());
    }
    let looked_region: Option<Vec<bool>> = order
        .iter()
        .any(|t| t.attended == Attended::OnLooked)
        .then(|| {
            (0..ev.support.len())
                .map(|i| ev.support[i] || ev.figure[i])
                .collect()
        });
    let mut particles = Vec::new();
    for (n, t) in order.iter().enumerate() {
        // One submission per model of the target: its places' silhouettes together.
        for (k, &c) in t.candidates.iter().enumerate() {
            let poses: Vec<Affine3A> = options[n]
                .iter()
                .filter(|(m, _)| *m == c)
                .map(|(_, o)| o.pose.pose(&models[c], t.placement, support))
                .collect();
            if poses.is_empty() {
                continue;
            }
            for covers in stages[n][k].silhouettes(obs, &poses)? {
                particles.push(Particle {
                    target: n,
                    looked: t.attended == Attended::Looked,
                    covers,
                });
            }
        }
    }
    Ok(attention_map(
        obs.width * obs.height,
        looked_region.as_deref(),
        &particles,
    ))
}

/// The first round: every target fitted alone into the world with nothing else
/// explained, its best few distinct places over all its models.
pub(super) struct FirstRound {
    pub(super) options: Vec<TargetOptions>,
    pub(super) hypotheses: usize,
}

pub(super) fn first_round(
    stages: &mut [Vec<PoseScorer>],
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    support: f32,
    params: &FitParams,
) -> Result<FirstRound, PerceptionError> {
    let mut out = FirstRound {
        options: Vec::new(),
        hypotheses: 0,
    };
    let alone = ExplainedWorld {
        obs,
        ev,
        support,
        placed: &[],
        attention: &[],
    };
    for (n, t) in order.iter().enumerate() {
        let mut opts = Vec::new();
        for (k, &c) in t.candidates.iter().enumerate() {
            let m = &models[c];
            let seed = params.seed ^ ((n as u64) << 32) ^ seed_key(models, c);
            let f = fit_model(
                &mut stages[n][k],
                &alone,
                (m, t.placement),
                None,
                params,
                seed,
            )?;
            out.hypotheses += f.hypotheses;
            opts.extend(f.options.into_iter().map(|o| (c, o)));
        }
        opts.sort_by(|a, b| b.1.llr.total_cmp(&a.1.llr));
        // The best distinct places over all models (another model at the same place is
        // the same explanation of the data, less likely).
        let distinct = distinct_places(opts, |(c, o)| (o.pose.position, models[*c].radius));
        out.options.push(distinct);
    }
    Ok(out)
}

/// Without depth the support's height is unknown: it is the height, within the range K
/// gives the support's class (else 0.3 to 1.1 m below the camera), at which the
/// narrative's objects standing on it jointly explain the image best (each at its own
/// place: one object alone would grow or shrink to cover the most colourful blob).
/// Every 5 cm with unrefined fits, then every centimetre around the best. Returns the
/// height and the hypotheses it cost.
pub(super) fn support_from_objects(
    stages: &mut [Vec<PoseScorer>],
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<(f32, usize), PerceptionError> {
    let (lo, hi) = support_range(obs, order);
    if !order.iter().any(|t| t.placement == Placement::Resting) {
        return Ok((0.5 * (lo + hi), 0));
    }
    let quick = FitParams {
        refine_steps: 0,
        ..*params
    };
    let mut spent = 0;
    let mut tried: Vec<(f32, f64)> = Vec::new();
    let mut joint = |y: f32, tried: &mut Vec<(f32, f64)>| -> Result<(), PerceptionError> {
        if tried.iter().any(|x| (x.0 - y).abs() < 1e-4) {
            return Ok(());
        }
        let r = first_round(stages, obs, ev, order, models, y, &quick)?;
        spent += r.hypotheses;
        let chosen = best_assignment(order, &r.options, models, y);
        let total: f64 = chosen
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.map(|c| r.options[i][c].1.llr))
            .sum();
        tried.push((y, total));
        Ok(())
    };
    for y in coarse_support_heights((lo, hi)) {
        joint(y, &mut tried)?;
    }
    let best = |tried: &[(f32, f64)]| {
        tried
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|x| x.0)
            .unwrap_or(lo)
    };
    let y0 = best(&tried);
    for d in [-0.02, -0.01, 0.01, 0.02] {
        let y = y0 + d;
        if (lo - 0.02..=hi + 0.02).contains(&y) {
            joint(y, &mut tried)?;
        }
    }
    Ok((best(&tried), spent))
}
