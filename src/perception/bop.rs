//! The BOP dataset and results formats (<https://bop.felk.cvut.cz>): `scene_camera.json`,
//! `scene_gt.json`, `scene_gt_info.json`, `models_info.json` and the results CSV
//! (`scene_id,im_id,obj_id,score,R,t,time`). Millimetres, R row-major, x_camera =
//! R x_model + t; OpenCV intrinsics with pixel centres at integers. Errors name the file
//! and, for JSON syntax and CSV rows, the line and column.

use super::metrics::{ModelSymmetries, PinholeK, RigidPose};
use glam::{DMat3, DVec3};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A malformed BOP file.
#[derive(Debug, thiserror::Error)]
pub enum BopError {
    /// A file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A JSON syntax error.
    #[error("{file}:{line}:{column}: {message}")]
    Syntax {
        /// The file.
        file: PathBuf,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// What serde_json found.
        message: String,
    },
    /// A value is missing or has the wrong shape.
    #[error("{file}: {at}: expected {expected}")]
    Field {
        /// The file.
        file: PathBuf,
        /// Where (e.g. `"3"/cam_K`).
        at: String,
        /// What was expected there.
        expected: String,
    },
}

/// One image's camera (a `scene_camera.json` entry).
#[derive(Clone, Debug, PartialEq)]
pub struct BopCamera {
    /// Intrinsics.
    pub k: PinholeK,
    /// Depth in mm = 16-bit value x `depth_scale`.
    pub depth_scale: f64,
    /// The camera's pose in the world (from `cam_R_w2c`, `cam_t_w2c`, mm), if given.
    pub camera_from_world: Option<RigidPose>,
}

/// One ground-truth instance (a `scene_gt.json` entry).
#[derive(Clone, Debug, PartialEq)]
pub struct GtInstance {
    /// Object id (the model).
    pub obj_id: u32,
    /// Model to camera, mm.
    pub pose: RigidPose,
}

/// A model's `models_info.json` entry.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    /// Diameter, mm.
    pub diameter: f64,
    /// Bounding box minimum corner, mm.
    pub min: DVec3,
    /// Bounding box size, mm.
    pub size: DVec3,
    /// Its symmetries.
    pub symmetries: ModelSymmetries,
}

/// One pose estimate (a results CSV row).
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// Scene id.
    pub scene_id: u32,
    /// Image id.
    pub im_id: u32,
    /// Object id.
    pub obj_id: u32,
    /// Confidence, higher is better.
    pub score: f64,
    /// Model to camera, mm.
    pub pose: RigidPose,
    /// Seconds spent on the image (the same on every row of an image).
    pub time: f64,
}

/// Reads and parses a JSON file.
pub fn read_json(path: &Path) -> Result<Value, BopError> {
    let text = std::fs::read_to_string(path).map_err(|source| BopError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    parse_json(&text, path)
}

/// Parses JSON text read from `path`.
pub fn parse_json(text: &str, path: &Path) -> Result<Value, BopError> {
    serde_json::from_str(text).map_err(|e| BopError::Syntax {
        file: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })
}

fn field(path: &Path, at: &str, expected: &str) -> BopError {
    BopError::Field {
        file: path.to_path_buf(),
        at: at.to_string(),
        expected: expected.to_string(),
    }
}

fn numbers(v: Option<&Value>, n: usize, path: &Path, at: &str) -> Result<Vec<f64>, BopError> {
    let what = format!("an array of {n} finite numbers");
    let a = v
        .and_then(Value::as_array)
        .filter(|a| a.len() == n)
        .ok_or_else(|| field(path, at, &what))?;
    a.iter()
        .map(|x| x.as_f64().filter(|x| x.is_finite()))
        .collect::<Option<Vec<f64>>>()
        .ok_or_else(|| field(path, at, &what))
}

fn rotation(v: Option<&Value>, path: &Path, at: &str) -> Result<DMat3, BopError> {
    rotation_from_rows(&numbers(v, 9, path, at)?, path, at)
}

/// How far from orthonormal a file's rotation may be: LM-O's published ground truth is
/// off by up to 0.0096 (image 982 of scene 2, determinant 1.0137).
pub const ROTATION_TOLERANCE: f64 = 0.02;

/// The rotation nearest `m` (its polar factor, by Newton's iteration R <- (R + R^-T) / 2).
pub fn nearest_rotation(m: DMat3) -> DMat3 {
    let mut r = m;
    for _ in 0..20 {
        r = (r + r.inverse().transpose()) * 0.5;
    }
    r
}

/// Nine numbers, row-major, as a rotation matrix (the nearest rotation to a matrix within
/// [`ROTATION_TOLERANCE`] of one), or an error naming `at`.
fn rotation_from_rows(r: &[f64], path: &Path, at: &str) -> Result<DMat3, BopError> {
    let m = DMat3::from_cols_array(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]);
    let err = (m.transpose() * m - DMat3::IDENTITY).to_cols_array();
    if err.iter().any(|e| e.abs() > ROTATION_TOLERANCE)
        || (m.determinant() - 1.0).abs() > ROTATION_TOLERANCE
    {
        return Err(field(
            path,
            at,
            "a rotation matrix (orthonormal within 0.02, determinant 1)",
        ));
    }
    Ok(nearest_rotation(m))
}

fn pose(v: &Value, r: &str, t: &str, path: &Path, at: &str) -> Result<RigidPose, BopError> {
    let t = numbers(v.get(t), 3, path, &format!("{at}/{t}"))?;
    Ok(RigidPose {
        r: rotation(v.get(r), path, &format!("{at}/{r}"))?,
        t: DVec3::new(t[0], t[1], t[2]),
    })
}

fn entries<'a>(v: &'a Value, path: &Path) -> Result<Vec<(u32, &'a Value)>, BopError> {
    let map = v
        .as_object()
        .ok_or_else(|| field(path, "the top level", "an object keyed by id"))?;
    map.iter()
        .map(|(k, v)| {
            k.parse::<u32>()
                .map(|id| (id, v))
                .map_err(|_| field(path, k, "a non-negative integer id as key"))
        })
        .collect()
}

/// Focal lengths in pixels a real camera has (a 1-pixel-wide lens to a 100,000-pixel
/// telephoto); outside, the numbers are in the wrong unit or garbage.
pub const FOCAL_RANGE_PX: std::ops::RangeInclusive<f64> = 1.0..=1.0e5;

/// Millimetres per depth unit that a depth PNG can mean.
pub const DEPTH_SCALE_RANGE: std::ops::RangeInclusive<f64> = 1.0e-4..=100.0;

/// The farthest a camera or an object is placed from the origin, mm (1 km).
pub const MAX_TRANSLATION_MM: f64 = 1.0e6;

/// `cam_K` as the pinhole model the renderer has: `[fx, 0, cx, 0, fy, cy, 0, 0, 1]` with
/// focal lengths in [`FOCAL_RANGE_PX`]; the message says what is wrong.
fn check_intrinsics(k: &[f64]) -> Result<(), String> {
    if !(FOCAL_RANGE_PX.contains(&k[0]) && FOCAL_RANGE_PX.contains(&k[4])) {
        return Err(format!(
            "focal lengths fx = k[0], fy = k[4] in pixels from {} to {} (got {} and {})",
            FOCAL_RANGE_PX.start(),
            FOCAL_RANGE_PX.end(),
            k[0],
            k[4]
        ));
    }
    if k[1].abs() > 1e-6 * k[0] {
        return Err(format!(
            "no skew: k[1] = 0 (got {}; a skewed pinhole is not supported: undistort and rectify the image first)",
            k[1]
        ));
    }
    if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        return Err(format!(
            "the pinhole form [fx, 0, cx, 0, fy, cy, 0, 0, 1] (got k[3] = {}, third row {}, {}, {})",
            k[3], k[6], k[7], k[8]
        ));
    }
    if k[2].abs() > *FOCAL_RANGE_PX.end() || k[5].abs() > *FOCAL_RANGE_PX.end() {
        return Err(format!(
            "a principal point cx = k[2], cy = k[5] in pixels (got {}, {})",
            k[2], k[5]
        ));
    }
    Ok(())
}

impl BopCamera {
    /// Refuses an image whose principal point lies outside it (a camera entry of another
    /// image size, or intrinsics for another resolution).
    pub fn check_image_size(&self, width: usize, height: usize) -> Result<(), String> {
        let (w, h) = (width as f64, height as f64);
        if !(-0.5..=w - 0.5).contains(&self.k.cx) || !(-0.5..=h - 0.5).contains(&self.k.cy) {
            return Err(format!(
                "the image is {width} x {height} but the camera's principal point (cx, cy) = ({}, {}) lies outside it: is the camera entry for another image size?",
                self.k.cx, self.k.cy
            ));
        }
        Ok(())
    }
}

/// The most discrete symmetries a `models_info.json` entry may list.
pub const MAX_DISCRETE_SYMMETRIES: usize = 64;

/// The most continuous symmetries a `models_info.json` entry may list.
pub const MAX_CONTINUOUS_SYMMETRIES: usize = 2;

/// `scene_camera.json`: per image id, its camera.
pub fn parse_scene_camera(v: &Value, path: &Path) -> Result<BTreeMap<u32, BopCamera>, BopError> {
    let mut out = BTreeMap::new();
    for (id, e) in entries(v, path)? {
        let at = format!("\"{id}\"");
        let k = numbers(e.get("cam_K"), 9, path, &format!("{at}/cam_K"))?;
        check_intrinsics(&k).map_err(|what| field(path, &format!("{at}/cam_K"), &what))?;
        let depth_scale = match e.get("depth_scale") {
            None => 1.0,
            Some(d) => d
                .as_f64()
                .filter(|d| DEPTH_SCALE_RANGE.contains(d))
                .ok_or_else(|| {
                    field(
                        path,
                        &format!("{at}/depth_scale"),
                        &format!(
                            "millimetres per depth unit from {} to {} (BOP's sensors use 0.1 to 1)",
                            DEPTH_SCALE_RANGE.start(),
                            DEPTH_SCALE_RANGE.end()
                        ),
                    )
                })?,
        };
        let camera_from_world = if e.get("cam_R_w2c").is_some() {
            let p = pose(e, "cam_R_w2c", "cam_t_w2c", path, &at)?;
            if p.t.length() > MAX_TRANSLATION_MM {
                return Err(field(
                    path,
                    &format!("{at}/cam_t_w2c"),
                    &format!(
                        "a translation in millimetres within {} m of the world's origin",
                        MAX_TRANSLATION_MM / 1000.0
                    ),
                ));
            }
            Some(p)
        } else {
            None
        };
        out.insert(
            id,
            BopCamera {
                k: PinholeK {
                    fx: k[0],
                    fy: k[4],
                    cx: k[2],
                    cy: k[5],
                },
                depth_scale,
                camera_from_world,
            },
        );
    }
    Ok(out)
}

/// `scene_gt.json`: per image id, its ground-truth instances in file order.
pub fn parse_scene_gt(v: &Value, path: &Path) -> Result<BTreeMap<u32, Vec<GtInstance>>, BopError> {
    let mut out = BTreeMap::new();
    for (id, e) in entries(v, path)? {
        let list = e
            .as_array()
            .ok_or_else(|| field(path, &format!("\"{id}\""), "a list of instances"))?;
        let mut gts = Vec::new();
        for (i, g) in list.iter().enumerate() {
            let at = format!("\"{id}\"[{i}]");
            let obj_id = g
                .get("obj_id")
                .and_then(Value::as_u64)
                .ok_or_else(|| field(path, &format!("{at}/obj_id"), "a non-negative integer"))?;
            gts.push(GtInstance {
                obj_id: obj_id as u32,
                pose: pose(g, "cam_R_m2c", "cam_t_m2c", path, &at)?,
            });
        }
        out.insert(id, gts);
    }
    Ok(out)
}

/// `scene_gt_info.json`: per image id, each instance's visible fraction.
pub fn parse_visible_fractions(
    v: &Value,
    path: &Path,
) -> Result<BTreeMap<u32, Vec<f64>>, BopError> {
    let mut out = BTreeMap::new();
    for (id, e) in entries(v, path)? {
        let list = e
            .as_array()
            .ok_or_else(|| field(path, &format!("\"{id}\""), "a list of instances"))?;
        let fractions = list
            .iter()
            .enumerate()
            .map(|(i, g)| {
                g.get("visib_fract")
                    .and_then(Value::as_f64)
                    .filter(|f| (0.0..=1.0).contains(f))
                    .ok_or_else(|| {
                        field(
                            path,
                            &format!("\"{id}\"[{i}]/visib_fract"),
                            "a number in [0, 1]",
                        )
                    })
            })
            .collect::<Result<Vec<f64>, BopError>>()?;
        out.insert(id, fractions);
    }
    Ok(out)
}

/// The objects to find in each image, BOP's 6D localisation task: per (scene_id, im_id),
/// (obj_id, instance count) in file order.
pub type TestTargets = BTreeMap<(u32, u32), Vec<(u32, usize)>>;

/// `test_targets_bop19.json`: a list of `{"scene_id", "im_id", "obj_id", "inst_count"}`.
pub fn read_test_targets(path: &Path) -> Result<TestTargets, BopError> {
    let v = read_json(path)?;
    let list = v.as_array().ok_or_else(|| {
        field(
            path,
            "(top level)",
            "a list of {\"scene_id\", \"im_id\", \"obj_id\", \"inst_count\"}",
        )
    })?;
    let mut out = TestTargets::new();
    for (n, e) in list.iter().enumerate() {
        let get = |key: &str| {
            e.get(key)
                .and_then(|x| x.as_u64())
                .and_then(|x| u32::try_from(x).ok())
                .ok_or_else(|| field(path, &format!("[{n}]/{key}"), "a whole number"))
        };
        let count = get("inst_count")?;
        if count == 0 {
            return Err(field(path, &format!("[{n}]/inst_count"), "at least 1"));
        }
        out.entry((get("scene_id")?, get("im_id")?))
            .or_default()
            .push((get("obj_id")?, count as usize));
    }
    Ok(out)
}

/// `models_info.json`: per object id, diameter, box and symmetries.
pub fn parse_models_info(v: &Value, path: &Path) -> Result<BTreeMap<u32, ModelInfo>, BopError> {
    let mut out = BTreeMap::new();
    for (id, e) in entries(v, path)? {
        let at = format!("\"{id}\"");
        let num = |key: &str| {
            e.get(key)
                .and_then(Value::as_f64)
                .filter(|x| x.is_finite())
                .ok_or_else(|| field(path, &format!("{at}/{key}"), "a finite number"))
        };
        let diameter = num("diameter")?;
        if diameter <= 0.0 {
            return Err(field(
                path,
                &format!("{at}/diameter"),
                "a positive diameter",
            ));
        }
        let symmetries = parse_symmetries(e, path, &at)?;
        out.insert(
            id,
            ModelInfo {
                diameter,
                min: DVec3::new(num("min_x")?, num("min_y")?, num("min_z")?),
                size: DVec3::new(num("size_x")?, num("size_y")?, num("size_z")?),
                symmetries,
            },
        );
    }
    Ok(out)
}

/// A `models_info.json` entry's symmetries, at most [`MAX_DISCRETE_SYMMETRIES`] discrete
/// rigid transformations and [`MAX_CONTINUOUS_SYMMETRIES`] axes; `at` names the entry.
fn parse_symmetries(e: &Value, path: &Path, at: &str) -> Result<ModelSymmetries, BopError> {
    let list_of = |key: &str, max: usize| -> Result<&[Value], BopError> {
        let Some(v) = e.get(key) else {
            return Ok(&[]);
        };
        let list = v
            .as_array()
            .ok_or_else(|| field(path, &format!("{at}/{key}"), "an array"))?;
        if list.len() > max {
            return Err(field(
                path,
                &format!("{at}/{key}"),
                &format!(
                    "at most {max} symmetries (got {}; BOP's models have at most a few dozen discrete and one continuous)",
                    list.len()
                ),
            ));
        }
        Ok(list)
    };
    let mut symmetries = ModelSymmetries::default();
    for (i, s) in list_of("symmetries_discrete", MAX_DISCRETE_SYMMETRIES)?
        .iter()
        .enumerate()
    {
        let at = format!("{at}/symmetries_discrete[{i}]");
        let m = numbers(Some(s), 16, path, &at)?;
        if m[12..] != [0.0, 0.0, 0.0, 1.0] {
            return Err(field(
                path,
                &at,
                "a 4 x 4 rigid transformation, row-major, with the last row 0, 0, 0, 1",
            ));
        }
        let r = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
        symmetries.discrete.push(RigidPose {
            r: rotation_from_rows(&r, path, &at)?,
            t: DVec3::new(m[3], m[7], m[11]),
        });
    }
    for (i, s) in list_of("symmetries_continuous", MAX_CONTINUOUS_SYMMETRIES)?
        .iter()
        .enumerate()
    {
        let at = format!("{at}/symmetries_continuous[{i}]");
        let a = numbers(s.get("axis"), 3, path, &format!("{at}/axis"))?;
        let o = numbers(s.get("offset"), 3, path, &format!("{at}/offset"))?;
        let axis = DVec3::new(a[0], a[1], a[2]);
        if axis.length() < 1e-9 {
            return Err(field(path, &format!("{at}/axis"), "a non-zero axis"));
        }
        symmetries
            .continuous
            .push((axis, DVec3::new(o[0], o[1], o[2])));
    }
    Ok(symmetries)
}

/// A matrix's nine numbers row-major, as BOP's files write them.
pub fn row_major(r: &DMat3) -> [f64; 9] {
    r.transpose().to_cols_array()
}

/// The results CSV, header first.
pub fn results_csv(estimates: &[Estimate]) -> String {
    let mut s = String::from("scene_id,im_id,obj_id,score,R,t,time\n");
    for e in estimates {
        let r: Vec<String> = row_major(&e.pose.r)
            .iter()
            .map(|x| format!("{x:.9}"))
            .collect();
        let t: Vec<String> = e
            .pose
            .t
            .to_array()
            .iter()
            .map(|x| format!("{x:.6}"))
            .collect();
        s += &format!(
            "{},{},{},{:.6},{},{},{:.6}\n",
            e.scene_id,
            e.im_id,
            e.obj_id,
            e.score,
            r.join(" "),
            t.join(" "),
            e.time
        );
    }
    s
}

/// Parses a results CSV read from `path` (header optional).
pub fn parse_results_csv(text: &str, path: &Path) -> Result<Vec<Estimate>, BopError> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || (n == 0 && line.starts_with("scene_id")) {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let bad = |column: usize, expected: &str| BopError::Field {
            file: path.to_path_buf(),
            at: format!("line {}, column {column}", n + 1),
            expected: expected.to_string(),
        };
        if cells.len() != 7 {
            return Err(bad(
                1,
                "7 comma-separated fields: scene_id,im_id,obj_id,score,R,t,time",
            ));
        }
        let column = |i: usize| 1 + cells[..i].iter().map(|c| c.len() + 1).sum::<usize>();
        let int = |i: usize| {
            cells[i]
                .trim()
                .parse::<u32>()
                .map_err(|_| bad(column(i), "a non-negative integer"))
        };
        let num = |i: usize| {
            cells[i]
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(column(i), "a finite number"))
        };
        let vec = |i: usize, len: usize| {
            let v: Option<Vec<f64>> = cells[i]
                .split_whitespace()
                .map(|x| x.parse::<f64>().ok().filter(|x| x.is_finite()))
                .collect();
            v.filter(|v| v.len() == len)
                .ok_or_else(|| bad(column(i), &format!("{len} space-separated finite numbers")))
        };
        let r = vec(4, 9)?;
        let t = vec(5, 3)?;
        out.push(Estimate {
            scene_id: int(0)?,
            im_id: int(1)?,
            obj_id: int(2)?,
            score: num(3)?,
            pose: RigidPose {
                r: DMat3::from_cols_array(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]),
                t: DVec3::new(t[0], t[1], t[2]),
            },
            time: num(6)?,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetries_are_bounded_and_must_be_rigid() {
        let path = Path::new("models_info.json");
        let entry = |sym: Value| {
            let mut e = serde_json::json!({"1": {"diameter": 100.0, "min_x": 0.0, "min_y": 0.0,
                "min_z": 0.0, "size_x": 1.0, "size_y": 1.0, "size_z": 1.0}});
            for (k, v) in sym.as_object().unwrap() {
                e["1"][k] = v.clone();
            }
            parse_models_info(&e, path)
        };
        let turn = [
            -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let ok = entry(serde_json::json!({"symmetries_discrete": [turn]})).unwrap();
        assert_eq!(
            ok[&1].symmetries.discrete[0].r,
            DMat3::from_diagonal(DVec3::new(-1.0, 1.0, -1.0))
        );
        let many = vec![turn; 3000];
        let e = entry(serde_json::json!({"symmetries_discrete": many})).unwrap_err();
        assert!(
            e.to_string().contains("at most 64 symmetries (got 3000"),
            "{e}"
        );
        let axes = vec![serde_json::json!({"axis": [0, 0, 1], "offset": [0, 0, 0]}); 100];
        let e = entry(serde_json::json!({"symmetries_continuous": axes})).unwrap_err();
        assert!(e.to_string().contains("at most 2 symmetries"), "{e}");
        let zero = [0.0; 16];
        let e = entry(serde_json::json!({"symmetries_discrete": [zero]})).unwrap_err();
        assert!(e.to_string().contains("symmetries_discrete[0]"), "{e}");
        let mut scaled = turn;
        scaled[0] = -2.0;
        let e = entry(serde_json::json!({"symmetries_discrete": [scaled]})).unwrap_err();
        assert!(e.to_string().contains("a rotation matrix"), "{e}");
    }

    #[test]
    fn results_round_trip_through_the_csv() {
        let e = Estimate {
            scene_id: 2,
            im_id: 7,
            obj_id: 3,
            score: 0.75,
            pose: RigidPose {
                r: DMat3::from_rotation_z(0.3),
                t: DVec3::new(10.0, -20.0, 800.0),
            },
            time: 1.5,
        };
        let text = results_csv(std::slice::from_ref(&e));
        let back = parse_results_csv(&text, Path::new("r.csv")).unwrap();
        assert_eq!(back.len(), 1);
        assert!(
            (back[0].pose.r - e.pose.r)
                .to_cols_array()
                .iter()
                .all(|x| x.abs() < 1e-8)
        );
        assert_eq!((back[0].scene_id, back[0].im_id, back[0].obj_id), (2, 7, 3));
        // R is row-major: the second value is R[0][1] = -sin.
        let second: f64 = text
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .nth(4)
            .unwrap()
            .split(' ')
            .nth(1)
            .unwrap()
            .parse()
            .unwrap();
        assert!((second + 0.3f64.sin()).abs() < 1e-8);
        let err = parse_results_csv("1,2,3,0.5,1 0 0,0 0 0,1\n", Path::new("bad.csv")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "bad.csv: line 1, column 11: expected 9 space-separated finite numbers"
        );
    }

    #[test]
    fn camera_and_ground_truth_files_parse_with_clear_errors() {
        let p = Path::new("scene_camera.json");
        let v = parse_json(
            r#"{"0": {"cam_K": [500, 0, 159.5, 0, 500, 119.5, 0, 0, 1], "depth_scale": 0.1,
            "cam_R_w2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_w2c": [0, 0, 1000]}}"#,
            p,
        )
        .unwrap();
        let cams = parse_scene_camera(&v, p).unwrap();
        assert_eq!(cams[&0].k.cx, 159.5);
        assert_eq!(cams[&0].depth_scale, 0.1);
        assert_eq!(cams[&0].camera_from_world.unwrap().t.z, 1000.0);
        let bad = parse_json(r#"{"0": {"cam_K": [500, 0, 159.5]}}"#, p).unwrap();
        assert_eq!(
            parse_scene_camera(&bad, p).unwrap_err().to_string(),
            "scene_camera.json: \"0\"/cam_K: expected an array of 9 finite numbers"
        );
        let err = parse_json("{\n  \"0\": [,]\n}", p).unwrap_err().to_string();
        assert!(err.starts_with("scene_camera.json:2:"), "{err}");
        let g = Path::new("scene_gt.json");
        let v = parse_json(r#"{"3": [{"obj_id": 2, "cam_R_m2c": [1, 0, 0, 0, 0, -1, 0, 1, 0], "cam_t_m2c": [1, 2, 3]}]}"#, g).unwrap();
        let gt = parse_scene_gt(&v, g).unwrap();
        assert_eq!(gt[&3][0].obj_id, 2);
        // Row-major: R[1][2] = -1 maps model z to camera -y.
        assert_eq!(
            gt[&3][0].pose.apply(DVec3::Z) - DVec3::new(1.0, 2.0, 3.0),
            DVec3::new(0.0, -1.0, 0.0)
        );
        let skew = parse_json(r#"{"3": [{"obj_id": 2, "cam_R_m2c": [2, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [1, 2, 3]}]}"#, g).unwrap();
        assert!(
            parse_scene_gt(&skew, g)
                .unwrap_err()
                .to_string()
                .contains("rotation matrix")
        );
        // Real ground truth is a rotation written to a few decimals, a little off (LM-O's
        // up to 0.0096): read as the nearest rotation. 0.5 % scaled: within; 5 %: refused.
        let turn = DMat3::from_rotation_y(0.7) * DMat3::from_rotation_x(-0.4);
        let rows = |m: DMat3| row_major(&m);
        let near = parse_json(
            &format!(
                r#"{{"3": [{{"obj_id": 2, "cam_R_m2c": {:?}, "cam_t_m2c": [1, 2, 3]}}]}}"#,
                rows(turn * 1.005)
            ),
            g,
        )
        .unwrap();
        let r = parse_scene_gt(&near, g).unwrap()[&3][0].pose.r;
        assert!((r - turn).abs_diff_eq(DMat3::ZERO, 1e-9), "{r} vs {turn}");
        let far = parse_json(
            &format!(
                r#"{{"3": [{{"obj_id": 2, "cam_R_m2c": {:?}, "cam_t_m2c": [1, 2, 3]}}]}}"#,
                rows(turn * 1.05)
            ),
            g,
        )
        .unwrap();
        assert!(parse_scene_gt(&far, g).is_err());
    }

    #[test]
    fn models_info_gives_symmetries_in_bop_layout() {
        let p = Path::new("models_info.json");
        let v = parse_json(r#"{"1": {"diameter": 120.5, "min_x": -10, "min_y": -20, "min_z": 0, "size_x": 20, "size_y": 40, "size_z": 100,
            "symmetries_discrete": [[-1, 0, 0, 0, 0, -1, 0, 5, 0, 0, 1, 0, 0, 0, 0, 1]],
            "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}}"#, p).unwrap();
        let info = parse_models_info(&v, p).unwrap();
        let s = &info[&1].symmetries;
        assert_eq!(s.discrete[0].t, DVec3::new(0.0, 5.0, 0.0));
        assert_eq!(s.discrete[0].apply(DVec3::X), DVec3::new(-1.0, 5.0, 0.0));
        assert_eq!(s.continuous[0].0, DVec3::Z);
        assert_eq!(info[&1].size.z, 100.0);
    }
}
