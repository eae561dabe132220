//! The belief loop as a library: an Emulator configured once and stepped with narrative
//! increments and actions (no observation here: tests/perception.rs explains images).

use naivphys::emulator::StepInput;
use naivphys::physics::events::EventKind;
use naivphys::{Emulator, EmulatorConfig};

fn k() -> naivphys::ontology::WorldOntology {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn");
    naivphys::ontology::WorldOntology::load(&path, &[]).expect("the project ontology loads")
}

fn config() -> EmulatorConfig {
    EmulatorConfig {
        particles: 8,
        seed: 3,
        ..Default::default()
    }
}

/// (event, subject, probability) of each anticipated event, in order.
fn anticipated(e: &mut Emulator, program: &str, horizon: f32) -> Vec<(EventKind, String, f64)> {
    e.anticipate(Some(program), horizon)
        .expect("the program runs")
        .iter()
        .map(|a| (a.kind, a.subject.clone(), a.probability))
        .collect()
}

/// A confident fit of `entity` as `model` at `at` (what the explanation tests feed in).
fn fitted(entity: &str, model: usize, at: glam::Vec3) -> naivphys::perception::fit::Fitted {
    naivphys::perception::fit::Fitted {
        entity: entity.into(),
        model,
        world_from_object: glam::Affine3A::from_translation(at),
        llr: 100.0,
        visible_pixels: 100,
        effort: 0,
        spread: (0.0, 0.0),
        cues: Default::default(),
        runner_up: None,
        runner_up_cues: None,
        class_posterior: vec![(model, 1.0)],
        model_llrs: vec![(model, 100.0)],
        hypotheses: 1,
    }
}

/// An explanation that found `found` on a support at 0.8 m.
fn seen(found: Vec<naivphys::perception::fit::Fitted>) -> naivphys::perception::fit::Explanation {
    naivphys::perception::fit::Explanation {
        support: (0.8, "depth".into()),
        found,
        not_found: Vec::new(),
        hypotheses: 0,
        emulations: Vec::new(),
        attention: Vec::new(),
    }
}

#[test]
fn the_belief_loop_anticipates_what_a_tilt_does_and_refines_the_context() {
    let k = k();
    let mut e = Emulator::new(&k, config());
    let s = e
        .step(StepInput {
            narrative: Some("The spoon is in the red plastic bowl. The bowl is on the table."),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(s.t, 0);
    assert_eq!(s.particles, 8);
    assert_eq!(e.belief().len(), 8);
    let names: Vec<&str> = s.seconds.iter().map(|x| x.0).collect();
    assert_eq!(names, ["context understanding", "imagination"]);
    // Waiting, nothing happens in a settled world; tilted far, the spoon leaves the bowl.
    let still = anticipated(&mut e, "wait 1", 1.0);
    assert!(
        !still
            .iter()
            .any(|(kind, who, _)| who == "spoon_1" && *kind == EventKind::LeavesContainer),
        "{still:?}"
    );
    e.imagine();
    let tilted = anticipated(&mut e, "tilt bowl_1 120 for 1 s; wait 1", 2.0);
    let out = tilted
        .iter()
        .find(|(kind, who, _)| who == "spoon_1" && *kind == EventKind::LeavesContainer)
        .unwrap_or_else(|| panic!("{tilted:?}"));
    assert!(out.2 > 0.5, "{tilted:?}");
    // The next increment refines the same context: the mug joins the spoon and the bowl.
    let s = e
        .step(StepInput {
            narrative: Some("The mug is on the table."),
            ..Default::default()
        })
        .unwrap();
    assert_eq!(s.t, 1);
    let g = &e.context().steps[1].graphs[0];
    for id in ["spoon_1", "bowl_1", "mug_1"] {
        assert!(g.entity(id).is_some(), "{id} in {:?}", g.entities);
    }
    assert_eq!(e.belief().len(), 8);
    assert!(e.belief().iter().all(|p| p.graph.entity("mug_1").is_some()));
}

#[test]
fn the_same_seed_gives_the_same_belief_and_a_bad_horizon_is_refused() {
    let k = k();
    let run = || {
        let mut e = Emulator::new(&k, config());
        e.understand_context("The spoon is in the red plastic bowl. The bowl is on the table.")
            .unwrap();
        e.imagine();
        anticipated(&mut e, "tilt bowl_1 55 for 1 s; wait 1", 2.0)
    };
    assert_eq!(run(), run());
    let mut e = Emulator::new(&k, config());
    for h in [f32::NAN, -1.0, f32::INFINITY] {
        let err = e.anticipate(None, h).unwrap_err().to_string();
        assert!(err.contains("horizon"), "{err}");
    }
    let err = e
        .understand_context("The spoon is in the the.")
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 1"), "{err}");
}

/// Before: the spoon in the bowl on the table. After: the spoon is out of the bowl.
/// Of waiting, a slight tilt and a steep one, the steep tilt explains it; an observation
/// that nothing left the bowl is best explained by waiting.
#[test]
fn state_explanation_recovers_the_tilt_that_made_the_spoon_leave_the_bowl() {
    use naivphys::emulator::ObservedChange;
    let k = k();
    let mut e = Emulator::new(&k, config());
    e.understand_context("The spoon is in the red plastic bowl. The bowl is on the table.")
        .unwrap();
    e.imagine();
    let candidates = [
        "wait 2",
        "tilt bowl_1 10 for 1 s; wait 1",
        "tilt bowl_1 120 for 1 s; wait 1",
    ];
    let out = [ObservedChange {
        kind: EventKind::LeavesContainer,
        subject: "spoon_1".into(),
    }];
    let s = e.explain_state(&out, &candidates, 2.0).unwrap();
    eprintln!("{}", s.text);
    assert_eq!(s.actions[0].program, candidates[2], "{s:#?}");
    assert!(s.actions[0].posterior > 0.6, "{s:#?}");
    let total: f64 = s.actions.iter().map(|a| a.posterior).sum();
    assert!((total - 1.0).abs() < 1e-12);
    let wait = s.actions.iter().find(|a| a.program == "wait 2").unwrap();
    assert_eq!(wait.agreeing, 0.0, "{s:#?}");
    assert!(s.text.contains("spoon_1 leaves container") && s.text.contains("tilt bowl_1 120"));
    // The belief itself is untouched: it still has its settled worlds.
    assert_eq!(e.belief().len(), 8);
    assert!(e.explain_state(&[], &candidates, 2.0).is_err());
}

/// K says milk is in a bottle (0.6), a carton (0.3) or a cup (0.1); six cartons seen
/// move the probabilities to the Dirichlet means (10 x 0.3 + 6) / 16 and so on, the next
/// step understands with them, and the saved ontology loads again with them.
#[test]
fn learning_moves_a_probability_toward_what_was_seen_and_the_saved_ontology_loads() {
    use naivphys::context::Knowledge;
    use naivphys::context::knowledge::np;
    let k = k();
    let (milk, is_in) = (np("Milk"), np("isIn"));
    let carton = np("MilkCarton");
    let p = |k: &naivphys::ontology::WorldOntology, filler: &str| {
        Knowledge::new(k)
            .probable_fillers(&milk, &is_in)
            .iter()
            .find(|a| a.class == filler)
            .map(|a| a.probability)
            .unwrap()
    };
    assert!((p(&k, &carton) - 0.3).abs() < 1e-9);
    let mut e = Emulator::new(&k, config());
    e.understand_context("The milk is on the table.").unwrap();
    let updates = e
        .learn_probabilities(&milk, &is_in, &[(&carton, 6)])
        .unwrap();
    let after = |axiom: &str| {
        updates
            .iter()
            .find(|u| u.axiom.ends_with(axiom))
            .unwrap()
            .after
    };
    assert!(
        (after("MilkCarton") - 9.0 / 16.0).abs() < 1e-4,
        "{updates:#?}"
    );
    assert!((after("Bottle") - 6.0 / 16.0).abs() < 1e-4, "{updates:#?}");
    assert!((after("Cup") - 1.0 / 16.0).abs() < 1e-4, "{updates:#?}");
    assert!(
        updates[0].why.contains("of 6 outcomes seen"),
        "{updates:#?}"
    );
    // The emulator's K is the learnt one; more evidence counts with the first.
    assert!((p(e.context().ontology(), &carton) - 0.5625).abs() < 1e-4);
    e.learn_probabilities(&milk, &is_in, &[(&carton, 4)])
        .unwrap();
    assert!((p(e.context().ontology(), &carton) - 13.0 / 20.0).abs() < 1e-4);
    // The next step forks the milk's vessel with the learnt weights.
    e.understand_context("The bowl is on the table.").unwrap();
    let dir = std::env::temp_dir().join(format!("naivphys-learn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("learnt.ofn");
    e.save_ontology(&path, "http://www.naivphys.org/ont/learnt.owl")
        .unwrap();
    let again = naivphys::ontology::WorldOntology::load(&path, &[]).unwrap();
    assert!((p(&again, &carton) - 0.65).abs() < 1e-4);
    assert!(
        e.learn_probabilities(&milk, &is_in, &[(&np("Bowl"), 1)])
            .is_err()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The changes two explanations show: the spoon the graph puts in the bowl, seen in it
/// first, has left it when it is then seen moved and farther from the bowl's axis than
/// the bowl's radius; a small move inside the bowl is no change, a spoon not seen again
/// is none either, a spoon first seen out of the bowl shows none, and a bowl not seen
/// again is taken where it was seen before.
#[test]
fn the_changes_between_two_explanations_are_what_left_its_container() {
    use glam::Vec3;
    use naivphys::emulator::state::changes_between;
    use naivphys::imagination::shapes::cuboid;
    use naivphys::perception::fit::ObjectModel;
    let k = k();
    let mut e = Emulator::new(&k, config());
    e.understand_context("The spoon is in the bowl. The bowl is on the table.")
        .unwrap();
    let graph = e.context().leaves()[0].clone();
    let models = vec![
        ObjectModel::new(
            1,
            "bowl",
            "bowl",
            false,
            cuboid(Vec3::new(0.16, 0.06, 0.16)),
            true,
        ),
        ObjectModel::new(
            2,
            "spoon",
            "spoon",
            false,
            cuboid(Vec3::new(0.15, 0.01, 0.02)),
            false,
        ),
    ];
    let bowl = Vec3::new(0.1, 0.8, -0.3);
    let before = seen(vec![
        fitted("bowl_1", 0, bowl),
        fitted("spoon_1", 1, bowl + Vec3::Y * 0.01),
    ]);
    let nudged = seen(vec![
        fitted("bowl_1", 0, bowl),
        fitted("spoon_1", 1, bowl + Vec3::new(0.03, 0.01, 0.0)),
    ]);
    assert!(changes_between(&graph, &before, &nudged, &models).is_empty());
    let out = seen(vec![
        fitted("bowl_1", 0, bowl),
        fitted("spoon_1", 1, bowl + Vec3::new(0.0, -0.02, 0.2)),
    ]);
    let changes = changes_between(&graph, &before, &out, &models);
    assert_eq!(changes.len(), 1, "{changes:?}");
    assert_eq!(
        (changes[0].kind, changes[0].subject.as_str()),
        (EventKind::LeavesContainer, "spoon_1")
    );
    // The bowl out of view: where it was before.
    let bowl_gone = seen(vec![fitted("spoon_1", 1, bowl + Vec3::new(0.2, 0.0, 0.0))]);
    assert_eq!(
        changes_between(&graph, &before, &bowl_gone, &models).len(),
        1
    );
    let spoon_gone = seen(vec![fitted("bowl_1", 0, bowl)]);
    assert!(changes_between(&graph, &before, &spoon_gone, &models).is_empty());
    // A spoon the first image already saw out of the bowl (the fit misplaced it) shows
    // no change, wherever the second sees it.
    let misplaced = seen(vec![
        fitted("bowl_1", 0, bowl),
        fitted("spoon_1", 1, bowl + Vec3::new(0.0, 0.0, 0.4)),
    ]);
    assert!(changes_between(&graph, &misplaced, &out, &models).is_empty());
}

/// Learning from an explanation: the vessel the imagination inferred for the milk, seen
/// as a milk carton, is one outcome of `Milk isIn`; seen as a class K does not annotate
/// for milk it teaches nothing and says why; an observation that found no such vessel
/// says there is nothing to learn.
#[test]
fn learning_from_an_explanation_counts_the_class_seen_for_the_fluids_vessel() {
    use glam::Vec3;
    use naivphys::context::Knowledge;
    use naivphys::context::knowledge::np;
    use naivphys::imagination::shapes::cuboid;
    use naivphys::perception::fit::ObjectModel;
    let k = k();
    let (milk, is_in, carton) = (np("Milk"), np("isIn"), np("MilkCarton"));
    let mut e = Emulator::new(&k, config());
    e.understand_context("The milk is on the table.").unwrap();
    let leaf = &e.context().leaves()[0];
    let milk_id = leaf
        .entities
        .iter()
        .find(|x| x.class_iri == milk)
        .map(|x| x.id.clone())
        .expect("the milk is an entity");
    let vessel = leaf
        .entities
        .iter()
        .find(|x| x.inferred_for.as_deref() == Some(milk_id.as_str()))
        .map(|x| x.id.clone())
        .expect("the imagination infers a vessel for the milk");
    let model = |obj_id: u32, iri: &str| {
        ObjectModel::new(
            obj_id,
            iri,
            iri,
            false,
            cuboid(Vec3::new(0.07, 0.2, 0.07)),
            false,
        )
    };
    let models = vec![model(1, &carton), model(2, &np("Bowl"))];
    let seen = |found: Vec<(&str, usize)>| {
        seen(
            found
                .into_iter()
                .map(|(entity, model)| fitted(entity, model, Vec3::ZERO))
                .collect(),
        )
    };
    let p = |e: &Emulator| {
        Knowledge::new(e.context().ontology())
            .probable_fillers(&milk, &is_in)
            .iter()
            .find(|a| a.class == carton)
            .map(|a| a.probability)
            .unwrap()
    };
    // K's 0.3 counts as ten outcomes, three of them cartons: one more carton of eleven.
    let (updates, notes) = e.learn_from_explanation(&seen(vec![(&vessel, 0)]), &models);
    assert!(notes.is_empty(), "{notes:?}");
    assert!(
        updates.iter().any(|u| u.axiom.ends_with("MilkCarton")),
        "{updates:#?}"
    );
    assert!((p(&e) - 4.0 / 11.0).abs() < 1e-4, "{}", p(&e));
    // A bowl is none of milk's annotated vessels: nothing learnt, and the reason.
    let (updates, notes) = e.learn_from_explanation(&seen(vec![(&vessel, 1)]), &models);
    assert!(updates.is_empty(), "{updates:#?}");
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].contains(&milk_id) && notes[0].contains("none of the alternatives"),
        "{notes:?}"
    );
    assert!((p(&e) - 4.0 / 11.0).abs() < 1e-4);
    // Nothing found that holds a fluid of the context.
    let (updates, notes) = e.learn_from_explanation(&seen(Vec::new()), &models);
    assert!(updates.is_empty());
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(notes[0].contains("nothing to learn"), "{notes:?}");
}

#[test]
fn the_ground_truth_harness_aims_the_camera_and_compares_what_was_found() {
    use naivphys::emulator::ground_truth::{
        NEAREST_TRUTH_M, OBSERVATION_DISTANCE_M, found_records, observation_camera, real_world,
    };
    use naivphys::imagination::compiler::Motion;
    use naivphys::perception::fit::ObjectModel;
    let k = k();
    let mut e = Emulator::new(&k, config());
    e.step(StepInput {
        narrative: Some("The spoon is in the red plastic bowl. The bowl is on the table."),
        ..Default::default()
    })
    .unwrap();
    let real = real_world(&e, Some("Spoon"), 7).unwrap();
    let bodies = &real.world.scene.bodies;
    let centre = |b: &naivphys::imagination::compiler::Body| {
        let (lo, hi) = b.mesh.bounds();
        b.world_from_object.transform_point3((lo + hi) * 0.5)
    };
    let movable: Vec<_> = bodies
        .iter()
        .filter(|b| !matches!(b.motion, Motion::Fixed))
        .collect();
    assert!(movable.len() >= 2, "the spoon and the bowl");
    let target = movable.iter().map(|b| centre(b)).sum::<glam::Vec3>() / movable.len() as f32;
    // The camera is no farther than the distance from the objects' centre and looks at it
    // along its +z (OpenCV axes).
    let camera = observation_camera(&real.world.scene.to_scene(), bodies).unwrap();
    let eye = glam::Vec3::from(camera.world_from_camera.translation);
    let d = eye.distance(target);
    assert!(d <= OBSERVATION_DISTANCE_M + 1e-4, "{d} m");
    let ahead = camera
        .world_from_camera
        .transform_point3(glam::Vec3::new(0.0, 0.0, d));
    assert!(ahead.distance(target) < 1e-3, "{ahead} against {target}");
    // A fit of the spoon's own mesh at its true pose is 0 cm off; 5 cm away, 5 cm; an
    // entity the real world lacks matches the nearest movable body within reach only.
    let spoon = bodies
        .iter()
        .find(|b| b.class_iri.ends_with("Spoon"))
        .expect("a spoon");
    let model = ObjectModel::new(
        1,
        "spoon",
        &spoon.class_iri,
        false,
        spoon.mesh.clone(),
        false,
    );
    let models = vec![model];
    let kb = naivphys::context::Knowledge::new(&k);
    let at = |entity: &str, dx: f32| {
        let mut f = fitted(entity, 0, glam::Vec3::ZERO);
        f.world_from_object = glam::Affine3A::from_translation(glam::Vec3::new(dx, 0.0, 0.0))
            * spoon.world_from_object;
        f
    };
    let records = found_records(
        &seen(vec![at(&spoon.id, 0.0), at("imagined_1", 0.05)]),
        &models,
        bodies,
        &kb,
    );
    assert!(records[0].position_error_cm.unwrap() < 1e-3);
    assert_eq!(records[0].truth_class.as_deref(), Some("spoon"));
    // The imagined one is 5 cm from the spoon, which is found already: no match unless
    // another movable body lies within reach.
    let others_near = movable
        .iter()
        .filter(|b| b.id != spoon.id && !matches!(b.motion, Motion::Attached { .. }))
        .any(|b| {
            let p = glam::Affine3A::from_translation(glam::Vec3::new(0.05, 0.0, 0.0))
                .transform_point3(centre(spoon));
            p.distance(centre(b)) < NEAREST_TRUTH_M
        });
    assert_eq!(records[1].position_error_cm.is_some(), others_near);
    let alone = found_records(&seen(vec![at("imagined_1", 0.05)]), &models, bodies, &kb);
    let err = alone[0]
        .position_error_cm
        .expect("the spoon is within reach");
    assert!((err - 5.0).abs() < 1e-3, "{err} cm");
}
