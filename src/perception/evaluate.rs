//! BOP 2019 average recall over a set of images: per image and object, the top
//! estimates (as many as the object has targets there) are matched greedily to the
//! targets (ground truth at least 10 % visible) for every threshold of VSD, MSSD and
//! MSPD; recall is true positives over targets, AR_e the mean recall over e's
//! thresholds, AR the mean of the three.

use super::bop::{Estimate, GtInstance};
use super::metrics::{
    EstimateErrors, PinholeK, RigidPose, bop_fractions, bop_mspd_thresholds, distance_image,
    match_poses, mspd, mssd, render_depth, vsd,
};
use glam::DVec3;
use std::collections::BTreeMap;

/// BOP's visibility tolerance of VSD, mm.
pub const VSD_DELTA_MM: f64 = 15.0;
/// Ground truth less visible than this is not a target.
pub const MIN_VISIBLE_FRACTION: f64 = 0.1;

/// A model as the metrics need it: vertices and triangles in mm, diameter, symmetries.
#[derive(Clone, Debug)]
pub struct EvalModel {
    /// Vertices, mm.
    pub points: Vec<DVec3>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Vertex colours as the model file stores them (sRGB, 0 to 1), or empty.
    pub colors: Vec<glam::Vec3>,
    /// Diameter, mm.
    pub diameter: f64,
    /// Symmetry transformations, identity included.
    pub symmetries: Vec<RigidPose>,
}

/// One test image with its ground truth.
#[derive(Clone, Debug)]
pub struct EvalImage {
    /// Scene id.
    pub scene_id: u32,
    /// Image id.
    pub im_id: u32,
    /// Intrinsics.
    pub k: PinholeK,
    /// Image size.
    pub size: (usize, usize),
    /// The test depth (mm, 0 = no return), or None for an RGB-only image (VSD then
    /// counts every rendered pixel as visible, as BOP19 does where depth is missing).
    pub depth: Option<Vec<f64>>,
    /// Ground truth.
    pub gt: Vec<GtInstance>,
    /// Visible fraction of each ground-truth instance.
    pub visible_fraction: Vec<f64>,
}

/// The recalls of one evaluation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recalls {
    /// Mean of the three.
    pub ar: f64,
    /// VSD, mean over 10 taus x 10 thresholds.
    pub ar_vsd: f64,
    /// MSSD, mean over 10 thresholds.
    pub ar_mssd: f64,
    /// MSPD, mean over 10 thresholds.
    pub ar_mspd: f64,
    /// Recognition accuracy: per image and object, min(estimates, targets) summed, over
    /// the sum of max(estimates, targets); wrong classes and misses both count, an
    /// estimate of an instance less than 10 % visible neither way.
    pub recognition: f64,
    /// Targets.
    pub targets: usize,
}

/// Errors of one estimate against its image's targets of the same object.
struct Scored {
    score: f64,
    /// (target index, VSD per tau, MSSD / diameter, MSPD at 640 pixels width).
    errors: Vec<(usize, Vec<f64>, f64, f64)>,
}

fn score_image(
    image: &EvalImage,
    estimates: &[&Estimate],
    models: &BTreeMap<u32, EvalModel>,
) -> (Vec<Scored>, usize, (usize, usize)) {
    let targets: Vec<usize> = (0..image.gt.len())
        .filter(|&i| image.visible_fraction.get(i).copied().unwrap_or(1.0) >= MIN_VISIBLE_FRACTION)
        .collect();
    let (w, h) = image.size;
    let zeros = vec![0.0; w * h];
    let test = distance_image(image.depth.as_deref().unwrap_or(&zeros), w, &image.k);
    let taus = bop_fractions();
    // Per object: (targets, estimates, instances too little visible to be targets).
    let mut per_object: BTreeMap<u32, (usize, usize, usize)> = BTreeMap::new();
    for (i, g) in image.gt.iter().enumerate() {
        let entry = per_object.entry(g.obj_id).or_default();
        if targets.contains(&i) {
            entry.0 += 1;
        } else {
            entry.2 += 1;
        }
    }
    for e in estimates {
        per_object.entry(e.obj_id).or_default().1 += 1;
    }
    let recognised = per_object.values().map(|&(t, e, _)| t.min(e)).sum();
    // An estimate of a barely visible instance is neither right nor wrong.
    let total = per_object
        .values()
        .map(|&(t, e, hidden)| t.max(e - (e - t.min(e)).min(hidden)))
        .sum();
    let mut scored = Vec::new();
    for (&obj, &(n_targets, _, _)) in &per_object {
        let Some(model) = models.get(&obj) else {
            continue;
        };
        let mut mine: Vec<&&Estimate> = estimates.iter().filter(|e| e.obj_id == obj).collect();
        mine.sort_by(|a, b| b.score.total_cmp(&a.score));
        mine.truncate(n_targets);
        let render = |p: &RigidPose| {
            distance_image(
                &render_depth(&model.points, &model.triangles, p, &image.k, (w, h)),
                w,
                &image.k,
            )
        };
        let gt_dist: Vec<(usize, Vec<f64>)> = targets
            .iter()
            .filter(|&&t| image.gt[t].obj_id == obj)
            .map(|&t| (t, render(&image.gt[t].pose)))
            .collect();
        for e in mine {
            let est_dist = render(&e.pose);
            let errors = gt_dist
                .iter()
                .map(|(t, gd)| {
                    let g = &image.gt[*t].pose;
                    (
                        *t,
                        vsd(&test, &est_dist, gd, VSD_DELTA_MM, &taus, model.diameter),
                        mssd(&e.pose, g, &model.points, &model.symmetries) / model.diameter,
                        mspd(&e.pose, g, &image.k, &model.points, &model.symmetries) * 640.0
                            / w as f64,
                    )
                })
                .collect();
            scored.push(Scored {
                score: e.score,
                errors,
            });
        }
    }
    (scored, targets.len(), (recognised, total))
}

fn true_positives(
    scored: &[Scored],
    error: impl Fn(&(usize, Vec<f64>, f64, f64)) -> f64,
    th: f64,
) -> usize {
    let ests: Vec<EstimateErrors> = scored
        .iter()
        .map(|s| EstimateErrors {
            score: s.score,
            errors: s.errors.iter().map(|e| (e.0, error(e))).collect(),
        })
        .collect();
    match_poses(&ests, th)
        .iter()
        .filter(|m| m.is_some())
        .count()
}

/// The BOP 2019 recalls of `estimates` on `images` (estimates of other images are
/// ignored; an object without a model cannot be matched).
pub fn average_recall(
    images: &[EvalImage],
    estimates: &[Estimate],
    models: &BTreeMap<u32, EvalModel>,
) -> Recalls {
    let fractions = bop_fractions();
    let pixels = bop_mspd_thresholds();
    let mut vsd_tp = vec![0usize; fractions.len() * fractions.len()];
    let mut mssd_tp = vec![0usize; fractions.len()];
    let mut mspd_tp = vec![0usize; pixels.len()];
    let (mut targets, mut recognised, mut recognition_total) = (0, 0, 0);
    for image in images {
        let mine: Vec<&Estimate> = estimates
            .iter()
            .filter(|e| e.scene_id == image.scene_id && e.im_id == image.im_id)
            .collect();
        let (scored, n, (r, total)) = score_image(image, &mine, models);
        targets += n;
        recognised += r;
        recognition_total += total;
        // Matching is per object; estimates only carry errors to their own object's targets.
        for (ti, _) in fractions.iter().enumerate() {
            for (hi, &th) in fractions.iter().enumerate() {
                vsd_tp[ti * fractions.len() + hi] += true_positives(&scored, |e| e.1[ti], th);
            }
        }
        for (i, &th) in fractions.iter().enumerate() {
            mssd_tp[i] += true_positives(&scored, |e| e.2, th);
        }
        for (i, &th) in pixels.iter().enumerate() {
            mspd_tp[i] += true_positives(&scored, |e| e.3, th);
        }
    }
    let recall = |tp: &[usize]| {
        if targets == 0 {
            return 0.0;
        }
        tp.iter().map(|&t| t as f64 / targets as f64).sum::<f64>() / tp.len() as f64
    };
    let (ar_vsd, ar_mssd, ar_mspd) = (recall(&vsd_tp), recall(&mssd_tp), recall(&mspd_tp));
    Recalls {
        ar: (ar_vsd + ar_mssd + ar_mspd) / 3.0,
        ar_vsd,
        ar_mssd,
        ar_mspd,
        recognition: if recognition_total == 0 {
            0.0
        } else {
            recognised as f64 / recognition_total as f64
        },
        targets,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::metrics::symmetry_transformations;
    use glam::DMat3;

    fn cuboid(half: DVec3) -> EvalModel {
        let (points, triangles) = crate::perception::metrics::test_box(half);
        EvalModel {
            points,
            triangles,
            colors: Vec::new(),
            diameter: 2.0 * half.length(),
            symmetries: symmetry_transformations(&Default::default(), 0.01),
        }
    }

    fn image(gt: Vec<GtInstance>) -> EvalImage {
        let n = gt.len();
        EvalImage {
            scene_id: 1,
            im_id: 0,
            k: PinholeK {
                fx: 300.0,
                fy: 300.0,
                cx: 79.5,
                cy: 59.5,
            },
            size: (160, 120),
            depth: None,
            gt,
            visible_fraction: vec![1.0; n],
        }
    }

    fn at(x: f64, r: DMat3) -> RigidPose {
        RigidPose {
            r,
            t: DVec3::new(x, 0.0, 1000.0),
        }
    }

    fn estimate(obj_id: u32, pose: RigidPose, score: f64) -> Estimate {
        Estimate {
            scene_id: 1,
            im_id: 0,
            obj_id,
            score,
            pose,
            time: 1.0,
        }
    }

    #[test]
    fn the_true_poses_have_recall_one_and_a_shuffled_match_near_zero() {
        let models = BTreeMap::from([(1, cuboid(DVec3::new(40.0, 30.0, 20.0)))]);
        let gts = vec![
            GtInstance {
                obj_id: 1,
                pose: at(-120.0, DMat3::IDENTITY),
            },
            GtInstance {
                obj_id: 1,
                pose: at(120.0, DMat3::from_rotation_z(0.5)),
            },
        ];
        let img = image(gts.clone());
        let exact: Vec<Estimate> = gts.iter().map(|g| estimate(1, g.pose, 0.9)).collect();
        let r = average_recall(std::slice::from_ref(&img), &exact, &models);
        assert_eq!(
            (r.ar, r.ar_vsd, r.ar_mssd, r.ar_mspd, r.recognition),
            (1.0, 1.0, 1.0, 1.0, 1.0)
        );
        // Each estimate with the other instance's rotation, at the right place: the
        // 0.5 rad error moves the corners 50 mm from the axis by 2 x 50 x sin(0.25) =
        // 24.7 mm = 0.23 diameters (107.7 mm): correct for MSSD thresholds 0.25 to 0.5
        // (6 of 10).
        let swapped = vec![
            estimate(1, at(-120.0, DMat3::from_rotation_z(0.5)), 0.9),
            estimate(1, at(120.0, DMat3::IDENTITY), 0.8),
        ];
        let r = average_recall(std::slice::from_ref(&img), &swapped, &models);
        assert!((r.ar_mssd - 0.6).abs() < 1e-12, "{r:?}");
        // Estimates far from both instances match nothing.
        let lost = vec![estimate(1, at(0.0, DMat3::from_rotation_x(1.2)), 0.9)];
        let r = average_recall(std::slice::from_ref(&img), &lost, &models);
        assert_eq!(r.ar, 0.0);
        assert_eq!(r.recognition, 0.5);
    }

    #[test]
    fn an_estimate_of_the_wrong_object_or_instance_is_not_a_true_positive() {
        let models = BTreeMap::from([
            (1, cuboid(DVec3::splat(30.0))),
            (2, cuboid(DVec3::splat(30.0))),
        ]);
        let img = image(vec![GtInstance {
            obj_id: 1,
            pose: at(0.0, DMat3::IDENTITY),
        }]);
        let wrong_class = vec![estimate(2, at(0.0, DMat3::IDENTITY), 0.9)];
        let r = average_recall(std::slice::from_ref(&img), &wrong_class, &models);
        assert_eq!((r.ar, r.recognition), (0.0, 0.0));
        // A second, lower-scored estimate of the same object is beyond the top-1.
        let two = vec![
            estimate(1, at(200.0, DMat3::IDENTITY), 0.9),
            estimate(1, at(0.0, DMat3::IDENTITY), 0.5),
        ];
        let r = average_recall(std::slice::from_ref(&img), &two, &models);
        assert_eq!(r.ar, 0.0);
        // A barely visible instance is no target.
        let mut faint = img.clone();
        faint.visible_fraction = vec![0.05];
        let r = average_recall(
            std::slice::from_ref(&faint),
            &[estimate(1, at(0.0, DMat3::IDENTITY), 0.9)],
            &models,
        );
        assert_eq!(r.targets, 0);
    }
}
