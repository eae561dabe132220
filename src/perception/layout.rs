//! Perception's WGSL records (`shaders/fit_score.wgsl`, `shaders/edges.wgsl`), one Rust
//! struct each with the same layout (checked against naga's in `tests/shaders.rs`).

use bytemuck::{Pod, Zeroable};

/// WGSL `FitPixel` (`shaders/fit_score.wgsl`): what perception's score knows of an
/// image pixel before any hypothesis.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuFitPixel {
    /// Observed depth, metres; 0: no return; negative: no depth image.
    pub observed: f32,
    /// log P(observed | the explained world without the moving object).
    pub background_ll: f32,
    /// Depth of what a transparent object would show through, metres.
    pub behind: f32,
    /// Depth of explained glass in front of whatever stands behind it, metres; 0: none.
    pub glass_front: f32,
    /// Colour evidence, added where the moving object covers the pixel.
    pub colour: f32,
    /// Edge evidence, added where the moving object's outline passes.
    pub outline: f32,
    /// The attention the pixel's evidence is weighed by (`perception::attention`).
    pub attention: f32,
}

/// WGSL `FitConstants` (`shaders/fit_score.wgsl`): the moving object and the sensor
/// mixture of perception's score.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuFitConstants {
    /// Instance id of the moving object (glTF node + 1).
    pub moved_node: u32,
    /// 1: the moving object is transparent.
    pub moved_glass: u32,
    /// 1: score depth agreement only (the ablation).
    pub depth_only: u32,
    /// Padding.
    pub pad: u32,
    /// Noise at zero range, metres.
    pub sigma0: f32,
    /// Growth of the noise with the squared range, 1/m.
    pub sigma2: f32,
    /// Nearest range with a return, metres.
    pub range_lo: f32,
    /// Farthest range with a return, metres.
    pub range_hi: f32,
    /// P(no return) on glass.
    pub glass_dropout: f32,
    /// P(no return) on an opaque surface.
    pub opaque_dropout: f32,
    /// P(an occluder in front of the predicted surface).
    pub occluded: f32,
    /// P(an outlier anywhere in range).
    pub outlier: f32,
    /// Largest |log-likelihood ratio| of one pixel.
    pub llr_clamp: f32,
    /// Padding.
    pub pad1: [f32; 3],
}

/// WGSL `EdgeParams` (`shaders/edges.wgsl`): one pass of the observation's edge kernels.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuEdgeParams {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Jump flooding's step of this pass, pixels.
    pub jump: u32,
    /// The region kernels: 1 joins alike neighbours only, 0 any neighbours.
    pub by_similarity: u32,
    /// Colour gradient of a sure edge.
    pub high: f32,
    /// Colour gradient a sure edge continues through.
    pub low: f32,
    /// Depth step between neighbours that is an edge, metres.
    pub depth_step: f32,
    /// Distances are cut here, pixels.
    pub cap: f32,
}
