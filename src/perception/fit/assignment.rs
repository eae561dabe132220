//! Joint assignment: each target one of its first-round places (or none), the summed
//! log-likelihood ratio highest, no two resting objects standing in each other (the one
//! clash rule, `too_close`, shared with the refinement).

use super::params::MIN_LLR;
use super::search_pose::FitOption;
use super::search_pose::SearchPose;
use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use crate::perception::model::Target;
use glam::Affine3A;
use glam::Vec2;
use glam::Vec3;

/// A target's options in the world with nothing else explained: (model, option).
pub(super) type TargetOptions = Vec<(usize, FitOption)>;

/// The assignment of options to targets (or none) that maximises the summed
/// log-likelihood ratio with no two resting objects standing in each other: first over
/// what the narrative states, then over what the imagination adds, given that (an
/// imagined vessel explains what the stated entities leave). Each option's ratio was
/// earned alone, so two neighbours both earn the pixels they share: in one search an
/// imagined vessel standing where the stated glass bottle is, and the bottle pushed
/// beside it, outscored the bottle where it is.
pub(super) fn best_assignment(
    order: &[&Target],
    options: &[TargetOptions],
    models: &[ObjectModel],
    support: f32,
) -> Vec<Option<usize>> {
    // Beyond any image's log-likelihood ratio.
    const KEPT: f64 = 1e12;
    let imagined = |i: usize| order[i].stands_for.is_some();
    let stated_only: Vec<TargetOptions> = (0..order.len())
        .map(|i| {
            if imagined(i) {
                Vec::new()
            } else {
                options[i].clone()
            }
        })
        .collect();
    let stated = joint_assignment(order, &stated_only, models, support);
    let given: Vec<TargetOptions> = (0..order.len())
        .map(|i| match (imagined(i), stated[i]) {
            (true, _) => options[i].clone(),
            // Fixed: weighed so that no imagined entity can take its place.
            (false, Some(c)) => {
                let (m, mut o) = options[i][c];
                o.llr += KEPT;
                vec![(m, o)]
            }
            (false, None) => Vec::new(),
        })
        .collect();
    let with_imagined = joint_assignment(order, &given, models, support);
    (0..order.len())
        .map(|i| {
            if imagined(i) {
                with_imagined[i]
            } else {
                stated[i]
            }
        })
        .collect()
}

/// The assignment of `options` to targets (or none) that maximises the summed
/// log-likelihood ratio with no two resting objects standing in each other.
pub(super) fn joint_assignment(
    order: &[&Target],
    options: &[TargetOptions],
    models: &[ObjectModel],
    support: f32,
) -> Vec<Option<usize>> {
    fn search(
        i: usize,
        chosen: &mut Vec<Option<usize>>,
        total: f64,
        best: &mut (f64, Vec<Option<usize>>),
        ctx: &(&[&Target], &[TargetOptions], &[ObjectModel], f32),
    ) {
        let (order, options, models, support) = *ctx;
        if i == order.len() {
            if total > best.0 {
                *best = (total, chosen.clone());
            }
            return;
        }
        // Bound: even the best option of every remaining target cannot win.
        let rest: f64 = options[i..]
            .iter()
            .map(|o| o.iter().map(|x| x.1.llr.max(0.0)).fold(0.0, f64::max))
            .sum();
        if total + rest <= best.0 {
            return;
        }
        for (n, (mi, opt)) in options[i].iter().enumerate() {
            let m = &models[*mi];
            let here = opt.pose.pose(m, order[i].placement, support);
            let clash = chosen.iter().enumerate().any(|(j, c)| {
                c.is_some_and(|c| {
                    let (mj, oj) = &options[j][c];
                    let there = oj.pose.pose(&models[*mj], order[j].placement, support);
                    let d = Vec3::from(here.translation) - Vec3::from(there.translation);
                    let both_rest = order[i].placement == Placement::Resting
                        && order[j].placement == Placement::Resting;
                    let gap = if both_rest {
                        Vec2::new(d.x, d.z).length()
                    } else {
                        d.length()
                    };
                    too_close(gap, m.radius, models[*mj].radius)
                })
            });
            if clash || opt.llr < MIN_LLR {
                continue;
            }
            chosen.push(Some(n));
            search(i + 1, chosen, total + opt.llr, best, ctx);
            chosen.pop();
        }
        chosen.push(None);
        search(i + 1, chosen, total, best, ctx);
        chosen.pop();
    }
    let mut best = (f64::NEG_INFINITY, vec![None; order.len()]);
    search(
        0,
        &mut Vec::new(),
        0.0,
        &mut best,
        &(order, options, models, support),
    );
    best.1
}

/// Whether a resting model at `pose` stands closer to an explained one than the fit lets
/// two resting objects stand (the clash rule of the assignment and the refinement).
pub(super) fn overlaps_placed(
    m: &ObjectModel,
    pose: &SearchPose,
    placement: Placement,
    placed: &[(&ObjectModel, Affine3A)],
) -> bool {
    placement == Placement::Resting
        && placed.iter().any(|(q, at)| {
            let c = Vec3::from(at.translation);
            let gap = Vec2::new(c.x - pose.position.x, c.z - pose.position.z).length();
            too_close(gap, q.radius, m.radius)
        })
}

/// Whether two objects of radii `r1` and `r2` whose axes stand `gap` apart stand in each
/// other: nearer than 0.6 of their radii's sum (a mug's handle may reach past another's
/// rim, their bodies may not overlap).
pub(super) fn too_close(gap: f32, r1: f32, r2: f32) -> bool {
    gap < 0.6 * (r1 + r2)
}
