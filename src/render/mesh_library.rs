//! The mesh library shared by every particle scene of a batch: one obvhs BVH2 per mesh,
//! built once and uploaded once in threaded form (`threaded.rs`), triangles stored in
//! BVH leaf order so that a leaf's `first_index` indexes the mesh's triangles directly.

use super::gpu::GpuContext;
use super::layout::{GpuBvhNode, GpuMesh, GpuTriangle};
use super::threaded::thread_bvh;
use crate::scene::{Mesh, Texture};
use obvhs::BvhBuildParams;
use obvhs::triangle::Triangle;
use std::time::Duration;
use wgpu::util::DeviceExt;

/// Host-side BVHs and packed triangles of all meshes.
#[derive(Clone, Default)]
pub struct MeshLibrary {
    /// obvhs' own BVH of each mesh (the nodes below are these, packed), kept for the
    /// CPU traversal that baselines and checks the GPU one.
    pub bvhs: Vec<obvhs::bvh2::Bvh2>,
    /// All nodes, mesh after mesh; child indices are relative to the mesh's first node.
    pub nodes: Vec<GpuBvhNode>,
    /// All triangles in leaf order.
    pub triangles: Vec<GpuTriangle>,
    /// Per mesh, its ranges.
    pub meshes: Vec<GpuMesh>,
    /// Texture headers then texels (see `texels` in trace.wgsl).
    pub texels: Vec<u32>,
    /// Vertex positions of every mesh, for the rasteriser.
    pub raster_vertices: Vec<[f32; 3]>,
    /// Triangle corners in BVH leaf order (so a drawn primitive is the library's
    /// triangle of the same index), relative to the mesh's first vertex.
    pub raster_indices: Vec<u32>,
    /// Per mesh: its index range and first vertex in the raster buffers.
    pub raster_ranges: Vec<RasterRange>,
}

/// Where one mesh lies in the library's raster vertex and index buffers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RasterRange {
    /// First index.
    pub first_index: u32,
    /// Indices (three per triangle).
    pub index_count: u32,
    /// The mesh's first vertex.
    pub base_vertex: i32,
}

fn pack_uv(uv: glam::Vec2) -> u32 {
    let h = |x: f32| half_bits(x) as u32;
    h(uv.x) | (h(uv.y) << 16)
}

/// IEEE binary16 bits of `x` (round to nearest), for `unpack2x16float`.
fn half_bits(x: f32) -> u16 {
    let b = x.to_bits();
    let sign = ((b >> 16) & 0x8000) as u16;
    let exp = ((b >> 23) & 0xff) as i32 - 127 + 15;
    let mant = b & 0x7f_ffff;
    if exp >= 31 {
        return sign | 0x7c00;
    }
    if exp <= 0 {
        return sign;
    }
    let mut h = sign as u32 | ((exp as u32) << 10) | (mant >> 13);
    if mant & 0x1000 != 0 {
        h += 1;
    }
    h as u16
}

/// obvhs' nodes in the GPU record (binary layout, before threading).
pub fn binary_nodes(bvh: &obvhs::bvh2::Bvh2) -> Vec<GpuBvhNode> {
    bvh.nodes
        .iter()
        .map(|n| GpuBvhNode {
            lo: n.min.into(),
            prim_count: n.prim_count,
            hi: n.max.into(),
            first_index: n.first_index,
        })
        .collect()
}

impl MeshLibrary {
    /// Builds one BVH per mesh and packs textures.
    pub fn build(meshes: &[Mesh], textures: &[Texture]) -> MeshLibrary {
        let mut lib = MeshLibrary::default();
        for mesh in meshes {
            let tris: Vec<Triangle> = mesh
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| mesh.positions[i as usize].into());
                    Triangle {
                        v0: a,
                        v1: b,
                        v2: c,
                    }
                })
                .collect();
            let node_offset = lib.nodes.len() as u32;
            let tri_offset = lib.triangles.len() as u32;
            let mut range = RasterRange {
                first_index: lib.raster_indices.len() as u32,
                index_count: 0,
                base_vertex: lib.raster_vertices.len() as i32,
            };
            if tris.is_empty() {
                // An empty mesh: one inner node with an inverted box, skipping to the end.
                lib.nodes.push(GpuBvhNode {
                    lo: [1.0; 3],
                    prim_count: 0,
                    hi: [-1.0; 3],
                    first_index: 1,
                });
                lib.meshes.push(GpuMesh {
                    node_offset,
                    tri_offset,
                    node_count: 1,
                    tri_count: 0,
                });
                lib.bvhs.push(obvhs::bvh2::Bvh2::default());
                lib.raster_ranges.push(range);
                continue;
            }
            let params = BvhBuildParams {
                pre_split: false,
                ..BvhBuildParams::medium_build()
            };
            let bvh =
                obvhs::bvh2::builder::build_bvh2_from_tris(&tris, params, &mut Duration::default());
            lib.nodes.extend(thread_bvh(&binary_nodes(&bvh)));
            lib.raster_vertices
                .extend(mesh.positions.iter().map(|p| p.to_array()));
            for &p in &bvh.primitive_indices {
                let t = mesh.triangles[p as usize];
                lib.raster_indices.extend(t);
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                let uv = |i: u32| mesh.uvs.get(i as usize).copied().unwrap_or_default();
                lib.triangles.push(GpuTriangle {
                    v0: a.into(),
                    uv0: pack_uv(uv(t[0])),
                    e1: (b - a).into(),
                    uv1: pack_uv(uv(t[1])),
                    e2: (c - a).into(),
                    uv2: pack_uv(uv(t[2])),
                });
            }
            lib.meshes.push(GpuMesh {
                node_offset,
                tri_offset,
                node_count: bvh.nodes.len() as u32,
                tri_count: bvh.primitive_indices.len() as u32,
            });
            lib.bvhs.push(bvh);
            range.index_count = lib.raster_indices.len() as u32 - range.first_index;
            lib.raster_ranges.push(range);
        }
        let header = 4 * textures.len();
        lib.texels = vec![0; header];
        for (i, t) in textures.iter().enumerate() {
            lib.texels[4 * i] = lib.texels.len() as u32;
            lib.texels[4 * i + 1] = t.width;
            lib.texels[4 * i + 2] = t.height;
            lib.texels.extend(
                t.rgba8
                    .chunks_exact(4)
                    .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            );
        }
        if lib.texels.is_empty() {
            lib.texels.push(0);
        }
        lib
    }

    /// Uploads the library once; batches then reference it.
    pub fn upload(&self, gpu: &GpuContext) -> GpuMeshLibrary {
        let make = |label: &str, bytes: &[u8]| {
            gpu.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    // A binding may not be empty: a scene without meshes gets one zero record.
                    contents: if bytes.is_empty() { &[0u8; 48] } else { bytes },
                    usage: wgpu::BufferUsages::STORAGE,
                })
        };
        let raster = |label: &str, bytes: &[u8], usage| {
            gpu.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some(label),
                    contents: if bytes.is_empty() { &[0u8; 12] } else { bytes },
                    usage,
                })
        };
        GpuMeshLibrary {
            nodes: make("bvh nodes", bytemuck::cast_slice(&self.nodes)),
            triangles: make("triangles", bytemuck::cast_slice(&self.triangles)),
            meshes: make("mesh records", bytemuck::cast_slice(&self.meshes)),
            texels: make("texels", bytemuck::cast_slice(&self.texels)),
            mesh_count: self.meshes.len(),
            records: self.meshes.clone(),
            raster_vertices: raster(
                "raster vertices",
                bytemuck::cast_slice(&self.raster_vertices),
                wgpu::BufferUsages::VERTEX,
            ),
            raster_indices: raster(
                "raster indices",
                bytemuck::cast_slice(&self.raster_indices),
                wgpu::BufferUsages::INDEX,
            ),
            raster_ranges: self.raster_ranges.clone(),
        }
    }
}

/// The uploaded mesh library.
pub struct GpuMeshLibrary {
    /// BVH nodes.
    pub nodes: wgpu::Buffer,
    /// Triangles.
    pub triangles: wgpu::Buffer,
    /// Mesh records.
    pub meshes: wgpu::Buffer,
    /// Textures.
    pub texels: wgpu::Buffer,
    /// Number of meshes.
    pub mesh_count: usize,
    /// The mesh records as uploaded (node and triangle ranges).
    pub records: Vec<GpuMesh>,
    /// Vertex positions (`[f32; 3]`) for the rasteriser.
    pub raster_vertices: wgpu::Buffer,
    /// Triangle corners (u32) in BVH leaf order.
    pub raster_indices: wgpu::Buffer,
    /// Per mesh: its range in the two raster buffers.
    pub raster_ranges: Vec<RasterRange>,
}

#[cfg(test)]
mod tests {
    #[test]
    fn half_bits_match_known_values() {
        assert_eq!(super::half_bits(1.0), 0x3c00);
        assert_eq!(super::half_bits(0.5), 0x3800);
        assert_eq!(super::half_bits(-2.0), 0xc000);
        assert_eq!(super::half_bits(0.0), 0);
    }
}
