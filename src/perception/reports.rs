//! An explanation reported: JSON and Markdown with the reason for each entity, the
//! overlay of the fitted models on the image, and the per-pixel evidence image.

use super::bop_frames::bop_pose;
use super::fit::{Explanation, ObjectModel};
use super::gravity::UpSource;
use super::observation::Observation;

/// The explanation as JSON: the support, each entity found with its class, pose,
/// evidence and runner-up, and what was not found and why.
pub fn explanation_json(
    ex: &Explanation,
    models: &[ObjectModel],
    obs: &Observation,
) -> serde_json::Value {
    let found: Vec<serde_json::Value> = ex
        .found
        .iter()
        .map(|f| {
            let m = &models[f.model];
            let pose = bop_pose(&obs.camera, f.world_from_object);
            serde_json::json!({
                "entity": f.entity,
                "class": m.class,
                "obj_id": m.obj_id,
                "cam_R_m2c": pose.r.transpose().to_cols_array(),
                "cam_t_m2c": pose.t.to_array(),
                "rest": {
                    "up_in_model": (m.stance.upright_from_model.inverse() * glam::Vec3::Y).to_array(),
                    "share_of_drops": m.stance.share,
                },
                "log_likelihood_ratio": f.llr,
                "visible_pixels": f.visible_pixels,
                "refinement_steps_that_improved": f.effort,
                "spread": {"position_m": f.spread.0, "yaw_deg": f.spread.1},
                "hypotheses": f.hypotheses,
                "why": why(f, models),
                "cues": cues_json(&f.cues),
                "runner_up": f.runner_up.map(|(c, llr)| serde_json::json!({
                    "class": models[c].class, "obj_id": models[c].obj_id, "log_likelihood_ratio": llr,
                    "cues": f.runner_up_cues.as_ref().map(cues_json),
                    "lost_on": f.runner_up_cues.as_ref().and_then(|r| f.cues.wins_over(r)).map(|(n, d)| serde_json::json!({"cue": n, "by": d})),
                })),
                "class_posterior": f.class_posterior.iter().map(|&(c, p)| serde_json::json!({
                    "class": models[c].class, "obj_id": models[c].obj_id, "p": p})).collect::<Vec<_>>(),
            })
        })
        .collect();
    let up = match obs.up {
        UpSource::Given => serde_json::json!({"from": "the camera's pose (scene_camera.json)"}),
        UpSource::FromDepth(p) => serde_json::json!({
            "from": "the support plane fitted to depth (RANSAC, then least squares)",
            "normal_in_camera": p.up_in_camera.to_array(),
            "camera_height_m": p.height_m,
            "inliers": p.inliers,
            "points": p.points,
            "rms_m": p.rms_m,
        }),
    };
    serde_json::json!({
        "up": up,
        "support": {"height_m": ex.support.0, "from": ex.support.1},
        "found": found,
        "not_found": ex.not_found.iter().map(|n| {
            let looked = n.looked.map(|l| {
                let pose = bop_pose(&obs.camera, l.world_from_object);
                serde_json::json!({
                    "class": models[l.model].class, "obj_id": models[l.model].obj_id,
                    "cam_R_m2c": pose.r.transpose().to_cols_array(),
                    "cam_t_m2c": pose.t.to_array(),
                    "log_likelihood_ratio": l.cues.total(), "cues": cues_json(&l.cues),
                    "against_most": l.cues.against_most()})
            });
            serde_json::json!({"entity": n.entity, "reason": n.reason, "best_place": looked})
        }).collect::<Vec<_>>(),
        "hypotheses": ex.hypotheses,
        "emulations": ex.emulations.iter().map(|e| serde_json::json!({
            "summary": e.summary, "prior": e.prior, "log_likelihood_ratio": e.llr,
            "refinement_steps_that_improved": e.effort, "posterior": e.posterior,
            "draws": e.draws})).collect::<Vec<_>>(),
    })
}

/// Each cue's sum, the pixels, and the cue that carried the pose.
fn cues_json(c: &super::fit::Cues) -> serde_json::Value {
    serde_json::json!({
        "depth": c.depth,
        "colour": c.colour,
        "appearance": c.appearance,
        "outline": c.outline,
        "pixels": c.pixels,
        "carried_by": c.carried_by(),
    })
}

/// The cues that speak for and against a pose, in words: "depth +4975, outline +310;
/// against it colour -930".
fn cues_words(c: &super::fit::Cues) -> String {
    let said = |keep: fn(f64) -> bool| {
        c.named()
            .into_iter()
            .filter(|(_, v)| keep(*v))
            .map(|(n, v)| format!("{n} {v:+.0}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (pro, contra) = (said(|v| v >= 0.5), said(|v| v <= -0.5));
    match (pro.is_empty(), contra.is_empty()) {
        (false, false) => format!("{pro}; against it {contra}"),
        (false, true) => pro,
        (true, false) => format!("nothing for it; against it {contra}"),
        (true, true) => "no cue says anything".into(),
    }
}

/// One sentence of evidence for a found entity: which cues carried it, and on which
/// the runner-up lost.
fn why(f: &super::fit::Fitted, models: &[ObjectModel]) -> String {
    let m = &models[f.model];
    let carried = match f.cues.carried_by() {
        Some("depth") if m.glass => "carried by its depth, where glass leaves holes".into(),
        Some(cue) => format!("carried by its {cue}"),
        None => "carried by no cue".into(),
    };
    let mut s = format!(
        "{} pixels of the {} explain the data, {carried} ({}): log-likelihood ratio {:.0} ({:.2} per pixel) against the world without it",
        f.visible_pixels,
        m.class,
        cues_words(&f.cues),
        f.llr,
        f.llr / f.visible_pixels.max(1) as f64
    );
    if let Some((c, llr)) = f.runner_up {
        let p = f.class_posterior.first().map(|x| x.1).unwrap_or(1.0);
        s += &format!(
            "; the {} rather than the {} fitted at the same place: {:.0} against {:.0} (p = {p:.2})",
            m.class, models[c].class, f.llr, llr
        );
        if let Some((cue, by)) = f.runner_up_cues.as_ref().and_then(|r| f.cues.wins_over(r)) {
            s += &format!(", the {} losing most on {cue} ({by:.0})", models[c].class);
        }
    }
    s
}

/// The explanation in Markdown.
pub fn explanation_markdown(ex: &Explanation, models: &[ObjectModel]) -> String {
    let mut s = format!(
        "# What the robot sees\n\nSupport surface at {:.3} m (from {}).\n\n",
        ex.support.0, ex.support.1
    );
    for f in &ex.found {
        s += &format!(
            "- **{}** ({}): {}.\n",
            f.entity,
            models[f.model].class,
            why(f, models)
        );
    }
    for n in &ex.not_found {
        s += &format!("- **{}** not found: {}", n.entity, n.reason);
        if let Some(l) = &n.looked {
            s += &format!(
                "; at its best place as the {}: {}",
                models[l.model].class,
                cues_words(&l.cues)
            );
        }
        s += ".\n";
    }
    if ex.emulations.len() > 1 {
        let mut by: Vec<_> = ex.emulations.iter().collect();
        by.sort_by(|a, b| b.posterior.total_cmp(&a.posterior));
        s += "\n## The emulations the narrative leaves open\n\n| emulation | prior | log-likelihood ratio | effort | posterior | draws |\n|---|---|---|---|---|---|\n";
        for e in &by {
            s += &format!(
                "| {} | {:.3} | {:.0} | {} | {:.3} | {} |\n",
                e.summary, e.prior, e.llr, e.effort, e.posterior, e.draws
            );
        }
        if let [a, b, ..] = by[..] {
            s += &format!(
                "\n{} rather than {}: the data earns it a log-likelihood ratio of {:.0} against {:.0} (priors {:.3} and {:.3}).\n",
                a.summary, b.summary, a.llr, b.llr, a.prior, b.prior
            );
        }
    }
    s + &format!("\n{} hypotheses rendered and scored.\n", ex.hypotheses)
}

/// The RGB image with each found entity's silhouette outline drawn in (CPU z-buffer of
/// the fitted models).
pub fn overlay(obs: &Observation, ex: &Explanation, models: &[ObjectModel]) -> image::RgbImage {
    let (w, h) = (obs.width, obs.height);
    let mut img = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let c = obs.rgb[y as usize * w + x as usize] * 255.0;
        image::Rgb([c.x as u8, c.y as u8, c.z as u8])
    });
    let colours = [
        [255, 40, 40],
        [40, 220, 40],
        [60, 120, 255],
        [255, 200, 0],
        [255, 0, 255],
        [0, 220, 220],
    ];
    for (n, f) in ex.found.iter().enumerate() {
        let m = &models[f.model];
        let pose = bop_pose(&obs.camera, f.world_from_object);
        let points: Vec<glam::DVec3> = m
            .mesh
            .positions
            .iter()
            .map(|p| p.as_dvec3() * 1000.0)
            .collect();
        let depth = super::metrics::render_depth(&points, &m.mesh.triangles, &pose, &obs.k, (w, h));
        for y in 0..h {
            for x in 0..w {
                let inside = |x: usize, y: usize| depth[y * w + x] > 0.0;
                if !inside(x, y) {
                    continue;
                }
                let edge = x == 0
                    || y == 0
                    || x + 1 == w
                    || y + 1 == h
                    || !inside(x - 1, y)
                    || !inside(x + 1, y)
                    || !inside(x, y - 1)
                    || !inside(x, y + 1);
                if edge {
                    img.put_pixel(x as u32, y as u32, image::Rgb(colours[n % colours.len()]));
                }
            }
        }
    }
    img
}

/// The evidence of an explanation drawn on the image (`fit::evidence_map`): the RGB image
/// dimmed, and where a fitted object is seen, green as far as the data is better
/// explained with it than without it, red as far as worse (full at 4 log units a pixel).
pub fn evidence_image(obs: &Observation, map: &[f32]) -> image::RgbImage {
    let w = obs.width;
    image::RgbImage::from_fn(w as u32, obs.height as u32, |x, y| {
        let s = y as usize * w + x as usize;
        let grey = obs.rgb[s].dot(glam::Vec3::splat(1.0 / 3.0)) * 0.35 * 255.0;
        let v = (map[s] / 4.0).clamp(-1.0, 1.0);
        let strong = 80.0 + 175.0 * v.abs();
        let c = match map[s] {
            0.0 => [grey, grey, grey],
            x if x > 0.0 => [grey * 0.5, strong, grey * 0.5],
            _ => [strong, grey * 0.5, grey * 0.5],
        };
        image::Rgb(c.map(|v| v as u8))
    })
}
