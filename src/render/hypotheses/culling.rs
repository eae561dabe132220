//! Back-face culling for one camera: the library's BVH ordered for the eye, and the
//! triangles each step may skip.

use super::HypothesisRender;
use super::HypothesisStage;
use super::buffers::BackFaceCulling;
use crate::render::RenderError;
use crate::render::back_faces::closed_and_outward;
use crate::render::back_faces::front_faces;
use crate::render::gpu::GpuContext;
use crate::render::layout::GpuBvhNode;
use crate::render::mesh_library::MeshLibrary;
use crate::render::mesh_library::TexelTexture;
use crate::render::mesh_library::binary_nodes;
use crate::render::threaded::thread_bvh_for_eye;
use crate::scene::Mesh;
use glam::Affine3A;
use glam::Vec3;

impl HypothesisStage {
    /// Rewalks the moved instances' mesh BVHs near child first for the stage's camera
    /// (its position in each mesh's frame at the base pose; hypotheses move little), in a
    /// node texture of the stage's own. `library` is the host side of the uploaded one.
    pub fn order_for_camera(
        &mut self,
        gpu: &GpuContext,
        library: &MeshLibrary,
    ) -> Result<(), RenderError> {
        let nodes = self.camera_ordered_nodes(library);
        self.library.0 = TexelTexture::new(
            gpu,
            "bvh nodes ordered for the stage's camera",
            bytemuck::cast_slice(&nodes),
        )?;
        self.buffers = None;
        Ok(())
    }

    /// The library's nodes with the moved meshes' BVHs threaded near child first for
    /// the stage's camera at their base poses.
    pub(super) fn camera_ordered_nodes(&self, library: &MeshLibrary) -> Vec<GpuBvhNode> {
        let mut nodes = library.nodes.clone();
        for (inst, _, _) in &self.moved {
            let mesh = library.meshes[inst.mesh];
            let binary = binary_nodes(&library.bvhs[inst.mesh]);
            if binary.is_empty() {
                continue;
            }
            let ordered = thread_bvh_for_eye(&binary, self.base_eye(inst));
            let at = mesh.node_offset as usize;
            nodes[at..at + ordered.len()].copy_from_slice(&ordered);
        }
        nodes
    }

    /// The camera's position in `inst`'s object frame at its base pose.
    pub(super) fn base_eye(&self, inst: &crate::scene::Instance) -> Vec3 {
        inst.world_from_object
            .inverse()
            .transform_point3(self.camera.world_from_camera.translation.into())
    }

    /// From now on, each step's walk leaves out the moved meshes' back faces for every
    /// hypothesis of the step (`render/back_faces.rs`): in the stage's own node,
    /// triangle and mesh-record textures, rewritten per step, with the BVHs threaded
    /// for the camera as [`HypothesisStage::order_for_camera`] does. Only meshes that are
    /// closed and wound outward (`meshes`, the library's source) qualify, only the walk
    /// uses it, and a step keeps every triangle of a mesh where an eye is inside its
    /// box or hypotheses change meshes. `library` is the host side of the uploaded one.
    pub fn cull_back_faces(
        &mut self,
        gpu: &GpuContext,
        library: &MeshLibrary,
        meshes: &[Mesh],
    ) -> Result<(), RenderError> {
        let nodes = self.camera_ordered_nodes(library);
        let words = |label, w: &[u32]| TexelTexture::new(gpu, label, w);
        self.library = (
            words("culled bvh nodes", bytemuck::cast_slice(&nodes))?,
            words("culled triangles", bytemuck::cast_slice(&library.triangles))?,
            words("culled mesh records", bytemuck::cast_slice(&library.meshes))?,
        );
        self.culling = Some(BackFaceCulling {
            original: (nodes, library.triangles.clone(), library.meshes.clone()),
            eligible: meshes.iter().map(closed_and_outward).collect(),
            left_out: 0,
        });
        self.buffers = None;
        Ok(())
    }

    /// Triangles the last step's walk left out (0 without back-face culling).
    pub fn culled_triangles(&self) -> usize {
        self.culling.as_ref().map_or(0, |c| c.left_out)
    }

    /// Rewrites the culling textures for `world_from_object` (K x M poses).
    pub(super) fn cull_for_step(
        &mut self,
        gpu: &GpuContext,
        world_from_object: &[Affine3A],
        alternatives: bool,
    ) {
        let Some(c) = &self.culling else {
            return;
        };
        if (self.method != HypothesisRender::Walk || alternatives) && c.left_out == 0 {
            // Nothing to cull, and the textures already hold the whole meshes.
            return;
        }
        let (mut nodes, mut tris, mut records) = c.original.clone();
        let mut left_out = 0;
        let m = self.moved.len();
        let mut done = Vec::new();
        let eye_world: Vec3 = self.camera.world_from_camera.translation.into();
        for (inst, _, _) in &self.moved {
            let mesh = inst.mesh;
            if self.method != HypothesisRender::Walk
                || alternatives
                || done.contains(&mesh)
                || !c.eligible.get(mesh).copied().unwrap_or(false)
            {
                continue;
            }
            done.push(mesh);
            let eyes: Vec<Vec3> = world_from_object
                .iter()
                .enumerate()
                .filter(|(n, _)| self.moved[n % m].0.mesh == mesh)
                .map(|(_, p)| p.inverse().transform_point3(eye_world))
                .collect();
            let (lo, hi) = self.mesh_bounds[mesh];
            let pad = 1e-4 * (hi - lo).length() + 1e-6;
            if eyes
                .iter()
                .any(|e| e.cmpge(lo - pad).all() && e.cmple(hi + pad).all())
            {
                continue;
            }
            let r = records[mesh];
            let (t0, t1) = (r.tri_offset as usize, (r.tri_offset + r.tri_count) as usize);
            let Some((kept_nodes, kept)) = front_faces(&tris[t0..t1], &eyes, self.base_eye(inst))
            else {
                continue;
            };
            if kept_nodes.len() > r.node_count as usize {
                continue;
            }
            let n0 = r.node_offset as usize;
            nodes[n0..n0 + kept_nodes.len()].copy_from_slice(&kept_nodes);
            tris[t0..t0 + kept.len()].copy_from_slice(&kept);
            left_out += r.tri_count as usize - kept.len();
            records[mesh].node_count = kept_nodes.len() as u32;
            records[mesh].tri_count = kept.len() as u32;
        }
        if left_out > 0 || c.left_out > 0 {
            self.library.0.write(gpu, bytemuck::cast_slice(&nodes));
            self.library.1.write(gpu, bytemuck::cast_slice(&tris));
            self.library.2.write(gpu, bytemuck::cast_slice(&records));
        }
        if let Some(c) = &mut self.culling {
            c.left_out = left_out;
        }
    }
}
