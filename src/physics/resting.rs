//! How a body comes to rest on a horizontal plane, imagined: the mesh is dropped in
//! rapier from many orientations, and the orientations it settles in are grouped by
//! which of its directions points up (turning about the vertical changes nothing a
//! support can tell), each group weighed by its share of the drops.
//!
//! A body rests on a plane on its convex hull, so the hull is its collider: exact for
//! where it can rest, and cheap enough to drop a hundred times per model.

use super::{DT, pose_of};
use glam::{Affine3A, Quat, Vec3};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rapier3d::prelude::*;
use rayon::prelude::*;

/// How the drops are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DropParams {
    /// Drops, each from its own uniformly drawn orientation.
    pub drops: usize,
    /// Seed of the orientations.
    pub seed: u64,
    /// Longest a drop is simulated, seconds.
    pub seconds: f32,
    /// Two rests are one when their up directions (in the model's frame, up to its
    /// symmetries) are closer than this, radians.
    pub same_within: f32,
}

impl Default for DropParams {
    fn default() -> DropParams {
        DropParams {
            drops: 128,
            seed: 0,
            seconds: 3.0,
            same_within: 12f32.to_radians(),
        }
    }
}

/// One way the body rests on a plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestingPose {
    /// The direction of the model's frame that points up when it rests so (unit).
    pub up_in_model: Vec3,
    /// The turn that brings that direction to +Y (the shortest one; the fit adds the
    /// heading about the vertical).
    pub upright_from_model: Quat,
    /// Share of the drops (random and placed) that came to rest so.
    pub share: f64,
    /// Whether a placement on one of its largest faces came to rest so.
    pub placed: bool,
}

/// A uniformly distributed rotation (Shoemake's method).
pub fn uniform_rotation(rng: &mut ChaCha8Rng) -> Quat {
    let (u1, u2, u3) = (
        crate::random::unit_f32(rng),
        crate::random::unit_f32(rng),
        crate::random::unit_f32(rng),
    );
    let tau = std::f32::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Quat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

/// A body's convex hull: its collider, its faces' outward normals and areas.
pub struct Hull {
    shape: SharedShape,
    size: f32,
    /// (outward unit normal, area, corners in order) per planar face.
    pub faces: Vec<(Vec3, f32, Vec<Vec3>)>,
}

/// The hull of `points` (metres, model frame); None where they span no volume or one
/// is not finite.
pub fn hull_of(points: &[Vec3]) -> Option<Hull> {
    if points.iter().any(|p| !p.is_finite()) {
        return None;
    }
    let pts: Vec<_> = points
        .iter()
        .map(|p| rapier3d::math::Vector::new(p.x, p.y, p.z))
        .collect();
    let shape = SharedShape::convex_hull(&pts)?;
    let size = points.iter().fold(0f32, |m, p| m.max(p.length())).max(1e-3);
    // parry hulls coplanar points too: a sheet has no centre of mass to rest under.
    if shape.mass_properties(1.0).mass() < 1e-6 * size.powi(3) {
        return None;
    }
    let poly = shape.as_convex_polyhedron()?;
    let v = |i: u32| {
        let p = poly.points()[i as usize];
        Vec3::new(p.x, p.y, p.z)
    };
    let faces = poly
        .faces()
        .iter()
        .map(|f| {
            let first = f.first_vertex_or_edge as usize;
            let ids = &poly.vertices_adj_to_face()[first..first + f.num_vertices_or_edges as usize];
            let area: f32 = (1..ids.len().saturating_sub(1))
                .map(|k| {
                    0.5 * (v(ids[k]) - v(ids[0]))
                        .cross(v(ids[k + 1]) - v(ids[0]))
                        .length()
                })
                .sum();
            let corners = ids.iter().map(|&i| v(i)).collect();
            (Vec3::new(f.normal.x, f.normal.y, f.normal.z), area, corners)
        })
        .collect();
    Some(Hull { shape, size, faces })
}

impl Hull {
    /// The centre of mass of the hull, uniformly dense.
    pub fn centre_of_mass(&self) -> Vec3 {
        let c = self.shape.mass_properties(1.0).local_com;
        Vec3::new(c.x, c.y, c.z)
    }

    /// The up direction `up` snapped to the hull face it rests on (the face whose outward
    /// normal is nearest -up, within 5 degrees): the drop ends a hair off the exact rest.
    pub fn snapped(&self, up: Vec3) -> Vec3 {
        self.faces
            .iter()
            .map(|(n, _, _)| -*n)
            .filter(|u| u.angle_between(up) < 5f32.to_radians())
            .min_by(|a, b| a.angle_between(up).total_cmp(&b.angle_between(up)))
            .unwrap_or(up)
    }

    /// The face the body stands on when `up` is up: the one whose outward normal is
    /// within 5 degrees of down (None: it rests on an edge or a vertex).
    pub fn face_below(&self, up: Vec3) -> Option<&(Vec3, f32, Vec<Vec3>)> {
        let down = -up;
        self.faces
            .iter()
            .filter(|f| f.0.angle_between(down) < 5f32.to_radians())
            .min_by(|a, b| a.0.angle_between(down).total_cmp(&b.0.angle_between(down)))
    }

    /// Orientations that set the body down on each of its `n` largest faces (as a hand
    /// places it, where a throw rarely ends: a bottle on its base).
    pub fn placed_on_largest_faces(&self, n: usize) -> Vec<Quat> {
        let mut faces = self.faces.clone();
        faces.sort_by(|a, b| b.1.total_cmp(&a.1));
        faces
            .iter()
            .take(n)
            .map(|(normal, _, _)| Quat::from_rotation_arc(*normal, -Vec3::Y))
            .collect()
    }
}

/// The orientation `hull` comes to rest in after being dropped onto the plane y = 0
/// in orientation `start`.
pub fn drop_once(hull: &Hull, points: &[Vec3], start: Quat, seconds: f32) -> Option<Quat> {
    let size = hull.size;
    let mut world = PhysicsWorld::new();
    world.integration_parameters.dt = DT;
    world.integration_parameters.length_unit = size;
    let ground = RigidBodyBuilder::fixed().translation(rapier3d::math::Vector::new(0.0, -1.0, 0.0));
    world.insert(
        ground,
        ColliderBuilder::cuboid(100.0 * size, 1.0, 100.0 * size).friction(0.6),
    );
    // Dropped from a few millimetres, so that where it ends depends on how it starts
    // (the basin its orientation lies in), not on bounces; damping stops a body that
    // would roll for ever on a frictionless hull without moving where it can rest.
    let lowest = points
        .iter()
        .map(|p| (start * *p).y)
        .fold(f32::INFINITY, f32::min);
    let at = Affine3A::from_rotation_translation(start, Vec3::new(0.0, 0.005 - lowest, 0.0));
    let body = RigidBodyBuilder::dynamic()
        .pose(pose_of(&at))
        .linear_damping(0.5)
        .angular_damping(1.0);
    let (h, _) = world.insert(
        body,
        ColliderBuilder::new(hull.shape.clone())
            .density(1.0)
            .friction(0.6)
            .restitution(0.05),
    );
    let mut t = 0.0;
    while t < seconds {
        world.step();
        t += DT;
        if world.bodies.get(h).is_some_and(|b| b.is_sleeping()) {
            break;
        }
    }
    let r = world.bodies.get(h)?.position().rotation;
    Some(Quat::from_xyzw(r.x, r.y, r.z, r.w).normalize())
}

/// The up direction of `rest` (a world_from_model rotation) in the model's frame.
pub fn up_in_model(rest: Quat) -> Vec3 {
    (rest.inverse() * Vec3::Y).normalize()
}

/// The angle between up directions `a` and `b` up to the model's `symmetries`
/// (rotations of its frame; none given: the identity only).
pub fn angle_up_to_symmetry(a: Vec3, b: Vec3, symmetries: &[Quat]) -> f32 {
    let direct = a.angle_between(b);
    symmetries
        .iter()
        .map(|s| a.angle_between(*s * b))
        .fold(direct, f32::min)
}

/// Groups up directions (each with whether it ended a placement): each joins the
/// first group whose first member is within `same_within` of it (up to `symmetries`),
/// and a group rests as its first member does. Largest first.
pub fn group_up_directions(
    ups: &[(Vec3, bool)],
    symmetries: &[Quat],
    same_within: f32,
) -> Vec<RestingPose> {
    let mut groups: Vec<(Vec3, usize, bool)> = Vec::new();
    for &(u, placed) in ups {
        match groups
            .iter_mut()
            .find(|(first, _, _)| angle_up_to_symmetry(*first, u, symmetries) < same_within)
        {
            Some((_, n, p)) => {
                *n += 1;
                *p |= placed;
            }
            None => groups.push((u, 1, placed)),
        }
    }
    let total = ups.len().max(1) as f64;
    let mut out: Vec<RestingPose> = groups
        .into_iter()
        .map(|(up, n, placed)| RestingPose {
            up_in_model: up,
            upright_from_model: Quat::from_rotation_arc(up, Vec3::Y),
            share: n as f64 / total,
            placed,
        })
        .collect();
    // Stable, so equal shares keep the order they were found in.
    out.sort_by(|a, b| b.share.total_cmp(&a.share));
    out
}

/// Faces a body is also placed on (besides the random drops).
pub const PLACED_FACES: usize = 6;

/// The ways the hull of `points` (metres, model frame) rests on a plane, largest share
/// first: `params.drops` random drops and [`PLACED_FACES`] placements on its largest
/// faces, in parallel (the same seed gives the same answer); None for points that span
/// no volume or are not finite.
pub fn resting_poses(
    points: &[Vec3],
    symmetries: &[Quat],
    params: &DropParams,
) -> Option<Vec<RestingPose>> {
    let hull = hull_of(points)?;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut starts: Vec<Quat> = (0..params.drops)
        .map(|_| uniform_rotation(&mut rng))
        .collect();
    starts.extend(hull.placed_on_largest_faces(PLACED_FACES));
    let rests: Option<Vec<Quat>> = starts
        .par_iter()
        .map(|&q| drop_once(&hull, points, q, params.seconds))
        .collect();
    let ups: Vec<(Vec3, bool)> = rests?
        .into_iter()
        .enumerate()
        .map(|(i, r)| (hull.snapped(up_in_model(r)), i >= params.drops))
        .collect();
    Some(group_up_directions(&ups, symmetries, params.same_within))
}

/// How far the body must tip before it falls off the face it rests on (the hull face
/// facing down when `up` is up), radians: the angle at its centre of mass (of the
/// hull, uniformly dense) between the vertical and the nearest edge of that face. 0
/// where it rests on no face. A body of revolution lying rests on one thin strip of its
/// mesh and rolls at a nudge (a few degrees); a box on a side, a bottle on its base,
/// stay (tens of degrees).
pub fn tipping_margin(hull: &Hull, up: Vec3) -> f32 {
    let Some(face) = hull.face_below(up) else {
        return 0.0;
    };
    let (normal, corners) = (face.0, &face.2);
    let com = hull.centre_of_mass();
    let Some(&first) = corners.first() else {
        return 0.0;
    };
    let height = (first - com).dot(normal);
    let foot = com + normal * height;
    let inside = (0..corners.len())
        .map(|i| {
            let (a, b) = (corners[i], corners[(i + 1) % corners.len()]);
            let edge = (b - a).normalize_or_zero();
            let across = foot - a;
            (across - edge * across.dot(edge)).length()
        })
        .fold(f32::INFINITY, f32::min);
    if !inside.is_finite() || height <= 0.0 {
        return 0.0;
    }
    inside.atan2(height)
}

/// How hollow the body is under the hull face it rests on (the one facing down when
/// `up` is up): the mean depth, as a share of the body's extent across that face, at
/// which its own surface lies behind the face (rays from points spread over the face,
/// into the body). About 0 on a solid base or a foot ring, near 1 over an opening (a cup
/// upside down stands on its rim, its inside behind); 0 where it rests on no face (an
/// edge, a vertex) or the body is thin across the face (under 8 % of its largest side:
/// a fork, not a plate).
pub fn hollow_depth(hull: &Hull, points: &[Vec3], triangles: &[[u32; 3]], up: Vec3) -> f32 {
    let Some(face) = hull.face_below(up) else {
        return 0.0;
    };
    let normal = face.0;
    let rv = |p: Vec3| rapier3d::math::Vector::new(p.x, p.y, p.z);
    let Ok(mesh) = rapier3d::parry::shape::TriMesh::new(
        points.iter().map(|p| rv(*p)).collect(),
        triangles.to_vec(),
    ) else {
        return 0.0;
    };
    let depths: Vec<f32> = points.iter().map(|p| p.dot(normal)).collect();
    let extent = depths.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b))
        - depths.iter().fold(f32::INFINITY, |a, &b| a.min(b));
    let (mut sum, mut weight) = (0.0, 0.0);
    let corners = &face.2;
    let k = 6;
    for t in 1..corners.len().saturating_sub(1) {
        let (a, b, c) = (corners[0], corners[t], corners[t + 1]);
        let area = 0.5 * (b - a).cross(c - a).length();
        for i in 0..k {
            for j in 0..k - i {
                let (u, v) = (
                    (i as f32 + 1.0 / 3.0) / k as f32,
                    (j as f32 + 1.0 / 3.0) / k as f32,
                );
                let at = a + u * (b - a) + v * (c - a) + normal * (1e-4 * hull.size);
                let ray = rapier3d::parry::query::Ray::new(rv(at), rv(-normal));
                use rapier3d::parry::query::RayCast;
                let hit = mesh
                    .cast_local_ray(&ray, 1.01 * extent, false)
                    .unwrap_or(extent);
                sum += area * hit.min(extent);
                weight += area;
            }
        }
    }
    // A thin body (a fork, a spoon) has no inside to open: its curvature is not one.
    let (lo, hi) = points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    if weight <= 0.0 || extent < 0.08 * (hi - lo).max_element() {
        return 0.0;
    }
    sum / weight / extent
}

#[cfg(test)]
mod tests {
    use super::*;

    fn box_points(half: Vec3) -> Vec<Vec3> {
        (0..8)
            .map(|i| {
                Vec3::new(
                    if i & 1 == 0 { -half.x } else { half.x },
                    if i & 2 == 0 { -half.y } else { half.y },
                    if i & 4 == 0 { -half.z } else { half.z },
                )
            })
            .collect()
    }

    /// The solid angle a face of a box subtends at its centre (the face at distance
    /// `d` with half sides `a`, `b`): 4 atan(ab / (d sqrt(a² + b² + d²))).
    fn face_solid_angle(a: f32, b: f32, d: f32) -> f32 {
        4.0 * (a * b / (d * (a * a + b * b + d * d).sqrt())).atan()
    }

    fn cup(n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        // An open cylinder with a bottom (radius 4 cm, 8 cm tall, 4 mm walls): outer
        // and inner rings at the bottom and the rim, and a bottom disc.
        let ring = |r: f32, y: f32| -> Vec<Vec3> {
            (0..n)
                .map(|i| {
                    let a = std::f32::consts::TAU * i as f32 / n as f32;
                    Vec3::new(r * a.cos(), y, r * a.sin())
                })
                .collect()
        };
        let mut points = ring(0.04, 0.0);
        points.extend(ring(0.04, 0.08));
        points.extend(ring(0.036, 0.08));
        points.extend(ring(0.036, 0.004));
        points.push(Vec3::ZERO);
        points.push(Vec3::new(0.0, 0.004, 0.0));
        let (centre, inner_centre) = (4 * n as u32, 4 * n as u32 + 1);
        let mut tris = Vec::new();
        let n32 = n as u32;
        for i in 0..n32 {
            let j = (i + 1) % n32;
            for ring_pair in [(0, 1), (1, 2), (2, 3)] {
                let (a, b) = (ring_pair.0 * n32, ring_pair.1 * n32);
                tris.push([a + i, a + j, b + j]);
                tris.push([a + i, b + j, b + i]);
            }
            tris.push([centre, j, i]);
            tris.push([inner_centre, 3 * n32 + i, 3 * n32 + j]);
        }
        (points, tris)
    }

    #[test]
    fn a_cup_is_solid_under_its_base_and_its_side_but_hollow_under_its_rim() {
        let (points, tris) = cup(32);
        let hull = hull_of(&points).unwrap();
        let base = hollow_depth(&hull, &points, &tris, Vec3::Y);
        let rim = hollow_depth(&hull, &points, &tris, -Vec3::Y);
        // Upright on its bottom disc: solid; upside down on its rim: behind the opening,
        // (36/40)² = 0.81 of the disc, the inside's bottom 7.6 of 8 cm deep.
        assert!(base < 0.01, "{base}");
        let want = 0.81 * 0.076 / 0.08;
        assert!((rim - want).abs() < 0.05, "{rim}, want {want}");
        // Lying it rests on one strip of its side, which its wall is.
        let half_step = std::f32::consts::PI / 32.0;
        let side = -Vec3::new(half_step.cos(), 0.0, half_step.sin());
        let lying = hollow_depth(&hull, &points, &tris, side);
        assert!(lying < 0.01, "{lying}");
    }

    fn share_along(poses: &[RestingPose], axis: Vec3) -> f64 {
        poses
            .iter()
            .filter(|p| p.up_in_model.abs().dot(axis) > 0.99)
            .map(|p| p.share)
            .sum()
    }

    #[test]
    fn a_box_rests_on_its_faces_in_shares_near_the_solid_angles_they_subtend() {
        let half = Vec3::new(0.01, 0.03, 0.06);
        let params = DropParams {
            drops: 192,
            ..Default::default()
        };
        let poses = resting_poses(&box_points(half), &[], &params).expect("a box has volume");
        // Only its six faces: every up direction is an axis.
        assert!(
            poses
                .iter()
                .all(|p| p.up_in_model.abs().max_element() > 0.99),
            "{poses:?}"
        );
        assert_eq!(poses.len(), 6, "{poses:?}");
        // A face is below the centre of mass for about the orientations whose down
        // direction passes through it (quasi-static toppling): its solid angle over 4π.
        let expected = [
            (Vec3::X, face_solid_angle(half.y, half.z, half.x)),
            (Vec3::Y, face_solid_angle(half.x, half.z, half.y)),
            (Vec3::Z, face_solid_angle(half.x, half.y, half.z)),
        ];
        for (axis, omega) in expected {
            let want = 2.0 * omega as f64 / (4.0 * std::f64::consts::PI);
            let got = share_along(&poses, axis);
            assert!(
                (got - want).abs() < 0.12,
                "axis {axis}: share {got:.3}, solid angle {want:.3}"
            );
        }
        assert!(share_along(&poses, Vec3::X) > share_along(&poses, Vec3::Y));
        assert!(share_along(&poses, Vec3::Y) > share_along(&poses, Vec3::Z));
    }

    #[test]
    fn a_tall_cylinder_in_a_z_up_frame_stands_on_either_end_or_lies_as_one_pose_by_its_symmetry() {
        // A cylinder along model z (BOP's usual frame), 4 cm radius, 16 cm tall.
        let n = 24;
        let points: Vec<Vec3> = (0..n)
            .flat_map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                [0.0, 0.16].map(|z| Vec3::new(0.04 * a.cos(), 0.04 * a.sin(), z))
            })
            .collect();
        let symmetries: Vec<Quat> = (1..36)
            .map(|k| Quat::from_rotation_z(std::f32::consts::TAU * k as f32 / 36.0))
            .collect();
        let poses = resting_poses(&points, &symmetries, &DropParams::default()).expect("volume");
        assert_eq!(poses.len(), 3, "{poses:?}");
        // Lying is the most likely; standing it turns model z to +Y or -Y.
        assert!(poses[0].up_in_model.z.abs() < 0.05, "{poses:?}");
        for p in &poses[1..] {
            assert!(p.up_in_model.z.abs() > 0.99, "{p:?}");
            let axis = p.upright_from_model * Vec3::Z;
            assert!(axis.y.abs() > 0.99, "{axis}");
        }
        assert!(poses[0].share > 0.5, "{poses:?}");
        // Without the symmetry the lying rests would be many poses.
        let ups: Vec<(Vec3, bool)> = (0..12)
            .map(|k| (Quat::from_rotation_z(k as f32 * 0.5) * Vec3::X, false))
            .collect();
        assert!(group_up_directions(&ups, &[], 12f32.to_radians()).len() > 6);
        assert_eq!(
            group_up_directions(&ups, &symmetries, 12f32.to_radians()).len(),
            1
        );
    }

    #[test]
    fn the_same_seed_gives_the_same_rests_and_flat_points_give_none() {
        let pts = box_points(Vec3::new(0.02, 0.03, 0.05));
        let p = DropParams {
            drops: 16,
            ..Default::default()
        };
        assert_eq!(resting_poses(&pts, &[], &p), resting_poses(&pts, &[], &p));
        let flat: Vec<Vec3> = pts.iter().map(|v| Vec3::new(v.x, 0.0, v.z)).collect();
        assert_eq!(resting_poses(&flat, &[], &p), None);
        let mut nan = pts.clone();
        nan[3].x = f32::NAN;
        assert_eq!(resting_poses(&nan, &[], &p), None);
    }
}
