//! X(t+1) ~ P(X(t+1) | U(t), X(t), C(t+1)): particle worlds in rapier3d.
//!
//! Each particle is one imagined scene with its own perturbed poses and physical
//! parameters (mass, friction, restitution within K's ranges), stepped on its own
//! thread (rayon); the robot's program moves kinematic bodies (its base and arm, what
//! it holds, what it tilts). rapier uses glam 0.33 through glamx: conversions stay here.

pub mod events;
pub mod particles;
pub mod resting;

use crate::imagination::actions::{Program, Schema};
use crate::imagination::bodies::ColliderPart;
use crate::imagination::compiler::{ImaginedScene, Motion};
use crate::imagination::robot::{self, Robot};
use glam::{Affine3A, Quat, Vec3};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;
use rapier3d::prelude::*;
use std::collections::BTreeMap;

/// Seconds per physics step.
pub const DT: f32 = 1.0 / 240.0;

fn rv(v: Vec3) -> rapier3d::math::Vector {
    rapier3d::math::Vector::new(v.x, v.y, v.z)
}

fn gv(v: rapier3d::math::Vector) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

/// A rigid affine transform as rapier's pose.
pub fn pose_of(a: &Affine3A) -> Pose {
    let (_, r, t) = a.to_scale_rotation_translation();
    Pose::from_parts(
        rv(t),
        rapier3d::math::Rotation::from_xyzw(r.x, r.y, r.z, r.w).normalize(),
    )
}

/// Rapier's pose as an affine transform.
pub fn affine_of(p: &Pose) -> Affine3A {
    let r = p.rotation;
    Affine3A::from_rotation_translation(Quat::from_xyzw(r.x, r.y, r.z, r.w), gv(p.translation))
}

fn shared_shape(part: &ColliderPart) -> Option<(Pose, SharedShape)> {
    match part {
        ColliderPart::Cuboid { half, pose } => {
            Some((pose_of(pose), SharedShape::cuboid(half.x, half.y, half.z)))
        }
        ColliderPart::Hull(points) => {
            let pts: Vec<_> = points.iter().map(|p| rv(*p)).collect();
            Some((Pose::IDENTITY, SharedShape::convex_hull(&pts)?))
        }
    }
}

/// Physical parameters drawn for one body of one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawnParameters {
    /// Mass in kg.
    pub mass_kg: f32,
    /// Friction coefficient.
    pub friction: f32,
    /// Restitution.
    pub restitution: f32,
}

/// One particle world.
pub struct ParticleWorld {
    /// The rapier world (bodies, colliders, solver).
    pub world: PhysicsWorld,
    /// Entity id → rigid body.
    pub handles: BTreeMap<String, RigidBodyHandle>,
    /// The scene, poses kept in step with the simulation.
    pub scene: ImaginedScene,
    /// Parameters drawn per dynamic body.
    pub parameters: BTreeMap<String, DrawnParameters>,
    /// Simulated seconds since the program started.
    pub time: f32,
    /// The robot's program.
    pub program: Program,
    /// The robot's kinematic base and arm bodies.
    pub robot_base: Option<RigidBodyHandle>,
    /// The gripper body.
    pub robot_arm: Option<RigidBodyHandle>,
    /// What the gripper holds: (entity, gripper_from_object).
    pub held: Option<(String, Affine3A)>,
    step_start: Option<(usize, Option<Robot>, BTreeMap<String, Affine3A>)>,
}

fn draw(rng: &mut ChaCha8Rng, lo: f32, hi: f32) -> f32 {
    crate::random::between_f32(rng, lo, hi)
}

/// Inserts one body (drawing its physical parameters); `None` for bodies without colliders.
fn insert_body(
    world: &mut PhysicsWorld,
    b: &mut crate::imagination::compiler::Body,
    rng: &mut ChaCha8Rng,
) -> Option<(RigidBodyHandle, DrawnParameters)> {
    if b.colliders.is_empty() {
        return None;
    }
    let dynamic = matches!(b.motion, Motion::Dynamic);
    let mut p = DrawnParameters {
        mass_kg: b.mass_kg,
        friction: b.friction,
        restitution: b.restitution,
    };
    if dynamic {
        let r = b.ranges;
        p.friction = draw(rng, r.friction.0, r.friction.1);
        p.restitution = draw(rng, r.restitution.0, r.restitution.1);
        let (mlo, mhi) = r.mass_kg;
        p.mass_kg = (b.mass_kg * draw(rng, 0.9, 1.1)).clamp(mlo, mhi);
        let jitter = Vec3::new(draw(rng, -0.002, 0.002), 0.0, draw(rng, -0.002, 0.002));
        b.world_from_object = Affine3A::from_translation(jitter) * b.world_from_object;
    }
    let shapes: Vec<(Pose, SharedShape)> = b.colliders.iter().filter_map(shared_shape).collect();
    if shapes.is_empty() {
        return None;
    }
    let builder = if dynamic {
        RigidBodyBuilder::dynamic().ccd_enabled(true)
    } else {
        RigidBodyBuilder::fixed()
    };
    let body = builder.pose(pose_of(&b.world_from_object));
    let collider = ColliderBuilder::compound(shapes)
        .friction(p.friction)
        .restitution(p.restitution)
        .mass(p.mass_kg.max(1e-3));
    let (h, _) = world.insert(body, collider);
    Some((h, p))
}

/// Builds a particle world from an imagined scene: poses perturbed by a few millimetres,
/// masses by ±10 % (inside K's range), friction and restitution drawn in the material's
/// `np:frictionMin/Max` and `np:restitutionMin/Max`.
pub fn particle_world(mut scene: ImaginedScene, seed: u64) -> ParticleWorld {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world = PhysicsWorld::new();
    world.integration_parameters.dt = DT;
    // Household objects are about 10 cm: rapier scales its tolerances by this.
    world.integration_parameters.length_unit = 0.1;
    let mut handles = BTreeMap::new();
    let mut parameters = BTreeMap::new();
    for b in &mut scene.bodies {
        if let Some((h, p)) = insert_body(&mut world, b, &mut rng) {
            handles.insert(b.id.clone(), h);
            parameters.insert(b.id.clone(), p);
        }
    }
    let (mut robot_base, mut robot_arm) = (None, None);
    if let Some(r) = &scene.robot {
        let base = RigidBodyBuilder::kinematic_position_based().pose(pose_of(&r.world_from_base));
        let torso = ColliderBuilder::compound(vec![
            (
                Pose::from_parts(
                    rv(Vec3::new(0.0, 0.15, 0.0)),
                    rapier3d::math::Rotation::IDENTITY,
                ),
                SharedShape::cylinder(0.15, robot::BASE_RADIUS),
            ),
            (
                Pose::from_parts(
                    rv(Vec3::new(0.0, 0.5 * r.height, 0.05)),
                    rapier3d::math::Rotation::IDENTITY,
                ),
                SharedShape::cuboid(0.12, 0.5 * r.height - 0.15, 0.12),
            ),
        ]);
        robot_base = Some(world.insert(base, torso).0);
        let arm =
            RigidBodyBuilder::kinematic_position_based().pose(pose_of(&r.world_from_gripper()));
        robot_arm = Some(
            world
                .insert(arm, ColliderBuilder::cuboid(0.02, 0.02, 0.04))
                .0,
        );
    }
    ParticleWorld {
        world,
        handles,
        scene,
        parameters,
        time: 0.0,
        program: Program::default(),
        robot_base,
        robot_arm,
        held: None,
        step_start: None,
    }
}

impl ParticleWorld {
    /// Merges bodies imagined for a later narrative into the running world (incremental
    /// initialisation): the bodies already there keep their state.
    pub fn merge(&mut self, bodies: Vec<crate::imagination::compiler::Body>, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for mut b in bodies {
            if let Some((h, p)) = insert_body(&mut self.world, &mut b, &mut rng) {
                self.handles.insert(b.id.clone(), h);
                self.parameters.insert(b.id.clone(), p);
            }
            self.scene.bodies.push(b);
        }
        self.sync();
    }

    /// The current world pose of entity `id`.
    pub fn pose(&self, id: &str) -> Option<Affine3A> {
        self.scene.body(id).map(|b| b.world_from_object)
    }

    fn set_kinematic(&mut self, id: &str, pose: Affine3A) {
        let Some(h) = self.handles.get(id).copied() else {
            return;
        };
        let Some(rb) = self.world.bodies.get_mut(h) else {
            return;
        };
        if rb.body_type() != RigidBodyType::KinematicPositionBased {
            rb.set_body_type(RigidBodyType::KinematicPositionBased, true);
        }
        rb.set_next_kinematic_position(pose_of(&pose));
    }

    fn release(&mut self, id: &str) {
        let Some(h) = self.handles.get(id).copied() else {
            return;
        };
        if let Some(rb) = self.world.bodies.get_mut(h) {
            rb.set_body_type(RigidBodyType::Dynamic, true);
        }
    }

    /// Steps until every dynamic body sleeps (or `max_seconds`); returns the seconds taken.
    pub fn settle(&mut self, max_seconds: f32) -> f32 {
        let mut t = 0.0;
        while t < max_seconds {
            self.world.step();
            t += DT;
            self.sync();
            let moving = self.handles.values().any(|h| {
                self.world.bodies.get(*h).is_some_and(|rb| {
                    rb.is_dynamic() && !rb.is_sleeping() && gv(rb.linvel()).length() > 2e-3
                })
            });
            if !moving && t > 0.1 {
                break;
            }
        }
        t
    }

    /// One step of the program and the physics.
    pub fn step(&mut self) {
        self.apply_program();
        self.world.step();
        self.time += DT;
        self.sync();
    }

    /// Copies the simulated poses into the scene; attached bodies follow their parents.
    fn sync(&mut self) {
        // Each body looks its handle up (log n): one pass, not a search per handle.
        for b in &mut self.scene.bodies {
            if let Some(rb) = self
                .handles
                .get(&b.id)
                .and_then(|h| self.world.bodies.get(*h))
            {
                b.world_from_object = affine_of(rb.position());
            }
        }
        let attached: Vec<(usize, String, Affine3A)> = self
            .scene
            .bodies
            .iter()
            .enumerate()
            .filter_map(|(i, b)| match &b.motion {
                Motion::Attached {
                    to,
                    parent_from_object,
                } => Some((i, to.clone(), *parent_from_object)),
                _ => None,
            })
            .collect();
        for (i, to, rel) in attached {
            if let Some(p) = self.scene.body(&to).map(|b| b.world_from_object) {
                self.scene.bodies[i].world_from_object = p * rel;
            }
        }
    }

    fn apply_program(&mut self) {
        let Some((index, schema, s)) = self
            .program
            .at(self.time)
            .map(|(i, sc, s)| (i, sc.clone(), s))
        else {
            self.follow_robot();
            return;
        };
        if self.step_start.as_ref().is_none_or(|(i, _, _)| *i != index) {
            let poses = self
                .scene
                .bodies
                .iter()
                .map(|b| (b.id.clone(), b.world_from_object))
                .collect();
            self.step_start = Some((index, self.scene.robot.clone(), poses));
        }
        let (_, start_robot, start_poses) = self.step_start.clone().expect("set");
        let ease = s * s * (3.0 - 2.0 * s);
        if let Some(r0) = start_robot.as_ref() {
            self.move_robot(&schema, ease, r0, &start_poses);
        }
        match &schema {
            Schema::Grasp(id) if self.held.is_none() => {
                if let (Some(r), Some(p)) = (&self.scene.robot, self.pose(id)) {
                    let rel = r.world_from_gripper().inverse() * p;
                    self.held = Some((id.clone(), rel));
                }
            }
            Schema::Place(_) if s >= 1.0 => {
                if let Some((id, _)) = self.held.take() {
                    self.release(&id);
                }
            }
            Schema::Tilt(id, angle) => self.tilt(id, *angle, ease, &start_poses),
            _ => {}
        }
        self.follow_robot();
    }

    /// The robot's joints (or base) eased from where the step began toward the goal of
    /// `schema`.
    fn move_robot(
        &mut self,
        schema: &Schema,
        ease: f32,
        r0: &Robot,
        start_poses: &BTreeMap<String, Affine3A>,
    ) {
        let bodies = &self.scene.bodies;
        let Some(r) = self.scene.robot.as_mut() else {
            return;
        };
        let lerp = |a: f32, b: f32| a + (b - a) * ease;
        let mut goal = r0.clone();
        match schema {
            Schema::TurnBase(a) => {
                goal.world_from_base =
                    r0.world_from_base * Affine3A::from_quat(Quat::from_rotation_y(*a));
                let q0 = r0.world_from_base.to_scale_rotation_translation().1;
                let q1 = goal.world_from_base.to_scale_rotation_translation().1;
                r.world_from_base = Affine3A::from_rotation_translation(
                    q0.slerp(q1, ease),
                    r0.world_from_base.translation.into(),
                );
            }
            Schema::LookAt(id) => {
                if let Some(p) = start_poses.get(id) {
                    goal.look_at(p.translation.into());
                }
            }
            Schema::Reach(id) => {
                if let Some(b) = bodies.iter().find(|b| b.id == *id) {
                    let (lo, hi) = b.mesh.bounds();
                    let top = b.world_from_object.transform_point3(Vec3::new(
                        0.5 * (lo.x + hi.x),
                        hi.y,
                        0.5 * (lo.z + hi.z),
                    ));
                    goal.reach(top);
                }
            }
            Schema::Lift(h) => {
                let g = r0.world_from_gripper().translation;
                goal.reach(Vec3::from(g) + Vec3::new(0.0, *h, 0.0));
            }
            Schema::Place(on) => {
                if let Some(b) = bodies.iter().find(|b| b.id == *on) {
                    let top =
                        b.world_from_object
                            .transform_point3(Vec3::new(0.0, b.top + 0.08, 0.0));
                    goal.reach(top);
                }
            }
            _ => {}
        }
        if !matches!(schema, Schema::TurnBase(_)) {
            let (a, b) = (&r0.joints, &goal.joints);
            r.joints.head_pan = lerp(a.head_pan, b.head_pan);
            r.joints.head_tilt = lerp(a.head_tilt, b.head_tilt);
            r.joints.shoulder_pan = lerp(a.shoulder_pan, b.shoulder_pan);
            r.joints.shoulder_lift = lerp(a.shoulder_lift, b.shoulder_lift);
            r.joints.elbow = lerp(a.elbow, b.elbow);
            r.joints.wrist = lerp(a.wrist, b.wrist);
        }
    }

    /// Tilts `id` by `angle` (eased) about the point of its rim away from the robot.
    fn tilt(&mut self, id: &str, angle: f32, ease: f32, start_poses: &BTreeMap<String, Affine3A>) {
        if let (Some(p0), Some(b)) = (start_poses.get(id), self.scene.body(id)) {
            let rim = b
                .cavity
                .map(|c| (c.radius_top, c.rim))
                .unwrap_or((b.footprint, b.top));
            let from = self
                .scene
                .robot
                .as_ref()
                .map(|r| Vec3::from(r.world_from_base.translation))
                .unwrap_or(Vec3::new(0.0, 0.0, 2.0));
            let centre = Vec3::from(p0.translation);
            let mut away = centre - from;
            away.y = 0.0;
            let away = away.normalize_or(Vec3::NEG_Z);
            let pivot = centre + away * rim.0 + Vec3::Y * rim.1;
            let axis = Vec3::Y.cross(away).normalize();
            let rot = Affine3A::from_translation(pivot)
                * Affine3A::from_quat(Quat::from_axis_angle(axis, -angle * ease))
                * Affine3A::from_translation(-pivot);
            self.set_kinematic(id, rot * *p0);
        }
    }

    fn follow_robot(&mut self) {
        let Some(r) = self.scene.robot.clone() else {
            return;
        };
        if let Some(h) = self.robot_base
            && let Some(rb) = self.world.bodies.get_mut(h)
        {
            rb.set_next_kinematic_position(pose_of(&r.world_from_base));
        }
        let g = r.world_from_gripper();
        if let Some(h) = self.robot_arm
            && let Some(rb) = self.world.bodies.get_mut(h)
        {
            rb.set_next_kinematic_position(pose_of(&g));
        }
        if let Some((id, rel)) = self.held.clone() {
            self.set_kinematic(&id, g * rel);
        }
    }
}

/// Steps every particle `steps` times, in parallel (rayon).
pub fn step_particles(particles: &mut [ParticleWorld], steps: usize) {
    use rayon::prelude::*;
    particles.par_iter_mut().for_each(|p| {
        for _ in 0..steps {
            p.step();
        }
    });
}

/// Settles every particle in parallel; returns the seconds each took.
pub fn settle_particles(particles: &mut [ParticleWorld], max_seconds: f32) -> Vec<f32> {
    use rayon::prelude::*;
    particles
        .par_iter_mut()
        .map(|p| p.settle(max_seconds))
        .collect()
}
