//! The geometry-only kernel and the hypothesis stage against independent references:
//! obvhs' own CPU traversal of the same BVHs, the full tracer's AOVs, the scene rendered
//! with the hypothesis's pose applied, and a host recount of the GPU's reduction.

mod common;

use glam::{Affine3A, Vec3};
use naivphys::imagination::demo_scenes::{kitchen_tabletop, lab_bench};
use naivphys::render::cpu_trace::CpuLibrary;
use naivphys::render::hypotheses::HypothesisRender;
use naivphys::render::hypothesis_bench::{motion_error, perturbed_poses};
use naivphys::render::layout::GpuHypothesisScore;
use naivphys::render::mesh_library::MeshLibrary;
use naivphys::render::{
    GeometryBatch, GeometryImage, GeometryKernels, HypothesisStage, ParticleScene, RenderSettings,
    Roi, SceneRenderer, Shading,
};
use naivphys::scene::Scene;

fn bounds(scene: &Scene) -> Vec<(Vec3, Vec3)> {
    scene.meshes.iter().map(|m| m.bounds()).collect()
}

fn render_geometry(
    kernels: &GeometryKernels,
    scene: &Scene,
    particles: &[ParticleScene],
    size: (u32, u32),
    roi: Roi,
) -> Vec<GeometryImage> {
    let gpu = common::gpu();
    let library = MeshLibrary::build(&scene.meshes, &scene.textures)
        .upload(gpu)
        .unwrap();
    GeometryBatch::new(gpu, kernels, &library, &bounds(scene), particles, size, roi)
        .unwrap()
        .render_and_read(gpu, kernels)
        .unwrap()
}

/// The GPU's first hits of `scene` through its first camera against obvhs' CPU
/// traversal of the same BVHs: ids on 99.5 % of the pixels (edges may tie), and the same
/// depth where the ids agree. Returns the GPU's image.
fn assert_agrees_with_obvhs(
    kernels: &GeometryKernels,
    scene: &Scene,
    (w, h): (u32, u32),
) -> GeometryImage {
    let particle = ParticleScene::from_scene(scene, &scene.cameras[0]);
    let ours = render_geometry(
        kernels,
        scene,
        std::slice::from_ref(&particle),
        (w, h),
        Roi::full(w, h),
    )
    .remove(0);
    let library = MeshLibrary::build(&scene.meshes, &scene.textures);
    let cpu = CpuLibrary::new(&library);
    let view = cpu.view(&particle, &bounds(scene), w, h);
    let (depth, instance) = cpu.trace_geometry(&view, w, h);
    let n = (w * h) as usize;
    let same_id = (0..n).filter(|&i| instance[i] == ours.instance[i]).count();
    assert!(
        same_id as f32 >= 0.995 * n as f32,
        "instance ids agree on {same_id} of {n} pixels"
    );
    for i in 0..n {
        if instance[i] == ours.instance[i] && instance[i] > 0 {
            assert!(
                (depth[i] - ours.depth[i]).abs() <= 1e-4 * depth[i],
                "pixel {i}: obvhs depth {} against {}",
                depth[i],
                ours.depth[i]
            );
        }
    }
    ours
}

#[test]
fn geometry_kernel_agrees_with_obvhs_cpu_traversal_and_the_tracer() {
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let (w, h) = (160, 120);
    for scene in [kitchen_tabletop(), lab_bench()] {
        let ours = assert_agrees_with_obvhs(&kernels, &scene, (w, h));
        let n = (w * h) as usize;
        assert!(ours.instance.iter().filter(|&&i| i > 0).count() > n / 4);
        // The tracer's pixel-centre AOVs are the same first hits.
        let traced = common::render_one(
            &scene,
            &RenderSettings {
                width: w,
                height: h,
                ..Default::default()
            },
        );
        assert_eq!(traced.instance, ours.instance);
        for i in 0..n {
            assert_eq!(traced.depth[i], ours.depth[i], "pixel {i}");
            if ours.instance[i] > 0 {
                let a = Vec3::from(traced.normal[i]);
                assert!(
                    a.dot(ours.normal[i]) > 0.9999,
                    "pixel {i}: normal {a} against {}",
                    ours.normal[i]
                );
            }
        }
    }
}

/// A lattice of 216 small bowls in front of the kitchen camera: many rays enter more
/// than four bowls' boxes and miss the bowls inside, so the walk goes on from mesh to
/// mesh through the top-level BVH, culling by the closest hit so far. Asserts that this
/// happens on many pixels, then that the hits are obvhs' hits.
#[test]
fn a_dense_lattice_of_instances_gives_obvhs_first_hits() {
    use naivphys::render::batch::world_bounds;
    const CROWDED: usize = 4;
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let mut scene = kitchen_tabletop();
    scene
        .meshes
        .push(naivphys::imagination::shapes::bowl(0.022, 0.03, 0.003));
    let mesh = scene.meshes.len() - 1;
    scene.instances.clear();
    for i in 0..216u32 {
        let (x, y, z) = ((i % 6) as f32, ((i / 6) % 6) as f32, (i / 36) as f32);
        scene.instances.push(naivphys::scene::Instance {
            name: format!("bowl_{i}"),
            node: i,
            mesh,
            material: 0,
            world_from_object: Affine3A::from_rotation_translation(
                glam::Quat::from_rotation_x(0.3 * x + 0.2 * z),
                Vec3::new(-0.15 + 0.06 * x, 0.8 + 0.06 * y, -0.15 + 0.06 * z),
            ),
        });
    }
    let (w, h) = (160, 120);
    let (lo, hi) = scene.meshes[mesh].bounds();
    let boxes: Vec<(Vec3, Vec3)> = scene
        .instances
        .iter()
        .map(|inst| world_bounds(inst.world_from_object, lo, hi))
        .collect();
    let camera = &scene.cameras[0];
    let k = camera.projection.intrinsics(w, h);
    let origin = Vec3::from(camera.world_from_camera.translation);
    let mut crowded = 0;
    for y in 0..h {
        for x in 0..w {
            let d_cam = Vec3::new(
                (x as f32 + 0.5 - k.cx) / k.fx,
                (y as f32 + 0.5 - k.cy) / k.fy,
                1.0,
            );
            let d = camera.world_from_camera.transform_vector3(d_cam);
            let entered = boxes
                .iter()
                .filter(|(lo, hi)| {
                    let (t0, t1) = ((*lo - origin) / d, (*hi - origin) / d);
                    t0.min(t1).max_element().max(0.0) <= t0.max(t1).min_element()
                })
                .count();
            crowded += usize::from(entered > CROWDED);
        }
    }
    assert!(
        crowded > (w * h / 20) as usize,
        "only {crowded} rays enter more than {CROWDED} boxes"
    );
    let ours = assert_agrees_with_obvhs(&kernels, &scene, (w, h));
    let hits = ours.instance.iter().filter(|&&i| i > 0).count();
    assert!(hits > (w * h / 20) as usize, "{hits} pixels show a bowl");
}

#[test]
fn a_region_of_interest_at_reduced_resolution_samples_the_full_frame() {
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let scene = kitchen_tabletop();
    let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
    let (w, h) = (160, 120);
    let full = render_geometry(
        &kernels,
        &scene,
        std::slice::from_ref(&particle),
        (w, h),
        Roi::full(w, h),
    )
    .remove(0);
    let roi = Roi {
        x: 37,
        y: 21,
        width: 61,
        height: 45,
        step: 3,
    };
    let crop = render_geometry(&kernels, &scene, &[particle], (w, h), roi).remove(0);
    assert_eq!((crop.width, crop.height), (21, 15));
    for j in 0..crop.height {
        for i in 0..crop.width {
            let (x, y) = roi.image_pixel(i, j, w, h);
            let a = (j * crop.width + i) as usize;
            let b = (y * w + x) as usize;
            assert_eq!(crop.depth[a], full.depth[b], "target ({i}, {j})");
            assert_eq!(crop.instance[a], full.instance[b]);
        }
    }
}

/// The kitchen's mug as the moved object, its base pose and world centre.
/// The kitchen's mug alone, a box wholly behind the camera and, in a second scene, a
/// plank that reaches from beside the camera to in front of it: render_geometry runs
/// only the tiles `covered_tiles` lists and leaves the others background. Every pixel
/// that obvhs' CPU traversal hits lies in a listed tile (full frame, and a region
/// around the mug at half resolution); the plank lists every tile; and the GPU's
/// images are obvhs' images.
#[test]
fn tiles_no_instance_covers_stay_background_and_miss_no_hit() {
    use naivphys::render::geometry::{TILE, covered_tiles};
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let mut scene = kitchen_tabletop();
    let (i, _, centre) = mug(&scene);
    let camera = scene.cameras[0].clone();
    scene.instances = vec![scene.instances[i].clone()];
    scene
        .meshes
        .push(naivphys::imagination::shapes::cuboid(Vec3::new(
            0.3, 0.05, 0.4,
        )));
    let board = scene.meshes.len() - 1;
    let behind = camera
        .world_from_camera
        .transform_point3a(glam::Vec3A::new(0.0, 0.0, -0.5));
    let board_at = |name: &str, at: Vec3| naivphys::scene::Instance {
        name: name.into(),
        node: 7,
        mesh: board,
        material: 0,
        world_from_object: Affine3A::from_rotation_translation(
            camera.world_from_camera.to_scale_rotation_translation().1,
            at,
        ),
    };
    scene.instances.push(board_at("behind", behind.into()));
    let (w, h) = (160, 120);
    let library = MeshLibrary::build(&scene.meshes, &scene.textures);
    let cpu = CpuLibrary::new(&library);
    let particle = ParticleScene::from_scene(&scene, &camera);
    let view = cpu.view(&particle, &bounds(&scene), w, h);
    let k = camera.projection.intrinsics(w, h);
    let mug_px = camera.world_from_camera.inverse().transform_point3(centre);
    let around = glam::Vec2::new(
        k.fx * mug_px.x / mug_px.z + k.cx,
        k.fy * mug_px.y / mug_px.z + k.cy,
    );
    let roi = Roi {
        step: 2,
        ..Roi::around(around - 30.0, around + 30.0, 0, 1, w, h).unwrap()
    };
    for roi in [Roi::full(w, h), roi] {
        let tiles = covered_tiles(&particle, &bounds(&scene), (w, h), roi);
        let (tw, th) = roi.target_size();
        let all = (tw.div_ceil(TILE) * th.div_ceil(TILE)) as usize;
        assert!(
            !tiles.is_empty() && tiles.len() < all,
            "{} of {all} tiles listed",
            tiles.len()
        );
        let mut hits = 0;
        for j in 0..th {
            for i in 0..tw {
                let (x, y) = roi.image_pixel(i, j, w, h);
                if cpu.trace_pixel(&view, x, y).1 > 0 {
                    hits += 1;
                    assert!(
                        tiles.contains(&((i / TILE) | ((j / TILE) << 16))),
                        "{roi:?}: target pixel ({i}, {j}) hits the mug in an unlisted tile"
                    );
                }
            }
        }
        assert!(hits > 20, "{roi:?}: {hits} hits");
    }
    let ours = assert_agrees_with_obvhs(&kernels, &scene, (w, h));
    assert!(ours.instance.iter().filter(|&&i| i == 0).count() > (w * h / 2) as usize);
    // A plank from beside the camera into the view: its box crosses the camera's plane.
    let beside = camera
        .world_from_camera
        .transform_point3a(glam::Vec3A::new(0.25, 0.0, 0.1));
    scene.instances[1] = board_at("beside", beside.into());
    let particle = ParticleScene::from_scene(&scene, &camera);
    let tiles = covered_tiles(&particle, &bounds(&scene), (w, h), Roi::full(w, h));
    assert_eq!(tiles.len(), (w.div_ceil(TILE) * h.div_ceil(TILE)) as usize);
    let ours = assert_agrees_with_obvhs(&kernels, &scene, (w, h));
    assert!(ours.instance.contains(&8), "the plank is in view");
}

/// One scene per pose: `particle` with instance `i` placed there.
fn posed(particle: &ParticleScene, i: usize, poses: &[Affine3A]) -> Vec<ParticleScene> {
    poses
        .iter()
        .map(|p| {
            let mut q = particle.clone();
            q.instances[i].world_from_object = *p;
            q
        })
        .collect()
}

fn mug(scene: &Scene) -> (usize, Affine3A, Vec3) {
    named(scene, "mug")
}

/// The instance called `name`: its index, pose and world centre.
fn named(scene: &Scene, name: &str) -> (usize, Affine3A, Vec3) {
    let i = scene.instances.iter().position(|i| i.name == name).unwrap();
    let inst = &scene.instances[i];
    let (lo, hi) = scene.meshes[inst.mesh].bounds();
    let centre = inst.world_from_object.transform_point3(0.5 * (lo + hi));
    (i, inst.world_from_object, centre)
}

#[test]
fn a_hypothesis_renders_as_the_scene_with_its_pose_applied() {
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let scene = kitchen_tabletop();
    let (w, h) = (160, 120);
    let (m, base, centre) = mug(&scene);
    let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
    let host_library = MeshLibrary::build(&scene.meshes, &scene.textures);
    let library = host_library.upload(gpu).unwrap();
    let b = bounds(&scene);
    let mut stage =
        HypothesisStage::new(gpu, &kernels, (&library, &b), &particle, &[m], (w, h), 0.01).unwrap();
    // Larger motions than a fit would use, so that the mug moves across other objects.
    let (poses, _) = perturbed_poses(&[base], centre, 6, 0.08, 0.8, 7);
    let fitted = stage.fitted_roi(&poses, 4, 2);
    // Splatting and the BVH walk, in build order and ordered for the camera, find the
    // ray tracer's first hits exactly; the rasteriser (the default) the same up to
    // triangle edges and depth rounding.
    let full = Roi::full(w, h);
    use HypothesisRender::{Raster, Splat, Walk};
    for (roi, method, ordered) in [
        (full, Splat, false),
        (fitted, Splat, false),
        (full, Walk, false),
        (fitted, Walk, true),
        (full, Raster, false),
        (fitted, Raster, false),
    ] {
        stage.set_render(method);
        if ordered {
            stage.order_for_camera(gpu, &host_library).unwrap();
        }
        stage
            .set_hypotheses(gpu, &kernels, &poses, None, roi)
            .unwrap();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        stage.record_render(&kernels, &mut enc).unwrap();
        gpu.queue.submit([enc.finish()]);
        let images: Vec<GeometryImage> = stage
            .targets()
            .iter()
            .flat_map(|t| t.read(gpu).unwrap())
            .collect();
        let moved = posed(&particle, m, &poses);
        let expected = render_geometry(&kernels, &scene, &moved, (w, h), roi);
        let mut mug_pixels = 0;
        for (k, (a, e)) in images.iter().zip(&expected).enumerate() {
            let what = format!("hypothesis {k}, roi {roi:?}, {method:?}");
            if method == Raster {
                // Pixels on a triangle edge may see the neighbouring triangle or instance.
                let differ = (0..a.depth.len())
                    .filter(|&i| {
                        a.instance[i] != e.instance[i]
                            || (a.depth[i] - e.depth[i]).abs() > 1e-4 * e.depth[i]
                            || (e.depth[i] > 0.0 && a.normal[i].dot(e.normal[i]) < 0.999)
                    })
                    .count();
                assert!(
                    differ <= e.instance.len() / 100,
                    "{what}: {differ} of {} pixels differ",
                    e.instance.len()
                );
            } else {
                assert_eq!(a.instance, e.instance, "{what}");
                assert_eq!(a.depth, e.depth, "{what}");
                for (i, (na, ne)) in a.normal.iter().zip(&e.normal).enumerate() {
                    assert!(na.dot(*ne) > 0.9999 || (*na == *ne), "{what}, pixel {i}");
                }
            }
            mug_pixels += a
                .instance
                .iter()
                .filter(|&&i| i == scene.instances[m].node + 1)
                .count();
        }
        assert!(mug_pixels > 50, "the mug is seen ({mug_pixels} pixels)");
    }
}

/// A 160x120 stage of the kitchen moving `names`, observing the scene as it is:
/// (kernels, scene, stage, observation).
fn observed_kitchen_stage(
    names: &[&str],
    tolerance: f32,
) -> (GeometryKernels, Scene, HypothesisStage, GeometryImage) {
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let scene = kitchen_tabletop();
    let (w, h) = (160, 120);
    let moved: Vec<usize> = names
        .iter()
        .map(|n| scene.instances.iter().position(|i| i.name == *n).unwrap())
        .collect();
    let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
    let library = MeshLibrary::build(&scene.meshes, &scene.textures)
        .upload(gpu)
        .unwrap();
    let b = bounds(&scene);
    let observation = render_geometry(
        &kernels,
        &scene,
        std::slice::from_ref(&particle),
        (w, h),
        Roi::full(w, h),
    )
    .remove(0);
    let mut stage = HypothesisStage::new(
        gpu,
        &kernels,
        (&library, &b),
        &particle,
        &moved,
        (w, h),
        tolerance,
    )
    .unwrap();
    stage.set_observation(gpu, &observation.depth).unwrap();
    (kernels, scene, stage, observation)
}

#[test]
fn the_true_pose_scores_best_and_the_reduction_counts_what_the_host_counts() {
    let gpu = common::gpu();
    let (w, h) = (160, 120);
    let tol = 0.01;
    let (kernels, scene, mut stage, observation) = observed_kitchen_stage(&["mug"], tol);
    let (_, base, centre) = mug(&scene);
    let (poses, motions) = perturbed_poses(&[base], centre, 64, 0.02, 10f32.to_radians(), 3);
    let roi = stage.fitted_roi(&poses, 4, 1);
    assert!(roi.width < w / 2 && roi.height < h / 2, "{roi:?}");
    stage
        .set_hypotheses(gpu, &kernels, &poses, None, roi)
        .unwrap();
    let scores = recorded_scores(&stage, &kernels, false);
    assert_eq!(scores.len(), 64);
    let best = scores.iter().map(|s| s.score).fold(f32::MIN, f32::max);
    assert_eq!(scores[0].score, best, "hypothesis 0 is the true pose");
    assert_eq!((scores[0].iou, scores[0].free_space), (1.0, 0.0));
    // Larger errors score lower on average.
    let mut by_error: Vec<(f32, f32)> = motions
        .iter()
        .zip(&scores)
        .skip(1)
        .map(|(mo, s)| {
            let (r, t) = motion_error(*mo, centre);
            (t / 0.02 + r / 10.0, s.score)
        })
        .collect();
    by_error.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mean = |v: &[(f32, f32)]| v.iter().map(|x| x.1).sum::<f32>() / v.len() as f32;
    assert!(
        mean(&by_error[..21]) > mean(&by_error[42..]),
        "{by_error:?}"
    );

    // The host's count over the read-back targets matches the GPU's reduction exactly.
    let fixed = stage.static_layer().read(gpu).unwrap().remove(0);
    let images: Vec<GeometryImage> = stage
        .targets()
        .iter()
        .flat_map(|t| t.read(gpu).unwrap())
        .collect();
    for (k, img) in images.iter().enumerate() {
        let (mut agree, mut free, mut hyp, mut obs, mut both) = (0u32, 0u32, 0u32, 0u32, 0u32);
        for j in 0..img.height {
            for i in 0..img.width {
                let (x, y) = roi.image_pixel(i, j, w, h);
                let s = (y * w + x) as usize;
                let d = img.depth[(j * img.width + i) as usize];
                let (o, f) = (observation.depth[s], fixed.depth[s]);
                agree += (d > 0.0 && o > 0.0 && (d - o).abs() <= tol) as u32;
                free += (d > 0.0 && o > 0.0 && d < o - tol) as u32;
                let hm = d > 0.0 && (f == 0.0 || d < f - tol);
                let om = o > 0.0 && (f == 0.0 || o < f - tol);
                hyp += hm as u32;
                obs += om as u32;
                both += (hm && om) as u32;
            }
        }
        let n = (img.width * img.height) as f32;
        let iou = both as f32 / (hyp + obs - both) as f32;
        let s = &scores[k];
        assert_eq!(s.agree, agree as f32 / n, "hypothesis {k}");
        assert_eq!(s.free_space, free as f32 / n, "hypothesis {k}");
        assert_eq!(s.iou, iou, "hypothesis {k}");
    }

    // The walk rendered and scored in one kernel (lavapipe has subgroups) counts what
    // the walk's render and score kernels count.
    stage.set_render(HypothesisRender::Walk);
    stage
        .set_hypotheses(gpu, &kernels, &poses, None, roi)
        .unwrap();
    let walked = recorded_scores(&stage, &kernels, false);
    assert_eq!(
        stage.fuses_render_and_score(&kernels),
        gpu.device.features().contains(wgpu::Features::SUBGROUP)
    );
    assert_eq!(recorded_scores(&stage, &kernels, true), walked);
    assert_eq!(walked[0].iou, 1.0);
}

#[test]
fn one_kernel_counts_what_two_kernels_count_for_two_moved_instances_at_half_resolution() {
    let (kernels, scene, mut stage, _) = observed_kitchen_stage(&["mug", "bowl"], 0.01);
    let (_, base, centre) = mug(&scene);
    let bowl = scene
        .instances
        .iter()
        .position(|i| i.name == "bowl")
        .unwrap();
    stage.set_render(HypothesisRender::Walk);
    // Both move by the same rigid motions, farther than a fit would, so that their
    // screen rectangles differ from hypothesis to hypothesis.
    let two = [base, scene.instances[bowl].world_from_object];
    let (poses, _) = perturbed_poses(&two, centre, 48, 0.05, 0.5, 5);
    let roi = stage.fitted_roi(&poses, 4, 2);
    assert_eq!(roi.step, 2);
    assert_one_kernel_counts_what_two_count(&mut stage, &kernels, &scene, &poses, roi);
}

/// Sets `poses` over `roi` and asserts that the hypotheses' scores differ, that
/// hypothesis 0's mask is the observation's, and that render_and_score counts what the
/// separate kernels count, with screen rectangles from the moved meshes' boxes and then
/// from their vertices (`bound_by_vertices`).
fn assert_one_kernel_counts_what_two_count(
    stage: &mut HypothesisStage,
    kernels: &GeometryKernels,
    scene: &Scene,
    poses: &[Affine3A],
    roi: Roi,
) {
    let gpu = common::gpu();
    stage
        .set_hypotheses(gpu, kernels, poses, None, roi)
        .unwrap();
    let separate = recorded_scores(stage, kernels, false);
    assert!(separate.windows(2).any(|p| p[0] != p[1]));
    assert_eq!(separate[0].iou, 1.0);
    assert_eq!(
        recorded_scores(stage, kernels, true),
        separate,
        "box rectangles"
    );
    stage.bound_by_vertices(&scene.meshes);
    stage
        .set_hypotheses(gpu, kernels, poses, None, roi)
        .unwrap();
    assert_eq!(
        recorded_scores(stage, kernels, true),
        separate,
        "vertex rectangles"
    );
}

#[test]
fn leaving_out_back_faces_changes_no_first_hit_and_no_score() {
    let gpu = common::gpu();
    let (kernels, scene, mut stage, _) = observed_kitchen_stage(&["mug"], 0.01);
    let (_, base, centre) = mug(&scene);
    stage.set_render(HypothesisRender::Walk);
    let (poses, _) = perturbed_poses(&[base], centre, 40, 0.02, 10f32.to_radians(), 9);
    let roi = stage.fitted_roi(&poses, 4, 1);
    let run = |stage: &mut HypothesisStage| {
        stage
            .set_hypotheses(gpu, &kernels, &poses, None, roi)
            .unwrap();
        let scores = recorded_scores(stage, &kernels, false);
        let images: Vec<GeometryImage> = stage
            .targets()
            .iter()
            .flat_map(|t| t.read(gpu).unwrap())
            .collect();
        (scores, images)
    };
    let (scores, images) = run(&mut stage);
    assert_eq!(stage.culled_triangles(), 0);
    let host = MeshLibrary::build(&scene.meshes, &scene.textures);
    stage.cull_back_faces(gpu, &host, &scene.meshes).unwrap();
    let (culled_scores, culled_images) = run(&mut stage);
    let mug_triangles = scene.meshes[scene.instances[mug(&scene).0].mesh]
        .triangles
        .len();
    assert!(
        stage.culled_triangles() > mug_triangles / 4,
        "{} of {mug_triangles} left out",
        stage.culled_triangles()
    );
    assert_eq!(culled_scores, scores);
    assert_eq!(recorded_scores(&stage, &kernels, true), scores);
    for (a, b) in culled_images.iter().zip(&images) {
        assert_eq!(a.depth, b.depth);
        assert_eq!(a.instance, b.instance);
        assert_eq!(a.normal, b.normal);
    }
    // Splatting does not cull: its step writes the whole meshes back.
    stage.set_render(HypothesisRender::Splat);
    let (splat_scores, _) = run(&mut stage);
    assert_eq!(stage.culled_triangles(), 0);
    assert_eq!(splat_scores, scores);
}

/// render_and_score runs only on the blocks of pixels its host work list names
/// (`render/tile_list.rs`), from each hypothesis's screen rectangle. The table is a box
/// that runs off the frame, so its rectangles reach the image's edges and its pixels
/// fill their last rows and columns: a list that misses any block misses table pixels.
#[test]
fn one_kernel_counts_every_block_of_a_box_that_runs_off_the_frame() {
    let (kernels, scene, mut stage, _) = observed_kitchen_stage(&["table"], 0.01);
    let table = scene
        .instances
        .iter()
        .position(|i| i.name == "table")
        .unwrap();
    let base = scene.instances[table].world_from_object;
    stage.set_render(HypothesisRender::Walk);
    let (poses, _) = perturbed_poses(&[base], base.translation.into(), 12, 0.02, 0.1, 3);
    let roi = Roi::full(160, 120);
    assert_one_kernel_counts_what_two_count(&mut stage, &kernels, &scene, &poses, roi);
}

/// The scores of what is set, recorded by `record` (render, then score) or by
/// `record_scores` (one kernel where the device has subgroups).
fn recorded_scores(
    stage: &HypothesisStage,
    kernels: &GeometryKernels,
    one_kernel: bool,
) -> Vec<GpuHypothesisScore> {
    let gpu = common::gpu();
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    if one_kernel {
        stage.record_scores(kernels, &mut enc).unwrap();
    } else {
        stage.record(kernels, &mut enc).unwrap();
    }
    gpu.queue.submit([enc.finish()]);
    stage.read_scores(gpu).unwrap()
}

#[test]
fn hypotheses_beyond_one_binding_are_chunked_and_poses_update_in_place() {
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let scene = kitchen_tabletop();
    let (m, base, centre) = mug(&scene);
    let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
    let library = MeshLibrary::build(&scene.meshes, &scene.textures)
        .upload(gpu)
        .unwrap();
    let b = bounds(&scene);
    // Full frames of 640 x 480 so that few hypotheses fill a storage binding.
    let (w, h) = (640, 480);
    let per = naivphys::render::geometry::images_per_dispatch(gpu, Roi::full(w, h)).unwrap();
    let k = per as usize + 3;
    let mut stage =
        HypothesisStage::new(gpu, &kernels, (&library, &b), &particle, &[m], (w, h), 0.01).unwrap();
    let refused = HypothesisStage::new(
        gpu,
        &kernels,
        (&library, &b),
        &particle,
        &[m],
        (w, h),
        -0.01,
    );
    assert!(
        refused
            .err()
            .unwrap()
            .to_string()
            .contains("tolerance is -0.01")
    );
    let (poses, _) = perturbed_poses(&[base], centre, k, 0.02, 0.2, 11);
    let roi = stage.fitted_roi(&poses, 2, 1);
    stage
        .set_observation(gpu, &vec![0.0; (w * h) as usize])
        .unwrap();
    let run = |stage: &mut HypothesisStage, poses: &[Affine3A]| {
        stage
            .set_hypotheses(gpu, &kernels, poses, None, Roi::full(w, h))
            .unwrap();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        stage.record(&kernels, &mut enc).unwrap();
        gpu.queue.submit([enc.finish()]);
        stage.read_scores(gpu).unwrap()
    };
    // The walk chunks by storage binding (the rasteriser by its atlas, too).
    stage.set_render(HypothesisRender::Walk);
    let first = run(&mut stage, &poses);
    assert_eq!(stage.targets().len(), 2, "two chunks");
    assert!(
        stage
            .targets()
            .iter()
            .all(|t| t.depth.size() <= gpu.max_storage_binding())
    );
    // The last hypothesis (second chunk) sees the mug as the first does.
    let last = stage.targets()[1].read(gpu).unwrap();
    let mug_id = scene.instances[m].node + 1;
    assert!(last.last().unwrap().instance.contains(&mug_id));
    // Nothing observed: no agreement and no free space anywhere.
    assert!(first.iter().all(|s| s.agree == 0.0 && s.free_space == 0.0));
    // The one-kernel path counts each chunk's hypotheses into their own records: with
    // the static layer observed, agreement follows where each hypothesis puts the mug.
    stage
        .set_observation(gpu, &stage.static_layer().read(gpu).unwrap()[0].depth)
        .unwrap();
    let separate = run(&mut stage, &poses);
    assert_eq!(recorded_scores(&stage, &kernels, true), separate);
    assert!(separate.iter().any(|s| s.agree > 0.0));
    stage
        .set_observation(gpu, &vec![0.0; (w * h) as usize])
        .unwrap();
    // Reversed poses reuse the buffers and give the reversed masks.
    let reversed: Vec<Affine3A> = poses.iter().rev().copied().collect();
    run(&mut stage, &reversed);
    let again = stage.targets()[0].read(gpu).unwrap();
    assert_eq!(again[0].instance, last.last().unwrap().instance);
    assert!(roi.width < w);
    // The rasteriser's chunks hold the same hypotheses in the same order.
    stage.set_render(HypothesisRender::Raster);
    run(&mut stage, &reversed);
    let images: Vec<GeometryImage> = stage
        .targets()
        .iter()
        .flat_map(|t| t.read(gpu).unwrap())
        .collect();
    assert_eq!(images.len(), k);
    let walked = &last.last().unwrap().instance;
    let differ = images[0]
        .instance
        .iter()
        .zip(walked)
        .filter(|(a, b)| a != b)
        .count();
    assert!(differ <= walked.len() / 100, "{differ} pixels differ");
}

#[test]
fn perturbations_are_seeded_and_bounded() {
    let base = [Affine3A::from_translation(Vec3::new(0.1, 0.9, 0.0))];
    let c = Vec3::new(0.1, 0.95, 0.0);
    let (a, ma) = perturbed_poses(&base, c, 100, 0.02, 10f32.to_radians(), 5);
    let (b, _) = perturbed_poses(&base, c, 100, 0.02, 10f32.to_radians(), 5);
    let (d, _) = perturbed_poses(&base, c, 100, 0.02, 10f32.to_radians(), 6);
    assert_eq!(a, b);
    assert_ne!(a, d);
    assert_eq!(a[0], base[0]);
    for m in &ma[1..] {
        let (r, t) = motion_error(*m, c);
        assert!(r <= 10.0 + 1e-3 && t <= 0.02 + 1e-6, "{r} deg {t} m");
    }
    let known = Affine3A::from_translation(c + Vec3::new(0.0, 0.01, 0.0))
        * Affine3A::from_rotation_x(0.1)
        * Affine3A::from_translation(-c);
    let (r, t) = motion_error(known, c);
    assert!((r - 0.1f32.to_degrees()).abs() < 1e-3 && (t - 0.01).abs() < 1e-6);
}

#[test]
fn colour_of_glass_hypotheses_in_their_roi_is_the_tracers_scene_with_the_pose_applied() {
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let scene = lab_bench();
    let (w, h) = (128, 96);
    let (beaker, pose, centre) = named(&scene, "beaker");
    let particle = ParticleScene::from_scene(&scene, &scene.cameras[0]);
    let renderer = SceneRenderer::new(gpu, &scene).unwrap();
    let b = bounds(&scene);
    let mut stage = HypothesisStage::new(
        gpu,
        &kernels,
        (&renderer.library, &b),
        &particle,
        &[beaker],
        (w, h),
        0.01,
    )
    .unwrap();
    let settings = RenderSettings {
        width: w,
        height: h,
        shading: Shading::Lambert,
        ..Default::default()
    };
    let glass_id = scene.instances[beaker].node + 1;
    for (seed, step) in [(3, 1), (4, 2)] {
        let (poses, _) = perturbed_poses(&[pose], centre, 4, 0.03, 0.3, seed);
        let roi = stage.fitted_roi(&poses, 4, step);
        stage
            .set_hypotheses(gpu, &kernels, &poses, None, roi)
            .unwrap();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        let out = stage
            .record_colour(
                gpu,
                &renderer.tracer,
                &renderer.library,
                &settings,
                &mut enc,
            )
            .unwrap();
        gpu.queue.submit([enc.finish()]);
        let ours = out.read_all(gpu).unwrap();
        let scenes = posed(&particle, beaker, &poses);
        let full = renderer
            .render_batch(gpu, &scenes, &settings)
            .unwrap()
            .read_all(gpu)
            .unwrap();
        let (tw, th) = roi.target_size();
        let mut glass_pixels = 0;
        for (k, (a, e)) in ours.iter().zip(&full).enumerate() {
            assert_eq!((a.width, a.height), (tw, th));
            for j in 0..th {
                for i in 0..tw {
                    let (x, y) = roi.image_pixel(i, j, w, h);
                    let (t, p) = ((j * tw + i) as usize, (y * w + x) as usize);
                    let what = format!("hypothesis {k}, step {step}, target ({i}, {j})");
                    assert_eq!(a.rgb[t], e.rgb[p], "{what}");
                    assert_eq!(
                        (a.depth[t], a.instance[t]),
                        (e.depth[p], e.instance[p]),
                        "{what}"
                    );
                    glass_pixels += (a.instance[t] == glass_id) as usize;
                }
            }
        }
        // The beaker is seen in every step.
        assert!(
            glass_pixels > 20 / step as usize,
            "{glass_pixels} glass pixels"
        );
        assert_ne!(ours[0].rgb, ours[1].rgb, "the hypotheses differ");
    }
}
