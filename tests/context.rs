//! Context understanding (Algorithm 1): complete and consistent graphs for the paper's
//! and the original project's narratives, plausibility, transitions, sampling statistics.
//!
//! The checks read K directly (annotations, restrictions) rather than through the
//! context module, so that a pass that invents a fact or a value fails them.

mod common;

use common::json_find;
use naivphys::context::graph::{Predicate, SceneGraph};
use naivphys::context::{
    ContextUnderstanding, Knowledge, UnderstandingParams, Verdict, understand_context,
};
use naivphys::narrative::{Vocabulary, parse_narrative};
use naivphys::ontology::{RestrictionKind, WorldOntology};
use std::collections::BTreeSet;
use std::path::Path;

const NP: &str = "http://www.naivphys.org/ont/naivphys.owl#";
const SOMA: &str = "http://www.ease-crc.org/ont/SOMA.owl#";

fn np(n: &str) -> String {
    format!("{NP}{n}")
}

fn k() -> WorldOntology {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn");
    WorldOntology::load(&p, &[]).expect("ontology")
}

fn understand(k: &WorldOntology, text: &str, params: UnderstandingParams) -> ContextUnderstanding {
    understand_context(text, k, params).unwrap_or_else(|d| panic!("{text}: {d:?}"))
}

fn params(samples: usize, seed: u64) -> UnderstandingParams {
    UnderstandingParams {
        samples,
        seed,
        ..Default::default()
    }
}

/// Values of an annotation on `class` and every superclass.
fn annotations_up(k: &WorldOntology, class: &str, prop: &str) -> Vec<String> {
    let mut cs: Vec<String> = vec![class.to_string()];
    cs.extend(k.superclasses(class));
    cs.iter()
        .flat_map(|c| k.annotation_values(c, &np(prop)))
        .map(str::to_string)
        .collect()
}

fn numbers(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|x| x.parse().unwrap()).collect()
}

fn is_a(k: &WorldOntology, c: &str, sup: &str) -> bool {
    k.is_subclass_of(c, sup)
}

fn has_containment(k: &WorldOntology, class: &str) -> bool {
    k.restrictions_of(class).iter().any(|r| {
        r.property == format!("{SOMA}hasDisposition")
            && r.kind == RestrictionKind::Some
            && r.fillers.iter().any(|f| f == &format!("{SOMA}Containment"))
    })
}

fn aggregate(k: &WorldOntology, class: &str) -> bool {
    k.restrictions_of(class)
        .iter()
        .any(|r| r.property == np("hasIngredient"))
}

/// Complete, consistent, ready to render; panics with the reason.
fn check_graph(k: &WorldOntology, g: &SceneGraph, label: &str) {
    let ids: BTreeSet<&str> = g.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids.len(), g.entities.len(), "{label}: duplicate ids");
    let classes: BTreeSet<&str> = k.classes().collect();
    for e in &g.entities {
        let what = format!("{label}: {}", e.id);
        assert!(!e.id.starts_with('?'), "{what}: unresolved mention");
        assert!(
            classes.contains(e.class_iri.as_str()),
            "{what}: class {} not in K",
            e.class_iri
        );
        assert!(!e.why.is_empty(), "{what}: no explanation");
        if e.part_of.is_some() || aggregate(k, &e.class_iri) {
            continue;
        }
        let p = &e.properties;
        let m = p
            .material
            .as_ref()
            .unwrap_or_else(|| panic!("{what}: no material"));
        assert!(
            is_a(k, &m.value, &np("Material")),
            "{what}: material {}",
            m.value
        );
        let c = p
            .color
            .as_ref()
            .unwrap_or_else(|| panic!("{what}: no colour"));
        assert!(
            is_a(k, &c.value, &np("Color")),
            "{what}: colour {}",
            c.value
        );
        let mins = annotations_up(k, &e.class_iri, "sizeMinMetres");
        let maxs = annotations_up(k, &e.class_iri, "sizeMaxMetres");
        if !mins.is_empty() {
            let s = p
                .size_m
                .as_ref()
                .unwrap_or_else(|| panic!("{what}: no size"))
                .value;
            let ok = mins.iter().zip(&maxs).any(|(lo, hi)| {
                let (lo, hi) = (numbers(lo), numbers(hi));
                (0..3).all(|i| s[i] >= lo[i] - 1e-9 && s[i] <= hi[i] + 1e-9)
            });
            assert!(ok, "{what}: size {s:?} outside {mins:?}..{maxs:?}");
        }
        let mmin = annotations_up(k, &e.class_iri, "massMinKg");
        let mmax = annotations_up(k, &e.class_iri, "massMaxKg");
        if !mmin.is_empty() {
            let m = p
                .mass_kg
                .as_ref()
                .unwrap_or_else(|| panic!("{what}: no mass"))
                .value;
            let ok = mmin.iter().zip(&mmax).any(|(lo, hi)| {
                m >= lo.parse::<f64>().unwrap() - 1e-9 && m <= hi.parse::<f64>().unwrap() + 1e-9
            });
            assert!(ok, "{what}: mass {m} outside {mmin:?}..{mmax:?}");
        }
        // Placement: one parent at most; a chain to a room; floor-standing things in a room.
        let parents: Vec<_> = g
            .relations
            .iter()
            .filter(|r| r.subject == e.id && r.predicate.is_placement())
            .collect();
        assert!(parents.len() <= 1, "{what}: placed twice: {parents:?}");
        if is_a(k, &e.class_iri, &np("Room")) {
            assert!(parents.is_empty(), "{what}: a room placed in something");
            continue;
        }
        let chain = g.ancestors(&e.id);
        let in_room = chain.iter().any(|a| is_a(k, g.class_of(a), &np("Room")));
        let rooms = g
            .entities
            .iter()
            .any(|x| is_a(k, &x.class_iri, &np("Room")));
        assert!(!rooms || in_room, "{what}: not in a room ({chain:?})");
        let floor = is_a(k, &e.class_iri, &np("Agent")) || is_a(k, &e.class_iri, &np("Furniture"));
        if floor && in_room {
            assert!(
                is_a(k, g.class_of(&chain[0]), &np("Room")),
                "{what}: floor-standing thing on {}",
                chain[0]
            );
        }
        if !floor && in_room {
            assert!(
                !is_a(k, g.class_of(&chain[0]), &np("Room")),
                "{what}: lies on the floor of {}",
                chain[0]
            );
        }
        if is_a(k, &e.class_iri, &np("Fluid")) {
            let v = g.class_of(&chain[0]);
            assert!(
                has_containment(k, v) && !is_a(k, v, &np("Furniture")),
                "{what}: fluid not in a vessel but in {}",
                chain[0]
            );
        }
    }
    for r in &g.relations {
        let what = format!("{label}: {} {} {}", r.subject, r.predicate.name(), r.object);
        assert!(
            ids.contains(r.subject.as_str()) && ids.contains(r.object.as_str()),
            "{what}: dangling"
        );
        assert_ne!(r.subject, r.object, "{what}: self relation");
        assert!(!r.why.is_empty(), "{what}: no explanation");
        assert!(
            r.degree.is_some_and(|d| (0.0..=1.0).contains(&d)),
            "{what}: degree {:?}",
            r.degree
        );
        if r.predicate == Predicate::In {
            assert!(
                has_containment(k, g.class_of(&r.object)),
                "{what}: object is no container"
            );
        }
        if r.predicate.is_direction() {
            let f = r.frame.as_ref().expect("direction frame");
            assert!(
                is_a(k, g.class_of(f), &np("Agent")),
                "{what}: frame {f} is no agent"
            );
        }
    }
    for ev in &g.events {
        for role in &ev.roles {
            if let Some(p) = ev.participants.get(&role.name) {
                assert!(
                    ids.contains(p.as_str()),
                    "{label}: {} {} = {p} missing",
                    ev.id,
                    role.name
                );
                assert!(
                    is_a(k, g.class_of(p), &role.filler),
                    "{label}: {p} cannot be {}",
                    role.name
                );
            } else {
                assert_eq!(role.min, 0, "{label}: {} has no {}", ev.id, role.name);
            }
        }
    }
}

/// Entities of `class` (or a subclass).
fn of_class<'a>(k: &WorldOntology, g: &'a SceneGraph, class: &str) -> Vec<&'a str> {
    g.entities
        .iter()
        .filter(|e| is_a(k, &e.class_iri, class))
        .map(|e| e.id.as_str())
        .collect()
}

/// Every statement of `text` (except those listed in `skip`) holds in `g`.
fn check_stated(k: &WorldOntology, g: &SceneGraph, text: &str, skip: &[usize], label: &str) {
    let (statements, d) = parse_narrative(text, &Vocabulary::from_ontology(k));
    assert!(d.is_empty());
    for (i, s) in statements.iter().enumerate() {
        if skip.contains(&i) {
            continue;
        }
        let subjects = of_class(k, g, &s.subject.class_iri);
        assert!(
            !subjects.is_empty(),
            "{label}: no {} for '{}'",
            s.subject.noun,
            s.text
        );
        match &s.predicate {
            naivphys::narrative::Predicate::Relation {
                property_iri,
                object,
                ..
            } => {
                let pred = Predicate::from_property(property_iri).expect("spatial");
                let objects = of_class(k, g, &object.class_iri);
                let holds = subjects.iter().any(|a| {
                    objects.iter().any(|b| {
                        if pred.is_placement() {
                            // Directly, through a fluid's vessel, or through the chain.
                            g.holds(a, pred, b) || g.ancestors(a).contains(&b.to_string())
                        } else {
                            g.holds(a, pred, b)
                        }
                    })
                });
                assert!(holds, "{label}: '{}' does not hold", s.text);
            }
            naivphys::narrative::Predicate::Event {
                event_iri, object, ..
            } => {
                let objects = of_class(k, g, &object.class_iri);
                let ok = g.events.iter().any(|e| {
                    is_a(k, &e.class_iri, event_iri)
                        && e.participants
                            .values()
                            .any(|p| subjects.contains(&p.as_str()))
                        && e.participants
                            .values()
                            .any(|p| objects.contains(&p.as_str()))
                });
                assert!(ok, "{label}: event '{}' missing", s.text);
            }
            naivphys::narrative::Predicate::Attributes(list) => {
                for a in list {
                    let Some(iri) = &a.iri else { continue };
                    let ok = subjects.iter().any(|id| {
                        let p = &g.entity(id).unwrap().properties;
                        [&p.color, &p.material, &p.size_class, &p.shape, &p.tightness]
                            .iter()
                            .any(|v| v.as_ref().is_some_and(|v| &v.value == iri))
                    });
                    assert!(ok, "{label}: '{}' attribute {iri} missing", s.text);
                }
            }
            naivphys::narrative::Predicate::Definition(_) => {}
        }
    }
}

fn muster() -> Vec<String> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/ontology/naivphys4rp/muster_query_naivphysrp.txt");
    let Ok(t) = std::fs::read_to_string(&p) else {
        eprintln!(
            "{} not found: using the copy of its narratives in this test",
            p.display()
        );
        return MUSTER_FALLBACK.iter().map(|s| s.to_string()).collect();
    };
    t.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('\'') && !l.starts_with('['))
        .map(str::to_string)
        .collect()
}

const MUSTER_FALLBACK: [&str; 3] = [
    "The milk is on the table.",
    "The milk is in the table.",
    "The milk is on the table. The milk is in the fridge.",
];

#[test]
fn every_original_narrative_yields_complete_consistent_graphs() {
    let k = k();
    let narratives = muster();
    assert!(narratives.len() >= 3);
    for text in &narratives {
        let cu = understand(&k, text, params(8, 1));
        let step = &cu.steps[0];
        let expected = match text.as_str() {
            "The milk is in the table." => Verdict::Implausible,
            "The milk is on the table. The milk is in the fridge." => Verdict::Contradictory,
            _ => Verdict::Plausible,
        };
        assert_eq!(
            step.plausibility.verdict, expected,
            "{text}: {:?}",
            step.plausibility.reasons
        );
        assert!(step.stable, "{text}: not stable after MaxIter");
        let skip: Vec<usize> = match expected {
            Verdict::Implausible => vec![0],
            Verdict::Contradictory => vec![1],
            _ => vec![],
        };
        for g in &step.graphs {
            check_graph(&k, g, text);
            check_stated(&k, g, text, &skip, text);
        }
        let w: f64 = cu.leaves().iter().map(|g| g.weight).sum();
        assert!((w - 1.0).abs() < 1e-9, "{text}: leaf weights sum to {w}");
    }
}

#[test]
fn the_papers_breakfast_narrative() {
    let k = k();
    let text = "The robot prepares the breakfast. The spoon is in the red plastic bowl and the machine looks at the bowl. The robot is in the fridge. The bottle is left to the bottle.";
    let cu = understand(&k, text, params(4, 7));
    let s = &cu.steps[0];
    assert_eq!(s.plausibility.verdict, Verdict::Absurd);
    let reasons = s.plausibility.reasons.join("\n");
    assert!(
        reasons.contains("implausible") && reasons.contains("Refrigerator ⊑ ∀canContain.¬Agent"),
        "{reasons}"
    );
    assert!(
        reasons.contains("absurd") && reasons.contains("left_of itself"),
        "{reasons}"
    );
    for g in &s.graphs {
        check_graph(&k, g, text);
        check_stated(&k, g, text, &[3, 4], text);
        // "the machine" is the robot: one robot, the agent of both events.
        let robots = of_class(&k, g, &np("Robot"));
        assert_eq!(robots, ["robot_1"]);
        let observe = g
            .events
            .iter()
            .find(|e| e.class_iri == np("Observing"))
            .unwrap();
        assert_eq!(observe.participants["agent"], "robot_1");
        assert_eq!(observe.participants["object"], "bowl_1");
        let make = g.events.iter().find(|e| e.id == "making_1").unwrap();
        assert_eq!(make.class_iri, np("MakingBreakfast"));
        assert_eq!(make.participants["tool_bowl"], "bowl_1");
        let bowl = g.entity("bowl_1").unwrap();
        assert_eq!(bowl.properties.color.as_ref().unwrap().value, np("Red"));
        assert_eq!(
            bowl.properties.material.as_ref().unwrap().value,
            np("Plastic")
        );
        // The breakfast's ingredients are in the bowl it is made in; the robot is in the kitchen, not the fridge.
        for ing in ["milk_1", "cereal_1"] {
            assert!(g.holds(ing, Predicate::In, "bowl_1"), "{ing}");
            assert!(g.entity(ing).unwrap().inferred);
        }
        let kitchen = of_class(&k, g, &format!("{SOMA}Kitchen"));
        assert_eq!(kitchen.len(), 1);
        assert!(g.holds("robot_1", Predicate::In, kitchen[0]));
        assert!(
            g.entity("bottle_1").is_some(),
            "the bottle is still mentioned"
        );
    }
    // Autocorrect drops both offending statements (and the fridge they alone mention).
    let p = UnderstandingParams {
        autocorrect: true,
        ..params(4, 7)
    };
    let cu = understand(&k, text, p);
    let s = &cu.steps[0];
    assert_eq!(s.dropped.len(), 2, "{:?}", s.dropped);
    assert!(s.dropped[0].contains("The robot is in the fridge"));
    for g in &s.graphs {
        check_graph(&k, g, text);
        assert!(g.issues.is_empty());
        assert!(of_class(&k, g, &format!("{SOMA}Refrigerator")).is_empty());
        assert!(of_class(&k, g, &format!("{SOMA}Bottle")).is_empty());
    }
}

#[test]
fn the_papers_lab_narrative() {
    let k = k();
    let text = "A yellow fluid is right to the large rinse fluid bottle. A robot is in the laboratory and this robot observes the table.";
    let cu = understand(&k, text, params(8, 3));
    let s = &cu.steps[0];
    assert_eq!(
        s.plausibility.verdict,
        Verdict::Plausible,
        "{:?}",
        s.plausibility.reasons
    );
    for g in &s.graphs {
        check_graph(&k, g, text);
        check_stated(&k, g, text, &[], text);
        assert_eq!(
            of_class(&k, g, &np("Robot")),
            ["robot_1"],
            "'this robot' is 'a robot'"
        );
        assert_eq!(of_class(&k, g, &np("Room")), ["laboratory_1"]);
        let right = g
            .relations
            .iter()
            .find(|r| r.predicate == Predicate::RightOf)
            .unwrap();
        assert_eq!(right.frame.as_deref(), Some("robot_1"));
        let fluid = g.entity("fluid_1").unwrap();
        assert_eq!(fluid.properties.color.as_ref().unwrap().value, np("Yellow"));
    }
}

fn verdict_of(k: &WorldOntology, text: &str) -> (Verdict, String) {
    let cu = understand(k, text, params(2, 0));
    for g in &cu.steps[0].graphs {
        check_graph(k, g, text);
    }
    let s = &cu.steps[0];
    (s.plausibility.verdict, s.plausibility.reasons.join("\n"))
}

#[test]
fn implausible_absurd_and_contradictory_narratives_are_flagged_with_reasons() {
    let k = k();
    let cases: [(&str, Verdict, &str); 10] = [
        (
            "The robot is in the fridge.",
            Verdict::Implausible,
            "¬Agent",
        ),
        (
            "The spoon is in the milk.",
            Verdict::Implausible,
            "Milk no disposition SOMA:Containment",
        ),
        (
            "The milk is in the table.",
            Verdict::Implausible,
            "Table no disposition",
        ),
        (
            "The table observes the bowl.",
            Verdict::Implausible,
            "hasAgent.Agent",
        ),
        (
            "A spoon is in the bowl. A spoon is in the bowl. A spoon is in the bowl. A spoon is in the bowl.",
            Verdict::Implausible,
            "≤3 canContain.Spoon",
        ),
        (
            "The 5 kg bowl is on the table.",
            Verdict::Implausible,
            "0.05..0.5 kg",
        ),
        (
            "The bottle is left to the bottle.",
            Verdict::Absurd,
            "itself",
        ),
        (
            "The bowl is red. The bowl is blue.",
            Verdict::Contradictory,
            "Red and Blue",
        ),
        (
            "The bottle is left to the mug. The mug is left to the bottle.",
            Verdict::Contradictory,
            "both sides",
        ),
        (
            "The bottle is near the mug. The bottle is far from the mug.",
            Verdict::Contradictory,
            "near and far",
        ),
    ];
    for (text, verdict, needle) in cases {
        let (v, reasons) = verdict_of(&k, text);
        assert_eq!(v, verdict, "{text}: {reasons}");
        assert!(
            reasons.contains(needle),
            "{text}: '{needle}' not in {reasons}"
        );
    }
    for text in [
        "The table is in the kitchen.",
        "The red bowl is on the table. The blue bowl is on the table.",
        "The spoon is in the bowl. The bowl is on the table.",
    ] {
        assert_eq!(verdict_of(&k, text).0, Verdict::Plausible, "{text}");
    }
}

#[test]
fn coreference_and_decomposition() {
    let k = k();
    let cu = understand(
        &k,
        "The red bowl is on the table. The blue bowl is on the table. A robot is in the kitchen. A robot is in the kitchen. The mug is on the table.",
        params(1, 0),
    );
    let g = &cu.steps[0].graphs[0];
    assert_eq!(
        of_class(&k, g, &format!("{SOMA}Bowl")).len(),
        2,
        "red and blue bowls are two"
    );
    assert_eq!(
        of_class(&k, g, &np("Robot")).len(),
        2,
        "two indefinite robots"
    );
    assert_eq!(of_class(&k, g, &format!("{SOMA}Table")).len(), 1);
    // A mug has exactly one handle (Mug ⊑ =1 hasPart.Handle), made like the mug.
    let handle = g
        .entities
        .iter()
        .find(|e| e.class_iri == np("Handle"))
        .unwrap();
    assert_eq!(handle.part_of.as_deref(), Some("mug_1"));
    assert!(g.holds("mug_1", Predicate::HasPart, &handle.id));
    assert_eq!(
        handle.properties.material,
        g.entity("mug_1")
            .unwrap()
            .properties
            .material
            .clone()
            .map(|mut m| {
                m.why = handle.properties.material.as_ref().unwrap().why.clone();
                m
            })
    );
}

#[test]
fn definitions_change_k_at_run_time() {
    let k = k();
    let cu = understand(
        &k,
        "A pitcher is a glassy container. The pitcher is on the table.",
        params(2, 0),
    );
    let g = &cu.steps[0].graphs[0];
    let p = g
        .entities
        .iter()
        .find(|e| e.class_iri == np("Pitcher"))
        .expect("pitcher entity");
    assert_eq!(p.properties.material.as_ref().unwrap().value, np("Glass"));
    assert!(
        cu.ontology()
            .is_subclass_of(&np("Pitcher"), &format!("{SOMA}DesignedContainer"))
    );
}

#[test]
fn transitions_refine_replace_and_warn() {
    let k = k();
    // Implicit negation: the later placement replaces the earlier one.
    let cu = understand(
        &k,
        "The spoon is in the bowl.\n---\nThe spoon is on the table.\n",
        params(4, 0),
    );
    assert_eq!(cu.steps.len(), 2);
    for g in &cu.steps[0].graphs {
        assert!(g.holds("spoon_1", Predicate::In, "bowl_1"));
    }
    for g in &cu.steps[1].graphs {
        check_graph(&k, g, "spoon t=1");
        assert!(g.holds("spoon_1", Predicate::On, "table_1"));
        assert!(!g.holds("spoon_1", Predicate::In, "bowl_1"));
        assert!(g.entity("bowl_1").is_some(), "the bowl stays");
    }
    assert_eq!(cu.steps[1].transition_probability, 1.0);
    assert!(cu.steps[1].warnings.is_empty());
    // What t=0 resolved stays: the same spoon, the same size.
    let one = UnderstandingParams {
        p: 1,
        ..params(1, 0)
    };
    let cu = understand(
        &k,
        "The spoon is in the bowl.\n---\nThe spoon is on the table.\n",
        one,
    );
    let size = |t: usize| {
        cu.steps[t].graphs[0]
            .entity("spoon_1")
            .unwrap()
            .properties
            .size_m
            .clone()
            .unwrap()
            .value
    };
    assert_eq!(size(0), size(1));
    // An unexplained jump: low transition probability and a warning.
    let cu = understand(
        &k,
        "The robot is in the kitchen.\n---\nThe robot is in the toilet.\n",
        params(4, 0),
    );
    let s = &cu.steps[1];
    assert!((s.transition_probability - naivphys::context::UNEXPLAINED_JUMP).abs() < 1e-12);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("robot_1 was in kitchen_1")
                && w.contains("no statement that it moved")),
        "{:?}",
        s.warnings
    );
    for g in &s.graphs {
        assert!(g.holds("robot_1", Predicate::In, "toilet_1"));
        assert!(!g.holds("robot_1", Predicate::In, "kitchen_1"));
    }
    // The same change explained by an action.
    let cu = understand(
        &k,
        "The robot is in the kitchen.\n---\nThe robot goes to the toilet.\n",
        params(4, 0),
    );
    let s = &cu.steps[1];
    assert_eq!(s.transition_probability, 1.0);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert!(
        s.graphs
            .iter()
            .all(|g| g.holds("robot_1", Predicate::In, "toilet_1"))
    );
    // An event's location does not fight a later navigation (this used to loop forever).
    let cu = understand(
        &k,
        "The robot makes breakfast.\n---\nThe robot goes to the toilet.\n",
        params(2, 0),
    );
    for g in &cu.steps[1].graphs {
        assert!(g.holds("robot_1", Predicate::In, "toilet_1"));
        assert!(!g.explanation.iter().any(|l| l.contains("without settling")));
    }
    // New entities at t+1 join the old graph; coreference reaches back in time.
    let cu = understand(
        &k,
        "The bowl is on the table.\n---\nThe spoon is in the bowl. The bowl is red.\n",
        params(2, 0),
    );
    for g in &cu.steps[1].graphs {
        check_graph(&k, g, "t=1");
        assert!(g.holds("spoon_1", Predicate::In, "bowl_1"));
        assert!(g.holds("bowl_1", Predicate::On, "table_1"));
        assert_eq!(of_class(&k, g, &format!("{SOMA}Bowl")).len(), 1);
    }
}

#[test]
fn the_same_seed_gives_the_same_json() {
    let k = k();
    let text =
        "The milk is on the table. The bottle is left to the mug.\n---\nThe spoon is in the bowl.";
    let json = |seed| {
        let cu = understand(&k, text, params(6, seed));
        let kb = Knowledge::new(cu.ontology());
        serde_json::to_string(&cu.steps.iter().map(|s| s.to_json(&kb)).collect::<Vec<_>>()).unwrap()
    };
    assert_eq!(json(11), json(11));
    assert_ne!(json(11), json(12));
}

/// Pearson's chi-square of observed counts against expected probabilities.
fn chi_square(counts: &[f64], probabilities: &[f64]) -> f64 {
    let n: f64 = counts.iter().sum();
    counts
        .iter()
        .zip(probabilities)
        .map(|(c, p)| (c - n * p).powi(2) / (n * p))
        .sum()
}

fn vessel_counts(
    k: &WorldOntology,
    text: &str,
    fluid: &str,
    classes: &[String],
    m: usize,
    seed: u64,
) -> (Vec<f64>, Vec<f64>) {
    let p = UnderstandingParams {
        samples: m,
        p: 1,
        seed,
        ..Default::default()
    };
    let cu = understand(k, text, p);
    let vessel = |g: &SceneGraph| {
        let v = g.placement(fluid).expect("fluid placed").object.clone();
        let c = g.class_of(&v).to_string();
        classes
            .iter()
            .position(|x| *x == c)
            .expect("known vessel class")
    };
    let mut counts = vec![0.0; classes.len()];
    for g in &cu.steps[0].graphs {
        counts[vessel(g)] += 1.0;
    }
    let mut leaf_mass = vec![0.0; classes.len()];
    for g in cu.leaves() {
        leaf_mass[vessel(g)] += g.weight;
    }
    (counts, leaf_mass)
}

#[test]
fn sampling_frequencies_match_the_ontologys_probabilities() {
    let k = k();
    // Milk ⊑ ∃isIn.Bottle (0.6), MilkCarton (0.3), Cup (0.1).
    let classes = [
        format!("{SOMA}Bottle"),
        np("MilkCarton"),
        format!("{SOMA}Cup"),
    ];
    let probs = [0.6, 0.3, 0.1];
    let (counts, leaves) = vessel_counts(
        &k,
        "The milk is on the table.",
        "milk_1",
        &classes,
        20000,
        5,
    );
    for (l, p) in leaves.iter().zip(probs) {
        assert!((l - p).abs() < 1e-9, "leaf weights {leaves:?}");
    }
    let x2 = chi_square(&counts, &probs);
    // 2 degrees of freedom: P(X² > 13.8) = 0.001.
    assert!(x2 < 13.8, "counts {counts:?}, chi-square {x2}");
    // RinseFluid ⊑ ∃isIn.RinseFluidBottle (0.8), Canister (0.2).
    let classes = [np("RinseFluidBottle"), np("Canister")];
    let (counts, _) = vessel_counts(
        &k,
        "The rinse fluid is on the table.",
        "rinse_fluid_1",
        &classes,
        5000,
        9,
    );
    let x2 = chi_square(&counts, &[0.8, 0.2]);
    assert!(x2 < 10.8, "counts {counts:?}, chi-square {x2}");
    // Over many runs with different seeds (M = 1 each) the frequencies match too.
    let classes = [
        format!("{SOMA}Bottle"),
        np("MilkCarton"),
        format!("{SOMA}Cup"),
    ];
    let mut counts = [0.0; 3];
    for seed in 0..400 {
        let (c, _) = vessel_counts(
            &k,
            "The milk is in the fridge.",
            "milk_1",
            &classes,
            1,
            seed,
        );
        for i in 0..3 {
            counts[i] += c[i];
        }
    }
    let x2 = chi_square(&counts, &probs);
    assert!(x2 < 13.8, "over seeds: {counts:?}, chi-square {x2}");
}

#[test]
fn explanations_say_why_for_every_element() {
    let k = k();
    let cu = understand(
        &k,
        "The spoon is in the red plastic bowl. The machine looks at the bowl.",
        params(1, 0),
    );
    let kb = Knowledge::new(cu.ontology());
    let j = cu.steps[0].graphs[0].to_json(&kb);
    for e in j["entities"].as_array().unwrap() {
        assert!(!e["why"].as_str().unwrap().is_empty());
        let props = e["properties"].as_object().unwrap();
        let why = e["properties_why"].as_object().unwrap();
        for key in props.keys().filter(|k| *k != "color_rgb") {
            assert!(
                why.get(key)
                    .and_then(|w| w.as_str())
                    .is_some_and(|w| !w.is_empty()),
                "{} {key}",
                e["id"]
            );
        }
    }
    let bowl = json_find(&j["entities"], "id", "bowl_1");
    assert_eq!(bowl["properties"]["color"], "Red");
    assert!(
        bowl["properties_why"]["color"]
            .as_str()
            .unwrap()
            .contains("stated")
    );
    let spoon = json_find(&j["entities"], "id", "spoon_1");
    assert!(
        spoon["properties_why"]["material"]
            .as_str()
            .unwrap()
            .contains("defaultMaterial")
    );
    let rel = json_find(&j["relations"], "subject", "spoon_1");
    assert_eq!(rel["predicate"], "in");
    assert_eq!(rel["inferred"], false);
    let ev = &j["events"][0];
    assert_eq!(ev["participants"]["agent"], "robot_1");
    assert_eq!(ev["participants"]["object"], "bowl_1");
    let text = j["explanation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect::<Vec<_>>()
        .join("\n");
    assert!(
        text.contains(
            "'machine' in 'The machine looks at the bowl' (t=0, #2) is a new entity robot_1"
        ),
        "{text}"
    );
}

#[test]
fn a_held_object_is_in_the_gripper_not_on_a_support() {
    let k = k();
    for verb in ["holds", "grasps"] {
        let text = format!(
            "A robot is in the laboratory. The robot {verb} the beaker. A mug is on the table."
        );
        let cu = understand(&k, &text, params(2, 1));
        let kb = Knowledge::new(cu.ontology());
        for g in &cu.steps[0].graphs {
            let holding = g
                .events
                .iter()
                .find(|e| kb.is_a(&e.class_iri, &np("Holding")));
            let holding = holding.unwrap_or_else(|| panic!("{verb}: no Holding event"));
            assert_eq!(holding.participants["agent"], "robot_1");
            assert_eq!(holding.participants["object"], "beaker_1");
            assert_eq!(
                naivphys::context::spatial::held_by(&kb, g, "beaker_1"),
                Some("robot_1")
            );
            // The held beaker needs no support; the mug still stands on the table.
            assert!(
                g.relations.iter().all(|r| !(r.subject == "beaker_1"
                    && r.predicate == naivphys::context::Predicate::On)),
                "{verb}: {:?}",
                g.relations
            );
            assert!(g.holds("mug_1", naivphys::context::Predicate::On, "table_1"));
        }
    }
}

#[test]
fn containment_that_k_does_not_list_is_unusual_not_implausible() {
    let k = k();
    // Open world: K lists what a mug usually holds; a knife passes its opening.
    let (v, reasons) = verdict_of(&k, "A knife is in the mug.");
    assert_eq!(v, Verdict::Unusual, "{reasons}");
    assert!(
        reasons.contains("usually holds") && reasons.contains("Knife"),
        "{reasons}"
    );
    let cu = understand(&k, "A knife is in the mug.", params(1, 1));
    let g = &cu.steps[0].graphs[0];
    assert!(
        g.holds("knife_1", naivphys::context::Predicate::In, "mug_1"),
        "the claim is applied"
    );
    assert!(
        g.explanation.iter().any(|e| e.contains("weight x 0.3")),
        "{:?}",
        g.explanation
    );
    // What physics or K's definitions rule out stays implausible, with the physical reason.
    let (v, reasons) = verdict_of(&k, "A plate is in the cup.");
    assert_eq!(v, Verdict::Implausible, "{reasons}");
    assert!(reasons.contains("does not pass the opening"), "{reasons}");
    for text in [
        "The robot is in the fridge.",
        "The robot is in the cup.",
        "The milk is in the table.",
    ] {
        assert_eq!(verdict_of(&k, text).0, Verdict::Implausible, "{text}");
    }
    assert_eq!(
        verdict_of(&k, "A spoon is in the mug.").0,
        Verdict::Plausible
    );
}

#[test]
fn systematic_resampling_carries_each_leaf_by_its_weight() {
    use naivphys::context::carry_belief;
    use rand_core::SeedableRng;
    let weights: Vec<f64> = (0..100).map(|i| ((i * 37) % 11 + 1) as f64).collect();
    let total: f64 = weights.iter().sum();
    let leaves: Vec<SceneGraph> = weights
        .iter()
        .enumerate()
        .map(|(i, &w)| {
            let mut g = SceneGraph {
                weight: w,
                ..Default::default()
            };
            g.explain(format!("leaf {i}"));
            g
        })
        .collect();
    let n = 20;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (carried, note) = carry_belief(&leaves, n, &mut rng);
    let mut draws = 0.0;
    for g in &carried {
        let i: usize = g.explanation[0]
            .trim_start_matches("leaf ")
            .parse()
            .unwrap();
        let c = g.weight * n as f64;
        let expected = n as f64 * weights[i] / total;
        // Systematic: within one draw of n times the weight, never more spread.
        assert!(
            c.round() == c && (c - expected).abs() < 1.0,
            "leaf {i}: {c} draws for {expected:.2} expected"
        );
        assert!(
            g.explanation
                .last()
                .unwrap()
                .contains("systematic resampling")
        );
        draws += c;
    }
    assert_eq!(draws, n as f64);
    assert!(carried.len() <= n);
    assert!(note.unwrap().contains("of 100 leaves carried"));
    // Few enough leaves: all carried as they are.
    let (all, none) = carry_belief(&leaves[..10], n, &mut rng);
    assert_eq!((all.len(), none), (10, None));
}

#[test]
fn a_long_run_holds_a_belief_of_bounded_size() {
    let k = k();
    let text = naivphys::narrative::generate::random_narrative(11, 100, 10);
    let p = UnderstandingParams {
        carried: 8,
        max_graphs: 64,
        ..params(4, 1)
    };
    let cu = understand(&k, &text, p);
    assert_eq!(cu.steps.len(), 10);
    for s in &cu.steps {
        assert!(s.leaves <= 64, "t = {}: {} leaves", s.t, s.leaves);
        assert!(s.carried.0 <= 8, "t = {}: {} carried", s.t, s.carried.0);
        // Resampling is said where it happened.
        assert_eq!(s.carried.1.is_some(), s.leaves > 8, "t = {}", s.t);
    }
    assert!(cu.steps.iter().any(|s| s.carried.1.is_some()));
}

#[test]
fn a_loop_of_supports_is_a_contradiction_within_a_step_and_a_change_across_steps() {
    let k = k();
    for text in [
        "The plate is on the bowl. The bowl is on the plate.",
        "The plate is on the bowl. The bowl is on the box. The box is on the plate.",
        "The mug is in the bowl. The bowl is in the mug.",
    ] {
        let cu = understand(&k, text, params(4, 0));
        let s = &cu.steps[0];
        assert_eq!(s.plausibility.verdict, Verdict::Contradictory, "{text}");
        assert!(
            s.plausibility
                .reasons
                .iter()
                .any(|r| r.contains("would close the loop")),
            "{text}: {:?}",
            s.plausibility.reasons
        );
        // No graph holds the loop: every entity's chain of supports ends.
        for g in &s.graphs {
            for e in &g.entities {
                let chain = g.ancestors(&e.id);
                assert!(!chain.contains(&e.id), "{text}: {} rests on itself", e.id);
            }
        }
    }
    let cu = understand(
        &k,
        "The plate is on the bowl.\n---\nThe bowl is on the plate.",
        params(4, 0),
    );
    let s = &cu.steps[1];
    assert_eq!(s.plausibility.verdict, Verdict::Plausible);
    for g in &s.graphs {
        assert!(g.holds("bowl_1", Predicate::On, "plate_1"));
        assert!(!g.holds("plate_1", Predicate::On, "bowl_1"));
        assert!(
            g.explanation
                .iter()
                .any(|l| l.contains("ends plate_1 on bowl_1"))
        );
    }
}

#[test]
fn two_masses_stated_for_one_object_in_one_step_contradict() {
    let k = k();
    let cu = understand(
        &k,
        "The 200 g bowl is on the table. The 300 g bowl is on the table.",
        params(4, 0),
    );
    let s = &cu.steps[0];
    assert_eq!(s.plausibility.verdict, Verdict::Contradictory);
    assert!(
        s.plausibility
            .reasons
            .iter()
            .any(|r| r.contains("cannot weigh 0.2 kg and 0.3 kg")),
        "{:?}",
        s.plausibility.reasons
    );
    // The first statement stands; the same mass twice is no conflict.
    for g in &s.graphs {
        assert_eq!(
            g.entity("bowl_1")
                .unwrap()
                .properties
                .mass_kg
                .as_ref()
                .unwrap()
                .value,
            0.2
        );
    }
    let cu = understand(
        &k,
        "The 200 g bowl is on the table. The 200 g bowl is near the mug.",
        params(4, 0),
    );
    assert_eq!(cu.steps[0].plausibility.verdict, Verdict::Plausible);
}

#[test]
fn a_graphs_key_follows_its_content_not_its_history() {
    let k = k();
    let cu = understand(
        &k,
        "The spoon is in the red plastic bowl. The bowl is left to the mug.",
        params(1, 3),
    );
    let g = cu.steps[0].graphs[0].clone();
    let key = g.content_key();
    // The explanation is history, not content.
    let mut told = g.clone();
    told.explain("one more line".into());
    assert_eq!(told.content_key(), key);
    // A changed entity or relation changes the key, though its old key was cached and
    // the element is shared with the graph it was cloned from.
    let mut moved = g.clone();
    let i = moved
        .entities
        .iter()
        .position(|e| e.id == "spoon_1")
        .unwrap();
    moved
        .entity_at_mut(i)
        .properties
        .mass_kg
        .as_mut()
        .unwrap()
        .value += 0.001;
    assert_ne!(moved.content_key(), key);
    assert_eq!(
        g.content_key(),
        key,
        "the original keeps its content and key"
    );
    let mut nearer = g.clone();
    let r = nearer
        .relations
        .iter()
        .position(|r| r.predicate == Predicate::Near)
        .expect("a direction pair is near");
    let near = nearer
        .relations
        .iter_mut()
        .nth(r)
        .expect("found")
        .make_mut();
    near.degree = near.degree.map(|d| d * 0.5);
    assert_ne!(nearer.content_key(), key);
    // Equal content reached on another path has the same key (leaves merge).
    let mut back = moved.clone();
    let original = g.entities[i].properties.mass_kg.as_ref().unwrap().value;
    back.entity_at_mut(i)
        .properties
        .mass_kg
        .as_mut()
        .unwrap()
        .value = original;
    assert_eq!(back.content_key(), key);
}

#[test]
fn a_fork_beyond_the_tree_cap_builds_one_drawn_child() {
    use naivphys::context::passes::PassContext;
    use rand_core::SeedableRng;
    let k = k();
    let mut cx = PassContext {
        kb: Knowledge::new(&k),
        rng: rand_chacha::ChaCha8Rng::seed_from_u64(1),
        p: 2,
        max_graphs: 8,
        step: 0,
        texts: Vec::new(),
        guess: true,
        in_flight: 4,
        held: 0,
    };
    let w = [0.5, 0.3, 0.2];
    // Room for all three: every branch, each with its probability.
    assert_eq!(cx.branches(&w), vec![(0, 0.5), (1, 0.3), (2, 0.2)]);
    // No room: one branch, keeping its parent's weight, drawn by probability.
    cx.in_flight = 6;
    let mut counts = [0usize; 3];
    let n = 20_000;
    for _ in 0..n {
        let b = cx.branches(&w);
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].1, 1.0);
        counts[b[0].0] += 1;
    }
    for (c, p) in counts.iter().zip(w) {
        let f = *c as f64 / n as f64;
        // Binomial standard error at n = 20,000 is under 0.004.
        assert!((f - p).abs() < 0.015, "{counts:?}");
    }
}

/// The (subject, predicate, object) of every relation of every leaf between `a` and `b`,
/// with how often each leaf holds it.
fn pair_relations(cu: &ContextUnderstanding, a: &str, b: &str) -> Vec<Vec<(Predicate, usize)>> {
    cu.leaves()
        .iter()
        .map(|g| {
            let mut out: Vec<(Predicate, usize)> = Vec::new();
            for r in g
                .relations
                .iter()
                .filter(|r| (r.subject == a && r.object == b) || (r.subject == b && r.object == a))
            {
                match out.iter_mut().find(|(p, _)| *p == r.predicate) {
                    Some(x) => x.1 += 1,
                    None => out.push((r.predicate, 1)),
                }
            }
            out.sort_by_key(|x| x.0);
            out
        })
        .collect()
}

#[test]
fn a_direction_said_again_holds_once_and_implies_near_unless_far_is_said() {
    let k = k();
    let text =
        "The mug is right of the bowl. The mug is right of the bowl. The mug is right of the bowl.";
    let cu = understand(&k, text, params(4, 1));
    for leaf in pair_relations(&cu, "mug_1", "bowl_1") {
        assert_eq!(
            leaf,
            vec![(Predicate::RightOf, 1), (Predicate::Near, 1)],
            "{text}"
        );
    }
    let text = "The mug is right of the bowl. The mug is far from the bowl.";
    let cu = understand(&k, text, params(4, 1));
    for leaf in pair_relations(&cu, "mug_1", "bowl_1") {
        assert_eq!(
            leaf,
            vec![(Predicate::RightOf, 1), (Predicate::Far, 1)],
            "{text}"
        );
    }
    // Every near or far has a drawn degree once the step is understood.
    for g in cu.leaves() {
        assert!(g.relations.iter().all(|r| r.degree.is_some()), "{text}");
    }
}

#[test]
fn a_settled_element_is_asked_again_once_it_changes() {
    use naivphys::context::graph::Shared;
    let mut a = Shared::new(vec![1u32]);
    a.mark_settled(7);
    let b = a.clone();
    assert!(a.settled_in(7) && b.settled_in(7));
    assert!(
        !a.settled_in(8),
        "another Knowledge's generation asks again"
    );
    a.make_mut().push(2);
    assert!(!a.settled_in(7), "a changed element is asked again");
    assert!(b.settled_in(7), "the other holder's copy did not change");
}

#[test]
fn a_fork_shares_the_explanation_without_changing_what_either_graph_says() {
    let mut parent = SceneGraph::default();
    parent.explain("earlier step".into());
    parent.explanation.freeze();
    parent.explain("a".into());
    parent.explain("b".into());
    let mut child = parent.fork();
    child.explain("c".into());
    parent.explain("d".into());
    let all = |g: &SceneGraph| g.explanation.iter().cloned().collect::<Vec<_>>();
    let own = |g: &SceneGraph| g.explanation.unfrozen().cloned().collect::<Vec<_>>();
    assert_eq!(all(&child), ["earlier step", "a", "b", "c"]);
    assert_eq!(all(&parent), ["earlier step", "a", "b", "d"]);
    // Shared lines are still the step's own; only a freeze ends the step.
    assert_eq!(own(&child), ["a", "b", "c"]);
    assert_eq!(child.explanation.frozen_len(), 1);
    assert_eq!(child.explanation.len(), 4);
    assert_ne!(child.explanation, parent.explanation);
    child.explanation.freeze();
    assert!(own(&child).is_empty());
    assert_eq!(child.explanation.frozen_len(), 4);
    assert_eq!(child.explanation[3], "c");
}

/// The contents index (the `in` relations by container) answers what a scan of the list
/// answers after every kind of change, on a graph and on a copy that shares its index.
#[test]
fn the_contents_index_answers_what_a_scan_of_the_relations_answers() {
    use naivphys::context::graph::{Relation, Shared};
    use naivphys::context::relations::Relations;
    let ids = ["bowl_1", "cup_1", "spoon_1", "table_1", "milk_1", "box_1"];
    let make = |s: &str, in_: bool, o: &str| -> Shared<Relation> {
        Relation {
            subject: s.into(),
            predicate: if in_ { Predicate::In } else { Predicate::On },
            object: o.into(),
            degree: Some(1.0),
            inferred: true,
            frame: None,
            statement: None,
            why: String::new(),
        }
        .into()
    };
    let check = |rel: &Relations, when: &str| {
        for id in ids {
            let indexed: Vec<*const Relation> = rel.contents_of(id).map(|r| r.as_ptr()).collect();
            let scanned: Vec<*const Relation> = rel
                .iter()
                .filter(|r| r.predicate == Predicate::In && r.object == id)
                .map(|r| r.as_ptr())
                .collect();
            assert_eq!(indexed, scanned, "contents of {id} after {when}");
        }
    };
    let mut state: u64 = 7;
    let mut next = |n: usize| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 33) % n as u64) as usize
    };
    let mut rel = Relations::default();
    let mut copies: Vec<Relations> = Vec::new();
    let (mut contents_asked, mut longest) = (0, 0);
    for step in 0..600 {
        longest = longest.max(rel.len());
        match next(8) {
            0..=2 => {
                let r = make(ids[next(6)], next(3) > 0, ids[next(6)]);
                rel.push(r);
            }
            3 if !rel.is_empty() => {
                let i = next(rel.len());
                rel.remove(i);
            }
            4 => {
                // Few and many at once (the two ways the list is shortened).
                let subjects: Vec<&str> = (0..1 + next(4)).map(|_| ids[next(6)]).collect();
                let every = next(2) == 0;
                rel.remove_of_subjects(&subjects, |r| every || r.predicate == Predicate::In);
            }
            5 if step % 5 == 0 => {
                let o = ids[next(6)];
                rel.retain(|r| r.object != o);
            }
            6 => copies.push(rel.clone()),
            _ => {}
        }
        if next(3) == 0 {
            check(&rel, &format!("step {step}"));
            contents_asked += 1;
        }
    }
    for (i, c) in copies.iter().enumerate() {
        check(c, &format!("copy {i}"));
    }
    assert!(
        contents_asked > 100 && copies.len() > 20 && longest > 10,
        "{contents_asked} {} {longest}",
        copies.len()
    );
}

/// A step whose graphs hold more than `full_tree_statements` statements expands at most
/// `max_graphs × full_tree_statements / statements` leaves, and its tree says so (JSON
/// and text); the same step with a larger bound expands more, so the bound is what held
/// it; over steps the statements held are every step's so far.
#[test]
fn a_long_step_expands_fewer_leaves_so_that_its_work_stays_bounded() {
    let k = k();
    let text = naivphys::narrative::generate::random_narrative(7, 400, 1);
    let params = |full_tree_statements| UnderstandingParams {
        samples: 2,
        max_graphs: 64,
        full_tree_statements,
        ..Default::default()
    };
    assert_eq!(params(100).leaf_cap(400), 16);
    assert_eq!(params(100).leaf_cap(100), 64);
    assert_eq!(params(100).leaf_cap(usize::MAX), 1);
    let bounded = understand_context(&text, &k, params(100)).unwrap();
    let s = &bounded.steps[0];
    assert_eq!((s.leaf_cap, s.leaf_cap_lowered), (16, true));
    assert!(
        (8..=16).contains(&s.leaves),
        "{} leaves under a cap of 16",
        s.leaves
    );
    let kb = Knowledge::new(bounded.ontology());
    assert_eq!(s.to_json(&kb)["tree"]["leaf_cap"], 16);
    let text_out = s.to_text_with(&kb, naivphys::context::graph::History::Full);
    assert!(text_out.contains("leaves after") && text_out.contains("(at most 16:"));
    let full = understand_context(&text, &k, params(1000)).unwrap();
    let f = &full.steps[0];
    assert_eq!((f.leaf_cap, f.leaf_cap_lowered), (64, false));
    assert!(f.leaves > 16, "{} leaves without the bound", f.leaves);
    assert!(
        !f.to_text_with(&kb, naivphys::context::graph::History::Full)
            .contains("(at most")
    );
    // Over steps the cap follows what the graphs hold: the second step of two of 200
    // statements refines graphs of 400.
    let two = naivphys::narrative::generate::random_narrative(7, 400, 2);
    let cu = understand_context(&two, &k, params(250)).unwrap();
    let caps: Vec<(usize, bool)> = cu
        .steps
        .iter()
        .map(|s| (s.leaf_cap, s.leaf_cap_lowered))
        .collect();
    assert_eq!(caps, [(64, false), (40, true)]);
    assert!(
        cu.steps[1].leaves <= 40,
        "{} leaves under a cap of 40",
        cu.steps[1].leaves
    );
    // A step refines each carried graph, so no more are carried than its cap: the
    // second of three steps of 100 starts from the first's 16 and may carry 8.
    let three = naivphys::narrative::generate::random_narrative(7, 300, 3);
    let small = UnderstandingParams {
        max_graphs: 16,
        full_tree_statements: 100,
        carried: 32,
        ..params(100)
    };
    let cu = understand_context(&three, &k, small).unwrap();
    let s1 = &cu.steps[1];
    assert_eq!(s1.leaf_cap, 8);
    assert!(
        s1.leaves > 8,
        "{} leaves: the carried graphs alone exceed the cap",
        s1.leaves
    );
    assert!(
        s1.carried.0 <= 8,
        "{} carried past a cap of 8",
        s1.carried.0
    );
}
