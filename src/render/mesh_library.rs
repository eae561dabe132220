//! The mesh library shared by every particle scene of a batch: one obvhs BVH2 per mesh,
//! built once and uploaded once in threaded form (`threaded.rs`), triangles stored in
//! BVH leaf order so that a leaf's `first_index` indexes the mesh's triangles directly.
//! Nodes and triangles are uploaded as texel textures ([`TexelTexture`]), the rest as
//! storage buffers.

use super::error::RenderError;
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

/// A mesh's BVH as the library builds it. Leaves of at most 4 triangles, collapsed only
/// where that is as cheap as their test: eight lanes run a leaf's triangle loop as long
/// as its longest leaf, and with texel fetches cheap the triangle loop is half of a
/// walk's time (the mug's ROI hypotheses: 8 % faster than obvhs' default of 8 and cost
/// 3; leaves of 1 or 2 no faster).
pub(crate) fn mesh_bvh(tris: &[Triangle]) -> obvhs::bvh2::Bvh2 {
    let params = BvhBuildParams {
        pre_split: false,
        max_prims_per_leaf: 4,
        collapse_traversal_cost: 1.0,
        ..BvhBuildParams::medium_build()
    };
    obvhs::bvh2::builder::build_bvh2_from_tris(tris, params, &mut Duration::default())
}

/// Textures packed as texels: a header of 4 words per texture (offset of its texels,
/// width, height, 0), then each texture's RGBA8 pixels one word each; one zero word
/// where there is none (a binding may not be empty).
fn packed_texels(textures: &[Texture]) -> Vec<u32> {
    let mut texels = vec![0; 4 * textures.len()];
    for (i, t) in textures.iter().enumerate() {
        texels[4 * i] = texels.len() as u32;
        texels[4 * i + 1] = t.width;
        texels[4 * i + 2] = t.height;
        texels.extend(
            t.rgba8
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        );
    }
    if texels.is_empty() {
        texels.push(0);
    }
    texels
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
            let bvh = mesh_bvh(&tris);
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
        lib.texels = packed_texels(textures);
        lib
    }

    /// Uploads the library once; batches then reference it. Refused when its nodes or
    /// triangles exceed the texel textures the device allows.
    pub fn upload(&self, gpu: &GpuContext) -> Result<GpuMeshLibrary, RenderError> {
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
        Ok(GpuMeshLibrary {
            nodes: TexelTexture::new(gpu, "bvh nodes", bytemuck::cast_slice(&self.nodes))?,
            triangles: TexelTexture::new(gpu, "triangles", bytemuck::cast_slice(&self.triangles))?,
            meshes: TexelTexture::new(gpu, "mesh records", bytemuck::cast_slice(&self.meshes))?,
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
        })
    }
}

/// Records of whole 16-byte texels (a BVH node is 2, a triangle 3) in an `Rgba32Uint`
/// texture [`TEXEL_ROW`] texels wide, record after record, row after row, bound as a
/// read-only storage texture (`library_texel` in `shaders/scene.wgsl`). The walk reads
/// nodes and triangles so: lavapipe fetches a texel for all lanes with vector gathers
/// but loads from a storage buffer lane by lane, component by component (a flat walk of
/// the kitchen scene: 1.9 M rays/s from storage, 4.0-5.9 M from textures, the same
/// hits). Storage, not sampled: a sampled texture's `textureLoad` takes a mip level,
/// which lavapipe turns into a level, size and offset per lane for every fetch (about a
/// hundred instructions of its JIT code, read in the running process); a storage
/// texture has one level (geometry kernel 4.0 M -> 7.2 M rays/s).
#[derive(Clone, Debug)]
pub struct TexelTexture {
    /// The texture.
    pub texture: wgpu::Texture,
    /// Its one view, as bound.
    pub view: wgpu::TextureView,
    /// Texels holding records.
    pub texels: u32,
}

/// Width of a [`TexelTexture`] in texels (every Vulkan device allows 2D images this wide).
pub const TEXEL_ROW: u32 = 4096;

impl TexelTexture {
    /// `words` (a whole number of texels, 4 words each) in a texture of as many rows as
    /// they need (at least one); refused when that exceeds the device's 2D size.
    pub fn new(gpu: &GpuContext, label: &str, words: &[u32]) -> Result<TexelTexture, RenderError> {
        let texels = words.len().div_ceil(4) as u64;
        let t = Self::allocate(gpu, label, texels, "use fewer or simpler meshes")?;
        t.write(gpu, words);
        Ok(t)
    }

    /// A zeroed texture for `texels` records' texels, rewritten with [`TexelTexture::write`].
    pub fn writable(
        gpu: &GpuContext,
        label: &str,
        texels: u64,
    ) -> Result<TexelTexture, RenderError> {
        Self::allocate(gpu, label, texels, "use fewer hypotheses per step")
    }

    fn allocate(
        gpu: &GpuContext,
        label: &str,
        texels: u64,
        hint: &str,
    ) -> Result<TexelTexture, RenderError> {
        let rows = texels.div_ceil(TEXEL_ROW as u64).max(1);
        let max = gpu.limits.max_texture_dimension_2d as u64;
        if rows > max || TEXEL_ROW as u64 > max {
            return Err(RenderError::Input(format!(
                "the {label} need {texels} texels ({rows} rows of {TEXEL_ROW}); this device ({}) allows {max} x {max}: {hint}",
                gpu.info.name
            )));
        }
        let texture = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: TEXEL_ROW,
                height: rows as u32,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: crate::render::gpu::TEXEL_FORMAT,
            usage: wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        Ok(TexelTexture {
            texture,
            view,
            texels: texels as u32,
        })
    }

    /// Whether `words` fit this texture's rows, so [`TexelTexture::write`] can take them.
    pub fn holds(&self, words: &[u32]) -> bool {
        let rows = (words.len().div_ceil(4) as u64).div_ceil(TEXEL_ROW as u64);
        rows.max(1) <= self.texture.height() as u64
    }

    /// Writes `words` (whole texels, at most the texture's) from texel 0, in whole rows.
    pub fn write(&self, gpu: &GpuContext, words: &[u32]) {
        let rows = (words.len().div_ceil(4) as u32).div_ceil(TEXEL_ROW).max(1);
        let mut data = vec![0u32; (rows * TEXEL_ROW * 4) as usize];
        data[..words.len()].copy_from_slice(words);
        gpu.queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &self.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            bytemuck::cast_slice(&data),
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(TEXEL_ROW * 16),
                rows_per_image: Some(rows),
            },
            wgpu::Extent3d {
                width: TEXEL_ROW,
                height: rows,
                depth_or_array_layers: 1,
            },
        );
    }

    /// The layout entry of a texel texture at `binding` (compute stage, read-only
    /// storage).
    pub fn layout_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
        wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::StorageTexture {
                access: wgpu::StorageTextureAccess::ReadOnly,
                format: crate::render::gpu::TEXEL_FORMAT,
                view_dimension: wgpu::TextureViewDimension::D2,
            },
            count: None,
        }
    }
}

/// The uploaded mesh library.
pub struct GpuMeshLibrary {
    /// BVH nodes (2 texels each).
    pub nodes: TexelTexture,
    /// Triangles (3 texels each).
    pub triangles: TexelTexture,
    /// Mesh records (1 texel each).
    pub meshes: TexelTexture,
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
