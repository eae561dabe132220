//! The scorer of one model's pose hypotheses in an explained world (the support, if
//! given, and the objects placed so far): the hypothesis-free part of each pixel's score
//! prepared once, every batch of poses rendered and scored on the GPU, and the same
//! score pixel by pixel on the CPU as its reference.

use super::gpu_score::FitScoreInputs;
use super::gpu_score::render_and_score;
use super::params::Scoring;
use crate::imagination::shapes::cuboid;
use crate::perception::PerceptionError;
use crate::perception::appearance::{ChromaDensity, appearance_llr};
use crate::perception::evidence::Evidence;
use crate::perception::explanation::Cues;
use crate::perception::explanation::Score;
use crate::perception::kernels::PerceptionKernels;
use crate::perception::layout::GpuFitConstants;
use crate::perception::layout::GpuFitPixel;
use crate::perception::likelihood::{
    PixelModel, PixelPrediction, colour_term, depth_agreement, outline_llr,
};
use crate::perception::model::ObjectModel;
use crate::perception::observation::Observation;
use crate::render::GpuContext;
use crate::render::batch::ParticleScene;
use crate::render::geometry::GeometryImage;
use crate::render::geometry::Roi;
use crate::render::hypotheses::HypothesisStage;
use crate::render::mesh_library::MeshLibrary;
use crate::scene::Material;
use crate::scene::Mesh;
use crate::scene::Scene;
use glam::Affine3A;
use glam::Vec3;
use rayon::prelude::*;

/// The support's box: wide, thin, its top at y = 0.
pub(super) fn support_mesh() -> Mesh {
    cuboid(Vec3::new(8.0, 0.02, 8.0))
        .transformed(Affine3A::from_translation(Vec3::new(0.0, -0.02, 0.0)))
}

/// The world explained so far (the support, if given, and the placed models, uploaded
/// once), rendered with one moving model whose pose hypotheses are scored as the fit
/// scores them (also the benchmark's view of the fit's inner loop).
pub struct PoseScorer<'a> {
    gpu: &'a GpuContext,
    kernels: &'a PerceptionKernels,
    stage: HypothesisStage,
    moved_node: u32,
    moved_glass: bool,
    /// The explained world's first surface per pixel (no moving entity).
    background: GeometryImage,
    /// Per pixel, the depth of the explained world's first surface that is not glass.
    behind_glass: Vec<f32>,
    /// Per node + 1 of the scene, whether it is glass.
    node_glass: Vec<bool>,
    /// glTF node + 1 of the support (0 when there is none).
    support_node: u32,
    /// The GPU score's per-pixel evidence, prepared for one scoring.
    inputs: Option<(Scoring, FitScoreInputs)>,
    /// Per image pixel, the attention its evidence is weighed by (None: 1 everywhere).
    attention: Option<Vec<f32>>,
    /// The per-pixel likelihood the poses are scored by.
    model: PixelModel,
    /// The moving model's appearance, if it has one.
    appearance: Option<ChromaDensity>,
}

impl<'a> PoseScorer<'a> {
    /// Bytes a scorer holds per image pixel: its background (depth, instance, normal),
    /// the depth behind glass, the attention, the GPU score's pixel record and the
    /// stage's static layer (three 4-byte targets and its depth read back).
    pub const BYTES_PER_PIXEL: usize = size_of::<f32>() * 2
        + size_of::<u32>()
        + size_of::<Vec3>()
        + size_of::<f32>()
        + size_of::<GpuFitPixel>()
        + 4 * 4;

    /// Uploads the explained world and prepares hypotheses of `moving`.
    pub fn new(
        gpu: &'a GpuContext,
        kernels: &'a PerceptionKernels,
        obs: &Observation,
        support: Option<f32>,
        placed: &[(&ObjectModel, Affine3A)],
        moving: &ObjectModel,
    ) -> Result<PoseScorer<'a>, PerceptionError> {
        let ScorerScene {
            scene,
            node_glass,
            support_node,
            placed_glass,
            moved,
        } = scorer_scene(obs, support, placed, moving);
        let library = MeshLibrary::build(&scene.meshes, &scene.textures).upload(gpu)?;
        let bounds: Vec<_> = scene.meshes.iter().map(|m| m.bounds()).collect();
        let particle = ParticleScene::from_scene(&scene, &obs.camera);
        let size = (obs.width as u32, obs.height as u32);
        // The hypotheses see through explained glass, as the sensor does: glass placed
        // before hides nothing that stands behind it (the pixel's likelihood then
        // predicts glass in front of the moving object, `glass_front`).
        let mut see_through = particle.clone();
        for &i in &placed_glass {
            see_through.visible[i] = false;
        }
        let stage = HypothesisStage::new(
            gpu,
            kernels,
            (&library, &bounds),
            &see_through,
            &[moved],
            size,
            0.01,
        )?;
        let behind_glass = stage.static_layer().read(gpu)?.remove(0);
        let background = if placed_glass.is_empty() {
            behind_glass.clone()
        } else {
            let mut fixed = particle.clone();
            fixed.visible[moved] = false;
            geometry_image(gpu, kernels, &library, &bounds, &fixed, size)?
        };
        Ok(PoseScorer {
            gpu,
            kernels,
            stage,
            moved_node: scene.instances[moved].node + 1,
            moved_glass: moving.glass,
            background,
            behind_glass: behind_glass.depth,
            node_glass,
            support_node,
            inputs: None,
            attention: None,
            model: PixelModel::default(),
            appearance: moving.appearance.clone(),
        })
    }

    /// Weighs each image pixel's evidence by `attention` (full frame; empty: every
    /// pixel alike).
    pub fn set_attention(&mut self, attention: &[f32]) {
        self.attention = (!attention.is_empty()).then(|| attention.to_vec());
        self.inputs = None;
    }

    /// Scores by `model` from now on ([`PixelModel::default`] until called).
    pub fn set_pixel_model(&mut self, model: PixelModel) {
        if self.model != model {
            self.model = model;
            self.inputs = None;
        }
    }

    fn attention_at(&self, s: usize) -> f32 {
        self.attention.as_ref().map_or(1.0, |a| a[s])
    }

    /// The [`Score`] of each pose, in order, scored on the GPU.
    /// Poses are batched by where they project (cells of 64 pixels), so each
    /// submission's region of interest stays near its objects. `obs` and `ev` are the
    /// scorer's observation and its evidence.
    pub fn score(
        &mut self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        poses: &[Affine3A],
    ) -> Result<Vec<Score>, PerceptionError> {
        if self.inputs.as_ref().is_none_or(|(s, _)| *s != scoring) {
            let (pixels, constants) = self.fit_pixels(obs, ev, scoring);
            let inputs = FitScoreInputs::new(self.gpu, &pixels, &constants);
            self.inputs = Some((scoring, inputs));
        }
        self.score_grouped(obs, poses, |me, batch, roi| {
            me.stage
                .set_hypotheses(me.gpu, me.kernels, batch, None, roi)?;
            let (_, inputs) = me.inputs.as_ref().expect("prepared above");
            let area = (roi.step * roi.step) as f64;
            Ok(render_and_score(me.gpu, me.kernels, &me.stage, inputs)?
                .into_iter()
                .map(|[llr, visible]| Score {
                    llr: llr as f64 * area,
                    visible: visible as usize * area as usize,
                })
                .collect())
        })
    }

    /// The same scores computed on the CPU from the read-back targets, pixel by pixel in
    /// double precision: the reference the GPU score is tested against.
    pub fn score_on_cpu(
        &mut self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        poses: &[Affine3A],
    ) -> Result<Vec<Score>, PerceptionError> {
        self.score_grouped(obs, poses, |me, batch, roi| {
            let images = me.render_in(batch, roi)?;
            let me = &*me;
            Ok(images
                .par_iter()
                .map(|img| me.score_image_on_cpu(obs, ev, scoring, img, roi))
                .collect())
        })
    }

    /// Splits `poses` into batches of at most 256 that project near each other and
    /// scores each batch over its fitted region of interest with `batch`.
    fn score_grouped(
        &mut self,
        obs: &Observation,
        poses: &[Affine3A],
        mut batch: impl FnMut(&mut Self, &[Affine3A], Roi) -> Result<Vec<Score>, PerceptionError>,
    ) -> Result<Vec<Score>, PerceptionError> {
        let mut groups: std::collections::BTreeMap<(i32, i32), Vec<usize>> = Default::default();
        for (i, p) in poses.iter().enumerate() {
            let c = obs
                .project(Vec3::from(p.translation))
                .map(|q| ((q.x / 64.0).floor() as i32, (q.y / 64.0).floor() as i32))
                .unwrap_or((i32::MIN, 0));
            groups.entry(c).or_default().push(i);
        }
        let mut out = vec![Score::default(); poses.len()];
        for members in groups.values() {
            for chunk in members.chunks(256) {
                let poses: Vec<Affine3A> = chunk.iter().map(|&i| poses[i]).collect();
                let roi = self.stage.fitted_roi(&poses, 2, 1);
                for (&i, s) in chunk.iter().zip(batch(self, &poses, roi)?) {
                    out[i] = s;
                }
            }
        }
        Ok(out)
    }

    fn score_image_on_cpu(
        &self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        img: &GeometryImage,
        roi: Roi,
    ) -> Score {
        let (mut llr, mut visible) = (0.0f64, 0usize);
        self.for_each_pixel_term(obs, ev, scoring, img, roi, |_, term, outline| {
            visible += 1;
            llr += term as f64 + outline as f64;
        });
        let area = (roi.step * roi.step) as usize;
        Score {
            llr: llr * area as f64,
            visible: visible * area,
        }
    }

    /// Calls `f(image pixel, pixel term, outline term)` for every target pixel of `img`
    /// that the moving object covers, row by row.
    fn for_each_pixel_term(
        &self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        img: &GeometryImage,
        roi: Roi,
        mut f: impl FnMut(usize, f32, f32),
    ) {
        self.for_each_cue(
            obs,
            ev,
            scoring,
            img,
            roi,
            |s, [depth, colour, seen], edge, a| f(s, (depth + (colour + seen)) * a, edge * a),
        );
    }

    /// What each cue says of `pose`, at full resolution on the CPU.
    pub fn cues(
        &mut self,
        obs: &Observation,
        ev: &Evidence,
        pose: Affine3A,
    ) -> Result<Cues, PerceptionError> {
        let (images, roi) = self.render_poses(&[pose])?;
        let mut out = Cues::default();
        for img in &images {
            self.for_each_cue(obs, ev, Scoring::Full, img, roi, |_, [d, c, s], e, a| {
                out.depth += (d * a) as f64;
                out.colour += (c * a) as f64;
                out.appearance += (s * a) as f64;
                out.outline += (e * a) as f64;
                out.pixels += 1;
            });
        }
        Ok(out)
    }

    /// Calls `f(image pixel, [depth, colour, appearance] terms, outline term,
    /// attention)` for every target pixel of `img` that the moving object covers, row
    /// by row.
    fn for_each_cue(
        &self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        img: &GeometryImage,
        roi: Roi,
        mut f: impl FnMut(usize, [f32; 3], f32, f32),
    ) {
        let (w, h) = (obs.width as u32, obs.height as u32);
        let mine = |i: i64, j: i64| {
            i >= 0
                && j >= 0
                && i < img.width as i64
                && j < img.height as i64
                && img.instance[(j * img.width as i64 + i) as usize] == self.moved_node
        };
        for j in 0..img.height {
            for i in 0..img.width {
                let t = (j * img.width + i) as usize;
                if img.instance[t] != self.moved_node {
                    continue;
                }
                let (x, y) = roi.image_pixel(i, j, w, h);
                let s = (y * w + x) as usize;
                let terms = self.pixel_terms(obs, ev, scoring, s, img.depth[t]);
                let (a, b) = (i as i64, j as i64);
                let outline =
                    !(mine(a - 1, b) && mine(a + 1, b) && mine(a, b - 1) && mine(a, b + 1));
                let edge = if outline && scoring == Scoring::Full {
                    let e = self.outline_llr(ev.edge_distance[s]);
                    let front = self.glass_front(s);
                    // Behind explained glass the edges are the glass's: explained, they
                    // support no other outline (their absence still counts against it).
                    if front > 0.0 && img.depth[t] > front {
                        e.min(0.0)
                    } else {
                        e
                    }
                } else {
                    0.0
                };
                let a = if scoring == Scoring::Full {
                    self.attention_at(s)
                } else {
                    1.0
                };
                f(s, terms, edge, a);
            }
        }
    }

    /// Per image pixel, the log-likelihood ratio `pose` of the moving object earns
    /// there (pixel and outline terms; 0 where the object is not seen), full frame.
    pub fn pixel_evidence(
        &mut self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        pose: Affine3A,
    ) -> Result<Vec<f32>, PerceptionError> {
        let (images, roi) = self.render_poses(&[pose])?;
        let mut out = vec![0.0; obs.width * obs.height];
        for img in &images {
            self.for_each_pixel_term(obs, ev, scoring, img, roi, |s, term, edge| {
                out[s] = term + edge;
            });
        }
        Ok(out)
    }

    /// Per pose, the image pixels the moving object is seen at, full frame: all poses
    /// rendered in one submission.
    pub fn silhouettes(
        &mut self,
        obs: &Observation,
        poses: &[Affine3A],
    ) -> Result<Vec<Vec<bool>>, PerceptionError> {
        let (images, roi) = self.render_poses(poses)?;
        let (w, h) = (obs.width as u32, obs.height as u32);
        Ok(images
            .iter()
            .map(|img| {
                let mut out = vec![false; obs.width * obs.height];
                for j in 0..img.height {
                    for i in 0..img.width {
                        if img.instance[(j * img.width + i) as usize] == self.moved_node {
                            let (x, y) = roi.image_pixel(i, j, w, h);
                            out[(y * w + x) as usize] = true;
                        }
                    }
                }
                out
            })
            .collect())
    }

    /// The targets of `poses`, one image per pose in order, over their fitted region of
    /// interest, rendered in one submission.
    fn render_poses(
        &mut self,
        poses: &[Affine3A],
    ) -> Result<(Vec<GeometryImage>, Roi), PerceptionError> {
        let roi = self.stage.fitted_roi(poses, 2, 1);
        Ok((self.render_in(poses, roi)?, roi))
    }

    /// The targets of `poses` over `roi`, one image per pose in order, rendered in one
    /// submission and read back.
    fn render_in(
        &mut self,
        poses: &[Affine3A],
        roi: Roi,
    ) -> Result<Vec<GeometryImage>, PerceptionError> {
        self.stage
            .set_hypotheses(self.gpu, self.kernels, poses, None, roi)?;
        let mut enc = self.gpu.device.create_command_encoder(&Default::default());
        self.stage.record_render(self.kernels, &mut enc)?;
        self.gpu.queue.submit([enc.finish()]);
        let mut images = Vec::new();
        for t in self.stage.targets() {
            images.extend(t.read(self.gpu)?);
        }
        Ok(images)
    }

    /// The hypothesis-free part of the score per image pixel, and the constants, for
    /// the GPU score.
    fn fit_pixels(
        &self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
    ) -> (Vec<GpuFitPixel>, GpuFitConstants) {
        let model = self.model;
        let full = scoring == Scoring::Full;
        let pixels = (0..obs.width * obs.height)
            .map(|s| {
                let observed = obs.depth.as_ref().map(|d| d[s] as f64);
                let (background_ll, behind) = match observed {
                    Some(o) if full => self.background_likelihood(&model, ev, s, o),
                    _ => (0.0, 0.0),
                };
                GpuFitPixel {
                    observed: observed.map(|o| o as f32).unwrap_or(-1.0),
                    background_ll: background_ll as f32,
                    behind: behind as f32,
                    glass_front: if full { self.glass_front(s) } else { 0.0 },
                    colour: if full { self.colour_llr(ev, s) } else { 0.0 },
                    outline: if full {
                        self.outline_llr(ev.edge_distance[s])
                    } else {
                        0.0
                    },
                    attention: if full { self.attention_at(s) } else { 1.0 },
                }
            })
            .collect();
        let constants = GpuFitConstants {
            moved_node: self.moved_node,
            moved_glass: self.moved_glass as u32,
            depth_only: (scoring == Scoring::DepthOnly) as u32,
            pad: 0,
            sigma0: model.sensor.sigma0 as f32,
            sigma2: model.sensor.sigma2 as f32,
            range_lo: model.sensor.range.0 as f32,
            range_hi: model.sensor.range.1 as f32,
            glass_dropout: model.sensor.glass_dropout as f32,
            opaque_dropout: model.opaque_dropout as f32,
            occluded: model.occluded as f32,
            outlier: model.outlier as f32,
            llr_clamp: model.llr_clamp,
            pad1: [0.0; 3],
        };
        (pixels, constants)
    }

    /// The Gestalt term of one outline pixel: an object's outline lies on an edge of the
    /// image (+3 on one, falling to -3 at 4 pixels or more; half for glass, whose
    /// outline shows only as faint refraction).
    fn outline_llr(&self, distance: f32) -> f32 {
        outline_llr(self.model.outline_weight, distance, self.moved_glass)
    }

    /// log P(observed depth `o` at pixel s | the explained world there), and the depth
    /// a transparent moving object would show through there.
    fn background_likelihood(
        &self,
        model: &PixelModel,
        ev: &Evidence,
        s: usize,
        o: f64,
    ) -> (f64, f64) {
        let bg_id = self.background.instance[s];
        let bg_depth = self.background.depth[s] as f64;
        // What stands there without the moving entity: an explained object or the
        // support inside its region; elsewhere an unknown background that explains
        // whatever was seen.
        let known = bg_id != 0 && (bg_id != self.support_node || ev.support[s]);
        if known {
            let transparent = self
                .node_glass
                .get(bg_id as usize)
                .copied()
                .unwrap_or(false);
            let p = PixelPrediction {
                depth: bg_depth,
                transparent,
                depth_behind: if transparent {
                    self.behind_glass[s] as f64
                } else {
                    bg_depth
                },
            };
            (model.log_likelihood(o, &p), bg_depth)
        } else {
            let p = PixelPrediction {
                depth: if o > 0.0 { o } else { bg_depth },
                transparent: false,
                depth_behind: 0.0,
            };
            (model.log_likelihood(o, &p), o.max(0.0))
        }
    }

    /// Depth of the explained glass the explained world shows first at pixel s (0: none).
    fn glass_front(&self, s: usize) -> f32 {
        let id = self.background.instance[s] as usize;
        if id != 0 && self.node_glass.get(id).copied().unwrap_or(false) {
            self.background.depth[s]
        } else {
            0.0
        }
    }

    /// Colour evidence at pixel s, the GPU score's one colour input: the figure against
    /// ground ([`Self::figure_colour`]) plus the model's appearance.
    fn colour_llr(&self, ev: &Evidence, s: usize) -> f32 {
        let seen = self.appearance_llr(ev, s);
        self.figure_colour(ev, s) + seen
    }

    /// The figure-against-ground part of [`Self::colour_llr`]: only where the explained
    /// world shows the support (a pixel already explained by another object says nothing
    /// of this one's colour).
    fn figure_colour(&self, ev: &Evidence, s: usize) -> f32 {
        let bg_id = self.background.instance[s];
        if bg_id != self.support_node && bg_id != 0 {
            return 0.0;
        }
        colour_term(ev.colour_llr[s], self.moved_glass)
    }

    /// The moving model's appearance at pixel s: its colours against the image's,
    /// wherever it is seen (in front of another object too).
    fn appearance_llr(&self, ev: &Evidence, s: usize) -> f32 {
        match (&self.appearance, &ev.image_chroma) {
            (Some(m), Some(image)) if self.model.appearance_clamp > 0.0 => {
                appearance_llr(m, image, ev.blurred[s], self.model.appearance_clamp)
            }
            _ => 0.0,
        }
    }

    /// log P(observed pixel s | the moving entity's surface at depth d) - log P(observed
    /// pixel s | the explained world there), by cue: [depth, colour, appearance] (the
    /// depth-only ablation's agreement is its depth).
    fn pixel_terms(
        &self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        s: usize,
        d: f32,
    ) -> [f32; 3] {
        let mut llr = 0.0f32;
        if let Some(depth) = &obs.depth {
            let o = depth[s] as f64;
            if scoring == Scoring::DepthOnly {
                return [depth_agreement(&self.model.sensor, o, d as f64), 0.0, 0.0];
            }
            let model = &self.model;
            let (ll_bg, behind) = self.background_likelihood(model, ev, s, o);
            let front = self.glass_front(s);
            let prediction = if front > 0.0 && d > front {
                // Behind explained glass: the sensor sees the glass, or through it.
                PixelPrediction {
                    depth: front as f64,
                    transparent: true,
                    depth_behind: if self.moved_glass { behind } else { d as f64 },
                }
            } else {
                PixelPrediction {
                    depth: d as f64,
                    transparent: self.moved_glass,
                    depth_behind: behind,
                }
            };
            let ll = model.log_likelihood(o, &prediction);
            llr += ((ll - ll_bg) as f32).clamp(-model.llr_clamp, model.llr_clamp);
        } else if scoring == Scoring::DepthOnly {
            return [0.0; 3];
        }
        [llr, self.figure_colour(ev, s), self.appearance_llr(ev, s)]
    }
}

/// The explained world of a scorer as a scene: the support (if given), the placed
/// models and the moving one at the origin, with per node + 1 whether it is glass.
struct ScorerScene {
    scene: Scene,
    node_glass: Vec<bool>,
    /// glTF node + 1 of the support (0 when there is none).
    support_node: u32,
    /// Instances of the placed glass.
    placed_glass: Vec<usize>,
    /// Instance of the moving model.
    moved: usize,
}

fn scorer_scene(
    obs: &Observation,
    support: Option<f32>,
    placed: &[(&ObjectModel, Affine3A)],
    moving: &ObjectModel,
) -> ScorerScene {
    let mut scene = Scene::default();
    let mut node_glass = vec![false];
    let mut support_node = 0;
    if let Some(y) = support {
        let eye = Vec3::from(obs.camera.world_from_camera.translation);
        let at = Affine3A::from_translation(Vec3::new(eye.x, y, eye.z));
        support_node = scene.add_part(
            "support",
            support_mesh(),
            Material::opaque(Vec3::splat(0.5)),
            at,
        ) as u32
            + 1;
        node_glass.push(false);
    }
    let mut placed_glass = Vec::new();
    for (n, (m, pose)) in placed.iter().enumerate() {
        let i = scene.add_part(&format!("placed{n}"), m.mesh.clone(), material(m), *pose);
        node_glass.push(m.glass);
        if m.glass {
            placed_glass.push(i);
        }
    }
    let moved = scene.add_part(
        "moving",
        moving.mesh.clone(),
        material(moving),
        Affine3A::IDENTITY,
    );
    node_glass.push(moving.glass);
    ScorerScene {
        scene,
        node_glass,
        support_node,
        placed_glass,
        moved,
    }
}

/// One geometry image (depth, instance, normal) of `particle`, full frame.
pub(super) fn geometry_image(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    library: &crate::render::mesh_library::GpuMeshLibrary,
    bounds: &[(Vec3, Vec3)],
    particle: &ParticleScene,
    (w, h): (u32, u32),
) -> Result<GeometryImage, PerceptionError> {
    let batch = crate::render::GeometryBatch::new(
        gpu,
        kernels,
        library,
        bounds,
        std::slice::from_ref(particle),
        (w, h),
        Roi::full(w, h),
    )?;
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    batch.record(kernels, &mut enc);
    gpu.queue.submit([enc.finish()]);
    Ok(batch.targets[0].read(gpu)?.remove(0))
}

pub(super) fn material(m: &ObjectModel) -> Material {
    if m.glass {
        Material::glass(1.5)
    } else {
        Material::opaque(Vec3::splat(0.5))
    }
}
