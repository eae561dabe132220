//! obvhs' own CPU traversal of the same BVHs the GPU walks, on all cores (rayon): the
//! baseline of the geometry kernel's benchmark and an independent oracle for its tests.
//! The top level is an obvhs BVH2 over the instances' world boxes; each mesh is its
//! obvhs BVH2 from [`MeshLibrary::bvhs`], traversed in object space.

use super::batch::{ParticleScene, world_bounds};
use super::mesh_library::MeshLibrary;
use glam::{Affine3A, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use rayon::prelude::*;
use std::time::Duration;

/// One view prepared for CPU traversal.
pub struct CpuView {
    instances: Vec<(Affine3A, usize, u32)>,
    tlas: Bvh2,
    world_from_camera: Affine3A,
    intrinsics: [f32; 4],
}

/// Per mesh, its triangles in its BVH's leaf order (as the GPU stores them).
pub struct CpuLibrary<'a> {
    library: &'a MeshLibrary,
    triangles: Vec<Vec<Triangle>>,
}

impl<'a> CpuLibrary<'a> {
    /// Unpacks `library`'s triangles for obvhs' intersection routine.
    pub fn new(library: &'a MeshLibrary) -> CpuLibrary<'a> {
        let triangles = library
            .meshes
            .iter()
            .map(|m| {
                library.triangles[m.tri_offset as usize..(m.tri_offset + m.tri_count) as usize]
                    .iter()
                    .map(|t| {
                        let v0 = Vec3A::from(t.v0);
                        Triangle {
                            v0,
                            v1: v0 + Vec3A::from(t.e1),
                            v2: v0 + Vec3A::from(t.e2),
                        }
                    })
                    .collect()
            })
            .collect();
        CpuLibrary { library, triangles }
    }

    /// Prepares `scene`'s visible instances seen at `width` x `height`.
    pub fn view(
        &self,
        scene: &ParticleScene,
        mesh_bounds: &[(Vec3, Vec3)],
        width: u32,
        height: u32,
    ) -> CpuView {
        let instances: Vec<(Affine3A, usize, u32)> = scene
            .instances
            .iter()
            .enumerate()
            .filter(|(i, _)| scene.visible.get(*i).copied().unwrap_or(true))
            .map(|(_, inst)| (inst.world_from_object, inst.mesh, inst.node + 1))
            .collect();
        let boxes: Vec<Aabb> = instances
            .iter()
            .map(|&(w, m, _)| {
                let (lo, hi) = world_bounds(w, mesh_bounds[m].0, mesh_bounds[m].1);
                Aabb::new(lo.into(), hi.into())
            })
            .collect();
        let tlas = if boxes.is_empty() {
            Bvh2::default()
        } else {
            obvhs::bvh2::builder::build_bvh2(
                &boxes,
                obvhs::BvhBuildParams::fastest_build(),
                &mut Duration::default(),
            )
        };
        let k = scene.camera.projection.intrinsics(width, height);
        CpuView {
            instances: instances
                .into_iter()
                .map(|(w, m, id)| (w.inverse(), m, id))
                .collect(),
            tlas,
            world_from_camera: scene.camera.world_from_camera,
            intrinsics: [k.fx, k.fy, k.cx, k.cy],
        }
    }

    fn closest_in_mesh(&self, mesh: usize, ray: Ray) -> f32 {
        let tris = &self.triangles[mesh];
        if tris.is_empty() {
            return f32::INFINITY;
        }
        let mut hit = RayHit::none();
        self.library.bvhs[mesh].ray_traverse(ray, &mut hit, |r, id| tris[id].intersect(r));
        hit.t
    }

    /// (camera z, instance id) of the first hit through pixel `(x, y)`'s centre.
    pub fn trace_pixel(&self, view: &CpuView, x: u32, y: u32) -> (f32, u32) {
        let [fx, fy, cx, cy] = view.intrinsics;
        let d_cam = Vec3::new((x as f32 + 0.5 - cx) / fx, (y as f32 + 0.5 - cy) / fy, 1.0);
        let origin = view.world_from_camera.translation;
        let dir = view.world_from_camera.transform_vector3a(d_cam.into());
        if view.instances.is_empty() {
            return (0.0, 0);
        }
        let mut top = RayHit::none();
        let ray = Ray::new(origin, dir, 0.0, f32::INFINITY);
        view.tlas.ray_traverse(ray, &mut top, |r, leaf| {
            let (object_from_world, mesh, _) =
                view.instances[view.tlas.primitive_indices[leaf] as usize];
            let local = Ray::new(
                object_from_world.transform_point3a(r.origin),
                object_from_world.transform_vector3a(r.direction),
                0.0,
                r.tmax,
            );
            self.closest_in_mesh(mesh, local)
        });
        if top.t.is_finite() {
            let inst = view.tlas.primitive_indices[top.primitive_id as usize] as usize;
            (top.t, view.instances[inst].2)
        } else {
            (0.0, 0)
        }
    }

    /// Depth and instance images of `view`, rows traced in parallel on all cores.
    pub fn trace_geometry(&self, view: &CpuView, width: u32, height: u32) -> (Vec<f32>, Vec<u32>) {
        let rows: Vec<Vec<(f32, u32)>> = (0..height)
            .into_par_iter()
            .map(|y| (0..width).map(|x| self.trace_pixel(view, x, y)).collect())
            .collect();
        rows.into_iter().flatten().unzip()
    }
}
