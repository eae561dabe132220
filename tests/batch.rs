//! Batches of particle scenes: sizes the issue requires on lavapipe, automatic chunking,
//! and that every particle of a batch renders exactly as it does alone.

mod common;

use glam::{Affine3A, Quat, Vec3};
use naivphys::imagination::demo_scenes::kitchen_tabletop;
use naivphys::render::{
    ParticleScene, RenderSettings, Roi, SceneImages, SceneRenderer, Shading, TraceBatch, Tracer,
};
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

/// The target pixels of `roi` taken from `full`, the whole image: each target pixel's
/// image pixel as the geometry targets sample it (`Roi::image_pixel`).
fn crop(full: &SceneImages, roi: Roi) -> SceneImages {
    let (tw, th) = roi.target_size();
    let at: Vec<usize> = (0..th)
        .flat_map(|j| (0..tw).map(move |i| (i, j)))
        .map(|(i, j)| {
            let (x, y) = roi.image_pixel(i, j, full.width, full.height);
            (y * full.width + x) as usize
        })
        .collect();
    SceneImages {
        width: tw,
        height: th,
        rgb: at.iter().map(|&p| full.rgb[p]).collect(),
        depth: at.iter().map(|&p| full.depth[p]).collect(),
        instance: at.iter().map(|&p| full.instance[p]).collect(),
        normal: at.iter().map(|&p| full.normal[p]).collect(),
    }
}

/// Bit-exact images, or how many pixels differ.
fn assert_same(a: &SceneImages, e: &SceneImages, what: &str) {
    assert_eq!((a.width, a.height), (e.width, e.height), "{what}");
    let differ = (0..e.depth.len())
        .filter(|&i| {
            a.rgb[i] != e.rgb[i]
                || a.depth[i] != e.depth[i]
                || a.instance[i] != e.instance[i]
                || a.normal[i] != e.normal[i]
        })
        .count();
    assert_eq!(
        differ,
        0,
        "{what}: {differ} of {} pixels differ",
        e.depth.len()
    );
}

#[test]
fn a_trace_batch_traces_its_region_as_the_full_frame_and_rewrites_scenes_in_place() {
    let gpu = common::gpu();
    let scene = kitchen_tabletop();
    let renderer = SceneRenderer::new(gpu, &scene).unwrap();
    let bounds: Vec<_> = scene.meshes.iter().map(|m| m.bounds()).collect();
    // Lambert shading with shadow rays and four strata, so that every path of the
    // kernel sees the region's pixel mapping.
    let settings = RenderSettings {
        width: 96,
        height: 72,
        spp: 4,
        shading: Shading::Lambert,
        ..Default::default()
    };
    let particles: Vec<ParticleScene> = (0..3).map(|k| particle(&scene, 1000 * k)).collect();
    let full = |ps: &[ParticleScene]| {
        renderer
            .render_batch(gpu, ps, &settings)
            .unwrap()
            .read_all(gpu)
            .unwrap()
    };
    let expected = full(&particles);
    let roi = |x, y, width, height, step| Roi {
        x,
        y,
        width,
        height,
        step,
    };
    let make = |region| {
        TraceBatch::new(
            gpu,
            &renderer.tracer,
            &renderer.library,
            &bounds,
            &particles,
            &settings,
            region,
        )
    };
    for region in [roi(17, 9, 40, 31, 1), roi(3, 5, 91, 60, 3)] {
        let mut batch = make(region).unwrap();
        let run = |batch: &TraceBatch| {
            let mut enc = gpu.device.create_command_encoder(&Default::default());
            batch.record(&renderer.tracer, &mut enc);
            let out = batch.output(gpu, &mut enc);
            gpu.queue.submit([enc.finish()]);
            out.read_all(gpu).unwrap()
        };
        let ours = run(&batch);
        for (k, (a, e)) in ours.iter().zip(&expected).enumerate() {
            assert_same(a, &crop(e, region), &format!("scene {k}, {region:?}"));
        }
        // The mug moves: rewritten in place, the same images as a fresh full render.
        let moved: Vec<ParticleScene> = (0..3).map(|k| particle(&scene, 1000 * k + 900)).collect();
        let in_place = batch
            .set_scenes(gpu, &renderer.tracer, &renderer.library, &bounds, &moved)
            .unwrap();
        assert!(in_place, "a pose change fits the batch's buffers");
        let now = run(&batch);
        let fresh = full(&moved);
        assert_ne!(now, ours, "the mug moved");
        for (k, (a, e)) in now.iter().zip(&fresh).enumerate() {
            assert_same(a, &crop(e, region), &format!("moved scene {k}"));
        }
        // One more material than the buffer holds: that chunk is remade, still exact.
        let mut more = moved.clone();
        more[1].materials.push(Material::opaque(Vec3::ONE));
        let in_place = batch
            .set_scenes(gpu, &renderer.tracer, &renderer.library, &bounds, &more)
            .unwrap();
        assert!(!in_place, "the materials outgrew their buffer");
        assert_same(&run(&batch)[1], &crop(&fresh[1], region), "remade");
        assert!(
            batch
                .set_scenes(
                    gpu,
                    &renderer.tracer,
                    &renderer.library,
                    &bounds,
                    &more[..2]
                )
                .is_err()
        );
    }
    let bad = make(roi(90, 0, 10, 10, 1));
    assert!(
        matches!(&bad, Err(e) if e.to_string().contains("not a non-empty part of the 96 x 72 image")),
        "a region off the image is refused"
    );
}
