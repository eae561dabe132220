//! The BOP pose-error functions and the average recall (Hodaň et al., "BOP Challenge
//! 2020 on 6D Object Localization", ECCVW 2020), written from their definitions: VSD
//! (visible surface discrepancy), MSSD (maximum symmetry-aware surface distance) and
//! MSPD (maximum symmetry-aware projection distance), greedy matching of estimates to
//! ground truth by decreasing score, recall per threshold and AR.
//!
//! Conventions are BOP's: x_camera = R x_model + t, millimetres, OpenCV intrinsics with
//! pixel (u, v)'s centre at integer coordinates.

use glam::{DMat3, DVec2, DVec3};

/// A rigid transform x' = R x + t (a pose, model to camera, or a symmetry of a model).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidPose {
    /// Rotation.
    pub r: DMat3,
    /// Translation, millimetres.
    pub t: DVec3,
}

impl RigidPose {
    /// The identity.
    pub const IDENTITY: RigidPose = RigidPose {
        r: DMat3::IDENTITY,
        t: DVec3::ZERO,
    };

    /// Applies the transform to `p`.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.r * p + self.t
    }

    /// `self` after `other`: x -> self(other(x)).
    pub fn compose(&self, other: &RigidPose) -> RigidPose {
        RigidPose {
            r: self.r * other.r,
            t: self.r * other.t + self.t,
        }
    }
}

/// OpenCV pinhole intrinsics (BOP's `cam_K`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeK {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x (pixel centres at integers).
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

impl PinholeK {
    /// The image point of camera-frame point `p`.
    pub fn project(&self, p: DVec3) -> DVec2 {
        DVec2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }
}

/// A model's symmetries as BOP's `models_info.json` gives them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModelSymmetries {
    /// Discrete symmetries (rotation and translation in mm), identity not included.
    pub discrete: Vec<RigidPose>,
    /// Continuous rotational symmetries: (axis, offset in mm).
    pub continuous: Vec<(DVec3, DVec3)>,
}

/// Every symmetry transformation of a model, the identity first, continuous symmetries
/// discretised so that the vertex farthest from the axis moves at most
/// `max_sym_disc_step` diameters between consecutive rotations (BOP uses 0.01).
pub fn symmetry_transformations(sym: &ModelSymmetries, max_sym_disc_step: f64) -> Vec<RigidPose> {
    let mut discrete = vec![RigidPose::IDENTITY];
    discrete.extend(sym.discrete.iter().copied());
    if sym.continuous.is_empty() {
        return discrete;
    }
    let steps = (std::f64::consts::PI / max_sym_disc_step).ceil() as usize;
    let step = std::f64::consts::TAU / steps as f64;
    let mut continuous = Vec::new();
    for &(axis, offset) in &sym.continuous {
        for i in 0..steps {
            let r = DMat3::from_axis_angle(axis.normalize(), i as f64 * step);
            continuous.push(RigidPose {
                r,
                t: offset - r * offset,
            });
        }
    }
    let mut all = Vec::with_capacity(discrete.len() * continuous.len());
    for d in &discrete {
        for c in &continuous {
            all.push(c.compose(d));
        }
    }
    all
}

/// MSSD: the smallest over symmetries of the largest distance (mm) between a model
/// point in the estimated pose and in the symmetric ground-truth pose.
pub fn mssd(est: &RigidPose, gt: &RigidPose, points: &[DVec3], syms: &[RigidPose]) -> f64 {
    syms.iter()
        .map(|s| {
            let g = gt.compose(s);
            points
                .iter()
                .map(|&p| (est.apply(p) - g.apply(p)).length())
                .fold(0.0, f64::max)
        })
        .fold(f64::INFINITY, f64::min)
}

/// MSPD: the same over the points' projections (pixels).
pub fn mspd(
    est: &RigidPose,
    gt: &RigidPose,
    k: &PinholeK,
    points: &[DVec3],
    syms: &[RigidPose],
) -> f64 {
    syms.iter()
        .map(|s| {
            let g = gt.compose(s);
            points
                .iter()
                .map(|&p| (k.project(est.apply(p)) - k.project(g.apply(p))).length())
                .fold(0.0, f64::max)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Distance from the camera centre of every pixel's depth (0 stays 0), row-major.
pub fn distance_image(depth: &[f64], width: usize, k: &PinholeK) -> Vec<f64> {
    depth
        .iter()
        .enumerate()
        .map(|(i, &z)| {
            let (u, v) = ((i % width) as f64, (i / width) as f64);
            let x = (u - k.cx) / k.fx;
            let y = (v - k.cy) / k.fy;
            z * (x * x + y * y + 1.0).sqrt()
        })
        .collect()
}

/// BOP19 visibility: the model is visible where it is rendered and not behind the test
/// surface by more than `delta`, or where the test has no depth.
fn visible(test: f64, model: f64, delta: f64) -> bool {
    model > 0.0 && (model - test <= delta || test == 0.0)
}

/// VSD for each misalignment tolerance in `taus` (fractions of `diameter`), from the
/// distance images of the test scene and of the model rendered in the estimated and
/// the ground-truth pose (same size, mm, 0 = nothing), with visibility tolerance
/// `delta` mm (BOP: 15).
pub fn vsd(
    test: &[f64],
    est: &[f64],
    gt: &[f64],
    delta: f64,
    taus: &[f64],
    diameter: f64,
) -> Vec<f64> {
    let mut union = 0usize;
    let mut dists = Vec::new();
    for i in 0..test.len() {
        let vg = visible(test[i], gt[i], delta);
        // The estimate is also visible wherever the ground truth is and it is rendered.
        let ve = visible(test[i], est[i], delta) || (vg && est[i] > 0.0);
        if vg || ve {
            union += 1;
        }
        if vg && ve {
            dists.push((gt[i] - est[i]).abs() / diameter);
        }
    }
    if union == 0 {
        return vec![1.0; taus.len()];
    }
    let only_one = union - dists.len();
    taus.iter()
        .map(|&tau| {
            let costly = dists.iter().filter(|&&d| d >= tau).count();
            (costly + only_one) as f64 / union as f64
        })
        .collect()
}

/// Depth (camera z, mm; 0 = background) of a triangle mesh in `pose`, by a z-buffer
/// that samples pixel (u, v) at its centre (u, v) as OpenCV does.
pub fn render_depth(
    points: &[DVec3],
    triangles: &[[u32; 3]],
    pose: &RigidPose,
    k: &PinholeK,
    (width, height): (usize, usize),
) -> Vec<f64> {
    let mut depth = vec![0.0f64; width * height];
    let cam: Vec<DVec3> = points.iter().map(|&p| pose.apply(p)).collect();
    for t in triangles {
        let [a, b, c] = t.map(|i| cam[i as usize]);
        if a.z <= 1e-9 || b.z <= 1e-9 || c.z <= 1e-9 {
            continue;
        }
        let (pa, pb, pc) = (k.project(a), k.project(b), k.project(c));
        let area = (pb - pa).perp_dot(pc - pa);
        if area.abs() < 1e-12 {
            continue;
        }
        let lo = pa.min(pb).min(pc).ceil().max(DVec2::ZERO);
        let hi = pa
            .max(pb)
            .max(pc)
            .floor()
            .min(DVec2::new(width as f64 - 1.0, height as f64 - 1.0));
        for v in lo.y as usize..=hi.y.max(-1.0) as usize {
            if v as f64 > hi.y {
                break;
            }
            for u in lo.x as usize..=hi.x.max(-1.0) as usize {
                if u as f64 > hi.x {
                    break;
                }
                let p = DVec2::new(u as f64, v as f64);
                let wa = (pb - p).perp_dot(pc - p) / area;
                let wb = (pc - p).perp_dot(pa - p) / area;
                let wc = 1.0 - wa - wb;
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                // Perspective-correct: 1/z is affine in the image.
                let z = 1.0 / (wa / a.z + wb / b.z + wc / c.z);
                let d = &mut depth[v * width + u];
                if *d == 0.0 || z < *d {
                    *d = z;
                }
            }
        }
    }
    depth
}

/// One estimate's errors against the ground-truth instances of its object in its image.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimateErrors {
    /// The estimate's confidence.
    pub score: f64,
    /// (ground-truth index in the image, error).
    pub errors: Vec<(usize, f64)>,
}

/// Greedy BOP matching: estimates in order of decreasing score, each to the unmatched
/// ground truth with the smallest error below `threshold`. Returns, per estimate in
/// the given order, the matched ground-truth index.
pub fn match_poses(estimates: &[EstimateErrors], threshold: f64) -> Vec<Option<usize>> {
    let mut order: Vec<usize> = (0..estimates.len()).collect();
    order.sort_by(|&a, &b| estimates[b].score.total_cmp(&estimates[a].score));
    let mut taken: Vec<usize> = Vec::new();
    let mut matched = vec![None; estimates.len()];
    for i in order {
        let best = estimates[i]
            .errors
            .iter()
            .filter(|(g, e)| *e < threshold && !taken.contains(g))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some(&(g, _)) = best {
            taken.push(g);
            matched[i] = Some(g);
        }
    }
    matched
}

/// BOP19 thresholds: VSD's tau and every correctness threshold of VSD and MSSD
/// (fractions of the diameter): 0.05, 0.10, ..., 0.50.
pub fn bop_fractions() -> Vec<f64> {
    (1..=10).map(|i| 0.05 * i as f64).collect()
}

/// BOP19 MSPD thresholds in pixels at 640 pixels width: 5, 10, ..., 50.
pub fn bop_mspd_thresholds() -> Vec<f64> {
    (1..=10).map(|i| 5.0 * i as f64).collect()
}

/// An axis-aligned box of half extents `half` centred on the origin (mm), as vertices and
/// outward-wound triangles: the metrics' tests' model.
#[cfg(test)]
pub(crate) fn test_box(half: DVec3) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let pts = (0..8)
        .map(|i| {
            DVec3::new(
                if i & 1 == 0 { -half.x } else { half.x },
                if i & 2 == 0 { -half.y } else { half.y },
                if i & 4 == 0 { -half.z } else { half.z },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let tris = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    (pts, tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pinhole camera of focal length `f` pixels and principal point `c`.
    fn pinhole(f: f64, c: (f64, f64)) -> PinholeK {
        PinholeK {
            fx: f,
            fy: f,
            cx: c.0,
            cy: c.1,
        }
    }

    /// The pose `z` mm straight ahead of the camera, unturned.
    fn ahead(z: f64) -> RigidPose {
        RigidPose {
            r: DMat3::IDENTITY,
            t: DVec3::new(0.0, 0.0, z),
        }
    }

    fn cube(half: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        test_box(DVec3::splat(half))
    }

    #[test]
    fn mssd_of_a_known_rotation_is_the_chord_of_the_farthest_point() {
        let (pts, _) = cube(50.0);
        let gt = ahead(1000.0);
        let angle = 10f64.to_radians();
        let est = RigidPose {
            r: DMat3::from_rotation_z(angle),
            ..gt
        };
        // A corner at radius 50 sqrt 2 from the z axis moves along a chord 2 r sin(a/2).
        let expected = 2.0 * 50.0 * 2f64.sqrt() * (angle / 2.0).sin();
        let e = mssd(&est, &gt, &pts, &[RigidPose::IDENTITY]);
        assert!((e - expected).abs() < 1e-9, "{e} {expected}");
        // A 90-degree symmetry about z makes a 90-degree rotation error-free.
        let quarter = RigidPose {
            r: DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2),
            t: DVec3::ZERO,
        };
        let est90 = RigidPose {
            r: DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2),
            ..gt
        };
        let syms = symmetry_transformations(
            &ModelSymmetries {
                discrete: vec![quarter],
                continuous: vec![],
            },
            0.01,
        );
        assert!(mssd(&est90, &gt, &pts, &syms) < 1e-9);
        assert!(mssd(&est90, &gt, &pts, &[RigidPose::IDENTITY]) > 70.0);
    }

    #[test]
    fn a_continuous_symmetry_forgives_rotation_about_its_axis_only() {
        // Points on a circle of radius 40 about z, plus one on the axis.
        let pts: Vec<DVec3> = (0..36)
            .map(|i| {
                let a = i as f64 * 10f64.to_radians();
                DVec3::new(40.0 * a.cos(), 40.0 * a.sin(), 0.0)
            })
            .chain([DVec3::new(0.0, 0.0, 30.0)])
            .collect();
        let syms = symmetry_transformations(
            &ModelSymmetries {
                discrete: vec![],
                continuous: vec![(DVec3::Z, DVec3::ZERO)],
            },
            0.01,
        );
        assert_eq!(syms.len(), (std::f64::consts::PI / 0.01).ceil() as usize);
        let gt = ahead(800.0);
        let about_axis = RigidPose {
            r: DMat3::from_rotation_z(0.7),
            ..gt
        };
        // Discretised: at most half a step of arc at radius 40.
        let half_step = 40.0 * std::f64::consts::PI / syms.len() as f64;
        assert!(mssd(&about_axis, &gt, &pts, &syms) <= half_step + 1e-9);
        let tilted = RigidPose {
            r: DMat3::from_rotation_x(0.3),
            ..gt
        };
        assert!(mssd(&tilted, &gt, &pts, &syms) > 5.0);
    }

    #[test]
    fn mspd_of_a_known_shift_is_its_projection() {
        let (pts, _) = cube(20.0);
        let k = pinhole(500.0, (319.5, 239.5));
        let gt = ahead(1000.0);
        let est = RigidPose {
            t: DVec3::new(10.0, 0.0, 1000.0),
            ..gt
        };
        // Every point shifts by 10 fx / z: the nearest face (z = 980) the most.
        let e = mspd(&est, &gt, &k, &pts, &[RigidPose::IDENTITY]);
        assert!((e - 10.0 * 500.0 / 980.0).abs() < 1e-9, "{e}");
    }

    #[test]
    fn the_z_buffer_renders_a_cube_face_at_its_depth() {
        let (pts, tris) = cube(50.0);
        let k = pinhole(100.0, (15.5, 15.5));
        let pose = ahead(500.0);
        let d = render_depth(&pts, &tris, &pose, &k, (32, 32));
        // The front face at z = 450 covers |u - cx| <= 100 * 50 / 450 = 11.1 pixels.
        assert!((d[15 * 32 + 15] - 450.0).abs() < 1e-9);
        assert!((d[15 * 32 + 5] - 450.0).abs() < 1e-9);
        assert_eq!(d[15 * 32 + 4], 0.0);
        assert_eq!(d[0], 0.0);
        let covered = d.iter().filter(|&&z| z > 0.0).count();
        // Columns 5..=26 and rows likewise: 22 x 22.
        assert_eq!(covered, 22 * 22);
    }

    #[test]
    fn vsd_is_zero_for_the_true_pose_and_counts_misaligned_pixels() {
        let (pts, tris) = cube(50.0);
        let k = pinhole(100.0, (15.5, 15.5));
        let gt = ahead(500.0);
        let size = (32, 32);
        let dist = |p: &RigidPose| distance_image(&render_depth(&pts, &tris, p, &k, size), 32, &k);
        let test = dist(&gt);
        let taus = bop_fractions();
        let diameter = 100.0 * 3f64.sqrt();
        assert!(
            vsd(&test, &test, &test, 15.0, &taus, diameter)
                .iter()
                .all(|&e| e == 0.0)
        );
        // 30 mm deeper: the estimate is 30 > 15 mm behind the test surface, visible only
        // where the ground truth is; its 20 x 20 pixels are off by 30.0-30.3 mm (0.173-0.175
        // diameters), and 484 - 400 ground-truth pixels have no estimate.
        let deeper = RigidPose {
            t: DVec3::new(0.0, 0.0, 530.0),
            ..gt
        };
        let e = vsd(&test, &dist(&deeper), &test, 15.0, &taus, diameter);
        for (tau, e) in taus.iter().zip(&e) {
            let expected = if *tau <= 0.15 + 1e-9 {
                1.0
            } else {
                84.0 / 484.0
            };
            assert!((e - expected).abs() < 1e-12, "tau {tau}: {e}");
        }
        // Nothing seen: error 1 at every tau.
        let none = vec![0.0; 32 * 32];
        assert_eq!(
            vsd(&test, &none, &none, 15.0, &taus, diameter),
            vec![1.0; 10]
        );
    }

    #[test]
    fn matching_is_greedy_by_score_and_one_to_one() {
        // Two ground truths; the higher-scored estimate takes the one it fits best.
        let ests = vec![
            EstimateErrors {
                score: 0.5,
                errors: vec![(0, 0.1), (1, 0.3)],
            },
            EstimateErrors {
                score: 0.9,
                errors: vec![(0, 0.05), (1, 0.4)],
            },
        ];
        assert_eq!(match_poses(&ests, 0.35), vec![Some(1), Some(0)]);
        // A tighter threshold leaves the low-scored one unmatched.
        assert_eq!(match_poses(&ests, 0.2), vec![None, Some(0)]);
    }
}
