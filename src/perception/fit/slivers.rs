//! Dropping what explains only a sliver of a larger figure (a fork fitted into an
//! unmentioned bowl), with the figure's connected parts it is judged by.

use super::scorer::PoseScorer;
use crate::perception::PerceptionError;
use crate::perception::evidence::Evidence;
use crate::perception::explanation::Fitted;
use crate::perception::explanation::Looked;
use crate::perception::explanation::NotFound;
use crate::perception::kernels::PerceptionKernels;
use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use crate::perception::model::Target;
use crate::perception::observation::Observation;
use crate::render::GpuContext;
use glam::Affine3A;

/// The least share of a figure region (a connected part of the figure) that the found
/// entities must explain together for one of them lying in it to count as found: an
/// entity covering a sliver of a larger figure (a fork fitted into an unmentioned bowl)
/// explains a part of something else, not itself.
pub const MIN_FIGURE_SHARE: f64 = 0.25;

/// The connected parts (4-neighbours) of `figure`: per pixel its part's number + 1 (0:
/// not figure), and each part's size.
pub fn figure_parts(figure: &[bool], width: usize) -> (Vec<u32>, Vec<usize>) {
    let mut label = vec![0u32; figure.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..figure.len() {
        if !figure[start] || label[start] != 0 {
            continue;
        }
        sizes.push(0);
        let id = sizes.len() as u32;
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            sizes[id as usize - 1] += 1;
            let (x, y) = (i % width, i / width);
            let near = [
                (x > 0).then(|| i - 1),
                (x + 1 < width).then(|| i + 1),
                (y > 0).then(|| i - width),
                (i + width < figure.len()).then(|| i + width),
            ];
            for j in near.into_iter().flatten() {
                if figure[j] && label[j] == 0 {
                    label[j] = id;
                    stack.push(j);
                }
            }
        }
    }
    (label, sizes)
}

/// The found entities less those that explain only a sliver of the figure they lie in
/// (below [`MIN_FIGURE_SHARE`] of its main part explained by everything found), which
/// move to `not_found` with the numbers. Held and glass entities are not judged: a
/// held one shares its figure with the hand, glass is seen as holes and what is behind.
pub(super) fn drop_slivers(
    (gpu, kernels): (&GpuContext, &PerceptionKernels),
    (obs, ev, support): (&Observation, &Evidence, f32),
    found: Vec<Fitted>,
    order: &[&Target],
    models: &[ObjectModel],
    not_found: &mut Vec<NotFound>,
) -> Result<Vec<Fitted>, PerceptionError> {
    let mut seen = Vec::with_capacity(found.len());
    let mut placed: Vec<(&ObjectModel, Affine3A)> = Vec::new();
    for f in &found {
        let m = &models[f.model];
        let mut scorer = PoseScorer::new(gpu, kernels, obs, Some(support), &placed, m)?;
        seen.push(scorer.silhouettes(obs, &[f.world_from_object])?.remove(0));
        placed.push((m, f.world_from_object));
    }
    let (parts, sizes) = figure_parts(&ev.figure, obs.width);
    let mut explained = vec![0usize; sizes.len()];
    for i in 0..parts.len() {
        if parts[i] > 0 && seen.iter().any(|s| s[i]) {
            explained[parts[i] as usize - 1] += 1;
        }
    }
    let mut kept = Vec::new();
    for (f, mask) in found.into_iter().zip(&seen) {
        let held = order
            .iter()
            .any(|t| t.entity == f.entity && t.placement == Placement::Held);
        let mut counts: std::collections::BTreeMap<u32, usize> = Default::default();
        for (i, &on) in mask.iter().enumerate() {
            if on && parts[i] > 0 {
                *counts.entry(parts[i]).or_default() += 1;
            }
        }
        let main = counts
            .iter()
            .max_by_key(|(p, n)| (**n, std::cmp::Reverse(**p)));
        let verdict = main.map(|(&p, &n)| {
            let size = sizes[p as usize - 1];
            (n, size, explained[p as usize - 1] as f64 / size as f64)
        });
        match verdict {
            Some((n, size, share))
                if share < MIN_FIGURE_SHARE && !held && !models[f.model].glass =>
            {
                not_found.push(NotFound {
                    entity: f.entity.clone(),
                    reason: format!(
                        "its best place (log-likelihood ratio {:.0}) covers {n} pixels of a figure of {size} that what was found explains only {:.0} % of: what is there is larger than a {}, something the narrative does not say",
                        f.llr,
                        100.0 * share,
                        models[f.model].class
                    ),
                    looked: Some(Looked {
                        model: f.model,
                        world_from_object: f.world_from_object,
                        cues: f.cues,
                    }),
                });
            }
            _ => kept.push(f),
        }
    }
    Ok(kept)
}
