//! The second round: each chosen place refined in the world of what was explained
//! before it, with every model the target's class admits.

use super::assignment::TargetOptions;
use super::assignment::overlaps_placed;
use super::params::FitParams;
use super::posterior::class_posterior;
use super::proposals::all_headings;
use super::refinement::fit_model;
use super::scorer::PoseScorer;
use super::search_pose::FitOption;
use super::world::ExplainedWorld;
use crate::perception::PerceptionError;
use crate::perception::explanation::Cues;
use crate::perception::explanation::Fitted;
use crate::perception::explanation::Looked;
use crate::perception::explanation::NotFound;
use crate::perception::kernels::PerceptionKernels;
use crate::perception::model::ObjectModel;
use crate::perception::model::Target;
use crate::render::GpuContext;
use glam::Affine3A;

/// The second rounds of the targets in `order`, each at the place the assignment
/// `chosen` gave it among its first-round `options`, in `world` with those found before
/// it placed: what was found and the hypotheses it cost; what was not goes to `not_found`
/// with the reason. `first` holds the first round's scorers (per target, per
/// candidate), which weigh a target that got no place as the first round did.
pub(super) fn second_rounds(
    (gpu, kernels): (&GpuContext, &PerceptionKernels),
    (world, first): (&ExplainedWorld, &mut [Vec<PoseScorer>]),
    order: &[&Target],
    (options, chosen): (&[TargetOptions], &[Option<usize>]),
    models: &[ObjectModel],
    params: &FitParams,
    not_found: &mut Vec<NotFound>,
) -> Result<(Vec<Fitted>, usize), PerceptionError> {
    let mut placed: Vec<(usize, Affine3A)> = Vec::new();
    let mut found = Vec::new();
    let mut total = 0;
    for (n, t) in order.iter().enumerate() {
        let placed_models: Vec<(&ObjectModel, Affine3A)> =
            placed.iter().map(|&(i, p)| (&models[i], p)).collect();
        let Some(pick) = chosen[n] else {
            let best = options[n]
                .first()
                .map(|o| o.1.llr)
                .unwrap_or(f64::NEG_INFINITY);
            // Its best place alone, weighed by the first round's scorer of its model.
            let looked = match options[n].first() {
                Some(&(c, o)) => match t.candidates.iter().position(|&d| d == c) {
                    Some(k) => Some(looked_by(&mut first[n][k], world, t, (c, o), models)?),
                    None => None,
                },
                None => None,
            };
            not_found.push(NotFound {
                entity: t.entity.clone(),
                reason: format!(
                    "no figure where the graph expects the {}: no place left for it explains the data better than the world without it (its best fit alone: log-likelihood ratio {best:.1})",
                    t.class
                ),
                looked,
            });
            continue;
        };
        let world = ExplainedWorld {
            placed: &placed_models,
            ..*world
        };
        let (fitted, hypotheses) = second_round(
            (gpu, kernels),
            &world,
            t,
            options[n][pick],
            models,
            params,
            n,
        )?;
        total += hypotheses;
        let Some(fitted) = fitted else {
            not_found.push(NotFound {
                entity: t.entity.clone(),
                reason: format!(
                    "no figure where the graph expects the {}: seen among what was explained before it, no place for it explains the data better than the world without it (alone it had a log-likelihood ratio of {:.1})",
                    t.class,
                    options[n][pick].1.llr
                ),
                // Its first-round place, seen among what was explained before it.
                looked: Some(looked_at(
                    (gpu, kernels),
                    &world,
                    t,
                    options[n][pick],
                    models,
                    params,
                )?),
            });
            continue;
        };
        placed.push((fitted.model, fitted.world_from_object));
        found.push(fitted);
    }
    Ok((found, total))
}

/// A scorer of `m` in `world`, weighing as `params` and the world's attention say.
fn world_scorer<'a>(
    (gpu, kernels): (&'a GpuContext, &'a PerceptionKernels),
    world: &ExplainedWorld,
    m: &ObjectModel,
    params: &FitParams,
) -> Result<PoseScorer<'a>, PerceptionError> {
    // The support is rendered only where depth measured it.
    let mut stage = PoseScorer::new(
        gpu,
        kernels,
        world.obs,
        world.ev.support_height,
        world.placed,
        m,
    )?;
    stage.set_attention(world.attention);
    stage.set_pixel_model(params.pixel_model);
    Ok(stage)
}

/// Target `t`'s place `(model, o)` and what each cue says of it in `world`.
fn looked_at(
    (gpu, kernels): (&GpuContext, &PerceptionKernels),
    world: &ExplainedWorld,
    t: &Target,
    (model, o): (usize, FitOption),
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<Looked, PerceptionError> {
    let mut stage = world_scorer((gpu, kernels), world, &models[model], params)?;
    looked_by(&mut stage, world, t, (model, o), models)
}

/// Target `t`'s place `(model, o)` and what each cue says of it, weighed by `stage`
/// (a scorer of that model) in `world`'s observation.
fn looked_by(
    stage: &mut PoseScorer,
    world: &ExplainedWorld,
    t: &Target,
    (model, o): (usize, FitOption),
    models: &[ObjectModel],
) -> Result<Looked, PerceptionError> {
    let pose = o.pose.pose(&models[model], t.placement, world.support);
    Ok(Looked {
        model,
        world_from_object: pose,
        cues: stage.cues(world.obs, world.ev, pose)?,
    })
}

/// The second round of target number `n`: the place the assignment chose for it,
/// refined in the world of what was explained before it, all headings again (what hides
/// part of it is known now), for the chosen model and, at the same place, every other
/// model its class admits (a large or a medium bottle); the best explanation wins, and
/// none when no model finds a place there that explains the data (what seemed a figure
/// in the empty world was what the objects explained since show).
pub(super) fn second_round(
    (gpu, kernels): (&GpuContext, &PerceptionKernels),
    world: &ExplainedWorld,
    t: &Target,
    (chosen, first): (usize, FitOption),
    models: &[ObjectModel],
    params: &FitParams,
    n: usize,
) -> Result<(Option<Fitted>, usize), PerceptionError> {
    let again = FitParams {
        refine_steps: params.refine_steps.min(2),
        ..*params
    };
    let alternatives: Vec<usize> = std::iter::once(chosen)
        .chain(t.candidates.iter().copied().filter(|&c| c != chosen))
        .collect();
    let mut fits: Vec<(usize, FitOption)> = Vec::new();
    let mut cues: Vec<Cues> = Vec::new();
    let mut hypotheses = 0;
    for (k, &c) in alternatives.iter().enumerate() {
        let m = &models[c];
        let mut stage = world_scorer((gpu, kernels), world, m, params)?;
        let seed = second_round_seed(params.seed, n, &alternatives, k, models);
        let starts = all_headings(m, first.pose);
        let f = fit_model(
            &mut stage,
            world,
            (m, t.placement),
            Some(&starts),
            &again,
            seed,
        )?;
        hypotheses += f.hypotheses;
        let fit = match f.options.first() {
            Some(o) => Some(*o),
            // The chosen model found no place in the world explained so far. Where its
            // first-round place overlaps none of the objects explained since, an
            // imprecise earlier explanation (RGB only: depth unknown) may be what hides
            // it, and the first round's evidence stands; where it overlaps one, that
            // object explains what seemed this one.
            None if c == chosen && !overlaps_placed(m, &first.pose, t.placement, world.placed) => {
                Some(first)
            }
            None => None,
        };
        if let Some(o) = fit {
            let pose = o.pose.pose(m, t.placement, world.support);
            cues.push(stage.cues(world.obs, world.ev, pose)?);
            fits.push((c, o));
        }
    }
    // Stable: the first round's choice wins a tie.
    let mut ranked: Vec<usize> = (0..fits.len()).collect();
    ranked.sort_by(|&a, &b| fits[b].1.llr.total_cmp(&fits[a].1.llr));
    let fits: Vec<(usize, FitOption, Cues)> = ranked
        .iter()
        .map(|&i| (fits[i].0, fits[i].1, cues[i]))
        .collect();
    let Some(&best) = fits.first() else {
        return Ok((None, hypotheses));
    };
    Ok((
        Some(fitted_from(
            t,
            models,
            &fits,
            best,
            first.effort,
            world.support,
            hypotheses,
        )),
        hypotheses,
    ))
}

/// The seed of the second round's fit of `alternatives[k]`: the model's rank among the
/// alternatives (not its stances') and its stance, as the first round is seeded.
fn second_round_seed(
    seed: u64,
    n: usize,
    alternatives: &[usize],
    k: usize,
    models: &[ObjectModel],
) -> u64 {
    let m = &models[alternatives[k]];
    let mut before: Vec<u32> = alternatives[..k]
        .iter()
        .map(|&d| models[d].obj_id)
        .collect();
    before.sort_unstable();
    before.dedup();
    let rank = before.iter().filter(|&&id| id != m.obj_id).count() as u64;
    seed ^ 0x5eed ^ ((n as u64) << 32) ^ ((rank ^ ((m.stance.index as u64) << 24)) << 16)
}

/// Target `t` explained by `(model, o)` (with its cues), the best of the second round's
/// `fits` (best first), with the others as runner-up and class posterior.
pub(super) fn fitted_from(
    t: &Target,
    models: &[ObjectModel],
    fits: &[(usize, FitOption, Cues)],
    (model, o, cues): (usize, FitOption, Cues),
    first_effort: usize,
    support: f32,
    hypotheses: usize,
) -> Fitted {
    let llrs: Vec<(usize, f64)> = fits.iter().map(|(c, f, _)| (*c, f.llr)).collect();
    // One model's stances are one answer to what it is: the runner-up is another
    // model, a model's probability that of all its stances, each named by its best.
    let by_object = |pairs: Vec<(usize, f64)>, merge: fn(f64, f64) -> f64| {
        let mut out: Vec<(usize, f64)> = Vec::new();
        for (c, v) in pairs {
            match out
                .iter_mut()
                .find(|(d, _)| models[*d].obj_id == models[c].obj_id)
            {
                Some((_, w)) => *w = merge(*w, v),
                None => out.push((c, v)),
            }
        }
        out
    };
    let model_llrs = by_object(llrs.clone(), f64::max);
    let runner_up = model_llrs.get(1).copied();
    // The runner-up's model at its best, as `by_object` named it.
    let runner_up_cues = runner_up.and_then(|(c, llr)| {
        fits.iter()
            .find(|(d, f, _)| *d == c && f.llr == llr)
            .map(|f| f.2)
    });
    let mut posterior = by_object(class_posterior(&llrs), |a, b| a + b);
    posterior.sort_by(|a, b| b.1.total_cmp(&a.1));
    Fitted {
        entity: t.entity.clone(),
        model,
        world_from_object: o.pose.pose(&models[model], t.placement, support),
        llr: o.llr,
        visible_pixels: o.visible,
        effort: first_effort + o.effort,
        spread: o.spread,
        cues,
        runner_up,
        runner_up_cues,
        class_posterior: posterior,
        model_llrs,
        hypotheses,
    }
}
