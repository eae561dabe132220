//! Where up is when the camera's pose is not given: the support plane found in depth
//! (RANSAC on the back-projected points, refined by least squares), its normal taken as
//! up and the camera's height above it, so that perception can still say what rests on
//! what.
//!
//! The robot's camera is taken to be upright within 70 degrees: of the planes depth
//! shows, the support is the largest whose normal points up the image (a table seen from
//! above), not a wall behind it.

use super::bop::BopCamera;
use super::metrics::{PinholeK, RigidPose};
use glam::{DMat3, DVec3, Vec3};
use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};

/// A plane fitted to depth, in the camera's frame (OpenCV axes, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFit {
    /// Unit normal, pointing to the camera's side (up).
    pub up_in_camera: Vec3,
    /// The camera's distance from the plane, metres.
    pub height_m: f32,
    /// Points within [`INLIER_M`] of it, of those sampled.
    pub inliers: usize,
    /// Points sampled (every [`STRIDE`]th pixel with a return).
    pub points: usize,
    /// RMS distance of the inliers from the refined plane, metres.
    pub rms_m: f32,
}

/// Where the observation's up comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UpSource {
    /// The camera's pose in `scene_camera.json`.
    Given,
    /// The support plane fitted to depth.
    FromDepth(PlaneFit),
}

/// A point within this of the plane supports it (a Kinect's noise at 1.5 m is 6 mm).
pub const INLIER_M: f32 = 0.012;
/// Every how many pixels along a row and a column a point is sampled.
pub const STRIDE: usize = 4;
/// RANSAC draws.
pub const DRAWS: usize = 400;
/// The least cosine between the plane's normal and up the image (-y of the camera).
pub const MIN_UP_THE_IMAGE: f32 = 0.34;

fn points_of(depth: &[f32], width: usize, k: &PinholeK) -> Vec<Vec3> {
    let height = depth.len() / width.max(1);
    let mut out = Vec::new();
    for v in (0..height).step_by(STRIDE) {
        for u in (0..width).step_by(STRIDE) {
            let z = depth[v * width + u];
            if z > 0.0 && z.is_finite() {
                out.push(Vec3::new(
                    ((u as f64 - k.cx) / k.fx) as f32 * z,
                    ((v as f64 - k.cy) / k.fy) as f32 * z,
                    z,
                ));
            }
        }
    }
    out
}

/// The plane (unit normal toward the camera, distance) through three points; None when
/// they are in a line, or it faces away from up the image.
fn plane_through(a: Vec3, b: Vec3, c: Vec3) -> Option<(Vec3, f32)> {
    let n = (b - a).cross(c - a).try_normalize()?;
    // Toward the camera (at the origin): n . (0 - a) > 0.
    let n = if n.dot(-a) < 0.0 { -n } else { n };
    (-n.y >= MIN_UP_THE_IMAGE).then_some((n, n.dot(-a)))
}

/// The least-squares plane of `points`: through their centroid, normal along the
/// covariance's smallest eigenvector (by power iteration on trace - C, from `start`).
pub fn least_squares_plane(points: &[Vec3], start: Vec3) -> (Vec3, f32) {
    let n = points.len().max(1) as f64;
    let centroid = points.iter().fold(DVec3::ZERO, |s, p| s + p.as_dvec3()) / n;
    let mut c = DMat3::ZERO;
    for p in points {
        let d = p.as_dvec3() - centroid;
        c += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    let c = c / n;
    let shifted = DMat3::from_diagonal(DVec3::splat(c.x_axis.x + c.y_axis.y + c.z_axis.z)) - c;
    let mut v = start.as_dvec3();
    for _ in 0..100 {
        v = (shifted * v).try_normalize().unwrap_or(v);
    }
    let v = if v.dot(start.as_dvec3()) < 0.0 { -v } else { v };
    let normal = v.as_vec3();
    (normal, (-v.dot(centroid)) as f32)
}

/// The support plane in `depth` (camera z in metres, row-major, `width` wide) seen
/// through `k`; None when no plane facing up the image holds a tenth of the points.
pub fn support_plane(depth: &[f32], width: usize, k: &PinholeK, seed: u64) -> Option<PlaneFit> {
    let pts = points_of(depth, width, k);
    if pts.len() < 30 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<(usize, Vec3, f32)> = None;
    for _ in 0..DRAWS {
        let pick = |rng: &mut ChaCha8Rng| pts[(rng.next_u64() % pts.len() as u64) as usize];
        let (a, b, c) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        let Some((n, d)) = plane_through(a, b, c) else {
            continue;
        };
        let count = pts
            .iter()
            .filter(|p| (n.dot(**p) + d).abs() < INLIER_M)
            .count();
        if best.is_none_or(|(m, _, _)| count > m) {
            best = Some((count, n, d));
        }
    }
    let (count, n, d) = best?;
    if count * 10 < pts.len() {
        return None;
    }
    let inliers: Vec<Vec3> = pts
        .iter()
        .copied()
        .filter(|p| (n.dot(*p) + d).abs() < INLIER_M)
        .collect();
    let (normal, dist) = least_squares_plane(&inliers, n);
    let rms = (inliers
        .iter()
        .map(|p| (normal.dot(*p) + dist).powi(2))
        .sum::<f32>()
        / inliers.len().max(1) as f32)
        .sqrt();
    Some(PlaneFit {
        up_in_camera: normal,
        height_m: dist,
        inliers: inliers.len(),
        points: pts.len(),
        rms_m: rms,
    })
}

/// `cam` with the pose the plane gives it (BOP's conventions: a z-up world in mm whose
/// floor z = 0 is the plane, its x along the image's right as seen on the plane, the
/// camera above the origin).
pub fn camera_on_plane(cam: &BopCamera, plane: &PlaneFit) -> BopCamera {
    let up = plane.up_in_camera.as_dvec3().normalize();
    let right = (DVec3::X - up * up.x).try_normalize().unwrap_or(DVec3::Z);
    let ahead = up.cross(right);
    BopCamera {
        camera_from_world: Some(RigidPose {
            r: DMat3::from_cols(right, ahead, up),
            t: -up * plane.height_m as f64 * 1000.0,
        }),
        ..cam.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tilted_table_is_found_with_its_normal_and_height_under_noise_and_a_wall() {
        // A camera 0.9 m above a table, looking down 40 degrees; a wall 1.6 m ahead.
        let (w, h) = (160usize, 120usize);
        let k = PinholeK {
            fx: 140.0,
            fy: 140.0,
            cx: 79.5,
            cy: 59.5,
        };
        let tilt = 40f32.to_radians();
        let up = Vec3::new(0.0, -tilt.cos(), -tilt.sin());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut depth = vec![0.0f32; w * h];
        for v in 0..h {
            for u in 0..w {
                let ray = Vec3::new(
                    ((u as f64 - k.cx) / k.fx) as f32,
                    ((v as f64 - k.cy) / k.fy) as f32,
                    1.0,
                );
                // Table: up . (t ray) + 0.9 = 0; the wall: z = 1.6.
                let t_table = -0.9 / up.dot(ray);
                let z = if t_table > 0.0 { t_table.min(1.6) } else { 1.6 };
                let noise = (crate::random::unit_f32(&mut rng) - 0.5) * 0.006;
                depth[v * w + u] = z + noise;
            }
        }
        let p = support_plane(&depth, w, &k, 0).expect("a plane");
        assert!(p.up_in_camera.angle_between(up).to_degrees() < 1.0, "{p:?}");
        assert!((p.height_m - 0.9).abs() < 0.01, "{p:?}");
        assert!(p.rms_m < 0.004, "{p:?}");
        // Its camera: the table's points have world z = 0 (BOP, mm).
        let cam = BopCamera {
            k,
            depth_scale: 1.0,
            camera_from_world: None,
        };
        let pose = camera_on_plane(&cam, &p).camera_from_world.unwrap();
        let ray = Vec3::new(0.2, 0.3, 1.0);
        let on_table = (ray * (-0.9 / up.dot(ray))).as_dvec3() * 1000.0;
        let world = pose.r.transpose() * (on_table - pose.t);
        assert!(world.z.abs() < 10.0, "{world}");
        assert!((pose.r.determinant() - 1.0).abs() < 1e-12);
        // A camera looking at the wall only finds no support.
        let wall = vec![1.6f32; w * h];
        assert_eq!(support_plane(&wall, w, &k, 0), None);
    }
}
