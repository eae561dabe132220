//! From sampled scene graphs to settled particle worlds, and their anticipation: the path
//! `naivphys imagine` and `naivphys anticipate` take.

use super::events::{EventMonitor, PhysicalEvent};
use super::{ParticleWorld, particle_world};
use crate::context::{Knowledge, SceneGraph};
use crate::imagination::actions::{Program, program_from_events};
use crate::imagination::compiler::imagine_scene;
use rayon::prelude::*;

/// One particle: the graph it imagines, its world, its weight.
pub struct Particle {
    /// The scene graph (one of the M sampled).
    pub graph: SceneGraph,
    /// Its physical world.
    pub world: ParticleWorld,
    /// Its weight: 1/K, since the graphs were drawn by their weights already (weighting
    /// them again would count each graph's probability twice).
    pub weight: f64,
    /// Seconds of simulation it took to come to rest.
    pub settle_seconds: f32,
}

/// Imagines one particle per graph and settles them in parallel; particle k draws its
/// poses with `seed + k` and its physical parameters with a second stream. (K holds
/// `Rc` strings, so compiling, which asks K, runs on this thread.)
pub fn imagine_particles(
    graphs: &[SceneGraph],
    kb: &Knowledge,
    seed: u64,
    settle_seconds: f32,
) -> Vec<Particle> {
    let share = 1.0 / graphs.len().max(1) as f64;
    let mut particles: Vec<Particle> = graphs
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let s = seed.wrapping_add(k as u64);
            let scene = imagine_scene(g, kb, s);
            Particle {
                graph: g.clone(),
                world: particle_world(scene, s ^ 0x5DEE_CE66_D1CE_4E5D),
                weight: share,
                settle_seconds: 0.0,
            }
        })
        .collect();
    particles
        .par_iter_mut()
        .for_each(|p| p.settle_seconds = p.world.settle(settle_seconds));
    particles
}

/// Runs `program` (or the one the graph's events imply) for `horizon` seconds on every
/// particle in parallel and returns each particle's events.
pub fn run_particles(
    particles: &mut [Particle],
    kb: &Knowledge,
    program: Option<&Program>,
    horizon: f32,
) -> Vec<Vec<PhysicalEvent>> {
    for p in particles.iter_mut() {
        p.world.program = match program {
            Some(pr) => pr.clone(),
            None => program_from_events(&p.graph, kb),
        };
        p.world.time = 0.0;
    }
    particles
        .par_iter_mut()
        .map(|p| {
            let mut monitor = EventMonitor::new(&p.world);
            let steps = (horizon / crate::physics::DT).ceil() as usize;
            for _ in 0..steps {
                p.world.step();
                monitor.observe(&p.world);
            }
            monitor.events
        })
        .collect()
}
