//! Particle transition model throughput: particle-world steps per second for K = 1, 64,
//! 256 worlds of five objects on a table (stepped in parallel with rayon), against one
//! world stepped alone in the same process; and imagine-plus-render time per particle
//! (compile, settle, one 160x120 view in one batch). Writes target/bench-physics.md.

use naivphys::context::{Knowledge, UnderstandingParams, understand_context};
use naivphys::imagination::actions::{Program, parse_program};
use naivphys::physics::particles::imagine_particles;
use naivphys::physics::{ParticleWorld, step_particles};
use naivphys::render::{GpuContext, RenderSettings, SceneRenderer, Shading};
use std::path::PathBuf;
use std::time::Instant;

const SCENE: &str = "The spoon is in the bowl. The bowl is on the table. The mug is left to the bowl. The plate is near the bowl. A glass bottle is right to the bowl. The robot looks at the bowl.";

/// `kk` settled particle worlds of SCENE, each running `program`.
fn settled_worlds(
    k: &naivphys::ontology::WorldOntology,
    kk: usize,
    program: &Program,
) -> Vec<ParticleWorld> {
    let cu = understand_context(
        SCENE,
        k,
        UnderstandingParams {
            samples: kk,
            ..Default::default()
        },
    )
    .unwrap();
    let kb = Knowledge::new(cu.ontology());
    imagine_particles(&cu.steps[0].graphs, &kb, 1, 3.0)
        .into_iter()
        .map(|p| {
            let mut w = p.world;
            w.program = program.clone();
            w
        })
        .collect()
}

fn main() {
    let k = naivphys::ontology::WorldOntology::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn"),
        &[],
    )
    .unwrap();
    let threads = rayon::current_num_threads();
    let mut table = format!(
        "Machine: {threads} threads. Five dynamic objects per world, dt = 1/240 s, after settling, while the robot tilts the bowl (the spoon slides out).\n\n| K worlds | steps | time (s) | world-steps/s | vs baseline |\n|---|---|---|---|---|\n"
    );
    // A tilting bowl keeps the spoon moving (settled bodies sleep and cost little).
    let program = parse_program("tilt bowl_1 120 for 1 s").unwrap();
    let steps = 240;
    // The baseline: 64 worlds stepped one after another on one thread.
    let mut serial = settled_worlds(&k, 64, &program);
    let t = Instant::now();
    for w in &mut serial {
        for _ in 0..steps {
            w.step();
        }
    }
    let dt = t.elapsed().as_secs_f64();
    let base = (64 * steps) as f64 / dt;
    table.push_str(&format!(
        "| 64 one after another (baseline) | {steps} | {dt:.3} | {base:.0} | 1.00x |\n"
    ));
    for kk in [64usize, 1, 256] {
        let mut worlds = settled_worlds(&k, kk, &program);
        let t = Instant::now();
        step_particles(&mut worlds, steps);
        let dt = t.elapsed().as_secs_f64();
        let rate = (kk * steps) as f64 / dt;
        table.push_str(&format!(
            "| {kk} in parallel | {steps} | {dt:.3} | {rate:.0} | {:.2}x |\n",
            rate / base
        ));
    }
    // Imagine plus render per particle.
    let gpu = GpuContext::new().expect("a Vulkan adapter (lavapipe on CPU machines)");
    table.push_str("\n| K particles | understand + imagine + settle (s) | render 160x120 (s) | per particle (ms) |\n|---|---|---|---|\n");
    for kk in [1usize, 16, 64] {
        let t = Instant::now();
        let worlds = settled_worlds(&k, kk, &Program::default());
        let imagine = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let scenes: Vec<_> = worlds.iter().map(|w| w.scene.to_scene()).collect();
        let (library, batch) = naivphys::render::particles::merge_scenes(&scenes).unwrap();
        let renderer = SceneRenderer::new(&gpu, &library).unwrap();
        let settings = RenderSettings {
            width: 160,
            height: 120,
            shading: Shading::Lambert,
            ..Default::default()
        };
        let images = renderer
            .render_batch(&gpu, &batch, &settings)
            .unwrap()
            .read_all(&gpu)
            .unwrap();
        assert_eq!(images.len(), kk);
        let render = t.elapsed().as_secs_f64();
        table.push_str(&format!(
            "| {kk} | {imagine:.3} | {render:.3} | {:.1} |\n",
            1e3 * (imagine + render) / kk as f64
        ));
    }
    println!("{table}");
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-physics.md");
    naivphys::io::write_atomic(&out, table.as_bytes()).unwrap();
    println!("written {}", out.display());
}
