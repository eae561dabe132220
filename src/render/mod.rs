//! Z, rendering: batched GPU ray tracing of particle scenes (see ARCHITECTURE.md for the
//! kernel table). [`SceneRenderer`] is the convenience path from one glTF scene to images.

pub mod back_faces;
pub mod batch;
pub mod bind;
pub mod cpu_trace;
pub mod error;
pub mod geometry;
pub mod gpu;
pub mod hypotheses;
pub mod hypothesis_bench;
pub mod image_files;
pub mod layout;
pub mod mesh_library;
pub mod optics_test;
pub mod particles;
pub mod pipelines;
pub mod raster;
pub mod roi;
pub mod shaders;
pub mod threaded;
pub mod tile_list;
pub mod tlas;
pub mod trace_batch;
pub mod tracer;

pub use batch::{ParticleScene, RenderSettings, Shading};
pub use error::RenderError;
pub use geometry::{GeometryBatch, GeometryImage, GeometryKernels, GeometryTargets, Roi};
pub use gpu::GpuContext;
pub use hypotheses::HypothesisStage;
pub use optics_test::{evaluate_optics, optics_test_source};
pub use trace_batch::TraceBatch;
pub use tracer::{RenderOutput, SceneImages, Tracer};

use crate::scene::Scene;
use mesh_library::{GpuMeshLibrary, MeshLibrary};

/// A scene's mesh library uploaded once, with the tracer, ready to render batches of it.
pub struct SceneRenderer {
    /// The tracer pipeline.
    pub tracer: Tracer,
    /// The uploaded library.
    pub library: GpuMeshLibrary,
    /// Object-space bounds of each mesh.
    pub mesh_bounds: Vec<(glam::Vec3, glam::Vec3)>,
}

impl SceneRenderer {
    /// Builds BVHs for `scene`'s meshes and uploads them (refused when they exceed the
    /// device's textures).
    pub fn new(gpu: &GpuContext, scene: &Scene) -> Result<SceneRenderer, RenderError> {
        Self::with_tracer(gpu, scene, Tracer::new(gpu))
    }

    /// As [`SceneRenderer::new`], with the tracer's ray counters on.
    pub fn with_ray_counters(
        gpu: &GpuContext,
        scene: &Scene,
    ) -> Result<SceneRenderer, RenderError> {
        Self::with_tracer(gpu, scene, Tracer::with_ray_counters(gpu))
    }

    fn with_tracer(
        gpu: &GpuContext,
        scene: &Scene,
        tracer: Tracer,
    ) -> Result<SceneRenderer, RenderError> {
        let library = MeshLibrary::build(&scene.meshes, &scene.textures).upload(gpu)?;
        let mesh_bounds = scene.meshes.iter().map(|m| m.bounds()).collect();
        Ok(SceneRenderer {
            tracer,
            library,
            mesh_bounds,
        })
    }

    /// Renders a batch of particle scenes over this library in one dispatch per chunk.
    pub fn render_batch(
        &self,
        gpu: &GpuContext,
        scenes: &[ParticleScene],
        settings: &RenderSettings,
    ) -> Result<RenderOutput, RenderError> {
        self.tracer
            .render(gpu, &self.library, &self.mesh_bounds, scenes, settings)
    }
}

/// Renders the glTF file at `path` through its camera `camera` (its first when None)
/// with `settings`, and writes the images as EXR files into `out` (`naivphys render`).
pub fn render_gltf_file(
    gpu: &GpuContext,
    path: &std::path::Path,
    out: &std::path::Path,
    camera: Option<&str>,
    settings: &RenderSettings,
) -> Result<(), RenderError> {
    let scene = crate::scene::gltf_load::load_gltf(path)?;
    let cam = scene
        .camera(camera)
        .map_err(|e| RenderError::Input(format!("{}: {e}", path.display())))?;
    let renderer = SceneRenderer::new(gpu, &scene)?;
    let particle = ParticleScene::from_scene(&scene, cam);
    let output = renderer.render_batch(gpu, std::slice::from_ref(&particle), settings)?;
    let images = output.read_all(gpu)?;
    image_files::write_scene_images(out, &images[0])
}
