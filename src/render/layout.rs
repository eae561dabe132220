//! `#[repr(C)]` twins of the WGSL structs in `shaders/scene.wgsl`, `trace.wgsl`,
//! `targets.wgsl`, `score.wgsl` and `fit_score.wgsl`; a test checks their sizes and offsets against naga's
//! layout of the shaders.

use bytemuck::{Pod, Zeroable};

/// Per-dispatch parameters (WGSL `Frame`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuFrame {
    /// Target width (the region of interest's, in target pixels).
    pub width: u32,
    /// Target height.
    pub height: u32,
    /// Stratified samples per pixel side.
    pub spp_side: u32,
    /// Longest specular chain.
    pub max_bounces: u32,
    /// 0 unlit, 1 lambert.
    pub shading: u32,
    /// Scenes in this chunk.
    pub scene_count: u32,
    /// width * height.
    pub pixels_per_scene: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// The stratum this pass traces.
    pub sample_index: u32,
    /// Left column of the region of interest, image pixels.
    pub roi_x: u32,
    /// Top row of the region of interest, image pixels.
    pub roi_y: u32,
    /// Image pixels per target pixel; `width` x `height` are target pixels.
    pub roi_step: u32,
    /// Background radiance (rgb, unused).
    pub background: [f32; 4],
    /// World direction to the light, w = its irradiance.
    pub light_dir: [f32; 4],
    /// Ambient radiance (rgb, unused).
    pub ambient: [f32; 4],
}

/// An obvhs BVH2 node (WGSL `BvhNode`), 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuBvhNode {
    /// Box minimum.
    pub lo: [f32; 3],
    /// 0 for inner nodes.
    pub prim_count: u32,
    /// Box maximum.
    pub hi: [f32; 3],
    /// First child (inner) or first triangle of the mesh (leaf).
    pub first_index: u32,
}

/// A triangle as vertex and two edges, uv packed as f16 pairs (WGSL `Triangle`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuTriangle {
    /// First vertex.
    pub v0: [f32; 3],
    /// uv of v0 as two f16.
    pub uv0: u32,
    /// v1 - v0.
    pub e1: [f32; 3],
    /// uv of v1.
    pub uv1: u32,
    /// v2 - v0.
    pub e2: [f32; 3],
    /// uv of v2.
    pub uv2: u32,
}

/// Where a mesh's nodes and triangles start (WGSL `MeshRecord`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuMesh {
    /// First node in the node buffer.
    pub node_offset: u32,
    /// First triangle in the triangle buffer.
    pub tri_offset: u32,
    /// Node count.
    pub node_count: u32,
    /// Triangle count.
    pub tri_count: u32,
}

/// WGSL `Material`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuMaterial {
    /// Linear base colour.
    pub base_color: [f32; 4],
    /// sigma_a per metre (xyz) and IOR (w).
    pub absorption: [f32; 4],
    /// 0 opaque, 1 dielectric, 2 thin dielectric.
    pub kind: u32,
    /// Texture index or u32::MAX.
    pub texture: u32,
    /// Padding.
    pub pad: [u32; 2],
}

/// WGSL `Instance`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuInstance {
    /// Rows of object_from_world (3x4).
    pub object_from_world: [[f32; 4]; 3],
    /// World bounds minimum.
    pub world_lo: [f32; 3],
    /// Mesh index.
    pub mesh: u32,
    /// World bounds maximum.
    pub world_hi: [f32; 3],
    /// Material index into the batch's materials.
    pub material: u32,
    /// Written into instance images: glTF node + 1.
    pub output_id: u32,
    /// [`INSTANCE_VISIBLE`] | [`INSTANCE_DIELECTRIC`].
    pub flags: u32,
    /// Padding.
    pub pad: [u32; 2],
}

/// Instance flag: drawn.
pub const INSTANCE_VISIBLE: u32 = 1;
/// Instance flag: a dielectric (shadow rays pass through it).
pub const INSTANCE_DIELECTRIC: u32 = 2;

/// WGSL `View`: one particle scene's camera, instance range and top-level BVH.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuView {
    /// Rows of world_from_camera (3x4), OpenCV camera frame.
    pub world_from_camera: [[f32; 4]; 3],
    /// fx, fy, cx, cy.
    pub intrinsics: [f32; 4],
    /// First instance in the chunk's instance buffer.
    pub instance_offset: u32,
    /// Instance count.
    pub instance_count: u32,
    /// First node of the view's top-level BVH in the batch's TLAS buffer.
    pub tlas_offset: u32,
    /// Its node count; 0 when nothing is visible.
    pub tlas_count: u32,
}

/// WGSL `PixelOut`: what every later kernel reads in place.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuPixel {
    /// Linear RGB radiance and camera z depth in metres (0: nothing hit).
    pub rgb_depth: [f32; 4],
    /// World normal of the first hit; w holds the instance id bits (glTF node + 1, 0: none).
    pub normal_id: [f32; 4],
}

/// WGSL `TargetFrame` (`shaders/targets.wgsl`): the region of interest and image range
/// of one geometry, hypothesis or score dispatch.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuTargetFrame {
    /// Full image width.
    pub width: u32,
    /// Full image height.
    pub height: u32,
    /// ROI origin, image pixels.
    pub roi_x: u32,
    /// ROI origin, image pixels.
    pub roi_y: u32,
    /// Target image width in target pixels.
    pub roi_width: u32,
    /// Target image height in target pixels.
    pub roi_height: u32,
    /// Image pixels per target pixel along each axis.
    pub step: u32,
    /// Target images in this dispatch.
    pub image_count: u32,
    /// Index of the dispatch's first image among all.
    pub first_image: u32,
    /// Instances each hypothesis moves.
    pub moved_count: u32,
    /// Depth agreement tolerance, metres.
    pub tolerance: f32,
    /// 8 x 8 tiles per ROI row.
    pub tiles_x: u32,
}

/// WGSL `HypothesisScore` (`shaders/score.wgsl`): what is read back per hypothesis.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuHypothesisScore {
    /// iou + agree - 2 free_space; higher is better.
    pub score: f32,
    /// Fraction of ROI pixels whose depths agree.
    pub agree: f32,
    /// Fraction of ROI pixels where the hypothesis stands in observed free space.
    pub free_space: f32,
    /// Intersection over union of the hypothesis and observed object masks.
    pub iou: f32,
}

/// Per (hypothesis, moved instance) of the raster path (WGSL `RasterPose`): the
/// projection from the object into the hypothesis's atlas tile, its pose, that tile
/// and the eye.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuRasterPose {
    /// Clip space of the atlas from the object frame (column-major).
    pub clip_from_object: [[f32; 4]; 4],
    /// Rows of the pose, world from object.
    pub world_from_object: [[f32; 4]; 3],
    /// The tile: x0, y0, x1, y1 in atlas pixels.
    pub tile: [f32; 4],
    /// The camera centre in the world (w unused).
    pub eye: [f32; 4],
}

/// Rows of the 3x4 matrix of an affine map.
pub fn affine_rows(a: glam::Affine3A) -> [[f32; 4]; 3] {
    let m = glam::Mat4::from(a).transpose().to_cols_array_2d();
    [m[0], m[1], m[2]]
}
