//! Batches of particle scenes: sizes the issue requires on lavapipe, automatic chunking,
//! and that every particle of a batch renders exactly as it does alone.

mod common;

use glam::{Affine3A, Quat, Vec3};
use naivphys::imagination::demo_scenes::kitchen_tabletop;
use naivphys::render::{ParticleScene, RenderSettings, SceneRenderer, Tracer};
use naivphys::scene::{Material, Scene};

/// Particle k: the mug moves, the bowl hides on odd k, the bowl's colour and the camera vary.
fn particle(scene: &Scene, k: usize) -> ParticleScene {
    let mut p = ParticleScene::from_scene(scene, &scene.cameras[0]);
    let t = k as f32 / 4096.0;
    let mug = p.instances.iter().position(|i| i.name == "mug").unwrap();
    p.instances[mug].world_from_object =
        Affine3A::from_translation(Vec3::new(-0.3 * t, 0.0, 0.1 * t))
            * p.instances[mug].world_from_object;
    let bowl = p.instances.iter().position(|i| i.name == "bowl").unwrap();
    p.visible[bowl] = k.is_multiple_of(2);
    let bowl_material = p.instances[bowl].material;
    p.materials[bowl_material] = Material::opaque(Vec3::new(t, 0.2, 1.0 - t));
    p.camera.world_from_camera *= Affine3A::from_quat(Quat::from_rotation_y(0.05 * (t - 0.5)));
    p
}

fn check_batch(k_count: usize, width: u32, height: u32, probes: &[usize]) {
    let gpu = common::gpu();
    let scene = kitchen_tabletop();
    let renderer = SceneRenderer::with_ray_counters(gpu, &scene).unwrap();
    let settings = RenderSettings {
        width,
        height,
        ..Default::default()
    };
    let particles: Vec<ParticleScene> = (0..k_count).map(|k| particle(&scene, k)).collect();
    let out = renderer.render_batch(gpu, &particles, &settings).unwrap();
    let per_chunk = Tracer::scenes_per_chunk(gpu, width, height);
    assert_eq!(out.chunks.len(), k_count.div_ceil(per_chunk), "chunks");
    assert!(
        out.chunks
            .iter()
            .all(|c| c.pixels.size() <= gpu.max_storage_binding())
    );
    assert_eq!(
        out.ray_counts(gpu).unwrap().0,
        (k_count as u64) * (width * height) as u64,
        "one primary ray per pixel at 1 spp"
    );
    let all = out.read_all(gpu).unwrap();
    assert_eq!(all.len(), k_count);
    let bowl_id = scene
        .instances
        .iter()
        .find(|i| i.name == "bowl")
        .unwrap()
        .node
        + 1;
    for &k in probes {
        let alone = renderer
            .render_batch(gpu, std::slice::from_ref(&particles[k]), &settings)
            .unwrap()
            .read_all(gpu)
            .unwrap()
            .remove(0);
        assert_eq!(all[k], alone, "particle {k} differs from its solo render");
        assert_eq!(
            all[k].instance.contains(&bowl_id),
            k % 2 == 0,
            "bowl visibility of particle {k}"
        );
    }
    // Particles really differ: the mug moved between the first and the last.
    assert_ne!(all[0].instance, all[k_count - 1].instance);
}

#[test]
fn batch_of_4096_particles_at_64x48() {
    check_batch(4096, 64, 48, &[0, 1, 1365, 1366, 2731, 4095]);
}

#[test]
fn batch_of_256_particles_at_320x240() {
    check_batch(256, 320, 240, &[0, 53, 54, 255]);
}
