//! Real ontologies no one here wrote: SOMA's full import closure from SOMA-HOME, and the
//! original NaivPhys4RP ontology (RDF/XML). They live in `../shared/ontology` (CI has it);
//! without it these tests say so and return.

use naivphys::ontology::{RestrictionKind, WorldOntology};
use std::path::PathBuf;

fn shared(rel: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/ontology")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipped: {} is not here (it is in CI)", p.display());
        None
    }
}

const SOMA: &str = "http://www.ease-crc.org/ont/SOMA.owl#";

fn soma() -> Option<WorldOntology> {
    Some(WorldOntology::load(&shared("soma/SOMA-HOME.owl")?, &[]).unwrap())
}

#[test]
fn soma_home_import_closure_loads_every_module() {
    let Some(k) = soma() else { return };
    let names: Vec<String> = k
        .documents
        .iter()
        .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for m in [
        "SOMA-HOME.owl",
        "SOMA-ALL.owl",
        "SOMA.owl",
        "DUL.owl",
        "SOMA-OBJ.owl",
        "SOMA-ACT.owl",
        "SOMA-WF.owl",
    ] {
        assert!(names.iter().any(|n| n == m), "{m} not loaded: {names:?}");
    }
    assert_eq!(names.len(), 13, "{names:?}");
    // stack.md: about 679 classes in all.
    assert!(
        (650..=720).contains(&k.class_count()),
        "{} classes",
        k.class_count()
    );
}

#[test]
fn soma_taxonomy_and_dispositions() {
    let Some(k) = soma() else { return };
    let c = |n: &str| format!("{SOMA}{n}");
    assert!(k.is_subclass_of(&c("Bowl"), &c("Crockery")));
    assert!(k.is_subclass_of(&c("Crockery"), &c("DesignedContainer")));
    assert!(
        k.is_subclass_of(&c("Bowl"), &c("DesignedContainer")),
        "transitive closure"
    );
    assert!(k.is_subclass_of(&c("Refrigerator"), &c("Appliance")));
    assert!(k.is_subclass_of(&c("Refrigerator"), &c("DesignedContainer")));
    assert!(!k.is_subclass_of(&c("Bowl"), &c("Appliance")));
    let spoon = k.restrictions_of(&c("Spoon"));
    assert!(
        spoon.iter().any(|r| r.property == c("hasDisposition")
            && r.kind == RestrictionKind::Some
            && r.fillers == [c("Containment")]),
        "Spoon ⊑ ∃hasDisposition.Containment: {spoon:?}"
    );
    assert_eq!(k.class_named("Spoon"), Some(c("Spoon").as_str()));
}

#[test]
fn original_naivphys4rp_ontology_lists_its_containment_relations() {
    let Some(path) = shared("naivphys4rp/naivphys4rp.owl") else {
        return;
    };
    let k = WorldOntology::load(&path, &[]).unwrap();
    println!("naivphys4rp.owl: {} classes", k.class_count());
    assert!(
        k.class_count() >= 100,
        "{} classes (106 expected)",
        k.class_count()
    );
    let can_hold: Vec<_> = k
        .restrictions()
        .iter()
        .filter(|r| r.property.ends_with("#can_hold") && !r.fillers.is_empty())
        .collect();
    for r in &can_hold {
        let short = |s: &str| s.rsplit('#').next().unwrap().to_string();
        println!(
            "{} can_hold {:?}",
            short(&r.class),
            r.fillers.iter().map(|f| short(f)).collect::<Vec<_>>()
        );
    }
    assert!(
        can_hold.len() >= 5,
        "{} can_hold restrictions",
        can_hold.len()
    );
    assert!(
        can_hold
            .iter()
            .any(|r| r.fillers.iter().any(|f| f.ends_with("#Milk"))),
        "something can hold milk"
    );
}

#[test]
fn soma_class_count_is_reported() {
    let Some(k) = soma() else { return };
    println!(
        "SOMA-HOME closure: {} classes, {} restrictions",
        k.class_count(),
        k.restrictions().len()
    );
    assert!(k.restrictions().len() > 100);
}
