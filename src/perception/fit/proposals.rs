//! Where a model's search starts: candidate positions from the figure (and its holes
//! in the depth, for glass), at a few headings; all headings again in the second round.

use super::search_pose::SearchPose;
use crate::perception::evidence::Evidence;
use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use crate::perception::observation::Observation;
use glam::Vec3;

/// Where the entity may stand, from the figure blobs: for a resting object, the points
/// of the support below each blob's pixels (sampled), pushed back by its radius; for a
/// held one, points along each blob's middle ray at its depth.
pub(super) fn candidate_positions(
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

/// The first hypotheses of a model: its candidate positions, each at four headings (one
/// for a model symmetric about up).
pub(super) fn start_hypotheses(
    obs: &Observation,
    ev: &Evidence,
    m: &ObjectModel,
    placement: Placement,
    support: f32,
) -> Vec<SearchPose> {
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
                .map(move |&yaw| SearchPose { position: p, yaw })
        })
        .collect()
}

/// `pose` at the 12 headings of a full turn (the pose alone for a model symmetric about
/// its up axis): the second round's starts, since what hides part of it is known now.
pub(super) fn all_headings(m: &ObjectModel, pose: SearchPose) -> Vec<SearchPose> {
    if m.symmetric_about_up {
        return vec![pose];
    }
    (0..12)
        .map(|k| SearchPose {
            yaw: pose.yaw + k as f32 * std::f32::consts::TAU / 12.0,
            ..pose
        })
        .collect()
}
