//! A BOP-format dataset on disk: `DATASET/test/<scene>/{rgb,depth}/NNNNNN.png`,
//! `scene_camera.json`, `scene_gt.json`, `scene_gt_info.json`, `narrative.acdl` per
//! scene (`depth/` may be missing: RGB only), `DATASET/models/` (PLY in mm,
//! `models_info.json`, optionally `models_classes.json`) and optionally
//! `DATASET/conditions.json` mapping scene ids to condition names.

use super::PerceptionError;
use super::bop::{
    BopCamera, BopError, GtInstance, parse_models_info, parse_scene_camera, parse_scene_gt,
    parse_visible_fractions, read_json,
};
use super::evaluate::{EvalImage, EvalModel};
use super::metrics::symmetry_transformations;
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// BOP's discretisation of continuous symmetries (fraction of the diameter).
pub const MAX_SYM_DISC_STEP: f64 = 0.01;

/// One test image of a dataset.
#[derive(Clone, Debug)]
pub struct DatasetImage {
    /// Scene id.
    pub scene_id: u32,
    /// Image id.
    pub im_id: u32,
    /// Its camera.
    pub camera: BopCamera,
    /// Ground truth.
    pub gt: Vec<GtInstance>,
    /// Visible fraction per ground-truth instance.
    pub visible_fraction: Vec<f64>,
    /// The RGB image.
    pub rgb: PathBuf,
    /// The depth image, if the scene has depth.
    pub depth: Option<PathBuf>,
}

/// A dataset's test images, models, narratives and conditions.
#[derive(Clone, Debug)]
pub struct BopDataset {
    /// The dataset folder.
    pub root: PathBuf,
    /// Every test image, scene then image order.
    pub images: Vec<DatasetImage>,
    /// Models by obj_id (mm).
    pub models: BTreeMap<u32, EvalModel>,
    /// models_classes.json, if present.
    pub classes: Option<serde_json::Value>,
    /// Per scene id, its narrative.
    pub narratives: BTreeMap<u32, String>,
    /// Per scene id, its condition (conditions.json), if given.
    pub conditions: BTreeMap<u32, String>,
    /// `test_targets_bop19.json`, if given: what to look for where a scene has no
    /// narrative.
    pub targets: Option<super::bop::TestTargets>,
}

fn io(path: &Path, source: std::io::Error) -> BopError {
    BopError::Io {
        file: path.to_path_buf(),
        source,
    }
}

/// The most triangles a model may have unless the user raises the bound
/// (`--max-model-triangles`): BOP's models have 1,000 to 100,000; a million-triangle scan
/// takes minutes per image to fit and is better decimated first.
pub const MAX_MODEL_TRIANGLES: usize = 500_000;

/// The largest extent of a model, mm: an object a robot perceives on a table is smaller
/// than 10 m; larger coordinates are in another unit, or garbage.
pub const MAX_MODEL_EXTENT_MM: f32 = 10_000.0;

/// Reads the models folder `dir` (PLY in mm and models_info.json), each model at most
/// [`MAX_MODEL_TRIANGLES`] triangles.
pub fn load_models(dir: &Path) -> Result<BTreeMap<u32, EvalModel>, PerceptionError> {
    load_models_within(dir, MAX_MODEL_TRIANGLES)
}

/// [`load_models`] with at most `max_triangles` triangles a model; every model within
/// [`MAX_MODEL_EXTENT_MM`].
pub fn load_models_within(
    dir: &Path,
    max_triangles: usize,
) -> Result<BTreeMap<u32, EvalModel>, PerceptionError> {
    let info_path = dir.join("models_info.json");
    let info = parse_models_info(&read_json(&info_path)?, &info_path)?;
    let mut out = BTreeMap::new();
    for (id, i) in info {
        let path = dir.join(format!("obj_{id:06}.ply"));
        let mesh = crate::scene::ply::read_ply(&path, 1.0)?;
        if mesh.triangles.len() > max_triangles {
            return Err(PerceptionError::Input(format!(
                "{}: {} triangles, more than the {max_triangles} a model may have: fitting it would take minutes per image; decimate it (BOP's models have 1,000 to 100,000) or raise the bound with --max-model-triangles",
                path.display(),
                mesh.triangles.len()
            )));
        }
        let (lo, hi) = mesh.bounds();
        let extent = (hi - lo).max_element();
        if extent.is_nan() || extent > MAX_MODEL_EXTENT_MM {
            return Err(PerceptionError::Input(format!(
                "{}: the model spans {extent:e} mm: BOP models are in millimetres, and an object larger than {} m is no object on a table",
                path.display(),
                MAX_MODEL_EXTENT_MM / 1000.0
            )));
        }
        out.insert(
            id,
            EvalModel {
                points: mesh
                    .positions
                    .iter()
                    .map(|p| p.as_dvec3())
                    .collect::<Vec<DVec3>>(),
                triangles: mesh.triangles,
                colors: mesh.colors,
                diameter: i.diameter,
                symmetries: symmetry_transformations(&i.symmetries, MAX_SYM_DISC_STEP),
            },
        );
    }
    Ok(out)
}

/// Loads a dataset's test split, models (at most [`MAX_MODEL_TRIANGLES`] triangles
/// each), narratives and conditions.
pub fn load_dataset(root: &Path) -> Result<BopDataset, PerceptionError> {
    load_dataset_within(root, MAX_MODEL_TRIANGLES)
}

/// [`load_dataset`] with at most `max_triangles` triangles a model.
pub fn load_dataset_within(
    root: &Path,
    max_triangles: usize,
) -> Result<BopDataset, PerceptionError> {
    let test = root.join("test");
    let mut scenes: Vec<(u32, PathBuf)> = std::fs::read_dir(&test)
        .map_err(|e| io(&test, e))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .filter_map(|e| {
            let id = e.file_name().to_str()?.parse::<u32>().ok()?;
            Some((id, e.path()))
        })
        .collect();
    scenes.sort();
    if scenes.is_empty() {
        return Err(PerceptionError::Input(format!(
            "{}: no scene folders (expected test/000000/, test/000001/, ...)",
            test.display()
        )));
    }
    let mut images = Vec::new();
    let mut narratives = BTreeMap::new();
    for (scene_id, dir) in &scenes {
        let (scene_images, narrative) = read_scene(*scene_id, dir)?;
        images.extend(scene_images);
        if let Some(n) = narrative {
            narratives.insert(*scene_id, n);
        }
    }
    let models = load_models_within(&root.join("models"), max_triangles)?;
    check_models_of_ground_truth(root, &images, &models)?;
    let classes = read_json(&root.join("models").join("models_classes.json")).ok();
    let conditions = read_conditions(&root.join("conditions.json"))?;
    let targets_file = root.join("test_targets_bop19.json");
    let targets = match targets_file.exists() {
        true => Some(super::bop::read_test_targets(&targets_file)?),
        false => None,
    };
    Ok(BopDataset {
        root: root.to_path_buf(),
        images,
        models,
        classes,
        narratives,
        conditions,
        targets,
    })
}

/// One scene folder's images (cameras, ground truth, visibility, files) and narrative.
fn read_scene(
    scene_id: u32,
    dir: &Path,
) -> Result<(Vec<DatasetImage>, Option<String>), PerceptionError> {
    let read = |name: &str| {
        let p = dir.join(name);
        read_json(&p).map(|v| (v, p))
    };
    let (cams, p) = read("scene_camera.json")?;
    let cams = parse_scene_camera(&cams, &p)?;
    if cams.is_empty() {
        return Err(PerceptionError::Input(format!(
            "{}: no images (expected {{\"0\": {{\"cam_K\": [...], \"depth_scale\": ...}}, ...}}, one entry per image)",
            p.display()
        )));
    }
    let (gt, p) = read("scene_gt.json")?;
    let gt = parse_scene_gt(&gt, &p)?;
    if let Some(id) = gt.keys().find(|id| !cams.contains_key(id)) {
        return Err(PerceptionError::Input(format!(
            "{}: image {id} has ground truth but no camera in scene_camera.json",
            p.display()
        )));
    }
    let fractions = if dir.join("scene_gt_info.json").exists() {
        let (v, p) = read("scene_gt_info.json")?;
        parse_visible_fractions(&v, &p)?
    } else {
        BTreeMap::new()
    };
    let path = dir.join("narrative.acdl");
    let narrative = if path.exists() {
        let bytes = crate::io::read(&path)?;
        Some(crate::io::utf8_text(&path.display().to_string(), bytes)?)
    } else {
        None
    };
    let images = cams
        .into_iter()
        .map(|(im_id, camera)| {
            let gt_im = gt.get(&im_id).cloned().unwrap_or_default();
            let visible = fractions
                .get(&im_id)
                .cloned()
                .unwrap_or_else(|| vec![1.0; gt_im.len()]);
            let depth = dir.join("depth").join(format!("{im_id:06}.png"));
            DatasetImage {
                scene_id,
                im_id,
                camera,
                gt: gt_im,
                visible_fraction: visible,
                rgb: dir.join("rgb").join(format!("{im_id:06}.png")),
                depth: depth.exists().then_some(depth),
            }
        })
        .collect();
    Ok((images, narrative))
}

/// Refuses ground truth that names an object the dataset has no model of.
fn check_models_of_ground_truth(
    root: &Path,
    images: &[DatasetImage],
    models: &BTreeMap<u32, EvalModel>,
) -> Result<(), PerceptionError> {
    for im in images {
        if let Some(g) = im.gt.iter().find(|g| !models.contains_key(&g.obj_id)) {
            return Err(PerceptionError::Input(format!(
                "{}: image {}: obj_id {} has no model in {} (expected obj_{:06}.ply and its models_info.json entry)",
                root.join("test")
                    .join(format!("{:06}", im.scene_id))
                    .join("scene_gt.json")
                    .display(),
                im.im_id,
                g.obj_id,
                root.join("models").display(),
                g.obj_id
            )));
        }
    }
    Ok(())
}

/// `conditions.json` when the dataset has one: scene id to the condition's name (a
/// subset of a dataset may keep the whole set's file, so ids of absent scenes are no error).
fn read_conditions(path: &Path) -> Result<BTreeMap<u32, String>, PerceptionError> {
    let mut conditions = BTreeMap::new();
    if !path.exists() {
        return Ok(conditions);
    }
    let v = read_json(path)?;
    let map = v.as_object().ok_or_else(|| {
        PerceptionError::Input(format!(
            "{}: expected an object mapping scene ids to condition names, such as {{\"0\": \"transparent\"}}",
            path.display()
        ))
    })?;
    for (k, c) in map {
        let (Ok(id), Some(c)) = (k.parse::<u32>(), c.as_str()) else {
            return Err(PerceptionError::Input(format!(
                "{}: {k}: expected a scene id mapped to a condition name",
                path.display()
            )));
        };
        conditions.insert(id, c.to_string());
    }
    Ok(conditions)
}

/// A BOP depth image in millimetres (0 = no return), with its size.
pub fn read_depth_mm(
    path: &Path,
    depth_scale: f64,
) -> Result<(usize, usize, Vec<f64>), PerceptionError> {
    let img = image::open(path)
        .map_err(|e| PerceptionError::Image(format!("{}: {e}", path.display())))?;
    if img.color() != image::ColorType::L16 {
        return Err(PerceptionError::Image(format!(
            "{}: the depth image is {:?} ({} bits per pixel); a depth image is a 16-bit greyscale PNG (BOP: value x depth_scale = mm, 0 = no return){}",
            path.display(),
            img.color(),
            img.color().bits_per_pixel(),
            if img.color().has_color() {
                ": is this the colour image?"
            } else {
                ""
            }
        )));
    }
    let img = img.into_luma16();
    let (w, h) = img.dimensions();
    Ok((
        w as usize,
        h as usize,
        img.into_raw()
            .iter()
            .map(|&v| v as f64 * depth_scale)
            .collect(),
    ))
}

impl DatasetImage {
    /// The image size, from its RGB file.
    pub fn size(&self) -> Result<(usize, usize), PerceptionError> {
        let (w, h) = image::image_dimensions(&self.rgb)
            .map_err(|e| PerceptionError::Image(format!("{}: {e}", self.rgb.display())))?;
        Ok((w as usize, h as usize))
    }

    /// The image as the evaluation needs it (its test depth read when present).
    pub fn to_eval(&self) -> Result<EvalImage, PerceptionError> {
        let size = self.size()?;
        let depth = match &self.depth {
            Some(p) => {
                let (w, h, d) = read_depth_mm(p, self.camera.depth_scale)?;
                if (w, h) != size {
                    return Err(PerceptionError::Input(format!(
                        "{}: {w} x {h}, the RGB image is {} x {}",
                        p.display(),
                        size.0,
                        size.1
                    )));
                }
                Some(d)
            }
            None => None,
        };
        Ok(EvalImage {
            scene_id: self.scene_id,
            im_id: self.im_id,
            k: self.camera.k,
            size,
            depth,
            gt: self.gt.clone(),
            visible_fraction: self.visible_fraction.clone(),
        })
    }
}
