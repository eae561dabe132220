//! The project's own ontology (`ontology/*.ofn`): it loads through its catalog, and holds
//! the taxonomy, synonyms, containment with cardinalities, probabilities, action plans and
//! imagination data that context understanding and imagination will ask for.

use naivphys::ontology::{RestrictionKind, WorldOntology};
use std::path::PathBuf;

const NP: &str = "http://www.naivphys.org/ont/naivphys.owl#";
const SOMA: &str = "http://www.ease-crc.org/ont/SOMA.owl#";

fn np(n: &str) -> String {
    format!("{NP}{n}")
}
fn soma(n: &str) -> String {
    format!("{SOMA}{n}")
}

fn load(file: &str) -> WorldOntology {
    WorldOntology::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("ontology")
            .join(file),
        &[],
    )
    .unwrap()
}

#[test]
fn kitchen_taxonomy_synonyms_and_containment() {
    let k = load("naivphys-kitchen.ofn");
    assert_eq!(
        k.documents.len(),
        2,
        "kitchen imports the core through the catalog"
    );
    assert!(
        k.is_subclass_of(&np("Mug"), &soma("Cup"))
            && k.is_subclass_of(&np("Mug"), &soma("DesignedContainer"))
    );
    assert!(k.labels(&np("Robot")).contains(&"machine"));
    let fridge = k.labels(&soma("Refrigerator"));
    assert!(
        fridge.contains(&"fridge") && fridge.contains(&"refrigerator"),
        "{fridge:?}"
    );
    // A fridge can contain bottles and milk but nothing that is an agent, and a robot is one.
    let only = k.restrictions_of(&soma("Refrigerator"));
    assert!(only.iter().any(|r| r.property == np("canContain")
        && r.kind == RestrictionKind::All
        && r.fillers == [format!("not({})", np("Agent"))]));
    assert!(k.is_subclass_of(&np("Robot"), &np("Agent")));
    let bowl = k.restrictions_of(&soma("Bowl"));
    let can = bowl
        .iter()
        .find(|r| r.property == np("canContain") && r.kind == RestrictionKind::All)
        .unwrap();
    for f in [soma("Spoon"), np("Milk"), np("Cereal")] {
        assert!(can.fillers.contains(&f), "a bowl can contain {f}");
    }
    assert!(
        bowl.iter()
            .any(|r| r.kind == RestrictionKind::Max(3) && r.fillers == [soma("Spoon")])
    );
    // Inherited through the taxonomy: a bowl is a designed container, which has the Containment disposition.
    assert!(
        bowl.iter()
            .any(|r| r.property == soma("hasDisposition") && r.fillers == [soma("Containment")])
    );
}

#[test]
fn probabilities_plans_and_roles_are_in_the_ontology() {
    let k = load("naivphys-kitchen.ofn");
    let milk_in: Vec<(String, f64)> = k
        .restrictions_of(&np("Milk"))
        .into_iter()
        .filter(|r| r.property == np("isIn") && r.class == np("Milk"))
        .map(|r| {
            (
                r.fillers[0].clone(),
                WorldOntology::restriction_number(r, &np("probability")).unwrap(),
            )
        })
        .collect();
    assert_eq!(milk_in.len(), 3, "{milk_in:?}");
    assert!((milk_in.iter().map(|m| m.1).sum::<f64>() - 1.0).abs() < 1e-9);
    assert!(milk_in.contains(&(soma("Bottle"), 0.6)) && milk_in.contains(&(np("MilkCarton"), 0.3)));
    let steps: Vec<(u32, String)> = k
        .restrictions_of(&np("MakingBreakfast"))
        .into_iter()
        .filter(|r| r.property == np("hasStep"))
        .map(|r| {
            (
                WorldOntology::restriction_number(r, &np("stepOrder")).unwrap() as u32,
                r.fillers[0].clone(),
            )
        })
        .collect();
    assert!(
        steps.contains(&(1, np("FetchingMilk"))) && steps.contains(&(2, np("PouringMilk"))),
        "{steps:?}"
    );
    let observe = k.restrictions_of(&np("Observing"));
    assert!(
        observe
            .iter()
            .any(|r| r.property == np("hasAgent") && r.kind == RestrictionKind::Exact(1))
    );
    assert!(
        observe
            .iter()
            .any(|r| r.property == np("hasPerceivedObject") && r.kind == RestrictionKind::Exact(1))
    );
    assert_eq!(
        k.annotation_values(&np("isNear"), &np("distanceMaxMetres")),
        ["0.3"]
    );
}

#[test]
fn materials_and_colours_are_disjoint_and_imagination_data_is_complete() {
    let k = load("naivphys-kitchen.ofn");
    assert!(k.are_disjoint(&np("Glass"), &np("Steel")));
    assert!(k.are_disjoint(&np("Red"), &np("Blue")));
    assert!(!k.are_disjoint(&np("Glass"), &np("Glass")));
    assert_eq!(
        k.annotation_values(&np("Glass"), &np("indexOfRefraction")),
        ["1.5"]
    );
    let families = [
        "bowl",
        "cup",
        "mug",
        "drinking_glass",
        "bottle",
        "beaker",
        "flask",
        "vial",
        "table",
        "tray",
        "drawer",
        "box",
        "closed_box",
        "cuboid",
        "cylinder",
        "plate",
        "spoon",
        "fork",
        "knife",
    ];
    let mut with_shape = 0;
    for c in k.classes() {
        for f in k.annotation_values(c, &np("shapeFamily")) {
            assert!(families.contains(&f), "{c}: unknown shape family {f}");
            with_shape += 1;
        }
        if let Some(min) = k.annotation_values(c, &np("sizeMinMetres")).first() {
            let max = k.annotation_values(c, &np("sizeMaxMetres"));
            let parse = |s: &str| {
                s.split_whitespace()
                    .map(|x| x.parse::<f32>().unwrap())
                    .collect::<Vec<_>>()
            };
            let (lo, hi) = (
                parse(min),
                parse(
                    max.first()
                        .unwrap_or_else(|| panic!("{c}: size without a maximum")),
                ),
            );
            assert!(
                lo.len() == 3 && hi.len() == 3 && lo.iter().zip(&hi).all(|(a, b)| a <= b),
                "{c}: {lo:?} .. {hi:?}"
            );
        }
    }
    assert!(with_shape >= 12, "{with_shape} classes have a shape family");
    println!(
        "kitchen + core: {} classes, {} restrictions, {} annotations",
        k.class_count(),
        k.restrictions().len(),
        k.annotation_count()
    );
}

#[test]
fn lab_vocabulary() {
    let k = load("naivphys-lab.ofn");
    assert!(k.is_subclass_of(&np("LargeRinseFluidBottle"), &soma("Bottle")));
    assert!(k.is_subclass_of(&np("SterilityTestTable"), &soma("Table")));
    assert_eq!(
        k.labels(&np("LargeRinseFluidBottle")),
        ["large rinse fluid bottle"]
    );
    assert!(
        k.restrictions_of(&np("DrainTray"))
            .iter()
            .any(|r| r.kind == RestrictionKind::Max(1) && r.fillers == [np("Canister")])
    );
    println!(
        "lab + core: {} classes, {} restrictions, {} annotations",
        k.class_count(),
        k.restrictions().len(),
        k.annotation_count()
    );
}

#[test]
fn project_ontology_joins_soma_through_shared_iris() {
    let shared =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/ontology/soma/SOMA-HOME.owl");
    if !shared.exists() {
        eprintln!("skipped: {} is not here (it is in CI)", shared.display());
        return;
    }
    let build = horned_owl::model::Build::new();
    let mut docs = naivphys::ontology::load::read_import_closure(&shared, &[], &build).unwrap();
    let ours = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys-kitchen.ofn");
    docs.extend(naivphys::ontology::load::read_import_closure(&ours, &[], &build).unwrap());
    let k = WorldOntology::from_documents(&docs);
    // SOMA's own axioms and ours meet: our Mug is a SOMA Cup, and only SOMA says that
    // crockery is tableware.
    assert!(k.is_subclass_of(&np("Mug"), &soma("Tableware")));
    assert!(
        !load("naivphys-kitchen.ofn").is_subclass_of(&np("Mug"), &soma("Tableware")),
        "not from ours alone"
    );
    assert!(
        k.is_subclass_of(&soma("Refrigerator"), &soma("Appliance")),
        "from SOMA-HOME"
    );
    assert!(
        k.labels(&soma("Refrigerator")).contains(&"fridge"),
        "from ours"
    );
}

#[test]
fn classes_added_at_run_time_are_answered_and_retractable() {
    let mut k = load("naivphys-kitchen.ofn");
    let pitcher = np("Pitcher");
    assert!(!k.is_subclass_of(&pitcher, &soma("DesignedContainer")));
    let def = WorldOntology::class_definition(&pitcher, Some("pitcher"), Some(&soma("Crockery")));
    for c in &def {
        assert!(k.add(c.clone()));
    }
    assert!(!k.add(def[0].clone()), "adding twice changes nothing");
    assert!(
        k.is_subclass_of(&pitcher, &soma("DesignedContainer")),
        "inherits through the taxonomy"
    );
    assert_eq!(k.labels(&pitcher), ["pitcher"]);
    assert_eq!(k.class_named("Pitcher"), Some(pitcher.as_str()));
    // It also inherits the restrictions: crockery is a designed container with Containment.
    assert!(
        k.restrictions_of(&pitcher)
            .iter()
            .any(|r| r.fillers == [soma("Containment")])
    );
    assert!(k.retract(&def[1]));
    assert!(
        !k.is_subclass_of(&pitcher, &soma("DesignedContainer")),
        "the answer follows the retraction"
    );
    assert!(!k.retract(&def[1]));
}

#[test]
fn saved_ontology_reads_back_unchanged() {
    let mut k = load("naivphys-kitchen.ofn");
    for c in
        WorldOntology::class_definition(&np("Pitcher"), Some("pitcher"), Some(&soma("Crockery")))
    {
        k.add(c);
    }
    let dir = std::env::temp_dir().join(format!("naivphys-onto-{}", std::process::id()));
    let path = dir.join("saved.ofn");
    k.save(&path, "http://www.naivphys.org/ont/saved.owl")
        .unwrap();
    let back = WorldOntology::load(&path, &[]).unwrap();
    assert_eq!(back.axioms(), k.axioms(), "the same axioms and annotations");
    assert_eq!(back.class_count(), k.class_count());
    assert!(back.is_subclass_of(&np("Pitcher"), &soma("DesignedContainer")));
    let milk: Vec<_> = back
        .restrictions_of(&np("Milk"))
        .into_iter()
        .filter_map(|r| WorldOntology::restriction_number(r, &np("probability")))
        .collect();
    assert_eq!(milk.len(), 3, "axiom annotations survive");
    // And once more: the saved text is a fixed point.
    assert_eq!(
        back.to_functional_syntax("http://www.naivphys.org/ont/saved.owl")
            .unwrap(),
        std::fs::read_to_string(&path).unwrap()
    );
}

#[test]
fn an_individual_in_two_disjoint_classes_is_reported() {
    use horned_owl::model::{
        ArcStr, Build, Class, ClassAssertion, ClassExpression, Component, Individual,
        NamedIndividual,
    };
    let mut k = load("naivphys-kitchen.ofn");
    assert!(
        k.inconsistencies().is_empty(),
        "the project ontology is consistent"
    );
    let b = Build::<ArcStr>::new();
    let assert_type = |class: &str| {
        Component::ClassAssertion(ClassAssertion {
            ce: ClassExpression::Class(Class(b.iri(class))),
            i: Individual::Named(NamedIndividual(b.iri(np("bottle_material_1").as_str()))),
        })
        .into()
    };
    k.add(assert_type(&np("Glass")));
    assert!(k.inconsistencies().is_empty());
    k.add(assert_type(&np("Steel")));
    let found = k.inconsistencies();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].3.contains("disjoint"), "{}", found[0].3);
}

#[test]
fn domains_and_ranges() {
    let k = load("naivphys-kitchen.ofn");
    assert_eq!(k.domain_of(&np("isIn")), [np("PhysicalObject")]);
    assert_eq!(k.range_of(&np("isOn")), [np("PhysicalObject")]);
    assert!(k.domain_of(&np("isNear")).is_empty());
}

#[test]
fn the_default_ontology_holds_both_domains() {
    let k = load("naivphys.ofn");
    assert_eq!(k.documents.len(), 4, "naivphys, kitchen, lab, core");
    assert!(k.class_named("Milk").is_some() && k.class_named("Canister").is_some());
    println!(
        "naivphys.ofn: {} classes, {} restrictions, {} annotations",
        k.class_count(),
        k.restrictions().len(),
        k.annotation_count()
    );
}

#[test]
fn every_shape_family_class_has_what_imagination_needs() {
    let k = load("naivphys.ofn");
    let needs = [
        "sizeMinMetres",
        "sizeMaxMetres",
        "massMinKg",
        "massMaxKg",
        "defaultMaterial",
    ];
    let mut checked = 0;
    for c in k.classes() {
        if k.annotation_values(c, &np("shapeFamily")).is_empty() {
            continue;
        }
        checked += 1;
        for n in needs {
            // Imagination may take a value from a superclass.
            let mut own = vec![c.to_string()];
            own.extend(k.superclasses(c));
            assert!(
                own.iter()
                    .any(|x| !k.annotation_values(x, &np(n)).is_empty()),
                "{c} has no {n}, not even inherited"
            );
        }
        let material = k.annotation_values(c, &np("defaultMaterial"));
        for m in material {
            assert!(
                k.is_subclass_of(&np(m), &np("Material")),
                "{c}: default material {m} is not a material class"
            );
        }
    }
    assert!(checked >= 18, "{checked}");
}
