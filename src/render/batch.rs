//! A batch: K particle scenes that share one mesh library and differ in instance
//! transforms, visibility, materials and camera. This is what one render call covers.

use super::RenderError;
use super::gpu::GpuContext;
use super::layout::{
    GpuBvhNode, GpuInstance, GpuMaterial, GpuView, INSTANCE_DIELECTRIC, INSTANCE_VISIBLE,
    affine_rows,
};
use super::mesh_library::TexelTexture;
use super::tlas::Tlas;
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
    pub fn spp_side(&self) -> Result<u32, RenderError> {
        let n = (self.spp as f64).sqrt().round() as u32;
        if n == 0 || n * n != self.spp {
            let lo = ((self.spp as f64).sqrt().floor() as u32).max(1);
            return Err(RenderError::Input(format!(
                "--spp {} is not a square number n x n; try {} or {}",
                self.spp,
                lo * lo,
                (lo + 1) * (lo + 1)
            )));
        }
        Ok(n)
    }
}

/// How opaque surfaces turn into radiance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
    /// Visible instances of all scenes, each scene's in its top-level BVH's leaf order.
    pub instances: Vec<GpuInstance>,
    /// Materials of all scenes.
    pub materials: Vec<GpuMaterial>,
    /// Top-level BVH nodes of all scenes (leaf indices relative to the view's instances).
    pub tlas: Vec<GpuBvhNode>,
}

impl PackedScenes {
    /// The views, instances and top-level BVHs as texel textures (bindings 6, 4 and 5
    /// of every kernel that traces).
    pub fn upload_records(
        &self,
        gpu: &GpuContext,
    ) -> Result<(TexelTexture, TexelTexture, TexelTexture), RenderError> {
        let texels = |label, words: &[u32]| TexelTexture::new(gpu, label, words);
        Ok((
            texels("views", bytemuck::cast_slice(&self.views))?,
            texels("instances", bytemuck::cast_slice(&self.instances))?,
            texels("top-level BVHs", bytemuck::cast_slice(&self.tlas))?,
        ))
    }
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

/// The GPU record of one instance over a library with `mesh_bounds`, its material at
/// `material` in the batch's materials.
pub fn gpu_instance(
    inst: &Instance,
    mesh_bounds: &[(Vec3, Vec3)],
    material: u32,
    dielectric: bool,
) -> Result<GpuInstance, RenderError> {
    let &(lo, hi) = mesh_bounds.get(inst.mesh).ok_or_else(|| {
        RenderError::Input(format!(
            "instance '{}': mesh {} is not in the library",
            inst.name, inst.mesh
        ))
    })?;
    let (wlo, whi) = world_bounds(inst.world_from_object, lo, hi);
    Ok(GpuInstance {
        object_from_world: affine_rows(inst.world_from_object.inverse()),
        world_lo: wlo.into(),
        mesh: inst.mesh as u32,
        world_hi: whi.into(),
        material,
        output_id: inst.node + 1,
        flags: INSTANCE_VISIBLE | if dielectric { INSTANCE_DIELECTRIC } else { 0 },
        pad: [0; 2],
    })
}

/// The GPU view of `camera` at `width` x `height` over the given instance range and TLAS.
pub fn gpu_view(
    camera: &Camera,
    width: u32,
    height: u32,
    instances: (u32, u32),
    tlas: (u32, u32),
) -> GpuView {
    let k = camera.projection.intrinsics(width, height);
    GpuView {
        world_from_camera: affine_rows(camera.world_from_camera),
        intrinsics: [k.fx, k.fy, k.cx, k.cy],
        instance_offset: instances.0,
        instance_count: instances.1,
        tlas_offset: tlas.0,
        tlas_count: tlas.1,
    }
}

/// Packs `scenes` for the GPU; `mesh_bounds[m]` is mesh m's object-space box. Hidden
/// instances are left out; each scene gets a top-level BVH over its visible ones.
pub fn pack_scenes(
    scenes: &[ParticleScene],
    mesh_bounds: &[(Vec3, Vec3)],
    width: u32,
    height: u32,
) -> Result<PackedScenes, RenderError> {
    let mut packed = PackedScenes {
        views: Vec::new(),
        instances: Vec::new(),
        materials: Vec::new(),
        tlas: Vec::new(),
    };
    for (k, s) in scenes.iter().enumerate() {
        let material_base = packed.materials.len() as u32;
        packed
            .materials
            .extend(s.materials.iter().map(gpu_material));
        let mut records = Vec::new();
        for (i, inst) in s.instances.iter().enumerate() {
            if !s.visible.get(i).copied().unwrap_or(true) {
                continue;
            }
            let material = s.materials.get(inst.material).ok_or_else(|| {
                RenderError::Input(format!(
                    "scene {k}, instance '{}': material {} does not exist",
                    inst.name, inst.material
                ))
            })?;
            let dielectric = !matches!(material, Material::Opaque { .. });
            records.push(
                gpu_instance(
                    inst,
                    mesh_bounds,
                    material_base + inst.material as u32,
                    dielectric,
                )
                .map_err(|e| RenderError::Input(format!("scene {k}, {e}")))?,
            );
        }
        let boxes: Vec<(Vec3, Vec3)> = records
            .iter()
            .map(|r| (Vec3::from(r.world_lo), Vec3::from(r.world_hi)))
            .collect();
        let tlas = Tlas::build(&boxes);
        let instance_offset = packed.instances.len() as u32;
        let tlas_offset = packed.tlas.len() as u32;
        packed
            .instances
            .extend(tlas.order.iter().map(|&i| records[i as usize]));
        // Near child first for the view's eye: a primary ray's first hit then culls the
        // boxes behind it.
        let eye = s.camera.world_from_camera.translation.into();
        packed
            .tlas
            .extend(super::threaded::thread_bvh_for_eye(&tlas.nodes, eye));
        packed.views.push(gpu_view(
            &s.camera,
            width,
            height,
            (instance_offset, records.len() as u32),
            (tlas_offset, tlas.nodes.len() as u32),
        ));
    }
    Ok(packed)
}

/// World box of an object-space box under `world_from_object`, padded a little.
pub fn world_bounds(world_from_object: glam::Affine3A, lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
    let mut wlo = Vec3::splat(f32::MAX);
    let mut whi = Vec3::splat(f32::MIN);
    for p in crate::scene::box_corners(lo, hi) {
        let w = world_from_object.transform_point3(p);
        wlo = wlo.min(w);
        whi = whi.max(w);
    }
    let pad = 1e-5 * (1.0 + whi.abs().max(wlo.abs()).max_element());
    (wlo - pad, whi + pad)
}
