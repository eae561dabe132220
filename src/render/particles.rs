//! Z(t+1) ~ P(Z(t+1) | X(t+1)): every particle's camera view in one batch, and the
//! belief view that blends them by weight (darker where an object is more likely).

use super::batch::ParticleScene;
use super::tracer::SceneImages;
use crate::scene::{Instance, Material, Scene};

/// Scenes with meshes of their own as one batch: one mesh library holding every
/// scene's meshes, and one particle per scene seen through its first camera.
pub fn merge_scenes(scenes: &[Scene]) -> Result<(Scene, Vec<ParticleScene>), String> {
    let mut library = Scene::default();
    let mut particles = Vec::with_capacity(scenes.len());
    for (k, s) in scenes.iter().enumerate() {
        let mesh_offset = library.meshes.len();
        let texture_offset = library.textures.len();
        library.meshes.extend(s.meshes.iter().cloned());
        library.textures.extend(s.textures.iter().cloned());
        let materials: Vec<Material> = s
            .materials
            .iter()
            .map(|m| match m {
                Material::Opaque {
                    base_color,
                    texture,
                } => Material::Opaque {
                    base_color: *base_color,
                    texture: texture.map(|t| t + texture_offset),
                },
                other => other.clone(),
            })
            .collect();
        let instances: Vec<Instance> = s
            .instances
            .iter()
            .map(|i| Instance {
                mesh: i.mesh + mesh_offset,
                ..i.clone()
            })
            .collect();
        let camera = s
            .cameras
            .first()
            .cloned()
            .ok_or_else(|| format!("particle {k} has no camera"))?;
        particles.push(ParticleScene {
            visible: vec![true; instances.len()],
            instances,
            materials,
            camera,
        });
    }
    Ok((library, particles))
}

/// The belief view of weighted particle images: per pixel the probability that one of
/// the particle's `counted` instances (by node, 0-based) is seen there, and the
/// weighted mean colour. All images must have the same size.
pub fn belief_view(
    images: &[SceneImages],
    weights: &[f64],
    counted: &[Vec<bool>],
) -> Result<(Vec<f32>, Vec<[f32; 3]>), String> {
    let first = images.first().ok_or("no particle images")?;
    let n = (first.width * first.height) as usize;
    if images
        .iter()
        .any(|i| i.width != first.width || i.height != first.height)
    {
        return Err("particle images differ in size".into());
    }
    let total: f64 = weights.iter().sum::<f64>().max(1e-300);
    let mut p = vec![0f32; n];
    let mut rgb = vec![[0f32; 3]; n];
    for ((img, w), c) in images.iter().zip(weights).zip(counted) {
        let w = (*w / total) as f32;
        for i in 0..n {
            let node = img.instance[i];
            if node > 0 && c.get(node as usize - 1).copied().unwrap_or(false) {
                p[i] += w;
            }
            for (acc, c) in rgb[i].iter_mut().zip(img.rgb[i]) {
                *acc += w * c;
            }
        }
    }
    Ok((p, rgb))
}
