//! Synthetic observations Z of an imagined world: what the robot's RGB-D camera would
//! report if the world were as imagined, made by the renderer and the sensor model
//! ([`DepthSensor`]), so that a run can explain an observation whose truth it knows
//! (the demo's lab: glass seen in colour, with no depth on it).
//!
//! One batch of two views renders the scene as it is (colour with refraction, first
//! hit's depth, instance and normal) and without its transparent parts (the depth a
//! sensor gets through glass).

use super::PerceptionError;
use super::metrics::PinholeK;
use super::observation::Observation;
use super::sensor::{DepthSensor, SensorInput};
use crate::render::batch::ParticleScene;
use crate::render::image_files::linear_to_srgb;
use crate::render::{GpuContext, RenderSettings, SceneRenderer};
use crate::scene::{Camera, Material, Scene};
use glam::Vec3;

/// Whether a material lets light through (the sensor's glass).
pub fn is_transparent(m: &Material) -> bool {
    matches!(
        m,
        Material::Dielectric { .. } | Material::ThinDielectric { .. }
    )
}

/// A synthetic observation and what made it.
#[derive(Clone, Debug)]
pub struct SyntheticObservation {
    /// What the camera reports.
    pub observation: Observation,
    /// Per pixel: its first surface is transparent.
    pub transparent: Vec<bool>,
}

/// The observation `camera` makes of `scene` at `settings`' size: colour rendered with
/// refraction and quantised to 8-bit sRGB, depth through `sensor` with `seed`.
pub fn observe_scene(
    gpu: &GpuContext,
    scene: &Scene,
    camera: &Camera,
    settings: &RenderSettings,
    sensor: &DepthSensor,
    seed: u64,
) -> Result<SyntheticObservation, PerceptionError> {
    let (w, h) = (settings.width as usize, settings.height as usize);
    let seen = ParticleScene::from_scene(scene, camera);
    let transparent: Vec<bool> = scene
        .instances
        .iter()
        .map(|i| is_transparent(&scene.materials[i.material]))
        .collect();
    let behind = ParticleScene {
        visible: transparent.iter().map(|t| !t).collect(),
        ..seen.clone()
    };
    let renderer = SceneRenderer::new(gpu, scene)?;
    let images = renderer
        .render_batch(gpu, &[seen, behind], settings)?
        .read_all(gpu)?;
    let (front, back) = (&images[0], &images[1]);
    let intrinsics = camera
        .projection
        .intrinsics(settings.width, settings.height);
    // The renderer's principal point counts pixel edges from 0; BOP's counts centres.
    let k = PinholeK {
        fx: intrinsics.fx as f64,
        fy: intrinsics.fy as f64,
        cx: intrinsics.cx as f64 - 0.5,
        cy: intrinsics.cy as f64 - 0.5,
    };
    let mut obs = Observation {
        width: w,
        height: h,
        k,
        camera: camera.clone(),
        rgb: front
            .rgb
            .iter()
            .map(|c| Vec3::from_array(c.map(|x| (linear_to_srgb(x) * 255.0).round() / 255.0)))
            .collect(),
        depth: None,
        up: crate::perception::gravity::UpSource::Given,
    };
    let node_transparent = |instance: u32| {
        instance > 0
            && scene
                .instances
                .iter()
                .zip(&transparent)
                .any(|(i, &t)| t && i.node + 1 == instance)
    };
    let input = SensorInput {
        width: w,
        height: h,
        depth: front.depth.clone(),
        incidence_cos: (0..w * h)
            .map(|i| {
                let ray = camera
                    .world_from_camera
                    .transform_vector3(obs.ray((i % w) as f32, (i / w) as f32))
                    .normalize();
                Vec3::from_array(front.normal[i]).dot(ray).abs()
            })
            .collect(),
        transparent: front
            .instance
            .iter()
            .map(|&n| node_transparent(n))
            .collect(),
        depth_behind: back.depth.clone(),
    };
    obs.depth = Some(sensor.observe(&input, seed));
    Ok(SyntheticObservation {
        observation: obs,
        transparent: input.transparent,
    })
}
