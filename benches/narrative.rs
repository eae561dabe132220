//! ACDL throughput: statements parsed and grounded in the ontology per second, and the
//! cost of building the vocabulary from the ontology.

use criterion::{Criterion, Throughput};
use naivphys::narrative::{Vocabulary, parse_narrative};
use naivphys::ontology::WorldOntology;
use std::path::PathBuf;

fn main() {
    let k = WorldOntology::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn"),
        &[],
    )
    .unwrap();
    let v = Vocabulary::from_ontology(&k);
    let sentences = [
        "The spoon is in the red plastic bowl.",
        "The machine looks at the bowl.",
        "A yellow fluid is right to the large rinse fluid bottle.",
        "A robot is in the laboratory and this robot observes the table.",
        "The 200 g bottle is large and glassy.",
    ];
    let narrative: String = (0..20)
        .flat_map(|_| sentences)
        .collect::<Vec<_>>()
        .join(" ");
    let count = parse_narrative(&narrative, &v).0.len();
    let mut c = Criterion::default().configure_from_args();
    let mut g = c.benchmark_group("acdl");
    g.throughput(Throughput::Elements(count as u64));
    g.bench_function(format!("parse_and_ground_{count}_statements"), |b| {
        b.iter(|| parse_narrative(&narrative, &v))
    });
    g.finish();
    c.bench_function("vocabulary_from_ontology", |b| {
        b.iter(|| Vocabulary::from_ontology(&k))
    });
    c.final_summary();
}
