//! The perception test set (`reference/bop_naivphys`, made by
//! `reference/make_bop_dataset.py` with Mitsuba 3) read through the project's BOP code:
//! its ground truth must explain Mitsuba's geometry, and the BOP metrics must score it.

mod common;

use naivphys::perception::bop::Estimate;
use naivphys::perception::dataset::{BopDataset, load_dataset, read_depth_mm};
use naivphys::perception::evaluate::average_recall;
use naivphys::perception::metrics::render_depth;
use naivphys::perception::sensor::DepthSensor;
use std::path::PathBuf;

fn dataset() -> BopDataset {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/bop_naivphys");
    load_dataset(&root).unwrap()
}

fn is_glass(d: &BopDataset, obj: u32) -> bool {
    d.classes.as_ref().unwrap()[obj.to_string()]["material"] == "glass"
}

#[test]
fn the_test_set_has_sixty_images_over_five_conditions_with_narratives() {
    let d = dataset();
    assert!(d.images.len() >= 60, "{} images", d.images.len());
    let conditions: std::collections::BTreeSet<&str> =
        d.conditions.values().map(String::as_str).collect();
    assert_eq!(
        conditions,
        [
            "in_gripper",
            "occlusion",
            "opaque_clutter",
            "rgb_only",
            "transparent"
        ]
        .into()
    );
    for im in &d.images {
        let c = d.conditions[&im.scene_id].as_str();
        assert_eq!(im.depth.is_none(), c == "rgb_only", "scene {}", im.scene_id);
        assert!(!d.narratives[&im.scene_id].trim().is_empty());
        if c == "occlusion" {
            let f = im.visible_fraction[0];
            assert!((0.3..=0.7).contains(&f), "occlusion target {f} visible");
        }
        if c == "transparent" {
            assert!(im.gt.iter().filter(|g| is_glass(&d, g.obj_id)).count() >= 2);
        }
    }
}

#[test]
fn ground_truth_poses_explain_mitsubas_depth() {
    let d = dataset();
    let sensor = DepthSensor::default();
    let mut checked = (0, 0);
    for im in d.images.iter().filter(|im| im.depth.is_some()) {
        let (w, h, depth) =
            read_depth_mm(im.depth.as_ref().unwrap(), im.camera.depth_scale).unwrap();
        let held = d.conditions[&im.scene_id] == "in_gripper";
        let camera_from_world = im.camera.camera_from_world.unwrap();
        let mut table = Vec::new();
        for (n, g) in im.gt.iter().enumerate() {
            let model = &d.models[&g.obj_id];
            let rendered = render_depth(
                &model.points,
                &model.triangles,
                &g.pose,
                &im.camera.k,
                (w, h),
            );
            let seen: Vec<(f64, f64)> = rendered
                .iter()
                .zip(&depth)
                .filter(|(r, o)| **r > 0.0 && **o > 0.0)
                .map(|(r, o)| (*r, *o))
                .collect();
            let drawn = rendered.iter().filter(|r| **r > 0.0).count();
            let fits = |r: f64, o: f64| (o - r).abs() < 3000.0 * sensor.sigma(r / 1000.0) + 3.0;
            let fitting = seen.iter().filter(|(r, o)| fits(*r, *o)).count();
            // Seeing far behind where the model should stand: the model is not there.
            let through = seen.iter().filter(|(r, o)| *o > *r + 30.0).count();
            let what = format!("scene {} image {} obj {}", im.scene_id, im.im_id, g.obj_id);
            if is_glass(&d, g.obj_id) {
                // Glass never returns its own surface.
                assert!(
                    fitting as f64 <= 0.1 * drawn as f64,
                    "{what}: {fitting} of {drawn}"
                );
            } else if drawn > 100 {
                // Opaque: nothing is seen behind where the model stands (a pose 1 cm off
                // sees the table through 6-15 % of it, and 14-19 % of its returns miss).
                assert!(
                    through as f64 <= 0.02 * drawn as f64,
                    "{what}: {through} of {drawn} see through it"
                );
                // Occluded pixels aside (their returns are nearer), the returns are the
                // model's depths.
                let all = seen.len() as f64;
                let hidden = (1.0 - im.visible_fraction[n]) * drawn as f64;
                assert!(
                    fitting as f64 >= 0.97 * all - hidden,
                    "{what}: {fitting} of {all} fit"
                );
                checked.0 += 1;
            }
            // World frame z up: the model's up (+Y) is the world's +Z; things on the
            // table stand at one height between 0.7 and 0.9 m.
            let camera_to_world = camera_from_world.r.transpose();
            let r_world = camera_to_world * g.pose.r;
            let origin = camera_to_world * (g.pose.t - camera_from_world.t);
            if !(held && n == 0) {
                assert!((r_world * glam::DVec3::Y).z > 0.999);
                table.push(origin.z);
                checked.1 += 1;
            }
        }
        assert!(
            table
                .iter()
                .all(|z| (700.0..=900.0).contains(z) && (z - table[0]).abs() < 1.0),
            "{table:?}"
        );
    }
    assert!(checked.0 >= 40 && checked.1 >= 80, "{checked:?}");
}

#[test]
fn ground_truth_scores_ar_one_and_misplaced_poses_near_zero() {
    let d = dataset();
    let images: Vec<_> = d.images.iter().map(|im| im.to_eval().unwrap()).collect();
    let estimates = |shift: usize| -> Vec<Estimate> {
        (0..images.len())
            .flat_map(|i| {
                let (src, dst) = (&images[(i + shift) % images.len()], &images[i]);
                src.gt.iter().map(move |g| Estimate {
                    scene_id: dst.scene_id,
                    im_id: dst.im_id,
                    obj_id: g.obj_id,
                    score: 1.0,
                    pose: g.pose,
                    time: 0.0,
                })
            })
            .collect()
    };
    let truth = average_recall(&images, &estimates(0), &d.models);
    assert_eq!((truth.ar, truth.recognition), (1.0, 1.0), "{truth:?}");
    // Each image given the poses of another layout: the shuffled observation.
    let shuffled = average_recall(&images, &estimates(7), &d.models);
    assert!(shuffled.ar < 0.1, "{shuffled:?}");
}

#[test]
fn the_renderer_sees_the_ground_truth_where_mitsuba_did() {
    use naivphys::perception::observation::{camera_of, mesh_from_model, world_from_model};
    use naivphys::render::batch::ParticleScene;
    use naivphys::render::geometry::{GeometryBatch, GeometryKernels, Roi};
    use naivphys::render::mesh_library::MeshLibrary;
    use naivphys::scene::{Material, Scene};
    let d = dataset();
    let gpu = common::gpu();
    let kernels = GeometryKernels::new(gpu);
    let sensor = DepthSensor::default();
    let mut compared = 0;
    for im in d
        .images
        .iter()
        .filter(|im| im.depth.is_some() && im.im_id == 0)
    {
        let (w, h, observed) =
            read_depth_mm(im.depth.as_ref().unwrap(), im.camera.depth_scale).unwrap();
        let camera = camera_of(&im.camera, w as u32, h as u32).unwrap();
        let mut scene = Scene::default();
        for (n, g) in im.gt.iter().enumerate() {
            let m = &d.models[&g.obj_id];
            scene.add_part(
                &format!("gt{n}"),
                mesh_from_model(&m.points, &m.triangles),
                Material::opaque(glam::Vec3::splat(0.5)),
                world_from_model(&camera, &g.pose),
            );
        }
        let library = MeshLibrary::build(&scene.meshes, &scene.textures).upload(gpu);
        let bounds: Vec<_> = scene.meshes.iter().map(|m| m.bounds()).collect();
        let particle = ParticleScene::from_scene(&scene, &camera);
        let (w32, h32) = (w as u32, h as u32);
        let ours = GeometryBatch::new(
            gpu,
            &kernels,
            &library,
            &bounds,
            std::slice::from_ref(&particle),
            (w32, h32),
            Roi::full(w32, h32),
        )
        .unwrap()
        .render_and_read(gpu, &kernels)
        .unwrap()
        .remove(0);
        let (mut fit, mut all) = (0usize, 0usize);
        for ((&id, &depth), &seen) in ours.instance.iter().zip(&ours.depth).zip(&observed) {
            if id == 0 || seen == 0.0 || is_glass(&d, im.gt[id as usize - 1].obj_id) {
                continue;
            }
            let z = depth as f64 * 1000.0;
            let tolerance = 3000.0 * sensor.sigma(z / 1000.0) + 3.0;
            // The gripper is not in the ground truth: what it hides is not compared.
            if seen < z - tolerance {
                continue;
            }
            all += 1;
            fit += ((seen - z).abs() < tolerance) as usize;
        }
        assert!(
            fit as f64 >= 0.97 * all as f64,
            "scene {}: {fit} of {all}",
            im.scene_id
        );
        compared += all;
    }
    assert!(compared > 20_000, "{compared} pixels compared");
}

/// A copy of the test set holding only the scenes `keep` (first image of each).
fn subset(name: &str, keep: &[u32]) -> PathBuf {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/bop_naivphys");
    let dir =
        std::env::temp_dir().join(format!("naivphys-perception-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    fn copy_tree(from: &std::path::Path, to: &std::path::Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap() {
            let e = e.unwrap();
            if e.path().is_dir() {
                copy_tree(&e.path(), &to.join(e.file_name()));
            } else {
                std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
            }
        }
    }
    copy_tree(&src.join("models"), &dir.join("models"));
    for s in keep {
        let name = format!("{s:06}");
        copy_tree(&src.join("test").join(&name), &dir.join("test").join(&name));
    }
    std::fs::copy(src.join("conditions.json"), dir.join("conditions.json")).unwrap();
    dir
}

fn ontology() -> naivphys::ontology::WorldOntology {
    naivphys::ontology::WorldOntology::load(&common::root().join("ontology/naivphys.ofn"), &[])
        .unwrap()
}

/// The headline check at reduced size (the first image of each of the 15 scenes;
/// `make bench` runs all 60): `naivphys eval`'s recalls on the Mitsuba test set.
#[test]
fn eval_recognises_and_poses_the_test_sets_objects() {
    use naivphys::perception::commands::eval_command;
    use naivphys::perception::fit::FitParams;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/bop_naivphys");
    let out = std::env::temp_dir().join(format!("naivphys-eval-{}", std::process::id()));
    let s = eval_command(
        common::gpu(),
        &ontology(),
        &root,
        None,
        &out,
        Some(1),
        &FitParams::default(),
    )
    .unwrap();
    let metrics = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    eprintln!("{metrics}");
    assert_eq!(s.images, 15);
    assert!(s.overall.ar >= 0.6, "{metrics}");
    assert!(s.by_condition["transparent"].ar >= 0.5, "{metrics}");
    assert!(s.overall.recognition >= 0.9, "{metrics}");
}

/// Perception must look at the data: each image's narrative fitted into another image's
/// observation finds poses that score near zero against this image's ground truth.
#[test]
fn a_shuffled_observation_explains_nothing() {
    use naivphys::context::Knowledge;
    use naivphys::perception::dataset::load_models;
    use naivphys::perception::evidence::Observation;
    use naivphys::perception::fit::FitParams;
    use naivphys::perception::perceive::{
        load_object_models, perceive_image, targets_from_narrative,
    };
    use naivphys::render::geometry::GeometryKernels;
    let d = dataset();
    let k = ontology();
    let kb = Knowledge::new(&k);
    let eval = load_models(&d.root.join("models")).unwrap();
    let models = load_object_models(&d.root.join("models"), &eval, &kb).unwrap();
    let kernels = GeometryKernels::new(common::gpu());
    let firsts: Vec<_> = d
        .images
        .iter()
        .filter(|im| im.im_id == 0 && im.depth.is_some())
        .take(4)
        .collect();
    let (mut images, mut truth_ests, mut shuffled_ests) = (Vec::new(), Vec::new(), Vec::new());
    for (n, im) in firsts.iter().enumerate() {
        let other = firsts[(n + 1) % firsts.len()];
        let targets = targets_from_narrative(&d.narratives[&im.scene_id], &k, &models, 0).unwrap();
        let params = FitParams::default();
        let seen = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
        let wrong = Observation::load(&other.rgb, other.depth.as_deref(), &im.camera).unwrap();
        let id = (im.scene_id, im.im_id);
        let fit = |obs: &Observation| {
            perceive_image(common::gpu(), &kernels, obs, &targets, &models, &params, id)
                .unwrap()
                .1
        };
        truth_ests.extend(fit(&seen));
        shuffled_ests.extend(fit(&wrong));
        images.push(im.to_eval().unwrap());
    }
    let right = average_recall(&images, &truth_ests, &d.models);
    let shuffled = average_recall(&images, &shuffled_ests, &d.models);
    eprintln!(
        "own observation AR {:.3}, shuffled {:.3}",
        right.ar, shuffled.ar
    );
    assert!(right.ar > 0.5, "{right:?}");
    assert!(shuffled.ar < 0.1, "{shuffled:?}");
}

/// Glass returns holes or what is behind it: a score of depth agreement alone (no
/// sensor mixture, no colour, no outlines) does worse on the transparent scenes.
#[test]
fn depth_agreement_alone_does_worse_on_glass() {
    use naivphys::perception::commands::eval_command;
    use naivphys::perception::fit::{FitParams, Scoring};
    let d = dataset();
    let glass: Vec<u32> = d
        .conditions
        .iter()
        .filter(|(_, c)| *c == "transparent")
        .map(|(s, _)| *s)
        .collect();
    let data = subset("transparent", &glass);
    let run = |scoring: Scoring, name: &str| {
        let out =
            std::env::temp_dir().join(format!("naivphys-ablation-{name}-{}", std::process::id()));
        let params = FitParams {
            scoring,
            ..FitParams::default()
        };
        eval_command(
            common::gpu(),
            &ontology(),
            &data,
            None,
            &out,
            Some(1),
            &params,
        )
        .unwrap()
    };
    let full = run(Scoring::Full, "full");
    let depth_only = run(Scoring::DepthOnly, "depth");
    eprintln!(
        "transparent AR: full {:.3}, depth only {:.3}",
        full.overall.ar, depth_only.overall.ar
    );
    assert!(
        full.overall.ar >= depth_only.overall.ar + 0.15,
        "full {:?} depth only {:?}",
        full.overall,
        depth_only.overall
    );
}
