//! The ground-truth harness of synthetic observations: the real world an observation
//! is made of (one more world imagined from the understood graphs), the robot's camera
//! aimed at it, and what the explanation found compared with that world (the demo's and
//! the tests' shared yardstick).

use super::belief::{Emulator, EmulatorConfig};
use super::error::EmulatorError;
use crate::context::{Knowledge, SceneGraph};
use crate::imagination::compiler::{Body, Motion};
use crate::imagination::demo_scenes::look_at;
use crate::perception::fit::{Explanation, ObjectModel};
use crate::perception::synthetic::SyntheticObservation;
use crate::physics::particles::{self, Particle};
use crate::scene::{Camera, Scene};
use glam::Vec3;

/// Farthest a found entity with no namesake in the real world may be from a real body
/// to be compared with it, metres.
pub const NEAREST_TRUTH_M: f32 = 0.1;

/// Metres from the observation camera to the centre of the objects it is aimed at.
pub const OBSERVATION_DISTANCE_M: f32 = 0.9;

/// One entity found in an observation, against the world the observation was made of.
#[derive(Clone, Debug)]
pub struct FoundRecord {
    /// Entity id.
    pub entity: String,
    /// The model's class label.
    pub class: String,
    /// The true class's label, when the real world has the entity.
    pub truth_class: Option<String>,
    /// Distance between the fitted and the true object's box centres, centimetres.
    pub position_error_cm: Option<f64>,
    /// Log-likelihood ratio of the data with it against without it.
    pub llr: f64,
    /// Pixels of it seen.
    pub visible_pixels: usize,
    /// Spread of the best hypotheses: position (cm) and yaw (degrees).
    pub spread: (f32, f32),
    /// P(class | data), best first (labels).
    pub class_posterior: Vec<(String, f64)>,
    /// Its pose: translation (m) and rotation (xyzw) in the renderer's world.
    pub pose: ([f32; 3], [f32; 4]),
}

/// The real world of a synthetic observation: one more world imagined from the last
/// step's graphs (the first that has an entity of class `prefer`, else the most
/// probable), with a seed of its own.
pub fn real_world(
    e: &Emulator,
    prefer: Option<&str>,
    seed: u64,
) -> Result<Particle, EmulatorError> {
    let kb = Knowledge::new(e.context().ontology());
    let leaves = e.context().leaves();
    let mut sorted: Vec<&SceneGraph> = leaves.iter().collect();
    sorted.sort_by(|a, b| b.weight.total_cmp(&a.weight));
    let wanted = prefer.map(crate::context::knowledge::np);
    let graph = sorted
        .iter()
        .find(|g| {
            wanted
                .as_ref()
                .is_some_and(|c| g.entities.iter().any(|x| kb.is_a(&x.class_iri, c)))
        })
        .or(sorted.first())
        .ok_or_else(|| EmulatorError::Input("nothing understood to observe".into()))?;
    let settle_s = EmulatorConfig::default().settle_s;
    particles::imagine_particles(&[(*graph).clone()], &kb, seed, settle_s)
        .pop()
        .ok_or_else(|| EmulatorError::Input("the real world could not be imagined".into()))
}

/// The robot's camera aimed at the centre of the world's movable objects, moved along
/// its line of sight to at most [`OBSERVATION_DISTANCE_M`] from it.
pub fn observation_camera(scene: &Scene, bodies: &[Body]) -> Result<Camera, EmulatorError> {
    let camera = scene.camera(None)?.clone();
    let movable: Vec<Vec3> = bodies
        .iter()
        .filter(|b| !matches!(b.motion, Motion::Fixed))
        .map(|b| {
            let (lo, hi) = b.mesh.bounds();
            b.world_from_object.transform_point3((lo + hi) * 0.5)
        })
        .collect();
    if movable.is_empty() {
        return Ok(camera);
    }
    let target = movable.iter().copied().sum::<Vec3>() / movable.len() as f32;
    let eye = Vec3::from(camera.world_from_camera.translation);
    let back = (eye - target).normalize_or(Vec3::new(0.0, 0.6, 0.8));
    // Never behind where the camera is: that would put it inside the robot's head.
    let distance = OBSERVATION_DISTANCE_M.min(eye.distance(target));
    Ok(Camera {
        world_from_camera: look_at(target + back * distance, target),
        ..camera
    })
}

/// Pixels whose first surface is glass, and of them those the sensor returned a depth
/// for.
pub fn glass_pixels(synthetic: &SyntheticObservation) -> (usize, usize) {
    let depth = synthetic.observation.depth.as_deref().unwrap_or(&[]);
    let glass = synthetic
        .transparent
        .iter()
        .enumerate()
        .filter(|(_, t)| **t);
    glass.fold((0, 0), |(n, with), (i, _)| {
        (
            n + 1,
            with + usize::from(depth.get(i).is_some_and(|z| *z > 0.0)),
        )
    })
}

/// Each entity `ex` found, against the real world's bodies `truth`: its namesake there
/// (or, for an imagined entity whose id differs in each emulation, the nearest movable
/// body within [`NEAREST_TRUTH_M`] that nothing else found), the position error, the
/// spread and the class posterior.
pub fn found_records(
    ex: &Explanation,
    models: &[ObjectModel],
    truth: &[Body],
    kb: &Knowledge,
) -> Vec<FoundRecord> {
    let centre = |m: &crate::scene::Mesh, pose: glam::Affine3A| {
        let (lo, hi) = m.bounds();
        pose.transform_point3((lo + hi) * 0.5)
    };
    ex.found
        .iter()
        .map(|f| {
            let m = &models[f.model];
            let here = centre(&m.mesh, f.world_from_object);
            let real = truth.iter().find(|b| b.id == f.entity).or_else(|| {
                // An imagined entity (the milk's vessel) has another id in each
                // emulation: it is the real world's movable body where it was found.
                truth
                    .iter()
                    .filter(|b| !matches!(b.motion, Motion::Fixed | Motion::Attached { .. }))
                    .filter(|b| ex.found.iter().all(|o| o.entity != b.id))
                    .map(|b| (b, here.distance(centre(&b.mesh, b.world_from_object))))
                    .filter(|(_, d)| *d < NEAREST_TRUTH_M)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(b, _)| b)
            });
            let (_, r, t) = f.world_from_object.to_scale_rotation_translation();
            FoundRecord {
                entity: f.entity.clone(),
                class: m.class.clone(),
                truth_class: real.map(|b| kb.label(&b.class_iri)),
                position_error_cm: real
                    .map(|b| 100.0 * here.distance(centre(&b.mesh, b.world_from_object)) as f64),
                llr: f.llr,
                visible_pixels: f.visible_pixels,
                spread: (f.spread.0 * 100.0, f.spread.1),
                class_posterior: f
                    .class_posterior
                    .iter()
                    .map(|(i, p)| (models[*i].class.clone(), *p))
                    .collect(),
                pose: (t.to_array(), r.to_array()),
            }
        })
        .collect()
}
