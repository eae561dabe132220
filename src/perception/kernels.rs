//! Perception's GPU pipelines (the fit's score, the observation's region and edge
//! kernels), compiled once beside the geometry kernels they build on: a perception
//! function takes [`PerceptionKernels`] and hands its geometry part to the renderer.

use super::layout::GpuEdgeParams;
use crate::render::GpuContext;
use crate::render::geometry::GeometryKernels;
use crate::render::pipelines::{kernel, kernel_with_uniform};

/// The geometry kernels and perception's own.
pub struct PerceptionKernels {
    /// The renderer's geometry, hypothesis and score kernels.
    pub geometry: GeometryKernels,
    /// The fit score: score_fit, finish_fit and their shared layout.
    pub(crate) fit: (
        wgpu::ComputePipeline,
        wgpu::ComputePipeline,
        wgpu::BindGroupLayout,
    ),
    /// The observation's grouping and edges ([`EDGE_ENTRY_POINTS`]) and their shared
    /// layout.
    pub(crate) edges: (Vec<wgpu::ComputePipeline>, wgpu::BindGroupLayout),
}

impl PerceptionKernels {
    /// Compiles the geometry kernels and perception's for `gpu`.
    pub fn new(gpu: &GpuContext) -> PerceptionKernels {
        PerceptionKernels {
            geometry: GeometryKernels::new(gpu),
            fit: fit_score_kernels(gpu),
            edges: edge_kernels(gpu),
        }
    }
}

/// Perception's kernels extend the geometry kernels: wherever the renderer wants those,
/// these serve.
impl std::ops::Deref for PerceptionKernels {
    type Target = GeometryKernels;
    fn deref(&self) -> &GeometryKernels {
        &self.geometry
    }
}

/// The edge kernels' entry points, in the order they run (`PerceptionKernels::edges`).
pub const EDGE_ENTRY_POINTS: [&str; 9] = [
    "seed_ground",
    "seed_regions",
    "join_regions",
    "colour_gradient",
    "classify_edges",
    "grow_edges",
    "seed_edges",
    "jump_flood",
    "distance_to_edge",
];

/// Perception's fit score: its per-row pass, the finish and their layout.
fn fit_score_kernels(
    gpu: &GpuContext,
) -> (
    wgpu::ComputePipeline,
    wgpu::ComputePipeline,
    wgpu::BindGroupLayout,
) {
    let (mut pipelines, layout) = kernel(
        gpu,
        "fit_score",
        &[
            (7, true),
            (8, true),
            (21, true),
            (22, true),
            (23, false),
            (24, false),
        ],
        &["score_fit", "finish_fit"],
    );
    let finish = pipelines.pop().expect("two entry points");
    let score = pipelines.pop().expect("two entry points");
    (score, finish, layout)
}

/// Perception's edge and region kernels, in the order they run ([`EDGE_ENTRY_POINTS`]).
fn edge_kernels(gpu: &GpuContext) -> (Vec<wgpu::ComputePipeline>, wgpu::BindGroupLayout) {
    kernel_with_uniform::<GpuEdgeParams>(
        gpu,
        "edges",
        &[
            (25, true),
            (26, true),
            (27, false),
            (28, true),
            (29, false),
            (30, false),
        ],
        &EDGE_ENTRY_POINTS,
    )
}
