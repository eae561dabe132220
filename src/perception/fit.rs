//! X(t) ~ P(X(t) | U, X, Z(t), C(t)): the observation fitted into the imagined world.
//!
//! The narrative's movable entities are imagined where the graph puts them (resting on
//! the support, or held in the robot's gripper in front of its camera) with the shapes
//! of their classes; each is then fitted into the data by a batched, coarse-to-fine
//! search over its pose and over the models its class leaves open. Every step renders
//! all its hypotheses through the hypothesis stage in one submission and scores each by
//! the log-likelihood ratio of the observation under "this object stands here" against
//! "only what is already explained stands here": the sensor's per-pixel depth mixture
//! (so a hole in the depth where glass stands is evidence for it) plus the colour's
//! figure-against-support ratio. Entities are explained in turn, largest first, each
//! joining the explained world the next is rendered into (explaining away, occlusion).

use super::PerceptionError;
use super::attention::{Attended, Particle, attention_map};
use super::evidence::{Evidence, Observation};
pub use super::explanation::{EmulationWeight, Explanation, Fitted, NotFound};
use super::fit_score::{FitScoreInputs, render_and_score};
use super::sensor::{PixelModel, PixelPrediction};
use crate::budget::{Bounds, Estimate, LinearCost};
use crate::imagination::shapes::cuboid;
use crate::render::GpuContext;
use crate::render::batch::ParticleScene;
use crate::render::geometry::{GeometryImage, GeometryKernels, Roi};
use crate::render::hypotheses::HypothesisStage;
use crate::render::layout::{GpuFitConstants, GpuFitPixel};
use crate::render::mesh_library::MeshLibrary;
use crate::scene::{Material, Mesh, Scene};
use glam::{Affine3A, Quat, Vec2, Vec3};
use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use rayon::prelude::*;

/// An object model the fit can place: a BOP model with what K says of its class.
#[derive(Clone, Debug)]
pub struct ObjectModel {
    /// BOP object id.
    pub obj_id: u32,
    /// Class label ("medium rinse fluid bottle").
    pub class: String,
    /// Class IRI.
    pub iri: String,
    /// Transparent (glass): the sensor often returns nothing or what is behind it.
    pub glass: bool,
    /// The mesh in metres, model frame (+Y up, resting on its lowest point).
    pub mesh: Mesh,
    /// Lowest y of the mesh.
    pub min_y: f32,
    /// Height, metres.
    pub height: f32,
    /// Largest horizontal distance of a vertex from the model's Y axis, metres.
    pub radius: f32,
    /// Whether turning about its up axis leaves it unchanged (a glass, not a mug).
    pub symmetric_about_up: bool,
}

impl ObjectModel {
    /// A model from BOP vertices (mm) and triangles.
    pub fn new(
        obj_id: u32,
        class: &str,
        iri: &str,
        glass: bool,
        mesh: Mesh,
        symmetric_about_up: bool,
    ) -> ObjectModel {
        let (lo, hi) = mesh.bounds();
        let radius = mesh
            .positions
            .iter()
            .map(|p| Vec2::new(p.x, p.z).length())
            .fold(0.0, f32::max);
        ObjectModel {
            obj_id,
            class: class.to_string(),
            iri: iri.to_string(),
            glass,
            mesh,
            min_y: lo.y,
            height: hi.y - lo.y,
            radius,
            symmetric_about_up,
        }
    }

    /// The pose of the model resting upright on the plane y = `support` with its axis
    /// at (x, z), turned by `yaw` about the vertical.
    pub fn resting(&self, support: f32, x: f32, z: f32, yaw: f32) -> Affine3A {
        Affine3A::from_rotation_translation(
            Quat::from_rotation_y(yaw),
            Vec3::new(x, support - self.min_y, z),
        )
    }
}

/// How an entity is placed in the imagined world.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Upright on the support surface.
    Resting,
    /// In the robot's gripper, in front of its camera.
    Held,
}

/// An entity of the narrative to find.
#[derive(Clone, Debug)]
pub struct Target {
    /// Its id in the scene graph (`mug_1`).
    pub entity: String,
    /// Its class label as the narrative names it.
    pub class: String,
    /// The models its class admits (indices into the fit's models): a "bottle" may be
    /// the large or the medium one.
    pub candidates: Vec<usize>,
    /// Where the graph puts it.
    pub placement: Placement,
    /// The height range of its support's class in K (renderer world y: the floor of a
    /// z-up world is y = 0), used where depth cannot measure it.
    pub support_heights: Option<(f32, f32)>,
    /// For an entity the imagination added, what it stands for ("the vessel of
    /// fluid_1"): the graphs the narrative leaves open differ in what fills it.
    pub stands_for: Option<String>,
    /// What the narrative's observing events say of it ([`super::attention`]).
    pub attended: Attended,
}

/// Which evidence the score uses (the ablations of the acceptance).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scoring {
    /// Sensor mixture on depth plus colour figure-ground.
    Full,
    /// Depth agreement only: +1 per pixel within 3 sigma, -1 otherwise, no mixture, no
    /// colour.
    DepthOnly,
}

/// Search settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitParams {
    /// Seed of the random refinement moves.
    pub seed: u64,
    /// Hypotheses per refinement step.
    pub refine_hypotheses: usize,
    /// Refinement steps (each halves the move radius).
    pub refine_steps: usize,
    /// Which evidence the score uses.
    pub scoring: Scoring,
    /// Whether the second round weighs each pixel's evidence by the attention
    /// ([`super::attention`]); false: every pixel alike (the ablation).
    pub attention: bool,
    /// The time and memory the fit of one image may be estimated to take before it
    /// starts ([`crate::budget`]); [`Bounds::NONE`] measures nothing.
    pub bounds: Bounds,
}

impl Default for FitParams {
    fn default() -> Self {
        FitParams {
            seed: 0,
            refine_hypotheses: 32,
            refine_steps: 3,
            scoring: Scoring::Full,
            attention: true,
            bounds: Bounds::NONE,
        }
    }
}

/// Fewest visible pixels, and least log-likelihood ratio, of a found entity.
const MIN_PIXELS: usize = 20;
const MIN_LLR: f64 = 10.0;
/// Weight of an outline pixel's edge term.
const OUTLINE_WEIGHT: f32 = 3.0;
/// A pixel's log-likelihood ratio is clamped: one pixel never decides a fit.
const PIXEL_LLR_CLAMP: f32 = 8.0;

/// The support's box: wide, thin, its top at y = 0.
fn support_mesh() -> Mesh {
    cuboid(Vec3::new(8.0, 0.02, 8.0))
        .transformed(Affine3A::from_translation(Vec3::new(0.0, -0.02, 0.0)))
}

/// The world explained so far (the support, if given, and the placed models, uploaded
/// once), rendered with one moving model whose pose hypotheses are scored as the fit
/// scores them (also the benchmark's view of the fit's inner loop).
pub struct PoseScorer<'a> {
    gpu: &'a GpuContext,
    kernels: &'a GeometryKernels,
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
        kernels: &'a GeometryKernels,
        obs: &Observation,
        support: Option<f32>,
        placed: &[(&ObjectModel, Affine3A)],
        moving: &ObjectModel,
    ) -> Result<PoseScorer<'a>, PerceptionError> {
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
            &library,
            &bounds,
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
        })
    }

    /// Weighs each image pixel's evidence by `attention` (full frame; empty: every
    /// pixel alike).
    pub fn set_attention(&mut self, attention: &[f32]) {
        self.attention = (!attention.is_empty()).then(|| attention.to_vec());
        self.inputs = None;
    }

    fn attention_at(&self, s: usize) -> f32 {
        self.attention.as_ref().map_or(1.0, |a| a[s])
    }

    /// (log-likelihood ratio, visible pixels) of each pose, in order, scored on the GPU.
    /// Poses are batched by where they project (cells of 64 pixels), so each
    /// submission's region of interest stays near its objects. `obs` and `ev` are the
    /// scorer's observation and its evidence.
    pub fn score(
        &mut self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        poses: &[Affine3A],
    ) -> Result<Vec<(f64, usize)>, PerceptionError> {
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
                .map(|[llr, visible]| (llr as f64 * area, visible as usize * area as usize))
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
    ) -> Result<Vec<(f64, usize)>, PerceptionError> {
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
        mut batch: impl FnMut(&mut Self, &[Affine3A], Roi) -> Result<Vec<(f64, usize)>, PerceptionError>,
    ) -> Result<Vec<(f64, usize)>, PerceptionError> {
        let mut groups: std::collections::BTreeMap<(i32, i32), Vec<usize>> = Default::default();
        for (i, p) in poses.iter().enumerate() {
            let c = obs
                .project(Vec3::from(p.translation))
                .map(|q| ((q.x / 64.0).floor() as i32, (q.y / 64.0).floor() as i32))
                .unwrap_or((i32::MIN, 0));
            groups.entry(c).or_default().push(i);
        }
        let mut out = vec![(0.0, 0); poses.len()];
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
    ) -> (f64, usize) {
        let (mut llr, mut visible) = (0.0f64, 0usize);
        self.for_each_pixel_term(obs, ev, scoring, img, roi, |_, term, outline| {
            visible += 1;
            llr += term as f64 + outline as f64;
        });
        let area = (roi.step * roi.step) as usize;
        (llr * area as f64, visible * area)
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
                let term = self.pixel_llr(obs, ev, scoring, s, img.depth[t]);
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
                f(s, term * a, edge * a);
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
        let model = PixelModel::default();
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
            llr_clamp: PIXEL_LLR_CLAMP,
            pad1: [0.0; 3],
        };
        (pixels, constants)
    }

    /// The Gestalt term of one outline pixel: an object's outline lies on an edge of the
    /// image (+3 on one, falling to -3 at 4 pixels or more; half for glass, whose
    /// outline shows only as faint refraction).
    fn outline_llr(&self, distance: f32) -> f32 {
        let e = OUTLINE_WEIGHT * (1.0 - 0.5 * distance.min(4.0));
        if self.moved_glass { 0.5 * e } else { e }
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

    /// Colour evidence at pixel s: only where the explained world shows the support (a
    /// pixel already explained by another object says nothing of this one's colour).
    fn colour_llr(&self, ev: &Evidence, s: usize) -> f32 {
        let bg_id = self.background.instance[s];
        if bg_id != self.support_node && bg_id != 0 {
            return 0.0;
        }
        let c = ev.colour_llr[s];
        // Glass shows the support through it about half of the time.
        if self.moved_glass {
            (0.5 + 0.5 * c.exp()).ln()
        } else {
            c
        }
    }

    /// log P(observed pixel s | the moving entity's surface at depth d) - log P(observed
    /// pixel s | the explained world there).
    fn pixel_llr(
        &self,
        obs: &Observation,
        ev: &Evidence,
        scoring: Scoring,
        s: usize,
        d: f32,
    ) -> f32 {
        let mut llr = 0.0f32;
        if let Some(depth) = &obs.depth {
            let o = depth[s] as f64;
            if scoring == Scoring::DepthOnly {
                let sigma = 0.003 + 0.0014 * (d as f64).powi(2);
                return if o > 0.0 && (o - d as f64).abs() < 3.0 * sigma + 0.005 {
                    1.0
                } else {
                    -1.0
                };
            }
            let model = PixelModel::default();
            let (ll_bg, behind) = self.background_likelihood(&model, ev, s, o);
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
            llr += ((ll - ll_bg) as f32).clamp(-PIXEL_LLR_CLAMP, PIXEL_LLR_CLAMP);
        } else if scoring == Scoring::DepthOnly {
            return 0.0;
        }
        llr + self.colour_llr(ev, s)
    }
}

/// One geometry image (depth, instance, normal) of `particle`, full frame.
fn geometry_image(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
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

fn material(m: &ObjectModel) -> Material {
    if m.glass {
        Material::glass(1.5)
    } else {
        Material::opaque(Vec3::splat(0.5))
    }
}

/// A uniform draw in [0, 1).
fn unit(rng: &mut ChaCha8Rng) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}

/// A pose hypothesis in the search's own coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PoseParams {
    /// Resting: (x, z) of the axis on the support; held: the model origin in the world.
    position: Vec3,
    yaw: f32,
}

impl PoseParams {
    fn pose(&self, m: &ObjectModel, placement: Placement, support: f32) -> Affine3A {
        match placement {
            Placement::Resting => m.resting(support, self.position.x, self.position.z, self.yaw),
            Placement::Held => {
                Affine3A::from_rotation_translation(Quat::from_rotation_y(self.yaw), self.position)
            }
        }
    }
}

/// Where the entity may stand, from the figure blobs: for a resting object, the points
/// of the support below each blob's pixels (sampled), pushed back by its radius; for a
/// held one, points along each blob's middle ray at its depth.
fn candidate_positions(
    obs: &Observation,
    ev: &Evidence,
    m: &ObjectModel,
    placement: Placement,
    support: f32,
) -> Vec<Vec3> {
    let eye = Vec3::from(obs.camera.world_from_camera.translation);
    let mut out: Vec<Vec3> = Vec::new();
    let mut push = |p: Vec3, min_gap: f32| {
        if p.is_finite() && out.iter().all(|q| (*q - p).length() > min_gap) {
            out.push(p);
        }
    };
    if placement == Placement::Resting {
        // Every 4th figure pixel (rows and columns) says where the object's surface is:
        // its 3D point where depth returned one above the support, else where its ray
        // meets the object's mid-height plane, and for a glass model at a hole in the
        // support's returns also the plane at a tenth of its height (its foot: a figure
        // that is only the glass's lower part, where it hides the support's returns, put
        // every mid-height guess too near the camera). The axis lies half a radius
        // behind the surface.
        let (mid, foot) = (support + 0.5 * m.height, support + 0.1 * m.height);
        for i in 0..obs.width * obs.height {
            if !ev.figure[i]
                || !(i / obs.width).is_multiple_of(4)
                || !(i % obs.width).is_multiple_of(4)
            {
                continue;
            }
            let seen = obs
                .depth
                .as_ref()
                .map(|d| d[i])
                .filter(|&z| z > 0.0)
                .map(|z| obs.world_point(i, z))
                .filter(|p| p.y > support + 0.01 && p.y < support + m.height + 0.02);
            // For an opaque model a hole is a dropout at an edge, not its foot.
            let hole = m.glass && obs.depth.as_ref().is_some_and(|d| d[i] <= 0.0) && ev.support[i];
            let planes: &[f32] = if hole { &[mid, foot] } else { &[mid] };
            let points: Vec<Vec3> = match seen {
                Some(p) => vec![p],
                None => planes
                    .iter()
                    .filter_map(|&y| obs.plane_depth(i, y).map(|z| obs.world_point(i, z)))
                    .collect(),
            };
            for p in points {
                let away = Vec3::new(p.x - eye.x, 0.0, p.z - eye.z).normalize_or_zero();
                push(p + away * 0.5 * m.radius, 0.5 * m.radius.max(0.02));
            }
        }
        return out;
    }
    for blob in &ev.blobs {
        let dir = obs
            .camera
            .world_from_camera
            .transform_vector3(obs.ray(blob.centroid.x, blob.centroid.y));
        let depths: Vec<f32> = match blob.depth {
            Some(d) if d < 1.2 => vec![d + m.radius],
            _ => vec![0.4, 0.5, 0.6],
        };
        for z in depths {
            let c = eye + dir * z;
            push(Vec3::new(c.x, c.y - m.min_y - 0.5 * m.height, c.z), 0.01);
        }
    }
    out
}

/// One local optimum of a model's fit.
#[derive(Clone, Copy, Debug)]
struct FitOption {
    pose: PoseParams,
    llr: f64,
    visible: usize,
    /// Refinement steps that improved it by more than one log unit.
    effort: usize,
    /// Spread of the near-best moves of its last step: position (m), yaw (degrees).
    spread: (f32, f32),
}

/// A model's fit in one explained world: its options and the hypotheses it cost.
struct ModelFit {
    options: Vec<FitOption>,
    hypotheses: usize,
}

/// The first hypotheses of a model: its candidate positions, each at four headings (one
/// for a model symmetric about up).
fn start_hypotheses(
    obs: &Observation,
    ev: &Evidence,
    m: &ObjectModel,
    placement: Placement,
    support: f32,
) -> Vec<PoseParams> {
    let headings: Vec<f32> = if m.symmetric_about_up {
        vec![0.0]
    } else {
        (0..4)
            .map(|i| i as f32 * std::f32::consts::FRAC_PI_2)
            .collect()
    };
    candidate_positions(obs, ev, m, placement, support)
        .into_iter()
        .flat_map(|p| {
            headings
                .iter()
                .map(move |&yaw| PoseParams { position: p, yaw })
        })
        .collect()
}

/// How many distinct places of a model (and of a target, over its models) the fit keeps
/// to refine: each a different explanation.
const DISTINCT_PLACES: usize = 6;

/// The best scored hypotheses (at most six) at distinct places, a model radius apart:
/// each a different explanation.
fn distinct_best(
    mut all: Vec<(PoseParams, (f64, usize))>,
    radius: f32,
) -> Vec<(PoseParams, (f64, usize))> {
    all.sort_by(|a, b| b.1.0.total_cmp(&a.1.0));
    let mut picked: Vec<(PoseParams, (f64, usize))> = Vec::new();
    for h in all.into_iter().filter(|h| h.1.0.is_finite()) {
        if picked.len() >= DISTINCT_PLACES {
            break;
        }
        if picked
            .iter()
            .all(|q| (q.0.position - h.0.position).length() > radius.max(0.02))
        {
            picked.push(h);
        }
    }
    picked
}

/// Fits one model into the observation: coarse hypotheses at every candidate position
/// and a few headings (or the given `starts`), then from the best distinct ones
/// `refine_steps` steps of random moves with a radius that halves each step. Returns
/// the refined options, best first.
#[allow(clippy::too_many_arguments)]
fn fit_model(
    stage: &mut PoseScorer,
    obs: &Observation,
    ev: &Evidence,
    m: &ObjectModel,
    placement: Placement,
    support: f32,
    placed: &[(&ObjectModel, Affine3A)],
    starts: Option<&[PoseParams]>,
    params: &FitParams,
    seed: u64,
) -> Result<ModelFit, PerceptionError> {
    let collides = |p: &PoseParams| overlaps_placed(m, p, placement, placed);
    let mut rendered = 0;
    let mut evaluate = |stage: &mut PoseScorer,
                        hyps: &[PoseParams]|
     -> Result<Vec<(f64, usize)>, PerceptionError> {
        let poses: Vec<Affine3A> = hyps.iter().map(|h| h.pose(m, placement, support)).collect();
        rendered += poses.len();
        let mut s = stage.score(obs, ev, params.scoring, &poses)?;
        for (x, h) in s.iter_mut().zip(hyps) {
            if collides(h) || x.1 < MIN_PIXELS {
                x.0 = f64::NEG_INFINITY;
            }
        }
        Ok(s)
    };
    let seeds: Vec<(PoseParams, (f64, usize))> = match starts {
        Some(st) => {
            // Given starts are alternatives of one explanation: refine the best.
            let s = evaluate(stage, st)?;
            let best = (0..st.len()).max_by(|&a, &b| s[a].0.total_cmp(&s[b].0));
            best.map(|b| vec![(st[b], s[b])]).unwrap_or_default()
        }
        None => {
            let hyps = start_hypotheses(obs, ev, m, placement, support);
            let s = evaluate(stage, &hyps)?;
            distinct_best(hyps.into_iter().zip(s).collect(), m.radius)
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut options = Vec::new();
    for (start, start_score) in seeds {
        if !start_score.0.is_finite() {
            continue;
        }
        let (mut cur, mut cur_score, mut effort) = (start, start_score, 0);
        let mut spread = (0.0, 0.0);
        for step in 0..params.refine_steps {
            let moves = refine_moves(&mut rng, cur, m, placement, step, params.refine_hypotheses);
            let s = evaluate(stage, &moves)?;
            let top = (0..moves.len())
                .max_by(|&a, &b| s[a].0.total_cmp(&s[b].0))
                .unwrap_or(0);
            spread = near_best_spread(&moves, &s, top);
            if s[top].0 > cur_score.0 + 1.0 {
                effort += 1;
            }
            if s[top].0 >= cur_score.0 {
                cur = moves[top];
                cur_score = s[top];
            }
        }
        options.push(FitOption {
            pose: cur,
            llr: cur_score.0,
            visible: cur_score.1,
            effort,
            spread,
        });
    }
    options.sort_by(|a, b| b.llr.total_cmp(&a.llr));
    Ok(ModelFit {
        options,
        hypotheses: rendered,
    })
}

/// `k` random moves around `cur` (itself first) for refinement step `step`: within a
/// disc of 2 cm / 2^step on the support (and as much up or down when held), turned by up
/// to 34 degrees / 2^step; the first step also tries the heading turned half way round
/// (a mug's handle may hide behind it).
fn refine_moves(
    rng: &mut ChaCha8Rng,
    cur: PoseParams,
    m: &ObjectModel,
    placement: Placement,
    step: usize,
    k: usize,
) -> Vec<PoseParams> {
    let radius = 0.02 / (1 << step) as f32;
    let turn = if m.symmetric_about_up {
        0.0
    } else {
        0.6 / (1 << step) as f32
    };
    let mut moves = vec![cur];
    while moves.len() < k {
        let (a, r) = (unit(rng) * std::f32::consts::TAU, radius * unit(rng).sqrt());
        let mut p = cur;
        p.position.x += r * a.cos();
        p.position.z += r * a.sin();
        if placement == Placement::Held {
            p.position.y += radius * (2.0 * unit(rng) - 1.0);
        }
        p.yaw += turn * (2.0 * unit(rng) - 1.0);
        if step == 0 && !m.symmetric_about_up && moves.len() % 4 == 0 {
            p.yaw += std::f32::consts::PI;
        }
        moves.push(p);
    }
    moves
}

/// Standard deviation of position (m) and yaw (degrees) of the moves within 3 log units
/// of the best one (`top`): how well the data pins the pose down.
fn near_best_spread(moves: &[PoseParams], s: &[(f64, usize)], top: usize) -> (f32, f32) {
    let good: Vec<&PoseParams> = (0..moves.len())
        .filter(|&i| s[i].0 > s[top].0 - 3.0)
        .map(|i| &moves[i])
        .collect();
    let n = good.len().max(1) as f32;
    let mean = good.iter().map(|p| p.position).sum::<Vec3>() / n;
    let sd = (good
        .iter()
        .map(|p| (p.position - mean).length_squared())
        .sum::<f32>()
        / n)
        .sqrt();
    let yaw_sd = (good
        .iter()
        .map(|p| (p.yaw - moves[top].yaw).powi(2))
        .sum::<f32>()
        / n)
        .sqrt();
    (sd, yaw_sd.to_degrees())
}

/// A target's options in the world with nothing else explained: (model, option).
type TargetOptions = Vec<(usize, FitOption)>;

/// The assignment of options to targets (or none) that maximises the summed
/// log-likelihood ratio with no two resting objects standing in each other: first over
/// what the narrative states, then over what the imagination adds, given that (an
/// imagined vessel explains what the stated entities leave). Each option's ratio was
/// earned alone, so two neighbours both earn the pixels they share: in one search an
/// imagined vessel standing where the stated glass bottle is, and the bottle pushed
/// beside it, outscored the bottle where it is.
fn best_assignment(
    order: &[&Target],
    options: &[TargetOptions],
    models: &[ObjectModel],
    support: f32,
) -> Vec<Option<usize>> {
    // Beyond any image's log-likelihood ratio.
    const KEPT: f64 = 1e12;
    let imagined = |i: usize| order[i].stands_for.is_some();
    let stated_only: Vec<TargetOptions> = (0..order.len())
        .map(|i| {
            if imagined(i) {
                Vec::new()
            } else {
                options[i].clone()
            }
        })
        .collect();
    let stated = joint_assignment(order, &stated_only, models, support);
    let given: Vec<TargetOptions> = (0..order.len())
        .map(|i| match (imagined(i), stated[i]) {
            (true, _) => options[i].clone(),
            // Fixed: weighed so that no imagined entity can take its place.
            (false, Some(c)) => {
                let (m, mut o) = options[i][c];
                o.llr += KEPT;
                vec![(m, o)]
            }
            (false, None) => Vec::new(),
        })
        .collect();
    let with_imagined = joint_assignment(order, &given, models, support);
    (0..order.len())
        .map(|i| {
            if imagined(i) {
                with_imagined[i]
            } else {
                stated[i]
            }
        })
        .collect()
}

/// The assignment of `options` to targets (or none) that maximises the summed
/// log-likelihood ratio with no two resting objects standing in each other.
fn joint_assignment(
    order: &[&Target],
    options: &[TargetOptions],
    models: &[ObjectModel],
    support: f32,
) -> Vec<Option<usize>> {
    fn search(
        i: usize,
        chosen: &mut Vec<Option<usize>>,
        total: f64,
        best: &mut (f64, Vec<Option<usize>>),
        ctx: &(&[&Target], &[TargetOptions], &[ObjectModel], f32),
    ) {
        let (order, options, models, support) = *ctx;
        if i == order.len() {
            if total > best.0 {
                *best = (total, chosen.clone());
            }
            return;
        }
        // Bound: even the best option of every remaining target cannot win.
        let rest: f64 = options[i..]
            .iter()
            .map(|o| o.iter().map(|x| x.1.llr.max(0.0)).fold(0.0, f64::max))
            .sum();
        if total + rest <= best.0 {
            return;
        }
        for (n, (mi, opt)) in options[i].iter().enumerate() {
            let m = &models[*mi];
            let here = opt.pose.pose(m, order[i].placement, support);
            let clash = chosen.iter().enumerate().any(|(j, c)| {
                c.is_some_and(|c| {
                    let (mj, oj) = &options[j][c];
                    let there = oj.pose.pose(&models[*mj], order[j].placement, support);
                    let d = Vec3::from(here.translation) - Vec3::from(there.translation);
                    let both_rest = order[i].placement == Placement::Resting
                        && order[j].placement == Placement::Resting;
                    let gap = if both_rest {
                        Vec2::new(d.x, d.z).length()
                    } else {
                        d.length()
                    };
                    gap < 0.6 * (m.radius + models[*mj].radius)
                })
            });
            if clash || opt.llr < MIN_LLR {
                continue;
            }
            chosen.push(Some(n));
            search(i + 1, chosen, total + opt.llr, best, ctx);
            chosen.pop();
        }
        chosen.push(None);
        search(i + 1, chosen, total, best, ctx);
        chosen.pop();
    }
    let mut best = (f64::NEG_INFINITY, vec![None; order.len()]);
    search(
        0,
        &mut Vec::new(),
        0.0,
        &mut best,
        &(order, options, models, support),
    );
    best.1
}

/// The order targets are explained in (each refined in the world of those before it):
/// held first (the gripper's pose is known), then what the narrative states before what
/// the imagination adds (an imagined vessel explains what the stated entities leave),
/// each largest first; an imagined entity's candidates range from a vial to a tray, so
/// its size is that of its smallest. Targets with no model are left out.
pub fn explanation_order<'t>(targets: &'t [Target], models: &[ObjectModel]) -> Vec<&'t Target> {
    let mut order: Vec<&Target> = targets
        .iter()
        .filter(|t| !t.candidates.is_empty())
        .collect();
    let size = |t: &Target| {
        let held = (t.placement == Placement::Held) as u8;
        let stated = t.stands_for.is_none() as u8;
        let volume = t
            .candidates
            .iter()
            .map(|&c| (models[c].radius * models[c].height * 1e6) as u64)
            .min()
            .unwrap_or(0);
        (held, stated, volume)
    };
    order.sort_by_key(|t| std::cmp::Reverse(size(t)));
    order
}

/// Explains the observation `obs` (with its figure-ground `ev`) by the entities
/// `targets`, each one of its candidate `models`: every target is first fitted alone
/// (its best few distinct explanations), the assignment of explanations to targets with
/// the highest joint likelihood ratio and no two objects in one place is chosen, and
/// each chosen pose is then refined in the world of those explained before it, largest
/// first, so that what hides part of it is known.
pub fn explain_observation(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
    obs: &Observation,
    ev: &Evidence,
    targets: &[Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<Explanation, PerceptionError> {
    check_fit_memory(obs.width * obs.height, targets, models, params)?;
    let order = explanation_order(targets, models);
    let mut stages = first_round_scorers(gpu, kernels, obs, ev, &order, models, params)?;
    let mut total = 0;
    let (support, how) = match ev.support_height {
        Some(y) => (y, "the depth's dominant horizontal plane".to_string()),
        None => {
            let (y, n) = support_from_objects(&mut stages, obs, ev, &order, models, params)?;
            total += n;
            (y, "the height at which the narrative's objects, standing on it, best explain the image (no depth)".to_string())
        }
    };
    let first = first_round(&mut stages, obs, ev, &order, models, support, params)?;
    total += first.hypotheses;
    let options = first.options;
    let attention = if params.attention {
        first_round_attention(&mut stages, obs, ev, &order, &options, models, support)?
    } else {
        Vec::new()
    };
    let chosen = best_assignment(&order, &options, models, support);
    let mut not_found: Vec<NotFound> = targets
        .iter()
        .filter(|t| t.candidates.is_empty())
        .map(|t| NotFound {
            entity: t.entity.clone(),
            reason: format!("no model of the class '{}' to look for", t.class),
        })
        .collect();
    let nothing_placed = ExplainedWorld {
        obs,
        ev,
        support,
        placed: &[],
        attention: &attention,
    };
    let (found, hypotheses) = second_rounds(
        (gpu, kernels),
        &nothing_placed,
        &order,
        (&options, &chosen),
        models,
        params,
        &mut not_found,
    )?;
    let found = drop_slivers(
        (gpu, kernels),
        (obs, ev, support),
        found,
        &order,
        models,
        &mut not_found,
    )?;
    Ok(Explanation {
        support: (support, how),
        found,
        not_found,
        hypotheses: total + hypotheses,
        emulations: Vec::new(),
        attention,
    })
}

/// One scorer per target and model for the first round (nothing explained yet), reused
/// across the support heights tried without depth. Where `params` bounds the fit, the
/// first scorer built measures the device's speed and the whole fit's estimate is
/// checked before the others are built.
fn first_round_scorers<'a>(
    gpu: &'a GpuContext,
    kernels: &'a GeometryKernels,
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<Vec<Vec<PoseScorer<'a>>>, PerceptionError> {
    let mut measured = !params.bounds.max_seconds.is_finite();
    let mut out = Vec::with_capacity(order.len());
    for t in order {
        let mut row = Vec::with_capacity(t.candidates.len());
        for &c in &t.candidates {
            let started = std::time::Instant::now();
            let mut scorer =
                PoseScorer::new(gpu, kernels, obs, ev.support_height, &[], &models[c])?;
            if !measured {
                let build = started.elapsed().as_secs_f64();
                let cost = measure_scoring(&mut scorer, obs, ev, t, &models[c], params)?;
                let estimate = fit_estimate(obs, ev, order, models, params, (build, cost));
                crate::budget::check("the fit of this image", &estimate, &params.bounds)?;
                measured = true;
            }
            row.push(scorer);
        }
        out.push(row);
    }
    Ok(out)
}

/// The price of one scoring submission on this device, from `scorer` timed on a batch
/// of one and of up to 64 of its model's start hypotheses, each the faster of two runs
/// (after one untimed scoring that prepares the scorer's inputs, as the fit's first
/// would). Scoring is pure: the
/// fit's results do not change.
fn measure_scoring(
    scorer: &mut PoseScorer,
    obs: &Observation,
    ev: &Evidence,
    t: &Target,
    m: &ObjectModel,
    params: &FitParams,
) -> Result<LinearCost, PerceptionError> {
    let support = planning_support(obs, ev, std::slice::from_ref(&t));
    let poses: Vec<Affine3A> = start_hypotheses(obs, ev, m, t.placement, support)
        .iter()
        .take(64)
        .map(|h| h.pose(m, t.placement, support))
        .collect();
    let Some(first) = poses.first() else {
        return Ok(LinearCost {
            fixed: 0.0,
            per_item: 0.0,
        });
    };
    // The faster of two runs: a 2-core machine's other work only ever slows one down.
    let mut timed = |poses: &[Affine3A]| -> Result<(usize, f64), PerceptionError> {
        let mut best = f64::INFINITY;
        for _ in 0..2 {
            let started = std::time::Instant::now();
            scorer.score(obs, ev, params.scoring, poses)?;
            best = best.min(started.elapsed().as_secs_f64());
        }
        Ok((poses.len(), best))
    };
    timed(std::slice::from_ref(first))?;
    let one = timed(std::slice::from_ref(first))?;
    let many = timed(&poses)?;
    Ok(LinearCost::from_runs(one, many))
}

/// The support height hypotheses are counted at before it is known: the depth's plane,
/// else the middle of the range searched without depth.
fn planning_support(obs: &Observation, ev: &Evidence, order: &[&Target]) -> f32 {
    ev.support_height.unwrap_or_else(|| {
        let (lo, hi) = support_range(obs, order);
        0.5 * (lo + hi)
    })
}

/// The heights the support is searched within without depth: the range K gives the
/// support's class, else 0.3 to 1.1 m below the camera.
fn support_range(obs: &Observation, order: &[&Target]) -> (f32, f32) {
    let eye_y = obs.camera.world_from_camera.translation.y;
    order
        .iter()
        .find_map(|t| t.support_heights)
        .filter(|(lo, hi)| lo <= hi && *hi < eye_y)
        .unwrap_or((eye_y - 1.1, eye_y - 0.3))
}

/// The coarse heights, 5 cm apart, the support search tries first.
fn coarse_support_heights((lo, hi): (f32, f32)) -> Vec<f32> {
    let coarse = ((hi - lo) / 0.05).ceil().max(1.0) as usize;
    (0..=coarse)
        .map(|i| lo + (hi - lo) * i as f32 / coarse as f32)
        .collect()
}

/// The work the fit of an image plans, at most: the scorers it builds and the size of
/// every scoring submission (first round, the support search without depth, attention,
/// second round, the sliver check), as [`explain_observation`] runs them.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedFit {
    /// Scorers built (each uploads its world and renders its background).
    pub scorers: usize,
    /// Hypotheses of each submission (scorings and silhouettes).
    pub batches: Vec<usize>,
    /// Hypotheses scored, what [`Explanation::hypotheses`] counts.
    pub scored: usize,
}

/// The most work [`explain_observation`] of `targets` in `obs` does; the time estimate
/// counts it.
pub fn planned_fit(
    obs: &Observation,
    ev: &Evidence,
    targets: &[Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> PlannedFit {
    plan_in_order(obs, ev, &explanation_order(targets, models), models, params)
}

fn plan_in_order(
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> PlannedFit {
    let k = params.refine_hypotheses;
    let mut plan = PlannedFit {
        scorers: 0,
        batches: Vec::new(),
        scored: 0,
    };
    for t in order {
        for &c in &t.candidates {
            let m = &models[c];
            let start = |y: f32| start_hypotheses(obs, ev, m, t.placement, y).len();
            let scored = [
                start_batches(obs, ev, order, start),
                vec![k; DISTINCT_PLACES * params.refine_steps],
                vec![if m.symmetric_about_up { 1 } else { 12 }],
                vec![k; params.refine_steps.min(2)],
            ]
            .concat();
            plan.scored += scored.iter().sum::<usize>();
            plan.batches.extend(scored);
            // The attention's silhouettes of the target's places.
            plan.batches.push(DISTINCT_PLACES);
            plan.scorers += 2;
        }
        // The sliver check's silhouette.
        plan.scorers += 1;
        plan.batches.push(1);
    }
    plan
}

/// The start hypotheses' submissions of one model, `start(y)` of them at support height
/// `y`: once at the depth's plane; without depth, at every height the support search
/// tries ([`support_from_objects`]: its coarse heights, then four more about the best,
/// counted at the largest coarse count) and once more at the height it chose.
fn start_batches(
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    start: impl Fn(f32) -> usize,
) -> Vec<usize> {
    let searched =
        ev.support_height.is_none() && order.iter().any(|t| t.placement == Placement::Resting);
    if !searched {
        return vec![start(planning_support(obs, ev, order))];
    }
    let mut out: Vec<usize> = coarse_support_heights(support_range(obs, order))
        .into_iter()
        .map(start)
        .collect();
    let most = out.iter().copied().max().unwrap_or(0);
    out.extend([most; 5]);
    out
}

/// The fit's time (from the first scorer's build seconds and the measured submission
/// cost) and memory (the observation and evidence, every first-round scorer's full-frame
/// layers alive at once, and one more).
fn fit_estimate(
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
    (build, cost): (f64, LinearCost),
) -> Estimate {
    let plan = plan_in_order(obs, ev, order, models, params);
    let hypotheses: usize = plan.batches.iter().sum();
    Estimate {
        seconds: plan.scorers as f64 * build + cost.seconds(&plan.batches),
        bytes: fit_bytes(obs.width * obs.height, order),
        basis: format!(
            "at most {hypotheses} hypotheses in {} submissions and {} scorers; measured here, a scorer takes {build:.2} s to build and a submission {:.3} s + {:.2} ms per hypothesis",
            plan.batches.len(),
            plan.scorers,
            cost.fixed,
            cost.per_item * 1e3
        ),
    }
}

/// Bytes a pixel of the observation and its evidence takes (colour, depth, the
/// figure-ground maps and the edge and region kernels' intermediates).
const OBSERVATION_BYTES_PER_PIXEL: usize = size_of::<Vec3>() * 3 + size_of::<f32>() * 8 + 4;

/// The memory the fit of an image of `pixels` takes for the targets of `order`: the
/// observation and evidence, and every first-round scorer alive at once with one more.
pub(crate) fn fit_bytes(pixels: usize, order: &[&Target]) -> u64 {
    let scorers: usize = order.iter().map(|t| t.candidates.len()).sum::<usize>() + 1;
    (pixels * (OBSERVATION_BYTES_PER_PIXEL + scorers * PoseScorer::BYTES_PER_PIXEL)) as u64
}

/// Refuses the fit of an image of `pixels` for `targets` whose memory estimate is past
/// `params.bounds`, before the evidence is computed.
pub fn check_fit_memory(
    pixels: usize,
    targets: &[Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<(), PerceptionError> {
    let order = explanation_order(targets, models);
    let scorers: usize = order.iter().map(|t| t.candidates.len()).sum();
    let estimate = Estimate {
        seconds: 0.0,
        bytes: fit_bytes(pixels, &order),
        basis: format!(
            "{pixels} pixels, {scorers} first-round scorers at {} bytes a pixel each",
            PoseScorer::BYTES_PER_PIXEL
        ),
    };
    Ok(crate::budget::check(
        "the fit of this image",
        &estimate,
        &params.bounds,
    )?)
}

/// The second rounds of the targets in `order`, each at the place the assignment
/// `chosen` gave it among its first-round `options`, in `world` with those found before
/// it placed: what was found and the hypotheses it cost; what was not goes to `not_found`
/// with the reason.
fn second_rounds(
    (gpu, kernels): (&GpuContext, &GeometryKernels),
    world: &ExplainedWorld,
    order: &[&Target],
    (options, chosen): (&[TargetOptions], &[Option<usize>]),
    models: &[ObjectModel],
    params: &FitParams,
    not_found: &mut Vec<NotFound>,
) -> Result<(Vec<Fitted>, usize), PerceptionError> {
    let mut placed: Vec<(usize, Affine3A)> = Vec::new();
    let mut found = Vec::new();
    let mut total = 0;
    for (n, t) in order.iter().enumerate() {
        let Some(pick) = chosen[n] else {
            let best = options[n]
                .first()
                .map(|o| o.1.llr)
                .unwrap_or(f64::NEG_INFINITY);
            not_found.push(NotFound {
                entity: t.entity.clone(),
                reason: format!(
                    "no figure where the graph expects the {}: no place left for it explains the data better than the world without it (its best fit alone: log-likelihood ratio {best:.1})",
                    t.class
                ),
            });
            continue;
        };
        let placed_models: Vec<(&ObjectModel, Affine3A)> =
            placed.iter().map(|&(i, p)| (&models[i], p)).collect();
        let world = ExplainedWorld {
            placed: &placed_models,
            ..*world
        };
        let (fitted, hypotheses) =
            second_round(gpu, kernels, &world, t, options[n][pick], models, params, n)?;
        total += hypotheses;
        let Some(fitted) = fitted else {
            not_found.push(NotFound {
                entity: t.entity.clone(),
                reason: format!(
                    "no figure where the graph expects the {}: seen among what was explained before it, no place for it explains the data better than the world without it (alone it had a log-likelihood ratio of {:.1})",
                    t.class,
                    options[n][pick].1.llr
                ),
            });
            continue;
        };
        placed.push((fitted.model, fitted.world_from_object));
        found.push(fitted);
    }
    Ok((found, total))
}

/// The attention of the second round, from the first round's particles (every
/// target's distinct places, their silhouettes rendered by the target's own scorers, one
/// submission per model) and
/// the support's region where the robot looks at it; empty (every pixel alike) when the
/// narrative says nothing of looking.
fn first_round_attention(
    stages: &mut [Vec<PoseScorer>],
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    options: &[TargetOptions],
    models: &[ObjectModel],
    support: f32,
) -> Result<Vec<f32>, PerceptionError> {
    if order.iter().all(|t| t.attended == Attended::Unstated) {
        return Ok(Vec::new());
    }
    let looked_region: Option<Vec<bool>> = order
        .iter()
        .any(|t| t.attended == Attended::OnLooked)
        .then(|| {
            (0..ev.support.len())
                .map(|i| ev.support[i] || ev.figure[i])
                .collect()
        });
    let mut particles = Vec::new();
    for (n, t) in order.iter().enumerate() {
        // One submission per model of the target: its places' silhouettes together.
        for (k, &c) in t.candidates.iter().enumerate() {
            let poses: Vec<Affine3A> = options[n]
                .iter()
                .filter(|(m, _)| *m == c)
                .map(|(_, o)| o.pose.pose(&models[c], t.placement, support))
                .collect();
            if poses.is_empty() {
                continue;
            }
            for covers in stages[n][k].silhouettes(obs, &poses)? {
                particles.push(Particle {
                    target: n,
                    looked: t.attended == Attended::Looked,
                    covers,
                });
            }
        }
    }
    Ok(attention_map(
        obs.width * obs.height,
        looked_region.as_deref(),
        &particles,
    ))
}

/// Per image pixel, the log-likelihood ratio the explanation's objects earn there, each
/// in the world of those explained before it (as the fit scored it): positive where the
/// data is better explained with the object than without it. 0 where none is seen.
pub fn evidence_map(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
    obs: &Observation,
    ev: &Evidence,
    ex: &Explanation,
    models: &[ObjectModel],
    scoring: Scoring,
) -> Result<Vec<f32>, PerceptionError> {
    let mut map = vec![0.0f32; obs.width * obs.height];
    let mut placed: Vec<(&ObjectModel, Affine3A)> = Vec::new();
    for f in &ex.found {
        let m = &models[f.model];
        let mut scorer = PoseScorer::new(gpu, kernels, obs, ev.support_height, &placed, m)?;
        scorer.set_attention(&ex.attention);
        let pixels = scorer.pixel_evidence(obs, ev, scoring, f.world_from_object)?;
        for (a, b) in map.iter_mut().zip(pixels) {
            if b != 0.0 {
                *a = b;
            }
        }
        placed.push((m, f.world_from_object));
    }
    Ok(map)
}

/// The least share of a figure region (a connected part of the figure) that the found
/// entities must explain together for one of them lying in it to count as found: an
/// entity covering a sliver of a larger figure (a fork fitted into an unmentioned bowl)
/// explains a part of something else, not itself.
pub const MIN_FIGURE_SHARE: f64 = 0.25;

/// The connected parts (4-neighbours) of `figure`: per pixel its part's number + 1 (0:
/// not figure), and each part's size.
pub fn figure_parts(figure: &[bool], width: usize) -> (Vec<u32>, Vec<usize>) {
    let mut label = vec![0u32; figure.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..figure.len() {
        if !figure[start] || label[start] != 0 {
            continue;
        }
        sizes.push(0);
        let id = sizes.len() as u32;
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            sizes[id as usize - 1] += 1;
            let (x, y) = (i % width, i / width);
            let near = [
                (x > 0).then(|| i - 1),
                (x + 1 < width).then(|| i + 1),
                (y > 0).then(|| i - width),
                (i + width < figure.len()).then(|| i + width),
            ];
            for j in near.into_iter().flatten() {
                if figure[j] && label[j] == 0 {
                    label[j] = id;
                    stack.push(j);
                }
            }
        }
    }
    (label, sizes)
}

/// The found entities less those that explain only a sliver of the figure they lie in
/// (below [`MIN_FIGURE_SHARE`] of its main part explained by everything found), which
/// move to `not_found` with the numbers. Held and glass entities are not judged: a
/// held one shares its figure with the hand, glass is seen as holes and what is behind.
fn drop_slivers(
    (gpu, kernels): (&GpuContext, &GeometryKernels),
    (obs, ev, support): (&Observation, &Evidence, f32),
    found: Vec<Fitted>,
    order: &[&Target],
    models: &[ObjectModel],
    not_found: &mut Vec<NotFound>,
) -> Result<Vec<Fitted>, PerceptionError> {
    let mut seen = Vec::with_capacity(found.len());
    let mut placed: Vec<(&ObjectModel, Affine3A)> = Vec::new();
    for f in &found {
        let m = &models[f.model];
        let mut scorer = PoseScorer::new(gpu, kernels, obs, Some(support), &placed, m)?;
        seen.push(scorer.silhouettes(obs, &[f.world_from_object])?.remove(0));
        placed.push((m, f.world_from_object));
    }
    let (parts, sizes) = figure_parts(&ev.figure, obs.width);
    let mut explained = vec![0usize; sizes.len()];
    for i in 0..parts.len() {
        if parts[i] > 0 && seen.iter().any(|s| s[i]) {
            explained[parts[i] as usize - 1] += 1;
        }
    }
    let mut kept = Vec::new();
    for (f, mask) in found.into_iter().zip(&seen) {
        let held = order
            .iter()
            .any(|t| t.entity == f.entity && t.placement == Placement::Held);
        let mut counts: std::collections::BTreeMap<u32, usize> = Default::default();
        for (i, &on) in mask.iter().enumerate() {
            if on && parts[i] > 0 {
                *counts.entry(parts[i]).or_default() += 1;
            }
        }
        let main = counts
            .iter()
            .max_by_key(|(p, n)| (**n, std::cmp::Reverse(**p)));
        let verdict = main.map(|(&p, &n)| {
            let size = sizes[p as usize - 1];
            (n, size, explained[p as usize - 1] as f64 / size as f64)
        });
        match verdict {
            Some((n, size, share))
                if share < MIN_FIGURE_SHARE && !held && !models[f.model].glass =>
            {
                not_found.push(NotFound {
                    entity: f.entity.clone(),
                    reason: format!(
                        "its best place (log-likelihood ratio {:.0}) covers {n} pixels of a figure of {size} that what was found explains only {:.0} % of: what is there is larger than a {}, something the narrative does not say",
                        f.llr,
                        100.0 * share,
                        models[f.model].class
                    ),
                });
            }
            _ => kept.push(f),
        }
    }
    Ok(kept)
}

/// What a target of the second round is fitted into.
#[derive(Clone, Copy)]
struct ExplainedWorld<'a> {
    obs: &'a Observation,
    ev: &'a Evidence,
    /// The support's height.
    support: f32,
    /// The entities explained before this one.
    placed: &'a [(&'a ObjectModel, Affine3A)],
    /// Per image pixel, the attention the evidence is weighed by (empty: 1).
    attention: &'a [f32],
}

/// The second round of target number `n`: the place the assignment chose for it,
/// refined in the world of what was explained before it, all headings again (what hides
/// part of it is known now), for the chosen model and, at the same place, every other
/// model its class admits (a large or a medium bottle); the best explanation wins, and
/// none when no model finds a place there that explains the data (what seemed a figure
/// in the empty world was what the objects explained since show).
#[allow(clippy::too_many_arguments)]
fn second_round(
    gpu: &GpuContext,
    kernels: &GeometryKernels,
    world: &ExplainedWorld,
    t: &Target,
    (chosen, first): (usize, FitOption),
    models: &[ObjectModel],
    params: &FitParams,
    n: usize,
) -> Result<(Option<Fitted>, usize), PerceptionError> {
    let again = FitParams {
        refine_steps: params.refine_steps.min(2),
        ..*params
    };
    let alternatives =
        std::iter::once(chosen).chain(t.candidates.iter().copied().filter(|&c| c != chosen));
    let mut fits: Vec<(usize, FitOption)> = Vec::new();
    let mut hypotheses = 0;
    for (k, c) in alternatives.enumerate() {
        let m = &models[c];
        // The support is rendered only where depth measured it.
        let mut stage = PoseScorer::new(
            gpu,
            kernels,
            world.obs,
            world.ev.support_height,
            world.placed,
            m,
        )?;
        stage.set_attention(world.attention);
        let seed = params.seed ^ 0x5eed ^ ((n as u64) << 32) ^ ((k as u64) << 16);
        let starts = all_headings(m, first.pose);
        let f = fit_model(
            &mut stage,
            world.obs,
            world.ev,
            m,
            t.placement,
            world.support,
            world.placed,
            Some(&starts),
            &again,
            seed,
        )?;
        hypotheses += f.hypotheses;
        match f.options.first() {
            Some(o) => fits.push((c, *o)),
            // The chosen model found no place in the world explained so far. Where its
            // first-round place overlaps none of the objects explained since, an
            // imprecise earlier explanation (RGB only: depth unknown) may be what hides
            // it, and the first round's evidence stands; where it overlaps one, that
            // object explains what seemed this one.
            None if c == chosen && !overlaps_placed(m, &first.pose, t.placement, world.placed) => {
                fits.push((c, first))
            }
            None => {}
        }
    }
    // Stable: the first round's choice wins a tie.
    fits.sort_by(|a, b| b.1.llr.total_cmp(&a.1.llr));
    let Some(&(model, o)) = fits.first() else {
        return Ok((None, hypotheses));
    };
    Ok((
        Some(fitted_from(
            t,
            models,
            &fits,
            (model, o),
            first.effort,
            world.support,
            hypotheses,
        )),
        hypotheses,
    ))
}

/// `pose` at the 12 headings of a full turn (the pose alone for a model symmetric about
/// its up axis): the second round's starts, since what hides part of it is known now.
fn all_headings(m: &ObjectModel, pose: PoseParams) -> Vec<PoseParams> {
    if m.symmetric_about_up {
        return vec![pose];
    }
    (0..12)
        .map(|k| PoseParams {
            yaw: pose.yaw + k as f32 * std::f32::consts::TAU / 12.0,
            ..pose
        })
        .collect()
}

/// Target `t` explained by `(model, o)`, the best of the second round's `fits`, with
/// the others as runner-up and class posterior.
fn fitted_from(
    t: &Target,
    models: &[ObjectModel],
    fits: &[(usize, FitOption)],
    (model, o): (usize, FitOption),
    first_effort: usize,
    support: f32,
    hypotheses: usize,
) -> Fitted {
    let llrs: Vec<(usize, f64)> = fits.iter().map(|(c, f)| (*c, f.llr)).collect();
    Fitted {
        entity: t.entity.clone(),
        model,
        world_from_object: o.pose.pose(&models[model], t.placement, support),
        llr: o.llr,
        visible_pixels: o.visible,
        effort: first_effort + o.effort,
        spread: o.spread,
        runner_up: llrs.get(1).copied(),
        class_posterior: class_posterior(&llrs),
        model_llrs: llrs,
        hypotheses,
    }
}

/// Whether a resting model at `pose` stands closer to an explained one than the fit lets
/// two resting objects stand (the clash rule of the assignment and the refinement).
fn overlaps_placed(
    m: &ObjectModel,
    pose: &PoseParams,
    placement: Placement,
    placed: &[(&ObjectModel, Affine3A)],
) -> bool {
    placement == Placement::Resting
        && placed.iter().any(|(q, at)| {
            let c = Vec3::from(at.translation);
            Vec2::new(c.x - pose.position.x, c.z - pose.position.z).length()
                < 0.6 * (q.radius + m.radius)
        })
}

/// Log-likelihood ratios are divided by this before they become probabilities: the
/// colour evidence is read from a 5 x 5 blurred image, so about 25 neighbouring pixels
/// share each measurement, and counting them as independent would be overconfident.
pub const POSTERIOR_TEMPERATURE: f64 = 25.0;

/// P(model | data) over a target's alternatives from their log-likelihood ratios at one
/// place (a uniform prior over what the class admits), best first.
pub fn class_posterior(llrs: &[(usize, f64)]) -> Vec<(usize, f64)> {
    let best = llrs
        .iter()
        .map(|x| x.1)
        .filter(|l| l.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !best.is_finite() {
        return Vec::new();
    }
    let w: Vec<(usize, f64)> = llrs
        .iter()
        .map(|&(c, l)| (c, ((l - best) / POSTERIOR_TEMPERATURE).exp()))
        .collect();
    let sum: f64 = w.iter().map(|x| x.1).sum();
    let mut p: Vec<(usize, f64)> = w.into_iter().map(|(c, x)| (c, x / sum)).collect();
    p.sort_by(|a, b| b.1.total_cmp(&a.1));
    p
}

/// The first round: every target fitted alone into the world with nothing else
/// explained, its best few distinct places over all its models.
struct FirstRound {
    options: Vec<TargetOptions>,
    hypotheses: usize,
}

fn first_round(
    stages: &mut [Vec<PoseScorer>],
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    support: f32,
    params: &FitParams,
) -> Result<FirstRound, PerceptionError> {
    let mut out = FirstRound {
        options: Vec::new(),
        hypotheses: 0,
    };
    for (n, t) in order.iter().enumerate() {
        let mut opts = Vec::new();
        for (k, &c) in t.candidates.iter().enumerate() {
            let m = &models[c];
            let seed = params.seed ^ ((n as u64) << 32) ^ c as u64;
            let f = fit_model(
                &mut stages[n][k],
                obs,
                ev,
                m,
                t.placement,
                support,
                &[],
                None,
                params,
                seed,
            )?;
            out.hypotheses += f.hypotheses;
            opts.extend(f.options.into_iter().map(|o| (c, o)));
        }
        opts.sort_by(|a, b| b.1.llr.total_cmp(&a.1.llr));
        // The best six distinct places over all models (another model at the same
        // place is the same explanation of the data, less likely).
        let mut distinct: TargetOptions = Vec::new();
        for (c, o) in opts {
            let r = models[c].radius.max(0.02);
            if distinct.len() < DISTINCT_PLACES
                && distinct
                    .iter()
                    .all(|(_, q)| (q.pose.position - o.pose.position).length() > r)
            {
                distinct.push((c, o));
            }
        }
        out.options.push(distinct);
    }
    Ok(out)
}

/// Without depth the support's height is unknown: it is the height, within the range K
/// gives the support's class (else 0.3 to 1.1 m below the camera), at which the
/// narrative's objects standing on it jointly explain the image best (each at its own
/// place: one object alone would grow or shrink to cover the most colourful blob).
/// Every 5 cm with unrefined fits, then every centimetre around the best. Returns the
/// height and the hypotheses it cost.
fn support_from_objects(
    stages: &mut [Vec<PoseScorer>],
    obs: &Observation,
    ev: &Evidence,
    order: &[&Target],
    models: &[ObjectModel],
    params: &FitParams,
) -> Result<(f32, usize), PerceptionError> {
    let (lo, hi) = support_range(obs, order);
    if !order.iter().any(|t| t.placement == Placement::Resting) {
        return Ok((0.5 * (lo + hi), 0));
    }
    let quick = FitParams {
        refine_steps: 0,
        ..*params
    };
    let mut spent = 0;
    let mut tried: Vec<(f32, f64)> = Vec::new();
    let mut joint = |y: f32, tried: &mut Vec<(f32, f64)>| -> Result<(), PerceptionError> {
        if tried.iter().any(|x| (x.0 - y).abs() < 1e-4) {
            return Ok(());
        }
        let r = first_round(stages, obs, ev, order, models, y, &quick)?;
        spent += r.hypotheses;
        let chosen = best_assignment(order, &r.options, models, y);
        let total: f64 = chosen
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.map(|c| r.options[i][c].1.llr))
            .sum();
        tried.push((y, total));
        Ok(())
    };
    for y in coarse_support_heights((lo, hi)) {
        joint(y, &mut tried)?;
    }
    let best = |tried: &[(f32, f64)]| {
        tried
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|x| x.0)
            .unwrap_or(lo)
    };
    let y0 = best(&tried);
    for d in [-0.02, -0.01, 0.01, 0.02] {
        let y = y0 + d;
        if (lo - 0.02..=hi + 0.02).contains(&y) {
            joint(y, &mut tried)?;
        }
    }
    Ok((best(&tried), spent))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_parts_are_the_4_connected_regions_with_their_sizes() {
        // Two regions touching only at a corner are two; an L is one.
        let f = [
            true, true, false, false, //
            false, true, false, true, //
            false, false, true, true, //
        ];
        let (label, sizes) = figure_parts(&f, 4);
        assert_eq!(sizes, vec![3, 3]);
        assert_eq!(label, vec![1, 1, 0, 0, 0, 1, 0, 2, 0, 0, 2, 2]);
    }

    #[test]
    fn held_then_stated_then_imagined_targets_each_largest_first() {
        let models = vec![cylinder(0.02), cylinder(0.05), cylinder(0.2)];
        let target = |entity: &str, candidates: Vec<usize>, held: bool, imagined: bool| Target {
            entity: entity.into(),
            class: entity.into(),
            candidates,
            placement: if held {
                Placement::Held
            } else {
                Placement::Resting
            },
            support_heights: None,
            stands_for: imagined.then(|| format!("the vessel of {entity}")),
            attended: Attended::Unstated,
        };
        let targets = vec![
            // An imagined vessel that may be a vial or a tray: as small as a vial.
            target("vessel", vec![2, 0], false, true),
            target("small", vec![0], false, false),
            target("large", vec![2], false, false),
            target("held", vec![0], true, false),
            target("nothing", vec![], false, false),
        ];
        let order: Vec<&str> = explanation_order(&targets, &models)
            .iter()
            .map(|t| t.entity.as_str())
            .collect();
        assert_eq!(order, ["held", "large", "small", "vessel"]);
    }

    fn cylinder(radius: f32) -> ObjectModel {
        let mesh = cuboid(Vec3::new(2.0 * radius, 0.1, 2.0 * radius));
        ObjectModel::new(1, "thing", "iri", false, mesh, true)
    }

    fn option(x: f32, llr: f64) -> FitOption {
        FitOption {
            pose: PoseParams {
                position: Vec3::new(x, 0.0, 0.0),
                yaw: 0.0,
            },
            llr,
            visible: 100,
            effort: 0,
            spread: (0.0, 0.0),
        }
    }

    /// A 160 x 120 RGB-D view from 1.3 m high of a table top (y = 0.8, 1.2 m square),
    /// with a glass cylinder (radius 0.05 m, 0.3 m tall) standing at `at` near its back
    /// edge: the sensor returns nothing through the glass, nor beyond the table, so the
    /// glass shows only where it hides the table.
    fn glass_on_a_table(at: Vec2) -> Observation {
        use crate::perception::metrics::PinholeK;
        use crate::scene::{Camera, Projection};
        let (w, h) = (160, 120);
        let eye = Vec3::new(0.0, 1.3, 1.0);
        let world_from_camera =
            crate::imagination::demo_scenes::look_at(eye, Vec3::new(at.x, 0.9, at.y));
        let mut obs = Observation {
            width: w,
            height: h,
            k: PinholeK {
                fx: 150.0,
                fy: 150.0,
                cx: 79.5,
                cy: 59.5,
            },
            camera: Camera {
                name: "test".into(),
                world_from_camera,
                projection: Projection::Perspective {
                    yfov: 1.0,
                    aspect: None,
                },
            },
            rgb: Vec::new(),
            depth: None,
        };
        let (support, radius, height) = (0.8, 0.05, 0.3);
        let mut rgb = vec![Vec3::splat(0.7); w * h];
        let mut depth = vec![0.0f32; w * h];
        for i in 0..w * h {
            let Some(z) = obs.plane_depth(i, support) else {
                continue;
            };
            let p = obs.world_point(i, z);
            if p.x.abs() > 0.6 || p.z.abs() > 0.6 {
                continue;
            }
            rgb[i] = Vec3::new(0.5, 0.3, 0.15);
            // The glass hides the table where the ray passes through the cylinder.
            let dir = (p - eye) / z;
            let hides = (0..400).any(|k| {
                let q = eye + dir * (z * k as f32 / 400.0);
                Vec2::new(q.x - at.x, q.z - at.y).length() < radius
                    && q.y > support
                    && q.y < support + height
            });
            if !hides {
                depth[i] = z;
            }
        }
        obs.rgb = rgb;
        obs.depth = Some(depth);
        obs
    }

    #[test]
    fn a_glass_model_starts_where_its_hole_in_the_support_is() {
        let at = Vec2::new(0.05, -0.45);
        let obs = glass_on_a_table(at);
        let ev = crate::perception::evidence::figure_ground(&obs);
        let holes = (0..obs.width * obs.height)
            .filter(|&i| ev.figure[i] && obs.depth.as_ref().unwrap()[i] == 0.0)
            .count();
        assert!(holes > 20, "{holes} figure pixels");
        let mesh = cuboid(Vec3::new(0.1, 0.3, 0.1));
        let glass = ObjectModel::new(1, "glass", "iri", true, mesh.clone(), true);
        let opaque = ObjectModel::new(2, "mug", "iri", false, mesh, true);
        let nearest = |m: &ObjectModel| {
            candidate_positions(&obs, &ev, m, Placement::Resting, 0.8)
                .iter()
                .map(|p| Vec2::new(p.x - at.x, p.z - at.y).length())
                .fold(f32::INFINITY, f32::min)
        };
        // Mid-height guesses alone lie in front of the glass: the figure is only its
        // lower part, where it hides the table.
        let (g, o) = (nearest(&glass), nearest(&opaque));
        assert!(
            g < 0.05,
            "nearest start {g} m from the glass (its radius: 0.05 m)"
        );
        assert!(o > 0.2, "mid-height starts {o} m from it");
    }

    #[test]
    fn an_imagined_vessel_does_not_push_a_stated_object_off_its_place() {
        let models = vec![cylinder(0.05)];
        let target = |name: &str, imagined: bool| Target {
            entity: name.into(),
            class: "thing".into(),
            candidates: vec![0],
            placement: Placement::Resting,
            support_heights: None,
            stands_for: imagined.then(|| "the vessel of fluid_1".to_string()),
            attended: Attended::Unstated,
        };
        let (bottle, vessel) = (target("bottle", false), target("vessel", true));
        let order = vec![&bottle, &vessel];
        // Alone, each earns the blob at x = 0 (the bottle's pixels); the bottle beside it
        // at x = 0.2 earns part of the same pixels again. Summed, vessel at 0 and bottle
        // beside it (2100 + 1500) beat the bottle at 0 (2000): the pixels counted twice.
        let options = vec![
            vec![(0, option(0.0, 2000.0)), (0, option(0.2, 1500.0))],
            vec![(0, option(0.0, 2100.0)), (0, option(0.5, 30.0))],
        ];
        assert_eq!(
            best_assignment(&order, &options, &models, 0.0),
            vec![Some(0), Some(1)]
        );
        // Two stated objects still share the places jointly.
        let other = target("other", false);
        let order = vec![&bottle, &other];
        assert_eq!(
            best_assignment(&order, &options, &models, 0.0),
            vec![Some(1), Some(0)]
        );
    }

    #[test]
    fn the_assignment_gives_each_object_its_own_place() {
        let models = vec![cylinder(0.05)];
        let target = |name: &str| Target {
            entity: name.into(),
            class: "thing".into(),
            candidates: vec![0],
            placement: Placement::Resting,
            support_heights: None,
            stands_for: None,
            attended: Attended::Unstated,
        };
        let (a, b) = (target("a"), target("b"));
        let order = vec![&a, &b];
        // Both explain the blob at x = 0 best; b also explains the one at x = 0.5.
        let options = vec![
            vec![(0, option(0.0, 100.0))],
            vec![(0, option(0.0, 90.0)), (0, option(0.5, 60.0))],
        ];
        assert_eq!(
            best_assignment(&order, &options, &models, 0.0),
            vec![Some(0), Some(1)]
        );
        // A place worth less than the threshold is left empty rather than taken.
        let options = vec![
            vec![(0, option(0.0, 100.0))],
            vec![(0, option(0.0, 90.0)), (0, option(0.5, 5.0))],
        ];
        assert_eq!(
            best_assignment(&order, &options, &models, 0.0),
            vec![Some(0), None]
        );
        // Joint beats greedy: a's best place is b's only one.
        let options = vec![
            vec![(0, option(0.0, 100.0)), (0, option(1.0, 95.0))],
            vec![(0, option(0.0, 90.0))],
        ];
        assert_eq!(
            best_assignment(&order, &options, &models, 0.0),
            vec![Some(1), Some(0)]
        );
    }

    #[test]
    fn the_class_posterior_normalises_the_tempered_ratios() {
        let p = class_posterior(&[
            (3, 100.0),
            (5, 100.0 + POSTERIOR_TEMPERATURE),
            (7, f64::NEG_INFINITY),
        ]);
        assert_eq!(p.iter().map(|x| x.0).collect::<Vec<_>>(), [5, 3, 7]);
        let e = std::f64::consts::E;
        assert!((p[0].1 - e / (1.0 + e)).abs() < 1e-12, "{p:?}");
        assert!((p[1].1 - 1.0 / (1.0 + e)).abs() < 1e-12, "{p:?}");
        assert_eq!(p[2].1, 0.0);
        assert_eq!(class_posterior(&[(1, 42.0)]), [(1, 1.0)]);
        assert!(class_posterior(&[(1, f64::NEG_INFINITY)]).is_empty());
    }

    #[test]
    fn a_resting_model_stands_on_the_support() {
        let m = cylinder(0.04);
        let pose = m.resting(0.8, 0.1, -0.2, 0.3);
        let (lo, _) = m.mesh.bounds();
        let lowest = m
            .mesh
            .positions
            .iter()
            .map(|p| pose.transform_point3(*p).y)
            .fold(f32::MAX, f32::min);
        assert!((lowest - 0.8).abs() < 1e-5, "{lowest} {lo}");
        let axis = pose.transform_point3(Vec3::new(0.0, 0.5, 0.0));
        assert!((axis.x - 0.1).abs() < 1e-5 && (axis.z + 0.2).abs() < 1e-5);
    }
}
