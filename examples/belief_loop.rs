//! The belief loop from Rust: understand a narrative, imagine its particle worlds,
//! anticipate what tilting the bowl does, then refine the context with a new statement.
//! Run: `cargo run --release --example belief_loop`.

use naivphys::emulator::StepInput;
use naivphys::{Emulator, EmulatorConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/ontology/naivphys.ofn");
    let k = naivphys::ontology::WorldOntology::load(std::path::Path::new(path), &[])?;
    let config = EmulatorConfig {
        particles: 8,
        ..Default::default()
    };
    let mut emulator = Emulator::new(&k, config);
    let step = emulator.step(StepInput {
        narrative: Some("The spoon is in the red plastic bowl. The bowl is on the table."),
        action: Some((Some("tilt bowl_1 55 for 1 s; wait 1"), 2.0)),
        ..Default::default()
    })?;
    println!("t = {}: {} particles", step.t, step.particles);
    for a in &step.anticipations {
        println!("  anticipated: {}", a.sentence());
    }
    for (task, s) in &step.seconds {
        println!("  {task}: {s:.2} s");
    }
    let step = emulator.step(StepInput {
        narrative: Some("The mug is on the table."),
        ..Default::default()
    })?;
    let (text, plausibility) = step.context.expect("a narrative was given");
    println!(
        "t = {}: '{text}' is {}",
        step.t,
        plausibility.verdict.name()
    );
    Ok(())
}
