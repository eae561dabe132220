//! A BOP dataset re-expressed with its models in another frame: every model turned by
//! one rotation, with its vertices, box, symmetries and every ground-truth pose turned
//! with it, so that the data is the same and only the model frame differs (BOP's usual
//! z-up frame from the project's +Y-up one, say). Optionally the classes given by label
//! only, as a user writes them. Images, cameras and everything else are copied.

use super::PerceptionError;
use super::bop::{read_json, row_major};
use crate::io::FileError;
use crate::scene::ply::{parse_ply, ply_bytes};
use glam::{DMat3, DVec3};
use serde_json::{Value, json};
use std::path::Path;

/// What is changed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reframing {
    /// new_model_from_old_model.
    pub turn: DMat3,
    /// Drop every `"iri"` of `models_classes.json`: classes by their labels only.
    pub labels_only: bool,
}

/// A turn written as an axis and degrees, `x90`, `z-90`, `y180`.
pub fn parse_turn(text: &str) -> Result<DMat3, PerceptionError> {
    let bad = || {
        PerceptionError::Input(format!(
            "the turn '{text}' is not an axis and degrees (expected x90, y-90, z180, ...)"
        ))
    };
    let mut chars = text.chars();
    let axis = match chars.next().map(|c| c.to_ascii_lowercase()) {
        Some('x') => DVec3::X,
        Some('y') => DVec3::Y,
        Some('z') => DVec3::Z,
        _ => return Err(bad()),
    };
    let degrees: f64 = chars.as_str().parse().map_err(|_| bad())?;
    if !degrees.is_finite() {
        return Err(bad());
    }
    Ok(DMat3::from_axis_angle(axis, degrees.to_radians()))
}

fn mat_of_row_major(v: &[f64]) -> DMat3 {
    DMat3::from_cols_array(&[v[0], v[3], v[6], v[1], v[4], v[7], v[2], v[5], v[8]])
}

fn numbers(v: &Value) -> Option<Vec<f64>> {
    v.as_array()?.iter().map(|x| x.as_f64()).collect()
}

fn input(path: &Path, what: &str) -> PerceptionError {
    PerceptionError::Input(format!("{}: {what}", path.display()))
}

/// A `models_info.json` entry's symmetries turned: S' = T S T⁻¹ (4 x 4 row-major, mm),
/// continuous axes and offsets turned.
fn turned_symmetries(e: &mut Value, turn: DMat3, path: &Path) -> Result<(), PerceptionError> {
    if let Some(list) = e
        .get_mut("symmetries_discrete")
        .and_then(|s| s.as_array_mut())
    {
        for s in list {
            let v = numbers(s)
                .filter(|v| v.len() == 16)
                .ok_or_else(|| input(path, "a discrete symmetry is not 16 numbers"))?;
            let r = mat_of_row_major(&[v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]]);
            let t = turn * DVec3::new(v[3], v[7], v[11]);
            let r2 = row_major(&(turn * r * turn.transpose()));
            *s = json!([
                r2[0], r2[1], r2[2], t.x, r2[3], r2[4], r2[5], t.y, r2[6], r2[7], r2[8], t.z, 0.0,
                0.0, 0.0, 1.0
            ]);
        }
    }
    if let Some(list) = e
        .get_mut("symmetries_continuous")
        .and_then(|s| s.as_array_mut())
    {
        for s in list {
            for key in ["axis", "offset"] {
                if let Some(v) = s.get(key).and_then(numbers).filter(|v| v.len() == 3) {
                    s[key] = json!((turn * DVec3::from_slice(&v)).to_array());
                }
            }
        }
    }
    Ok(())
}

fn turn_models(src: &Path, out: &Path, turn: DMat3) -> Result<(), PerceptionError> {
    let info_path = src.join("models_info.json");
    let mut info = read_json(&info_path)?;
    let entries = info
        .as_object_mut()
        .ok_or_else(|| input(&info_path, "expected an object of obj_id to model info"))?;
    for (id, e) in entries.iter_mut() {
        let n: u32 = id
            .parse()
            .map_err(|_| input(&info_path, &format!("'{id}' is no obj_id")))?;
        let ply = src.join(format!("obj_{n:06}.ply"));
        let mut mesh =
            parse_ply(&crate::io::read(&ply)?, 1.0).map_err(|err| input(&ply, &err.to_string()))?;
        let t = turn.as_mat3();
        for p in &mut mesh.positions {
            *p = t * *p;
        }
        let (lo, hi) = mesh.bounds();
        for (k, v) in [("min_x", lo.x), ("min_y", lo.y), ("min_z", lo.z)] {
            e[k] = json!(v as f64);
        }
        for (k, v) in [
            ("size_x", hi.x - lo.x),
            ("size_y", hi.y - lo.y),
            ("size_z", hi.z - lo.z),
        ] {
            e[k] = json!(v as f64);
        }
        turned_symmetries(e, turn, &info_path)?;
        crate::io::write(
            &out.join(ply.file_name().expect("named")),
            &ply_bytes(&mesh, 1.0),
        )?;
    }
    let text = serde_json::to_vec_pretty(&info).expect("json");
    crate::io::write(&out.join("models_info.json"), &text)?;
    Ok(())
}

fn turn_poses(gt_path: &Path, out: &Path, turn: DMat3) -> Result<(), PerceptionError> {
    let mut gt = read_json(gt_path)?;
    for (_, instances) in gt.as_object_mut().into_iter().flatten() {
        for g in instances.as_array_mut().into_iter().flatten() {
            let r = g
                .get("cam_R_m2c")
                .and_then(numbers)
                .filter(|v| v.len() == 9)
                .ok_or_else(|| input(gt_path, "expected cam_R_m2c, 9 numbers"))?;
            // x_cam = R x_old = (R T⁻¹) x_new.
            g["cam_R_m2c"] = json!(row_major(&(mat_of_row_major(&r) * turn.transpose())));
        }
    }
    crate::io::write(out, &serde_json::to_vec_pretty(&gt).expect("json"))?;
    Ok(())
}

fn copy_tree(
    src: &Path,
    out: &Path,
    turn: DMat3,
    labels_only: bool,
) -> Result<(), PerceptionError> {
    std::fs::create_dir_all(out).map_err(FileError::io("create", out))?;
    let list = std::fs::read_dir(src).map_err(FileError::io("list", src))?;
    for entry in list {
        let entry = entry.map_err(FileError::io("list", src))?;
        let (from, to) = (entry.path(), out.join(entry.file_name()));
        let name = entry.file_name().to_string_lossy().to_string();
        if from.is_dir() {
            copy_tree(&from, &to, turn, labels_only)?;
        } else if name == "scene_gt.json" {
            turn_poses(&from, &to, turn)?;
        } else if name == "models_classes.json" && labels_only {
            let mut classes = read_json(&from)?;
            for (_, e) in classes.as_object_mut().into_iter().flatten() {
                if let Some(o) = e.as_object_mut() {
                    o.remove("iri");
                }
            }
            crate::io::write(&to, &serde_json::to_vec_pretty(&classes).expect("json"))?;
        } else if !(name.ends_with(".ply") || name == "models_info.json")
            || !src.join("models_info.json").exists()
        {
            std::fs::copy(&from, &to).map_err(FileError::io("copy", &from))?;
        }
    }
    if src.join("models_info.json").exists() {
        turn_models(src, out, turn)?;
    }
    Ok(())
}

/// Writes the dataset at `src` re-expressed by `how` into `out` (a staging folder: see
/// [`crate::io::write_folder`]).
pub fn reframe_dataset(src: &Path, out: &Path, how: &Reframing) -> Result<(), PerceptionError> {
    if !src.join("models").join("models_info.json").exists() {
        return Err(input(
            src,
            "no models/models_info.json: expected a BOP dataset's folder",
        ));
    }
    copy_tree(src, out, how.turn, how.labels_only)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_turn_parses_and_its_rows_read_back() {
        let t = parse_turn("x90").unwrap();
        assert!((t * DVec3::Y - DVec3::Z).length() < 1e-12);
        assert!(
            parse_turn("w90").is_err() && parse_turn("x").is_err() && parse_turn("xinf").is_err()
        );
        let m = parse_turn("z30").unwrap() * t;
        assert!((mat_of_row_major(&row_major(&m)) - m).abs_diff_eq(DMat3::ZERO, 1e-12));
    }
}
