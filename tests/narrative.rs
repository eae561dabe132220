//! ACDL narratives of the paper and of the original project parse to the right triples;
//! bad input gives located diagnostics with suggestions and never panics.

use naivphys::narrative::{NarrativeParser, Predicate, Vocabulary, parse_narrative};
use naivphys::ontology::WorldOntology;
use std::path::PathBuf;

fn ontology() -> WorldOntology {
    WorldOntology::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn"),
        &[],
    )
    .unwrap()
}

fn vocabulary() -> Vocabulary {
    Vocabulary::from_ontology(&ontology())
}

fn triples(text: &str) -> Vec<(String, String, String)> {
    let (statements, diagnostics) = parse_narrative(text, &vocabulary());
    assert!(
        diagnostics.is_empty(),
        "{text}: {}",
        diagnostics
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join("\n")
    );
    statements.iter().flat_map(|s| s.triples()).collect()
}

fn t(s: &str, p: &str, o: &str) -> (String, String, String) {
    (s.into(), p.into(), o.into())
}

#[test]
fn the_papers_narratives() {
    assert_eq!(
        triples("The spoon is in the red plastic bowl. The machine looks at the bowl."),
        [
            t("spoon", "in", "bowl"),
            t("bowl", "has_color", "red"),
            t("bowl", "has_material", "plastic"),
            t("machine", "looks_at", "bowl")
        ]
    );
    assert_eq!(
        triples("The robot is in the fridge."),
        [t("robot", "in", "fridge")]
    );
    assert_eq!(
        triples("A yellow fluid is right to the large rinse fluid bottle."),
        [
            t("fluid", "has_color", "yellow"),
            t("fluid", "right_to", "large rinse fluid bottle")
        ]
    );
    assert_eq!(
        triples("A robot is in the laboratory and this robot observes the table."),
        [
            t("robot", "in", "laboratory"),
            t("robot", "observes", "table")
        ]
    );
}

#[test]
fn grounding_names_ontology_entities() {
    let (s, d) = parse_narrative(
        "The spoon is in the red plastic bowl. The machine looks at the bowl.",
        &vocabulary(),
    );
    assert!(d.is_empty());
    assert!(s[0].subject.class_iri.ends_with("SOMA.owl#Spoon"));
    let Predicate::Relation {
        property_iri,
        object,
        ..
    } = &s[0].predicate
    else {
        panic!("{:?}", s[0].predicate)
    };
    assert!(property_iri.ends_with("#isIn") && object.class_iri.ends_with("#Bowl"));
    assert!(
        object.attributes[0]
            .iri
            .as_deref()
            .unwrap()
            .ends_with("#Red")
    );
    assert!(
        s[1].subject.class_iri.ends_with("#Robot"),
        "'machine' is a synonym of robot"
    );
    let Predicate::Event { event_iri, .. } = &s[1].predicate else {
        panic!()
    };
    assert!(event_iri.ends_with("#Observing"));
}

#[test]
fn predicate_adjectives_definitions_and_masses() {
    assert_eq!(triples("The bowl is red."), [t("bowl", "has_color", "red")]);
    assert_eq!(
        triples("The bottle is large and glassy."),
        [
            t("bottle", "has_size", "large"),
            t("bottle", "has_material", "glassy")
        ]
    );
    assert_eq!(
        triples("A beaker is a glassy container."),
        [
            t("beaker", "is_a", "container"),
            t("container", "has_material", "glassy")
        ]
    );
    assert_eq!(
        triples("The 200 g bowl is near to the mug."),
        [t("bowl", "has_mass", "200 g"), t("bowl", "near_to", "mug")]
    );
    let (s, _) = parse_narrative("The 200 g bowl is near to the mug.", &vocabulary());
    assert!((s[0].subject.attributes[0].mass_kg.unwrap() - 0.2).abs() < 1e-9);
    assert_eq!(
        triples("The milk is in front of the bowl, the spoon is far from the milk."),
        [
            t("milk", "in_front_of", "bowl"),
            t("spoon", "far_from", "milk")
        ]
    );
}

#[test]
fn every_narrative_of_the_original_project_parses() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/ontology/naivphys4rp/muster_query_naivphysrp.txt");
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!("skipped: {} is not here (it is in CI)", path.display());
        return;
    };
    let v = vocabulary();
    let narratives: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('\'') && !l.starts_with('['))
        .collect();
    assert!(narratives.len() >= 15, "{} narratives", narratives.len());
    for n in narratives {
        let (statements, diagnostics) = parse_narrative(n, &v);
        assert!(
            diagnostics.is_empty(),
            "{n}\n{}",
            diagnostics
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join("\n")
        );
        // Every sentence yields at least one statement; "and" joins two.
        let expected = n
            .split(['.'])
            .filter(|s| !s.trim().is_empty())
            .map(|s| 1 + s.matches(" and ").count())
            .sum::<usize>();
        assert_eq!(statements.len(), expected, "{n}");
    }
}

#[test]
fn a_class_added_at_run_time_becomes_a_word() {
    let mut k = ontology();
    let v = Vocabulary::from_ontology(&k);
    assert!(
        !parse_narrative("The pitcher is on the table.", &v)
            .1
            .is_empty()
    );
    for c in WorldOntology::class_definition(
        "http://www.naivphys.org/ont/naivphys.owl#Pitcher",
        Some("pitcher"),
        Some("http://www.ease-crc.org/ont/SOMA.owl#Crockery"),
    ) {
        k.add(c);
    }
    let v = Vocabulary::from_ontology(&k);
    let (s, d) = parse_narrative("The pitcher is on the table.", &v);
    assert!(d.is_empty(), "{d:?}");
    assert!(s[0].subject.class_iri.ends_with("#Pitcher"));
}

#[test]
fn errors_have_positions_expectations_and_suggestions() {
    let v = vocabulary();
    let (s, d) = parse_narrative(
        "The spoon is in the bowl.\nThe spon is in the bowl. The mug is on the table.",
        &v,
    );
    assert_eq!(s.len(), 2, "the statements around the error still parse");
    assert_eq!(d.len(), 1);
    assert_eq!((d[0].line, d[0].column), (2, 5));
    assert!(d[0].suggestions.contains(&"spoon".to_string()), "{}", d[0]);
    assert!(d[0].message.contains("unknown word 'spon'"), "{}", d[0]);
    assert!(d[0].context.contains("The spon is"), "{}", d[0]);
    let (_, d) = parse_narrative("The bowl is the.", &v);
    assert!(!d.is_empty() && !d[0].expected.is_empty(), "{d:?}");
    let (_, d) = parse_narrative("The bowl sits on the table.", &v);
    assert!(d[0].message.contains("Expected a verb"), "{}", d[0]);
}

#[test]
fn incremental_feeding_keeps_state() {
    let mut p = NarrativeParser::new(vocabulary());
    let (s, _) = p.feed("The spoon is in the ");
    assert!(s.is_empty(), "nothing complete yet");
    let (s, _) = p.feed("red bowl. The machine looks");
    assert_eq!(s.len(), 1);
    assert_eq!(s[0].text, "The spoon is in the red bowl");
    let (s, d) = p.feed(" at the bowl.\nThe robot is in the fidge.");
    assert_eq!(s.len(), 1);
    assert_eq!(
        &p.text()[s[0].subject.span.clone()],
        "The machine",
        "inner spans index the whole narrative"
    );
    assert_eq!(
        (d[0].line, d[0].column),
        (2, 21),
        "positions count from the start of the narrative"
    );
    let (s, d) = p.finish();
    assert!(s.is_empty() && d.is_empty());
}

/// A small deterministic generator (xorshift), so the fuzz inputs repeat run to run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn no_input_makes_it_panic() {
    let v = vocabulary();
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let valid = "The spoon is in the red plastic bowl. The machine looks at the bowl. The 200 g bottle is large and glassy, a robot is in the laboratory and this robot observes the table.";
    let alphabet: Vec<char> = "abcdefghijklmnopqrstuvwxyz .,0123456789\n-'éß€\t"
        .chars()
        .collect();
    for case in 0..3000 {
        let text: String = if case % 2 == 0 {
            (0..rng.below(80))
                .map(|_| alphabet[rng.below(alphabet.len())])
                .collect()
        } else {
            let mut chars: Vec<char> = valid.chars().collect();
            for _ in 0..1 + rng.below(6) {
                let i = rng.below(chars.len());
                match rng.below(3) {
                    0 => {
                        chars.remove(i);
                    }
                    1 => chars.insert(i, alphabet[rng.below(alphabet.len())]),
                    _ => chars[i] = alphabet[rng.below(alphabet.len())],
                }
            }
            chars.into_iter().collect()
        };
        let (_, diagnostics) = parse_narrative(&text, &v);
        for d in diagnostics {
            assert!(
                d.span.start <= d.span.end && d.span.end <= text.len(),
                "{text:?}: {d:?}"
            );
            assert!(d.line >= 1 && d.column >= 1 && !d.message.is_empty());
        }
    }
}

#[test]
fn definitional_statements_change_the_ontology() {
    let mut k = ontology();
    let np = |n: &str| format!("http://www.naivphys.org/ont/naivphys.owl#{n}");
    // A new word: the statement declares the class, its label and what it is.
    let (s, d) = parse_narrative(
        "A pitcher is a glassy container.",
        &Vocabulary::from_ontology(&k),
    );
    assert!(d.is_empty(), "{d:?}");
    for c in naivphys::narrative::definition_components(&s[0]).unwrap() {
        k.add(c);
    }
    let pitcher = np("Pitcher");
    assert!(k.is_subclass_of(
        &pitcher,
        "http://www.ease-crc.org/ont/SOMA.owl#DesignedContainer"
    ));
    assert!(
        k.restrictions_of(&pitcher)
            .iter()
            .any(|r| r.property == np("hasMaterial") && r.fillers == [np("Glass")])
    );
    let (s, d) = parse_narrative(
        "The pitcher is on the table.",
        &Vocabulary::from_ontology(&k),
    );
    assert!(
        d.is_empty() && s[0].subject.class_iri == pitcher,
        "the new word parses: {d:?}"
    );
    // A known word: "A beaker is a glassy container." adds the material to the beaker.
    let (s, _) = parse_narrative(
        "A beaker is a glassy container.",
        &Vocabulary::from_ontology(&k),
    );
    for c in naivphys::narrative::definition_components(&s[0]).unwrap() {
        k.add(c);
    }
    assert!(
        k.restrictions_of(&np("Beaker"))
            .iter()
            .any(|r| r.fillers == [np("Glass")])
    );
    // An unknown word outside a definition is still an error.
    let (_, d) = parse_narrative("The jug is on the table.", &Vocabulary::from_ontology(&k));
    assert!(d[0].message.contains("unknown word 'jug'"), "{}", d[0]);
}

#[test]
fn original_project_narratives_give_the_expected_triples() {
    assert_eq!(
        triples("The robot makes breakfast. The machine looks at the red bowl."),
        [
            t("robot", "makes", "breakfast"),
            t("machine", "looks_at", "bowl"),
            t("bowl", "has_color", "red")
        ]
    );
    assert_eq!(
        triples("The muesli is right to the bowl and the muesli is in the green box."),
        [
            t("muesli", "right_to", "bowl"),
            t("muesli", "in", "box"),
            t("box", "has_color", "green")
        ]
    );
    assert_eq!(
        triples(
            "The milk is in the bottle and the spoon is right to the milk. The robot observes the fridge and the robot is in the kitchen"
        ),
        [
            t("milk", "in", "bottle"),
            t("spoon", "right_to", "milk"),
            t("robot", "observes", "fridge"),
            t("robot", "in", "kitchen")
        ]
    );
    assert_eq!(
        triples("The white milk is in the fridge."),
        [t("milk", "has_color", "white"), t("milk", "in", "fridge")]
    );
}

#[test]
fn everyday_words_for_kitchen_and_lab_objects_parse() {
    // Words a user would use for the perception test set's objects and materials.
    let (s, d) = parse_narrative(
        "A steel can is on the table. A tin is left to the can. A transparent jar is right to the can. The robot sees the jar.",
        &vocabulary(),
    );
    assert!(
        d.is_empty(),
        "{}",
        d.iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join("\n")
    );
    assert!(s[0].subject.class_iri.ends_with("#Can"));
    assert!(s[1].subject.class_iri.ends_with("#Can"), "'tin' is a can");
    assert!(s[2].subject.class_iri.ends_with("#Jar"));
    let material = |i: usize| {
        s[i].subject
            .attributes
            .iter()
            .filter_map(|a| a.iri.clone())
            .collect::<Vec<_>>()
    };
    assert!(material(0).iter().any(|m| m.ends_with("#Steel")));
    assert!(
        material(2).iter().any(|m| m.ends_with("#Glass")),
        "'transparent' is glass: {:?}",
        material(2)
    );
}

#[test]
fn random_narratives_parse_without_errors() {
    use naivphys::narrative::generate::random_narrative;
    let k = naivphys::ontology::WorldOntology::load(
        &std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn"),
        &[],
    )
    .unwrap();
    let v = naivphys::narrative::Vocabulary::from_ontology(&k);
    for (_, step) in naivphys::narrative::split_steps(&random_narrative(1, 500, 5)) {
        let (st, d) = naivphys::narrative::parse_narrative(&step, &v);
        assert!(d.is_empty(), "{:?}", d.first());
        assert_eq!(st.len(), 100);
    }
}
