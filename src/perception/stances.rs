//! The ways each model rests on the support, from its mesh: imagined drops
//! ([`crate::physics::resting`]), remembered per model content in a cache folder so
//! that a dataset's models are dropped once.
//!
//! The cache is `$NAIVPHYS_CACHE`, else `$XDG_CACHE_HOME/naivphys`, else
//! `~/.cache/naivphys`: one `rests-<key>.json` per model, the key a hash of its vertices,
//! its symmetries and the drops' parameters. A file that does not read back is dropped
//! again and rewritten (atomically); a folder that cannot be written only costs the
//! drops next time.

use super::evaluate::EvalModel;
use super::model::Stance;
use crate::context::hashing::KeyHasher;
use crate::physics::resting::{
    DropParams, RestingPose, hollow_depth, hull_of, resting_poses, tipping_margin,
};
use glam::{Quat, Vec3};
use serde_json::{Value, json};
use std::hash::Hasher;
use std::path::{Path, PathBuf};

/// Rests rarer than this share of the drops are not searched, unless a placement on
/// one of the model's largest faces ended there (a bottle standing: rare when thrown,
/// usual when set down).
pub const MIN_SEARCHED_SHARE: f64 = 0.02;

/// Bumped when the drops change what they find.
const CACHE_VERSION: u64 = 1;

/// The cache folder (see the module's documentation); None where no variable names one.
pub fn cache_dir() -> Option<PathBuf> {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("NAIVPHYS_CACHE")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("naivphys")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("naivphys")))
}

/// A model's symmetries as rotations of its frame (the identity left out).
pub fn symmetry_rotations(m: &EvalModel) -> Vec<Quat> {
    m.symmetries
        .iter()
        .map(|s| Quat::from_mat3(&s.r.as_mat3()).normalize())
        .filter(|q| q.angle_between(Quat::IDENTITY) > 1e-4)
        .collect()
}

fn points_m(m: &EvalModel) -> Vec<Vec3> {
    m.points.iter().map(|p| (*p * 1e-3).as_vec3()).collect()
}

fn cache_key(points: &[Vec3], symmetries: &[Quat], params: &DropParams) -> u64 {
    let mut h = KeyHasher::default();
    h.write_u64(CACHE_VERSION);
    for p in points {
        for c in p.to_array() {
            h.write_u32(c.to_bits());
        }
    }
    for q in symmetries {
        for c in q.to_array() {
            h.write_u32(c.to_bits());
        }
    }
    h.write_u64(params.drops as u64);
    h.write_u64(params.seed);
    h.write_u32(params.seconds.to_bits());
    h.write_u32(params.same_within.to_bits());
    h.finish()
}

fn rests_json(rests: &[RestingPose]) -> Value {
    json!({
        "version": CACHE_VERSION,
        "rests": rests.iter().map(|r| json!({
            "up_in_model": r.up_in_model.to_array(),
            "share": r.share,
            "placed": r.placed,
        })).collect::<Vec<_>>(),
    })
}

fn rests_of_json(v: &Value) -> Option<Vec<RestingPose>> {
    if v.get("version")?.as_u64()? != CACHE_VERSION {
        return None;
    }
    v.get("rests")?
        .as_array()?
        .iter()
        .map(|r| {
            let up: Vec<f32> = r
                .get("up_in_model")?
                .as_array()?
                .iter()
                .map(|c| c.as_f64().map(|c| c as f32))
                .collect::<Option<_>>()?;
            let up = Vec3::from_slice(up.get(..3)?).try_normalize()?;
            Some(RestingPose {
                up_in_model: up,
                upright_from_model: Quat::from_rotation_arc(up, Vec3::Y),
                share: r.get("share")?.as_f64()?,
                placed: r.get("placed")?.as_bool()?,
            })
        })
        .collect()
}

/// How model `m` rests on a plane, largest share first: read from `cache` where it
/// holds them, else dropped (and written there). None for a mesh that spans no volume.
pub fn model_rests(
    m: &EvalModel,
    params: &DropParams,
    cache: Option<&Path>,
) -> Option<Vec<RestingPose>> {
    let points = points_m(m);
    let symmetries = symmetry_rotations(m);
    let file = cache.map(|d| {
        d.join(format!(
            "rests-{:016x}.json",
            cache_key(&points, &symmetries, params)
        ))
    });
    if let Some(known) = file
        .as_ref()
        .and_then(|f| std::fs::read(f).ok())
        .and_then(|b| serde_json::from_slice::<Value>(&b).ok())
        .and_then(|v| rests_of_json(&v))
    {
        return Some(known);
    }
    let rests = resting_poses(&points, &symmetries, params)?;
    if let Some(f) = file {
        let text = serde_json::to_vec_pretty(&rests_json(&rests)).unwrap_or_default();
        // A cache that cannot be written only costs the drops next time.
        let _ = crate::io::write_atomic(&f, &text);
    }
    Some(rests)
}

/// A rest on an opening (the body hollower than this under the face it stands on, see
/// [`hollow_depth`]) is not searched: things are set down hollow side up, a cup on its
/// base, not its rim.
pub const MAX_HOLLOW_BASE: f32 = 0.3;

/// K's size range of a class (`np:sizeMinMetres`, `np:sizeMaxMetres`: x, height, z as
/// the class stands).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassSize {
    /// Smallest x, y (height), z, metres.
    pub min: [f64; 3],
    /// Largest.
    pub max: [f64; 3],
}

/// How far `extent` (x, height, z of a model upright in a stance) lies outside `size`
/// (0 inside; else the largest relative excess over any side, the two horizontal
/// sides matched in either order, since the fit turns the model about the vertical).
pub fn size_mismatch(extent: Vec3, size: &ClassSize) -> f64 {
    let outside = |v: f64, lo: f64, hi: f64| {
        let v = v.max(1e-9);
        (lo / v - 1.0).max(v / hi.max(1e-9) - 1.0).max(0.0)
    };
    let (x, y, z) = (extent.x as f64, extent.y as f64, extent.z as f64);
    let height = outside(y, size.min[1], size.max[1]);
    let straight = outside(x, size.min[0], size.max[0]).max(outside(z, size.min[2], size.max[2]));
    let crossed = outside(z, size.min[0], size.max[0]).max(outside(x, size.min[2], size.max[2]));
    height.max(straight.min(crossed))
}

/// A rest that a tilt of the support by less than this undoes (see [`tipping_margin`])
/// is not searched: a bottle lying rolls at a nudge (its mesh's strip tips at 3.7
/// degrees for the project's 48-sided bodies of revolution), where things set down stay
/// (20 degrees and more standing, 45 for a box on a side).
pub const MIN_TIPPING_MARGIN: f32 = 10.0 * std::f32::consts::PI / 180.0;

/// A stance's extent is this much further outside K's size of the class than the best
/// stance's, and it is not searched: K says how the class stands (a carton is tall),
/// where the data alone cannot tell (RGB only: a carton lying nearer looks like one
/// standing).
pub const SIZE_MISMATCH_MARGIN: f64 = 0.25;

/// The rests the fit searches, as stances, each with whether the model is a body of
/// revolution about its up direction there (its symmetries turn about that axis by more
/// than eight different angles): those common enough ([`MIN_SEARCHED_SHARE`]), that a
/// nudge does not undo ([`MIN_TIPPING_MARGIN`]), standing on a base rather than an
/// opening ([`MAX_HOLLOW_BASE`]), and, where K gives the class's size,
/// as near to it as the nearest ([`SIZE_MISMATCH_MARGIN`]). Where a rule would leave
/// none it is not applied.
pub fn searched_stances(
    m: &EvalModel,
    rests: &[RestingPose],
    size: Option<&ClassSize>,
) -> Vec<(Stance, bool)> {
    let symmetries = symmetry_rotations(m);
    let points = points_m(m);
    let keep = |list: Vec<RestingPose>, rule: &dyn Fn(&RestingPose) -> bool| {
        let kept: Vec<RestingPose> = list.iter().copied().filter(|r| rule(r)).collect();
        if kept.is_empty() { list } else { kept }
    };
    let common = keep(rests.to_vec(), &|r| {
        r.share >= MIN_SEARCHED_SHARE || r.placed
    });
    let on_base = match hull_of(&points) {
        Some(hull) => {
            let stays = keep(common, &|r| {
                tipping_margin(&hull, r.up_in_model) >= MIN_TIPPING_MARGIN
            });
            keep(stays, &|r| {
                hollow_depth(&hull, &points, &m.triangles, r.up_in_model) <= MAX_HOLLOW_BASE
            })
        }
        None => common,
    };
    let extent = |r: &RestingPose| {
        let (lo, hi) = points.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| {
                let q = r.upright_from_model * *p;
                (lo.min(q), hi.max(q))
            },
        );
        hi - lo
    };
    let sized = match size {
        Some(size) => {
            let best = on_base
                .iter()
                .map(|r| size_mismatch(extent(r), size))
                .fold(f64::INFINITY, f64::min);
            keep(on_base, &|r| {
                size_mismatch(extent(r), size) <= best + SIZE_MISMATCH_MARGIN
            })
        }
        None => on_base,
    };
    sized
        .iter()
        .enumerate()
        .map(|(index, r)| {
            // Distinct turns about the up axis: a body lying has flips about it, not turns.
            let mut about_up: Vec<i32> = symmetries
                .iter()
                .filter_map(|q| {
                    let (axis, angle) = q.to_axis_angle();
                    (axis.dot(r.up_in_model).abs() > 0.999).then(|| {
                        (angle.to_degrees() * axis.dot(r.up_in_model).signum()).round() as i32
                    })
                })
                .collect();
            about_up.sort_unstable();
            about_up.dedup();
            let about_up = about_up.len();
            (
                Stance {
                    upright_from_model: r.upright_from_model,
                    share: r.share,
                    index,
                },
                about_up > 8,
            )
        })
        .collect()
}
