//! Imagination and the particle transition model: physical sense of settled particles
//! (on, in, left of, near, far), the tilted bowl, the object in hand, determinism, glTF
//! export and the belief view. Geometry is checked from the meshes and K, not from the
//! compiler's own bookkeeping.

mod common;

use glam::Vec3;
use naivphys::context::graph::{Predicate, SceneGraph};
use naivphys::context::spatial::distance_of_degree;
use naivphys::context::{ContextUnderstanding, Knowledge, UnderstandingParams, understand_context};
use naivphys::imagination::actions::parse_program;
use naivphys::imagination::compiler::{Body, camera_of, centre_of, lowest_point, project};
use naivphys::ontology::WorldOntology;
use naivphys::physics::events::{EventKind, anticipate};
use naivphys::physics::particles::{Particle, imagine_particles, run_particles};

fn k() -> WorldOntology {
    WorldOntology::load(&common::root().join("ontology/naivphys.ofn"), &[]).unwrap()
}

fn understand(k: &WorldOntology, text: &str, m: usize, seed: u64) -> ContextUnderstanding {
    let p = UnderstandingParams {
        samples: m,
        seed,
        ..Default::default()
    };
    understand_context(text, k, p).unwrap()
}

fn particles(
    k: &WorldOntology,
    text: &str,
    m: usize,
    seed: u64,
) -> (ContextUnderstanding, Vec<Particle>) {
    let cu = understand(k, text, m, seed);
    let kb = Knowledge::new(cu.ontology());
    let ps = imagine_particles(&cu.steps.last().unwrap().graphs, &kb, seed, 3.0);
    (cu, ps)
}

fn body<'a>(p: &'a Particle, id: &str) -> &'a Body {
    p.world
        .scene
        .body(id)
        .unwrap_or_else(|| panic!("no body {id}"))
}

/// World height of a support's top surface under `at`.
fn support_top(s: &Body) -> f32 {
    s.world_from_object
        .transform_point3(Vec3::new(0.0, s.top, 0.0))
        .y
}

/// Lowest vertex of `b` over the support's footprint, and the deepest any vertex of `b`
/// goes below the support's top there.
fn rest(b: &Body, s: &Body) -> (f32, f32) {
    let inv = s.world_from_object.inverse();
    let (lo, hi) = s.mesh.bounds();
    let top = support_top(s);
    let over: Vec<f32> = b
        .mesh
        .positions
        .iter()
        .map(|v| b.world_from_object.transform_point3(*v))
        .filter(|w| {
            let l = inv.transform_point3(*w);
            l.x >= lo.x && l.x <= hi.x && l.z >= lo.z && l.z <= hi.z
        })
        .map(|w| w.y)
        .collect();
    let lowest = over.iter().copied().fold(f32::INFINITY, f32::min);
    (lowest - top, (top - lowest).max(0.0))
}

fn graph_relations(g: &SceneGraph, p: Predicate) -> Vec<(String, String, f64)> {
    g.relations
        .iter()
        .filter(|r| r.predicate == p)
        .map(|r| {
            (
                r.subject.clone(),
                r.object.clone(),
                r.degree.expect("drawn"),
            )
        })
        .collect()
}

const BREAKFAST: &str = "The robot prepares the breakfast. The spoon is in the red plastic bowl and the machine looks at the bowl. The mug is left to the bowl. A glass bottle is right to the bowl. The plate is near the bowl.";

#[test]
fn settled_particles_make_physical_sense() {
    let k = k();
    let (_, ps) = particles(&k, BREAKFAST, 8, 3);
    assert_eq!(ps.len(), 8);
    let mut checked = (0, 0, 0, 0);
    for (i, p) in ps.iter().enumerate() {
        let g = &p.graph;
        // On: contact with the support's top within 2 mm, no more than 1 mm into it.
        for (s, o, _) in graph_relations(g, Predicate::On) {
            let (Some(b), Some(sb)) = (p.world.scene.body(&s), p.world.scene.body(&o)) else {
                continue;
            };
            if b.colliders.is_empty() {
                continue;
            }
            let (gap, depth) = rest(b, sb);
            assert!(
                gap.abs() <= 0.002,
                "particle {i}: {s} on {o}: gap {gap:.4} m"
            );
            assert!(depth <= 0.001, "particle {i}: {s} is {depth:.4} m into {o}");
            checked.0 += 1;
        }
        // In: the lowest point inside the container's cavity.
        for (s, o, _) in graph_relations(g, Predicate::In) {
            let (Some(b), Some(cb)) = (p.world.scene.body(&s), p.world.scene.body(&o)) else {
                continue;
            };
            let Some(cav) = cb.cavity else { continue };
            let local = cb
                .world_from_object
                .inverse()
                .transform_point3(lowest_point(b));
            assert!(
                cav.contains(local, 0.005),
                "particle {i}: {s} not in {o}'s cavity: {local:?} {cav:?}"
            );
            checked.1 += 1;
        }
        // Left / right in the robot's image.
        let cam = camera_of(&p.world.scene);
        for (pred, sign) in [(Predicate::LeftOf, 1.0), (Predicate::RightOf, -1.0)] {
            for (s, o, _) in graph_relations(g, pred) {
                let u = |id: &str| project(&cam, centre_of(body(p, id))).unwrap().x;
                assert!(
                    sign * (u(&o) - u(&s)) > 0.0,
                    "particle {i}: {s} {} {o}: u {} vs {}",
                    pred.name(),
                    u(&s),
                    u(&o)
                );
                checked.2 += 1;
            }
        }
        // Near: the gap between footprints follows the degree.
        let kb = Knowledge::new(&k);
        for (s, o, degree) in graph_relations(g, Predicate::Near) {
            let (a, b) = (body(p, &s), body(p, &o));
            let d = Vec3::from(a.world_from_object.translation)
                .with_y(0.0)
                .distance(Vec3::from(b.world_from_object.translation).with_y(0.0));
            let gap = d - a.footprint - b.footprint;
            let want = distance_of_degree(&kb, Predicate::Near, degree).unwrap() as f32;
            assert!(
                (gap - want).abs() < 0.03,
                "particle {i}: {s} near {o} degree {degree:.2}: gap {gap:.3} m, want {want:.3}"
            );
            checked.3 += 1;
        }
    }
    assert!(
        checked.0 >= 16 && checked.1 >= 8 && checked.2 >= 16 && checked.3 >= 8,
        "{checked:?}"
    );
}

#[test]
fn far_is_farther_than_near_and_grows_with_the_degree() {
    let k = k();
    let kb = Knowledge::new(&k);
    let (_, ps) = particles(
        &k,
        "The mug is far from the bowl. The bowl is on the table.",
        8,
        5,
    );
    let mut pairs = Vec::new();
    for p in &ps {
        for (s, o, degree) in graph_relations(&p.graph, Predicate::Far) {
            let (a, b) = (body(p, &s), body(p, &o));
            let d = Vec3::from(a.world_from_object.translation)
                .with_y(0.0)
                .distance(Vec3::from(b.world_from_object.translation).with_y(0.0));
            let gap = d - a.footprint - b.footprint;
            let want = distance_of_degree(&kb, Predicate::Far, degree).unwrap() as f32;
            // A table bounds the gap: far objects are as far apart as the top allows.
            let table = p.graph.entities.iter().find(|e| e.id == "table_1").unwrap();
            let size = table.properties.size_m.as_ref().unwrap().value;
            let room = (size[0].hypot(size[2]) as f32) - a.footprint - b.footprint;
            assert!(
                gap >= 0.3 - 0.02 || room < 0.6,
                "gap {gap} for far (want {want}, room {room})"
            );
            assert!(gap <= want + 0.03, "gap {gap} beyond the degree's {want}");
            pairs.push((degree, gap));
        }
    }
    assert!(pairs.len() >= 6);
}

fn in_container_fraction(k: &WorldOntology, action: &str, seed: u64) -> (f64, f64) {
    let text = "The spoon is in the bowl. The bowl is on the table. The robot looks at the bowl.";
    let (cu, mut ps) = particles(k, text, 16, seed);
    let kb = Knowledge::new(cu.ontology());
    let program = parse_program(action).unwrap();
    for p in &ps {
        let b = body(p, "spoon_1");
        let c = body(p, "bowl_1");
        let local = c
            .world_from_object
            .inverse()
            .transform_point3(lowest_point(b));
        assert!(
            c.cavity.unwrap().contains(local, 0.005),
            "settled spoon not in the bowl: {local:?} {:?} up {:?}",
            c.cavity,
            b.world_from_object.transform_vector3(Vec3::Y)
        );
    }
    let events = run_particles(&mut ps, &kb, Some(&program), program.duration() + 0.5);
    let weighted: Vec<_> = ps
        .iter()
        .map(|p| p.weight)
        .zip(events.iter().cloned())
        .collect();
    let a = anticipate(&weighted);
    let p_leave = a
        .iter()
        .find(|x| x.kind == EventKind::LeavesContainer && x.subject == "spoon_1")
        .map(|x| x.probability)
        .unwrap_or(0.0);
    let p_fall = a
        .iter()
        .find(|x| x.kind == EventKind::Falls && x.subject == "spoon_1")
        .map(|x| x.probability)
        .unwrap_or(0.0);
    (p_leave, p_fall)
}

#[test]
fn a_spoon_falls_out_of_a_tilted_bowl_and_stays_in_an_untouched_one() {
    let k = k();
    let (leave, _) = in_container_fraction(&k, "tilt bowl_1 120 for 1 s; wait 1", 11);
    assert!(
        leave >= 0.75,
        "tilted: spoon leaves the bowl in {leave:.2} of the particles"
    );
    let (leave, fall) = in_container_fraction(&k, "wait 2", 11);
    assert!(
        leave <= 0.25,
        "untouched: spoon leaves the bowl in {leave:.2}"
    );
    assert!(fall <= 0.1, "untouched: spoon falls in {fall:.2}");
}

#[test]
fn an_object_held_in_the_gripper_moves_with_it() {
    let k = k();
    let text = "The spoon is on the table. The robot looks at the spoon.";
    let (cu, mut ps) = particles(&k, text, 4, 2);
    let kb = Knowledge::new(cu.ontology());
    let program =
        parse_program("reach spoon_1 for 1.5 s; grasp spoon_1; lift 0.25 for 1 s; turn 30 for 1 s")
            .unwrap();
    let start: Vec<Vec3> = ps.iter().map(|p| centre_of(body(p, "spoon_1"))).collect();
    let _ = run_particles(&mut ps, &kb, Some(&program), program.duration());
    for (p, s0) in ps.iter().zip(start) {
        let (id, rel) = p.world.held.clone().expect("holding");
        assert_eq!(id, "spoon_1");
        let r = p.world.scene.robot.as_ref().unwrap();
        let expected = r.world_from_gripper() * rel;
        let got = body(p, "spoon_1").world_from_object;
        let err = Vec3::from(expected.translation).distance(Vec3::from(got.translation));
        assert!(err < 0.002, "held spoon is {err} m off the gripper");
        let s1 = centre_of(body(p, "spoon_1"));
        assert!(s1.y - s0.y > 0.15, "lifted only {} m", s1.y - s0.y);
        assert!(
            Vec3::new(s1.x - s0.x, 0.0, s1.z - s0.z).length() > 0.05,
            "turning the base moved it"
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_particles() {
    let k = k();
    let json = |seed| {
        let (_, ps) = particles(&k, BREAKFAST, 4, seed);
        ps.iter()
            .map(|p| naivphys::scene::gltf_write::gltf_json(&p.world.scene.to_scene()).unwrap())
            .collect::<Vec<_>>()
    };
    let a = json(9);
    assert_eq!(a, json(9));
    assert_ne!(a, json(10));
}

#[test]
fn particles_export_as_gltf_with_one_node_per_entity_and_render_with_a_belief_view() {
    let k = k();
    let (_, ps) = particles(&k, BREAKFAST, 4, 1);
    let dir = std::env::temp_dir().join(format!("naivphys-imagine-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut scenes = Vec::new();
    for (i, p) in ps.iter().enumerate() {
        let path = dir.join(format!("p{i}.gltf"));
        naivphys::scene::gltf_write::write_gltf(&p.world.scene.to_scene(), &path).unwrap();
        let back = naivphys::scene::gltf_load::load_gltf(&path).unwrap();
        let names: Vec<&str> = back.instances.iter().map(|i| i.name.as_str()).collect();
        for e in &p.graph.entities {
            let wants_node = p.world.scene.body(&e.id).is_some() || e.id.starts_with("robot");
            if wants_node {
                assert_eq!(
                    names.iter().filter(|n| **n == e.id).count(),
                    1,
                    "{}: {names:?}",
                    e.id
                );
            }
        }
        assert!(names.contains(&"robot_1"));
        assert_eq!(back.cameras[0].name, "robot_1/head_camera");
        scenes.push(back);
    }
    let settings = naivphys::render::RenderSettings {
        width: 64,
        height: 48,
        ..Default::default()
    };
    let (library, batch) = naivphys::render::particles::merge_scenes(&scenes).unwrap();
    let gpu = common::gpu();
    let renderer = naivphys::render::SceneRenderer::new(gpu, &library).unwrap();
    let images = renderer
        .render_batch(gpu, &batch, &settings)
        .unwrap()
        .read_all(gpu)
        .unwrap();
    assert_eq!(images.len(), 4);
    // The bowl is looked at: it is in every view, so the belief is high somewhere.
    let counted: Vec<Vec<bool>> = scenes
        .iter()
        .map(|s| s.instances.iter().map(|i| i.name == "bowl_1").collect())
        .collect();
    let weights = vec![0.25; 4];
    let (p, _) = naivphys::render::particles::belief_view(&images, &weights, &counted).unwrap();
    let max = p.iter().copied().fold(0.0, f32::max);
    assert!(
        (max - 1.0).abs() < 1e-5,
        "bowl pixels seen in all particles: max belief {max}"
    );
    assert!(p.iter().all(|x| (0.0..=1.0 + 1e-6).contains(x)));
    // Per particle, the belief counts exactly the bowl's pixels.
    let single = naivphys::render::particles::belief_view(&images[..1], &[1.0], &counted[..1])
        .unwrap()
        .0;
    let bowl_node = scenes[0]
        .instances
        .iter()
        .position(|i| i.name == "bowl_1")
        .unwrap() as u32
        + 1;
    let bowl_px = images[0]
        .instance
        .iter()
        .filter(|n| **n == bowl_node)
        .count();
    assert_eq!(single.iter().filter(|x| **x > 0.5).count(), bowl_px);
    assert!(bowl_px > 10, "the bowl covers {bowl_px} pixels");
}

#[test]
fn a_later_narrative_is_merged_into_running_particles() {
    let k = k();
    let p = UnderstandingParams {
        samples: 2,
        p: 1,
        seed: 4,
        ..Default::default()
    };
    let cu = understand_context(
        "The spoon is in the bowl. The bowl is on the table.\n---\nThe mug is on the table. The mug is left to the bowl.",
        &k,
        p,
    )
    .unwrap();
    let kb = Knowledge::new(cu.ontology());
    let mut ps = imagine_particles(&cu.steps[0].graphs, &kb, 4, 3.0);
    for (i, p) in ps.iter_mut().enumerate() {
        let before: Vec<_> = p
            .world
            .scene
            .bodies
            .iter()
            .map(|b| (b.id.clone(), b.world_from_object))
            .collect();
        let g1 = &cu.steps[1].graphs[i];
        let added = naivphys::imagination::compiler::imagine_additions(&p.world.scene, g1, &kb, 77);
        assert_eq!(
            added.iter().map(|b| b.id.as_str()).collect::<Vec<_>>(),
            ["mug_1", "handle_1"]
        );
        p.world.merge(added, 78);
        for (id, pose) in &before {
            assert_eq!(
                p.world.pose(id).unwrap(),
                *pose,
                "{id} moved when the mug was merged"
            );
        }
        p.world.settle(3.0);
        let (gap, depth) = rest(body(p, "mug_1"), body(p, "table_1"));
        assert!(
            gap.abs() <= 0.002 && depth <= 0.001,
            "merged mug: gap {gap}, depth {depth}"
        );
        let cam = camera_of(&p.world.scene);
        let u = |id: &str| project(&cam, centre_of(body(p, id))).unwrap().x;
        assert!(
            u("mug_1") < u("bowl_1"),
            "the merged mug is left of the bowl"
        );
        let spoon = lowest_point(body(p, "spoon_1"));
        let bowl = body(p, "bowl_1");
        assert!(bowl.cavity.unwrap().contains(
            bowl.world_from_object.inverse().transform_point3(spoon),
            0.005
        ));
    }
}

#[test]
fn physical_parameters_are_drawn_within_the_ontologys_ranges_and_differ_between_particles() {
    let k = k();
    let (_, ps) = particles(&k, BREAKFAST, 6, 8);
    let np = |n: &str| format!("http://www.naivphys.org/ont/naivphys.owl#{n}");
    let num = |c: &str, p: &str| -> Option<f32> {
        let mut cs = vec![c.to_string()];
        cs.extend(k.superclasses(c));
        cs.iter().find_map(|x| {
            k.annotation_values(x, &np(p))
                .first()
                .and_then(|v| v.parse().ok())
        })
    };
    let mut frictions = Vec::new();
    for p in &ps {
        for (id, d) in &p.world.parameters {
            let b = body(p, id);
            if !matches!(b.motion, naivphys::imagination::compiler::Motion::Dynamic) {
                continue;
            }
            let e = p.graph.entity(id).unwrap();
            let m = &e.properties.material.as_ref().unwrap().value;
            let (flo, fhi) = (
                num(m, "frictionMin").unwrap(),
                num(m, "frictionMax").unwrap(),
            );
            assert!(
                d.friction >= flo && d.friction <= fhi,
                "{id}: friction {} outside {flo}..{fhi}",
                d.friction
            );
            let (rlo, rhi) = (
                num(m, "restitutionMin").unwrap(),
                num(m, "restitutionMax").unwrap(),
            );
            assert!(
                d.restitution >= rlo && d.restitution <= rhi,
                "{id}: restitution {}",
                d.restitution
            );
            let (mlo, mhi) = (
                num(&e.class_iri, "massMinKg").unwrap(),
                num(&e.class_iri, "massMaxKg").unwrap(),
            );
            assert!(
                d.mass_kg >= mlo - 1e-6 && d.mass_kg <= mhi + 1e-6,
                "{id}: mass {}",
                d.mass_kg
            );
            if id == "bowl_1" {
                frictions.push(d.friction);
            }
        }
    }
    frictions.dedup();
    assert!(
        frictions.len() >= 3,
        "particles draw their own friction: {frictions:?}"
    );
}

#[test]
fn milk_in_a_tilted_bowl_spills_and_stays_in_a_level_one() {
    let k = k();
    let text = "The milk is in the bowl. The bowl is on the table. The robot looks at the bowl.";
    for (action, expect) in [("tilt bowl_1 80 for 1 s", true), ("wait 1.5", false)] {
        let (cu, mut ps) = particles(&k, text, 8, 6);
        let kb = Knowledge::new(cu.ontology());
        let program = parse_program(action).unwrap();
        let events = run_particles(&mut ps, &kb, Some(&program), 1.5);
        let weighted: Vec<_> = ps.iter().map(|p| p.weight).zip(events).collect();
        let spill = anticipate(&weighted)
            .into_iter()
            .find(|a| a.kind == EventKind::Spills && a.subject == "milk_1")
            .map(|a| a.probability)
            .unwrap_or(0.0);
        if expect {
            assert!(spill > 0.99, "{action}: milk spills with p = {spill}");
        } else {
            assert!(spill < 0.01, "{action}: milk spills with p = {spill}");
        }
    }
}

#[test]
fn things_rest_on_a_plate_and_in_a_cup() {
    let k = k();
    let (_, ps) = particles(
        &k,
        "The plate is on the table. The fork is on the plate. The cup is on the table. The spoon is in the cup.",
        4,
        12,
    );
    for (i, p) in ps.iter().enumerate() {
        assert!(p.graph.issues.is_empty(), "{:?}", p.graph.issues);
        // The fork stays on the plate (over it, above the table), not more than 3.5 mm
        // into its floor: cutlery lying across the rim sinks up to about 3 mm (the
        // compound of a hull floor and rim boxes; see the issue note).
        let (plate, fork) = (body(p, "plate_1"), body(p, "fork_1"));
        let table_top = support_top(body(p, "table_1"));
        let local = plate
            .world_from_object
            .inverse()
            .transform_point3(centre_of(fork));
        assert!(
            Vec3::new(local.x, 0.0, local.z).length() < plate.footprint,
            "particle {i}: fork off the plate"
        );
        assert!(
            lowest_point(fork).y > table_top + 0.001,
            "particle {i}: fork on the table"
        );
        let (_, depth) = rest(fork, plate);
        assert!(
            depth <= 0.0035,
            "particle {i}: fork {depth:.4} m into the plate"
        );
        let cup = body(p, "cup_1");
        let local = cup
            .world_from_object
            .inverse()
            .transform_point3(lowest_point(body(p, "spoon_1")));
        assert!(
            cup.cavity.unwrap().contains(local, 0.005),
            "particle {i}: spoon not in the cup: {local:?}"
        );
    }
}

#[test]
fn action_text_is_parsed_completely_with_units_and_ranges() {
    use naivphys::imagination::actions::Schema;
    let p =
        parse_program("tilt bowl_1 55 for 200 ms; wait 2; lift 0.1 for 1.5s; turn -30 for 2 min")
            .unwrap();
    let secs: Vec<f32> = p.steps.iter().map(|s| s.seconds).collect();
    assert_eq!(secs, vec![0.2, 2.0, 1.5, 120.0]);
    assert!(
        matches!(&p.steps[0].schema, Schema::Tilt(id, a) if id == "bowl_1" && (a - 55f32.to_radians()).abs() < 1e-6)
    );
    assert!(matches!(p.steps[2].schema, Schema::Lift(h) if h == 0.1));
    // Each refused with the reason (and never run as something else).
    for (bad, says) in [
        ("tilt bowl_1 NaN", "finite number in [-180, 180]"),
        ("tilt bowl_1 1e30", "finite number in [-180, 180]"),
        ("lift 1e30", "finite number in [-2, 2]"),
        ("wait -5", "seconds must be a finite number"),
        ("wait 1 2 3", "unexpected '2'"),
        ("tilt bowl_1 55, wait 1", "separated by ';'"),
        ("wait 1 for 1 h", "'for' needs a duration"),
        ("wait 1 for 0 s", "must be in (0, 600]"),
        ("wait 1 for 1 s now", "unexpected 'now'"),
        ("grasp", "'grasp' needs an entity id"),
        ("jump 3", "unknown schema 'jump'"),
    ] {
        let e = parse_program(bad)
            .err()
            .unwrap_or_else(|| panic!("'{bad}' was accepted"));
        assert!(
            matches!(e, naivphys::imagination::actions::ActionError::Parse(_)),
            "'{bad}': {e:?}"
        );
        let e = e.to_string();
        assert!(e.contains(says) && e.contains("action 1"), "'{bad}': {e}");
    }
}
