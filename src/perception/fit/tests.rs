//! The fit's unit tests: explanation order, starts, assignment, posterior, resting pose.

use super::assignment::best_assignment;
use super::proposals::candidate_positions;
use super::search_pose::FitOption;
use super::search_pose::SearchPose;
use super::{POSTERIOR_TEMPERATURE, class_posterior, explanation_order, figure_parts};
use crate::imagination::shapes::cuboid;
use crate::perception::attention::Attended;
use crate::perception::model::{ObjectModel, Placement, Target};
use crate::perception::observation::Observation;
use glam::{Vec2, Vec3};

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
        pose: SearchPose {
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
        up: crate::perception::gravity::UpSource::Given,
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
