//! The hypotheses' colour: their shaded images, traced per hypothesis scene (what the
//! bench and the demo show).

use super::HypothesisStage;
use crate::render::RenderError;
use crate::render::batch::RenderSettings;
use crate::render::gpu::GpuContext;
use crate::render::mesh_library::GpuMeshLibrary;
use crate::render::trace_batch::TraceBatch;
use crate::render::tracer::RenderOutput;
use crate::render::tracer::Tracer;

impl HypothesisStage {
    /// Records the colour render of the set hypotheses over their ROI into `encoder`:
    /// the tracer's radiance (refraction through glass included) of each hypothesis's
    /// whole scene, only inside the ROI, for transparent objects, which depth cannot
    /// score. `settings` give the shading and samples; their size must be the stage's.
    /// The batch is kept and rewritten in place while K and the ROI stay. The pixels
    /// are ready once `encoder` is submitted.
    pub fn record_colour(
        &mut self,
        gpu: &GpuContext,
        tracer: &Tracer,
        library: &GpuMeshLibrary,
        settings: &RenderSettings,
        encoder: &mut wgpu::CommandEncoder,
    ) -> Result<RenderOutput, RenderError> {
        let roi = self.roi().ok_or(RenderError::Input(
            "set hypotheses before rendering their colour".into(),
        ))?;
        if (settings.width, settings.height) != (self.width, self.height) {
            return Err(RenderError::Input(format!(
                "colour settings of {} x {} for a stage of {} x {}: give the stage's size",
                settings.width, settings.height, self.width, self.height
            )));
        }
        let scenes = self.hypothesis_scenes();
        match &mut self.colour {
            Some(c)
                if c.roi() == roi
                    && c.settings() == settings
                    && c.scene_count() == scenes.len() =>
            {
                c.set_scenes(gpu, tracer, library, &self.mesh_bounds, &scenes)?;
            }
            _ => {
                self.colour = Some(TraceBatch::new(
                    gpu,
                    tracer,
                    library,
                    &self.mesh_bounds,
                    &scenes,
                    settings,
                    roi,
                )?);
            }
        }
        let c = self.colour.as_ref().expect("set above");
        c.record(tracer, encoder);
        Ok(c.output(gpu, encoder))
    }
}
