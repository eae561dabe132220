//! A batch: K particle scenes that share one mesh library and differ in instance
//! transforms, visibility, materials and camera. This is what one render call covers.

use super::layout::{GpuInstance, GpuMaterial, GpuView, affine_rows};
use crate::scene::{Camera, Instance, Material, Scene};
use glam::Vec3;

/// One particle scene: placed instances over the shared meshes, its materials, its camera.
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleScene {
    /// Instances; `mesh` indexes the batch's mesh library, `material` this scene's materials.
    pub instances: Vec<Instance>,
    /// Per instance: drawn or not.
    pub visible: Vec<bool>,
    /// This scene's materials.
    pub materials: Vec<Material>,
    /// The camera this scene is seen through.
    pub camera: Camera,
}

impl ParticleScene {
    /// The particle that shows `scene` as it is, through `camera`.
    pub fn from_scene(scene: &Scene, camera: &Camera) -> ParticleScene {
        ParticleScene {
            instances: scene.instances.clone(),
            visible: vec![true; scene.instances.len()],
            materials: scene.materials.clone(),
            camera: camera.clone(),
        }
    }
}

/// Render settings shared by a whole batch.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples per pixel; must be a square n x n (stratum centres).
    pub spp: u32,
    /// Longest chain of specular bounces.
    pub max_bounces: u32,
    /// How opaque surfaces are shaded.
    pub shading: Shading,
    /// Radiance of rays that leave the scene.
    pub background: Vec3,
    /// World direction towards the directional light (lambert mode).
    pub light_dir: Vec3,
    /// Irradiance of the light (lambert mode).
    pub light_irradiance: f32,
    /// Ambient radiance (lambert mode).
    pub ambient: Vec3,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 320,
            height: 240,
            spp: 1,
            max_bounces: 32,
            shading: Shading::Unlit,
            background: Vec3::ZERO,
            light_dir: Vec3::new(0.3, 1.0, 0.5).normalize(),
            light_irradiance: 0.8,
            ambient: Vec3::splat(0.2),
        }
    }
}

impl RenderSettings {
    /// The side n of the n x n sample grid, or an error when `spp` is not a square.
    pub fn spp_side(&self) -> Result<u32, String> {
        let n = (self.spp as f64).sqrt().round() as u32;
        if n == 0 || n * n != self.spp {
            let lo = ((self.spp as f64).sqrt().floor() as u32).max(1);
            return Err(format!(
                "--spp {} is not a square number n x n; try {} or {}",
                self.spp,
                lo * lo,
                (lo + 1) * (lo + 1)
            ));
        }
        Ok(n)
    }
}

/// How opaque surfaces turn into radiance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Shading {
    /// An opaque surface emits its base colour (matches Mitsuba area emitters).
    Unlit,
    /// One directional light with hard shadows, plus ambient.
    Lambert,
}

/// GPU records of a range of particle scenes.
pub struct PackedScenes {
    /// Views, one per scene.
    pub views: Vec<GpuView>,
    /// Instances of all scenes.
    pub instances: Vec<GpuInstance>,
    /// Materials of all scenes.
    pub materials: Vec<GpuMaterial>,
}

fn gpu_material(m: &Material) -> GpuMaterial {
    match m {
        Material::Opaque {
            base_color,
            texture,
        } => GpuMaterial {
            base_color: [base_color.x, base_color.y, base_color.z, 1.0],
            absorption: [0.0, 0.0, 0.0, 1.0],
            kind: 0,
            texture: texture.map(|t| t as u32).unwrap_or(u32::MAX),
            pad: [0; 2],
        },
        Material::Dielectric { ior, .. } => {
            let s = m.absorption_per_metre();
            GpuMaterial {
                base_color: [1.0; 4],
                absorption: [s.x, s.y, s.z, *ior],
                kind: 1,
                texture: u32::MAX,
                pad: [0; 2],
            }
        }
        Material::ThinDielectric { ior } => GpuMaterial {
            base_color: [1.0; 4],
            absorption: [0.0, 0.0, 0.0, *ior],
            kind: 2,
            texture: u32::MAX,
            pad: [0; 2],
        },
    }
}

/// Packs `scenes` for the GPU; `mesh_bounds[m]` is mesh m's object-space box.
pub fn pack_scenes(
    scenes: &[ParticleScene],
    mesh_bounds: &[(Vec3, Vec3)],
    width: u32,
    height: u32,
) -> Result<PackedScenes, String> {
    let mut packed = PackedScenes {
        views: Vec::new(),
        instances: Vec::new(),
        materials: Vec::new(),
    };
    for (k, s) in scenes.iter().enumerate() {
        let material_base = packed.materials.len() as u32;
        packed
            .materials
            .extend(s.materials.iter().map(gpu_material));
        let instance_offset = packed.instances.len() as u32;
        for (i, inst) in s.instances.iter().enumerate() {
            let &(lo, hi) = mesh_bounds.get(inst.mesh).ok_or_else(|| {
                format!(
                    "scene {k}, instance '{}': mesh {} is not in the library",
                    inst.name, inst.mesh
                )
            })?;
            if inst.material >= s.materials.len() {
                return Err(format!(
                    "scene {k}, instance '{}': material {} does not exist",
                    inst.name, inst.material
                ));
            }
            let (wlo, whi) = world_bounds(inst.world_from_object, lo, hi);
            packed.instances.push(GpuInstance {
                object_from_world: affine_rows(inst.world_from_object.inverse()),
                world_lo: wlo.into(),
                mesh: inst.mesh as u32,
                world_hi: whi.into(),
                material: material_base + inst.material as u32,
                output_id: inst.node + 1,
                visible: s.visible.get(i).copied().unwrap_or(true) as u32,
                pad: [0; 2],
            });
        }
        let k_ = s.camera.projection.intrinsics(width, height);
        packed.views.push(GpuView {
            world_from_camera: affine_rows(s.camera.world_from_camera),
            intrinsics: [k_.fx, k_.fy, k_.cx, k_.cy],
            instance_offset,
            instance_count: s.instances.len() as u32,
            pad: [0; 2],
        });
    }
    Ok(packed)
}

/// World box of an object-space box under `world_from_object`, padded a little.
pub fn world_bounds(world_from_object: glam::Affine3A, lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
    let mut wlo = Vec3::splat(f32::MAX);
    let mut whi = Vec3::splat(f32::MIN);
    for c in 0..8 {
        let p = Vec3::new(
            if c & 1 == 0 { lo.x } else { hi.x },
            if c & 2 == 0 { lo.y } else { hi.y },
            if c & 4 == 0 { lo.z } else { hi.z },
        );
        let w = world_from_object.transform_point3(p);
        wlo = wlo.min(w);
        whi = whi.max(w);
    }
    let pad = 1e-5 * (1.0 + whi.abs().max(wlo.abs()).max_element());
    (wlo - pad, whi + pad)
}
