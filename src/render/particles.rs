//! Z(t+1) ~ P(Z(t+1) | X(t+1)): every particle's camera view in one batch, and the
//! belief view that blends them by weight (darker where an object is more likely).

use super::RenderError;
use super::batch::ParticleScene;
use super::tracer::SceneImages;
use crate::scene::{Instance, Material, Mesh, Scene};
use std::collections::HashMap;
use std::hash::{Hash, Hasher};

/// A hash of a mesh's exact contents (equal meshes hash equal).
fn mesh_hash(m: &Mesh) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for p in &m.positions {
        p.to_array().map(f32::to_bits).hash(&mut h);
    }
    m.triangles.hash(&mut h);
    for uv in &m.uvs {
        uv.to_array().map(f32::to_bits).hash(&mut h);
    }
    h.finish()
}

/// Scenes with meshes of their own as one batch: one mesh library holding every
/// distinct mesh of the scenes once (particles share their table, floor, robot and
/// every body whose drawn size did not change, so its BVH is built once), and one
/// particle per scene seen through its first camera.
pub fn merge_scenes(scenes: &[Scene]) -> Result<(Scene, Vec<ParticleScene>), RenderError> {
    let mut library = Scene::default();
    let mut particles = Vec::with_capacity(scenes.len());
    let mut known: HashMap<u64, Vec<usize>> = HashMap::new();
    for (k, s) in scenes.iter().enumerate() {
        let texture_offset = library.textures.len();
        let mesh_index: Vec<usize> = s
            .meshes
            .iter()
            .map(|m| {
                let same = known.entry(mesh_hash(m)).or_default();
                if let Some(&i) = same.iter().find(|&&i| library.meshes[i] == *m) {
                    return i;
                }
                library.meshes.push(m.clone());
                same.push(library.meshes.len() - 1);
                library.meshes.len() - 1
            })
            .collect();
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
                mesh: mesh_index[i.mesh],
                ..i.clone()
            })
            .collect();
        let camera = s
            .cameras
            .first()
            .cloned()
            .ok_or_else(|| RenderError::Input(format!("particle {k} has no camera")))?;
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
) -> Result<(Vec<f32>, Vec<[f32; 3]>), RenderError> {
    let first = images
        .first()
        .ok_or(RenderError::Input("no particle images".into()))?;
    let n = (first.width * first.height) as usize;
    if images
        .iter()
        .any(|i| i.width != first.width || i.height != first.height)
    {
        return Err(RenderError::Input("particle images differ in size".into()));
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_meshes_of_particles_are_stored_once() {
        let a = crate::imagination::demo_scenes::kitchen_tabletop();
        let mut b = a.clone();
        // One body of the second particle differs: only its mesh is added.
        b.meshes[1].positions[0].x += 0.01;
        let (library, particles) = merge_scenes(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(library.meshes.len(), a.meshes.len() + 1);
        for (p, s) in particles.iter().zip([&a, &b]) {
            for (i, inst) in p.instances.iter().enumerate() {
                assert_eq!(library.meshes[inst.mesh], s.meshes[s.instances[i].mesh]);
            }
        }
    }
}
