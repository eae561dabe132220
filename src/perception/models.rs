//! The project's object models in BOP form (`naivphys models export DIR`): one mesh per
//! movable class of K that has a shape family and a size range, drawn by the shape
//! library at the middle of that range, in the shape library's object frame (+Y up,
//! resting on y = 0, centred on the Y axis) and in millimetres; `models_info.json` with
//! diameters, boxes and the symmetries the mesh really has (tested on the mesh, not
//! assumed from the family), and `models_classes.json` mapping obj_id to class.

use super::PerceptionError;
use super::bop::ModelInfo;
use super::metrics::{ModelSymmetries, RigidPose};
use crate::context::Knowledge;
use crate::context::knowledge::{np, short};
use crate::imagination::bodies::body_shape;
use crate::imagination::family::{MaterialKind, ShapeFamily};
use crate::scene::Mesh;
use glam::{DMat3, DVec3, Vec3};
use std::path::{Path, PathBuf};

/// Shape families of furniture and appliances: fixed, not objects to recognise.
const FIXED_FAMILIES: [ShapeFamily; 3] = [
    ShapeFamily::Table,
    ShapeFamily::Drawer,
    ShapeFamily::ClosedBox,
];

/// One exported model.
#[derive(Clone, Debug)]
pub struct ExportedModel {
    /// BOP object id (1-based, in IRI order).
    pub obj_id: u32,
    /// The class.
    pub class_iri: String,
    /// Its label (the word a narrative uses).
    pub label: String,
    /// Its default material's local name (Glass, Plastic, ...), if K gives one.
    pub material: Option<String>,
    /// Its default colour (linear RGB), if K gives one.
    pub color: Option<[f64; 3]>,
    /// The mesh, metres, shape-library object frame.
    pub mesh: Mesh,
    /// Diameter, box and symmetries, mm.
    pub info: ModelInfo,
}

/// The models the fit searches over, straight from K (what `models export` writes and
/// `load_object_models` reads back): glass where K's material is glass, symmetric about
/// up where the shape has a continuous symmetry.
pub fn searchable_models(models: &[ExportedModel]) -> Vec<super::model::ObjectModel> {
    models
        .iter()
        .map(|m| {
            super::model::ObjectModel::new(
                m.obj_id,
                &m.label,
                &m.class_iri,
                m.material
                    .as_deref()
                    .is_some_and(|x| x.eq_ignore_ascii_case("glass")),
                m.mesh.clone(),
                !m.info.symmetries.continuous.is_empty(),
            )
        })
        .collect()
}

/// Each model's obj_id: its class's `np:bopObjId` in K, so that a class added to K never
/// renumbers the others; a class without one (or whose id another class took first)
/// gets the next id after every annotated one, in IRI order.
fn assign_obj_ids(kb: &Knowledge, models: &mut [ExportedModel]) {
    let mut taken = std::collections::BTreeSet::new();
    for m in models.iter_mut() {
        let id =
            kb.k.annotation_values(&m.class_iri, &np("bopObjId"))
                .first()
                .and_then(|v| v.trim().parse::<u32>().ok())
                .filter(|&id| id > 0);
        if let Some(id) = id.filter(|id| taken.insert(*id)) {
            m.obj_id = id;
        }
    }
    let first_free = taken.iter().next_back().copied().unwrap_or(0) + 1;
    for (id, m) in (first_free..).zip(models.iter_mut().filter(|m| m.obj_id == 0)) {
        m.obj_id = id;
    }
}

/// Every movable class of K with a shape family and a size range, as a model.
pub fn project_models(kb: &Knowledge) -> Vec<ExportedModel> {
    let mut classes: Vec<String> = kb.k.classes().map(str::to_string).collect();
    classes.sort();
    let mut out = Vec::new();
    for class in classes {
        let Some(family) = kb
            .inherited(&class, "shapeFamily")
            .and_then(|(f, _)| ShapeFamily::parse(&f))
        else {
            continue;
        };
        // A category that only inherits its shape while its subclasses bring their own
        // (crockery: bowls, cups, plates) is no object of one shape.
        let own = !kb
            .k
            .annotation_values(&class, &np("shapeFamily"))
            .is_empty();
        if (!own && !kb.imaginable_subclasses(&class).is_empty())
            || kb.is_a(&class, &np("Furniture"))
        {
            continue;
        }
        if FIXED_FAMILIES.contains(&family) {
            continue;
        }
        let (Some((lo, _)), Some((hi, _))) = (
            kb.triple(&class, "sizeMinMetres"),
            kb.triple(&class, "sizeMaxMetres"),
        ) else {
            continue;
        };
        let size = Vec3::new(
            (0.5 * (lo[0] + hi[0])) as f32,
            (0.5 * (lo[1] + hi[1])) as f32,
            (0.5 * (lo[2] + hi[2])) as f32,
        );
        let material = kb
            .inherited(&class, "defaultMaterial")
            .map(|(m, _)| short(&kb.class_named(&m).unwrap_or(m)));
        let wall = material
            .as_deref()
            .map_or(MaterialKind::Other, MaterialKind::of_class)
            .wall_m();
        let shape = body_shape(family, size, wall, false);
        let color = kb
            .inherited(&class, "defaultColor")
            .and_then(|(c, _)| kb.class_named(&c))
            .and_then(|c| kb.triple(&c, "rgb"))
            .map(|(v, _)| v);
        let info = model_info(&shape.mesh);
        out.push(ExportedModel {
            obj_id: 0,
            label: kb.label(&class),
            class_iri: class,
            material,
            color,
            mesh: shape.mesh,
            info,
        });
    }
    assign_obj_ids(kb, &mut out);
    out
}

/// Vertices in mm, duplicates (shared by faces) removed.
fn points_mm(mesh: &Mesh) -> Vec<DVec3> {
    let mut pts: Vec<DVec3> = mesh
        .positions
        .iter()
        .map(|p| p.as_dvec3() * 1000.0)
        .collect();
    pts.sort_by(|a, b| a.to_array().partial_cmp(&b.to_array()).expect("finite"));
    pts.dedup_by(|a, b| (*a - *b).length() < 1e-6);
    pts
}

/// Largest distance between two points.
pub fn diameter(points: &[DVec3]) -> f64 {
    let mut best = 0.0f64;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            best = best.max(a.distance_squared(*b));
        }
    }
    best.sqrt()
}

/// The largest distance from a transformed point to its nearest original point: 0 for
/// a symmetry of the point set.
fn misfit(points: &[DVec3], s: &RigidPose) -> f64 {
    points
        .iter()
        .map(|&p| {
            let q = s.apply(p);
            points
                .iter()
                .map(|o| o.distance_squared(q))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
        .sqrt()
}

/// The 23 rotations other than the identity that map an axis-aligned box onto itself
/// (signed permutation matrices of determinant 1).
fn box_rotations() -> Vec<DMat3> {
    let mut out = Vec::new();
    for perm in [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ] {
        for signs in 0..8 {
            let mut cols = [DVec3::ZERO; 3];
            for (c, &row) in perm.iter().enumerate() {
                let s = if signs & (1 << c) == 0 { 1.0 } else { -1.0 };
                cols[c][row] = s;
            }
            let m = DMat3::from_cols(cols[0], cols[1], cols[2]);
            if (m.determinant() - 1.0).abs() < 1e-9 && m != DMat3::IDENTITY {
                out.push(m);
            }
        }
    }
    out
}

/// Whether the points are a surface of revolution about the Y axis as the shape library
/// tessellates one: every point off the axis lies on a ring (same radius and height to
/// 0.01 mm) of at least 8 points with no angular gap above a quarter turn over 2.
fn revolved_about_y(points: &[DVec3]) -> bool {
    let mut rings: std::collections::BTreeMap<(i64, i64), Vec<f64>> = Default::default();
    for p in points {
        let rho = (p.x * p.x + p.z * p.z).sqrt();
        if rho < 0.01 {
            continue;
        }
        let key = ((rho * 100.0).round() as i64, (p.y * 100.0).round() as i64);
        rings.entry(key).or_default().push(p.z.atan2(p.x));
    }
    !rings.is_empty()
        && rings.values_mut().all(|angles| {
            angles.sort_by(f64::total_cmp);
            let wrap = angles[0] + std::f64::consts::TAU - angles[angles.len() - 1];
            let gap = angles.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max);
            angles.len() >= 8 && gap <= std::f64::consts::FRAC_PI_4 + 1e-6
        })
}

/// Diameter, box and symmetries of a mesh (mm). Continuous rotation about the Y axis
/// (the shape library's axis of revolution) when the vertices form evenly spread rings
/// about it; discrete symmetries among the 23 rotations of the bounding box
/// about its centre that map the vertices onto themselves exactly (0.1 % of the
/// diameter), leaving out rotations about Y when the continuous one covers them.
pub fn model_info(mesh: &Mesh) -> ModelInfo {
    let pts = points_mm(mesh);
    let d = diameter(&pts);
    let (lo, hi) = pts.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(l, h), p| (l.min(*p), h.max(*p)),
    );
    let mut symmetries = ModelSymmetries::default();
    if revolved_about_y(&pts) {
        symmetries.continuous.push((DVec3::Y, DVec3::ZERO));
    }
    let centre = 0.5 * (lo + hi);
    for r in box_rotations() {
        if !symmetries.continuous.is_empty() && (r * DVec3::Y - DVec3::Y).length() < 1e-9 {
            continue;
        }
        let s = RigidPose {
            r,
            t: centre - r * centre,
        };
        if misfit(&pts, &s) < 1e-3 * d {
            symmetries.discrete.push(s);
        }
    }
    ModelInfo {
        diameter: d,
        min: lo,
        size: hi - lo,
        symmetries,
    }
}

fn info_json(info: &ModelInfo) -> serde_json::Value {
    let mut v = serde_json::json!({
        "diameter": info.diameter,
        "min_x": info.min.x, "min_y": info.min.y, "min_z": info.min.z,
        "size_x": info.size.x, "size_y": info.size.y, "size_z": info.size.z,
    });
    if !info.symmetries.discrete.is_empty() {
        let d: Vec<Vec<f64>> = info
            .symmetries
            .discrete
            .iter()
            .map(|s| {
                let r = s.r.transpose().to_cols_array();
                vec![
                    r[0], r[1], r[2], s.t.x, r[3], r[4], r[5], s.t.y, r[6], r[7], r[8], s.t.z, 0.0,
                    0.0, 0.0, 1.0,
                ]
            })
            .collect();
        v["symmetries_discrete"] = serde_json::json!(d);
    }
    if !info.symmetries.continuous.is_empty() {
        let c: Vec<serde_json::Value> = info
            .symmetries
            .continuous
            .iter()
            .map(|(a, o)| serde_json::json!({"axis": a.to_array(), "offset": o.to_array()}))
            .collect();
        v["symmetries_continuous"] = serde_json::json!(c);
    }
    v
}

/// Writes `models` into `dir` as a BOP models folder: `obj_NNNNNN.ply` (mm),
/// `models_info.json`, `models_classes.json`. Each file is written whole (temporary
/// file, then rename). Returns the paths written.
pub fn export_models(
    models: &[ExportedModel],
    dir: &Path,
) -> Result<Vec<PathBuf>, PerceptionError> {
    let mut written = Vec::new();
    let mut info = serde_json::Map::new();
    let mut classes = serde_json::Map::new();
    for m in models {
        let path = dir.join(format!("obj_{:06}.ply", m.obj_id));
        crate::io::write(&path, &crate::scene::ply::ply_bytes(&m.mesh, 1000.0))?;
        written.push(path);
        info.insert(m.obj_id.to_string(), info_json(&m.info));
        classes.insert(
            m.obj_id.to_string(),
            serde_json::json!({
                "class": m.label,
                "iri": m.class_iri,
                "material": m.material.as_ref().map(|s| s.to_lowercase()),
                "color": m.color,
            }),
        );
    }
    for (name, v) in [("models_info.json", info), ("models_classes.json", classes)] {
        let path = dir.join(name);
        let text = serde_json::to_string_pretty(&serde_json::Value::Object(v))?;
        crate::io::write(&path, text.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imagination::shapes;

    #[test]
    fn symmetries_are_found_on_the_mesh() {
        // A revolved cup: continuous about Y.
        let cup = model_info(&shapes::cup(0.04, 0.09, 0.003));
        assert_eq!(cup.symmetries.continuous, vec![(DVec3::Y, DVec3::ZERO)]);
        assert!((cup.diameter - 2.0 * (40.0f64.powi(2) + 45.0f64.powi(2)).sqrt()).abs() < 2.0);
        // A mug's handle breaks it; its mirror plane is not a rotation.
        let mug = model_info(&shapes::mug(0.04, 0.09, 0.003));
        assert!(mug.symmetries.continuous.is_empty(), "{:?}", mug.symmetries);
        // A box has half turns about its three axes through its centre; a square prism
        // also quarter turns about its square axis (8 in all), a cube 24.
        let boxy = model_info(&shapes::cuboid(Vec3::new(0.1, 0.2, 0.3)));
        assert_eq!(boxy.symmetries.discrete.len(), 3);
        let flip = boxy
            .symmetries
            .discrete
            .iter()
            .find(|s| s.r * DVec3::Y == -DVec3::Y)
            .unwrap();
        assert!(
            (flip.apply(DVec3::new(0.0, boxy.min.y, 0.0)).y - (boxy.min.y + boxy.size.y)).abs()
                < 1e-9
        );
        assert_eq!(
            model_info(&shapes::cuboid(Vec3::new(0.1, 0.2, 0.1)))
                .symmetries
                .discrete
                .len(),
            7
        );
        assert_eq!(
            model_info(&shapes::cuboid(Vec3::splat(0.1)))
                .symmetries
                .discrete
                .len(),
            23
        );
        // A revolved bowl is continuous about Y, whatever its tessellation.
        let bowl = model_info(&shapes::bowl(0.08, 0.05, 0.004));
        assert_eq!(bowl.symmetries.continuous.len(), 1);
        // A knife has none.
        let knife = model_info(&shapes::knife(0.2, 0.02, 0.003));
        assert!(knife.symmetries.continuous.is_empty());
    }
}
