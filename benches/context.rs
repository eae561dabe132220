//! Context understanding throughput: scene graphs per second for M = 1, 16, 256 on the
//! paper's breakfast narrative and on the longest narrative of the original project,
//! against parsing the same text alone (the baseline, measured in the same process).
//! Then the length curves: one run each of narratives of 10 to 20,000 statements (one
//! statement pair repeated, the kitchen narrative repeated, random statements) and of 1
//! to 1000 steps of ten random statements; a series stops after a run over 30 s.
//! Writes the tables to target/bench-context.md.

use criterion::{Criterion, Throughput};
use naivphys::context::{UnderstandingParams, understand_context};
use naivphys::narrative::{Vocabulary, parse_narrative};
use naivphys::ontology::WorldOntology;
use std::path::PathBuf;
use std::time::{Duration, Instant};

// The binary's allocator (src/main.rs), so that these figures are what `naivphys
// understand` spends.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

const NARRATIVES: [(&str, &str); 2] = [
    (
        "breakfast",
        "The robot prepares the breakfast. The spoon is in the red plastic bowl and the machine looks at the bowl.",
    ),
    (
        "kitchen-9",
        "The red bowl is on the table. The spoon is in the bowl. The red plastic mug is right to the bowl. The milk is in the bottle and the bottle is behind the bowl. The muesli is right to the bowl and the muesli is in the green box. The robot looks at the red bowl and the table is in the kitchen.",
    ),
];

fn mean_time(mut f: impl FnMut(), budget: Duration) -> f64 {
    f();
    let start = Instant::now();
    let mut n = 0u32;
    while start.elapsed() < budget || n < 3 {
        f();
        n += 1;
    }
    start.elapsed().as_secs_f64() / n as f64
}

fn main() {
    let k = WorldOntology::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn"),
        &[],
    )
    .unwrap();
    let v = Vocabulary::from_ontology(&k);
    let mut c = Criterion::default().configure_from_args();
    let mut table = String::from(
        "| narrative | M | leaves | understand (ms) | graphs/s | parse alone (ms) | understand / parse |\n|---|---|---|---|---|---|---|\n",
    );
    for (name, text) in NARRATIVES {
        let parse = mean_time(
            || {
                std::hint::black_box(parse_narrative(text, &v));
            },
            Duration::from_millis(500),
        );
        let mut g = c.benchmark_group(format!("understand_{name}"));
        for m in [1usize, 16, 256] {
            let params = UnderstandingParams {
                samples: m,
                ..Default::default()
            };
            let leaves = understand_context(text, &k, params.clone())
                .unwrap()
                .leaves()
                .len();
            g.throughput(Throughput::Elements(m as u64));
            g.bench_function(format!("M{m}"), |b| {
                b.iter(|| understand_context(text, &k, params.clone()).unwrap())
            });
            let t = mean_time(
                || {
                    std::hint::black_box(understand_context(text, &k, params.clone()).unwrap());
                },
                Duration::from_secs(1),
            );
            table.push_str(&format!(
                "| {name} | {m} | {leaves} | {:.2} | {:.0} | {:.3} | {:.0} |\n",
                t * 1e3,
                m as f64 / t,
                parse * 1e3,
                t / parse
            ));
        }
        g.finish();
    }
    c.final_summary();
    table.push_str(&length_curves(&k));
    println!("\n{table}");
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-context.md");
    naivphys::io::write_atomic(&out, table.as_bytes()).unwrap();
    println!("written {}", out.display());
}

/// Seconds to understand `text` once with the default parameters.
fn seconds(k: &WorldOntology, text: &str) -> f64 {
    seconds_with(k, text, UnderstandingParams::default())
}

fn seconds_with(k: &WorldOntology, text: &str, params: UnderstandingParams) -> f64 {
    let start = Instant::now();
    std::hint::black_box(understand_context(text, k, params).unwrap());
    start.elapsed().as_secs_f64()
}

fn length_curves(k: &WorldOntology) -> String {
    use naivphys::narrative::generate::random_narrative;
    const STOP: f64 = 30.0;
    let repeated = |n: usize| "The spoon is in the bowl. The bowl is on the table. ".repeat(n / 2);
    let kitchen = |n: usize| {
        let s: Vec<&str> = NARRATIVES[1].1.split_inclusive(". ").collect();
        (0..n).map(|i| s[i % s.len()]).collect::<String>()
    };
    let random = |n: usize| random_narrative(7, n, 1);
    let mut out =
        String::from("\n| narrative | statements | steps | seconds |\n|---|---|---|---|\n");
    let series: [(&str, &dyn Fn(usize) -> String); 3] = [
        ("repeated", &repeated),
        ("kitchen", &kitchen),
        ("random", &random),
    ];
    for (name, make) in series {
        let sizes: &[usize] = if name == "random" {
            &[10, 30, 100, 300, 1000, 3000, 10_000, 20_000]
        } else {
            &[10, 100, 1000, 10_000, 20_000]
        };
        for &n in sizes {
            let t = seconds(k, &make(n));
            out.push_str(&format!("| {name} | {n} | 1 | {t:.2} |\n"));
            if t > STOP {
                out.push_str(&format!(
                    "| {name} | larger | 1 | not run (over {STOP} s) |\n"
                ));
                break;
            }
        }
    }
    // What the bound on a long step's leaves saves: the same steps with all 256 leaves.
    for n in [1000, 3000, 10_000] {
        let all = UnderstandingParams {
            full_tree_statements: usize::MAX,
            ..UnderstandingParams::default()
        };
        let t = seconds_with(k, &random(n), all);
        out.push_str(&format!(
            "| random, all 256 leaves at any length | {n} | 1 | {t:.2} |\n"
        ));
    }
    for steps in [1, 3, 10, 30, 100, 300, 1000] {
        let t = seconds(k, &random_narrative(7, 10 * steps, steps));
        out.push_str(&format!(
            "| random, 10 per step | {} | {steps} | {t:.2} |\n",
            10 * steps
        ));
        if t > STOP {
            out.push_str(&format!(
                "| random, 10 per step | larger | more | not run (over {STOP} s) |\n"
            ));
            break;
        }
    }
    out
}
