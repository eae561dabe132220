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

/// `eval` of the first image of each scene of `dataset` into `out`.
fn first_images<'a>(
    dataset: &'a std::path::Path,
    out: &'a std::path::Path,
) -> naivphys::perception::commands::EvalInput<'a> {
    naivphys::perception::commands::EvalInput {
        dataset,
        models: None,
        targets: None,
        out,
        images_per_scene: Some(1),
        force: false,
        max_model_triangles: naivphys::perception::dataset::MAX_MODEL_TRIANGLES,
    }
}

/// `input` evaluated with the default fit, and its metrics.json.
fn eval_with_metrics(
    input: &naivphys::perception::commands::EvalInput,
) -> (naivphys::perception::commands::EvalSummary, String) {
    let s = naivphys::perception::commands::eval_command(
        common::gpu(),
        &ontology(),
        input,
        &naivphys::perception::fit::FitParams::default(),
    )
    .unwrap();
    let metrics = std::fs::read_to_string(input.out.join("metrics.json")).unwrap();
    (s, metrics)
}

/// A fresh copy of the dataset's models folder at `dir`.
fn copy_models(d: &BopDataset, dir: &std::path::Path) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    for e in std::fs::read_dir(d.root.join("models")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
    }
}

/// The dataset's object models as the fit reads them.
fn dataset_models(
    d: &BopDataset,
    k: &naivphys::ontology::WorldOntology,
) -> Vec<naivphys::perception::fit::ObjectModel> {
    let kb = naivphys::context::Knowledge::new(k);
    let eval = naivphys::perception::dataset::load_models(&d.root.join("models")).unwrap();
    naivphys::perception::targets::load_object_models(
        &d.root.join("models"),
        &eval,
        &kb,
        naivphys::perception::fit::Rests::FromMesh,
    )
    .unwrap()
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
    use naivphys::perception::PerceptionKernels;
    use naivphys::perception::bop_frames::{camera_of, mesh_from_model, world_from_model};
    use naivphys::render::batch::ParticleScene;
    use naivphys::render::geometry::{GeometryBatch, Roi};
    use naivphys::render::mesh_library::MeshLibrary;
    use naivphys::scene::{Material, Scene};
    let d = dataset();
    let gpu = common::gpu();
    let kernels = PerceptionKernels::new(gpu);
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
        let library = MeshLibrary::build(&scene.meshes, &scene.textures)
            .upload(gpu)
            .unwrap();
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

/// What the scoring tests share: the dataset, its object models as the fit sees them,
/// the kernels and each scene's condition.
fn scoring_setup() -> (
    BopDataset,
    Vec<naivphys::perception::fit::ObjectModel>,
    naivphys::perception::PerceptionKernels,
    serde_json::Value,
) {
    let d = dataset();
    let k = ontology();
    let models = dataset_models(&d, &k);
    let kernels = naivphys::perception::PerceptionKernels::new(common::gpu());
    let conditions =
        serde_json::from_str(&std::fs::read_to_string(d.root.join("conditions.json")).unwrap())
            .unwrap();
    (d, models, kernels, conditions)
}

/// The headline check at reduced size (the first image of each of the 15 scenes;
/// `make bench` runs all 60): `naivphys eval`'s recalls on the Mitsuba test set, with
/// the models as the project writes them (+Y up) and in BOP's usual frame (z up).
#[test]
fn eval_recognises_and_poses_the_test_sets_objects_in_either_model_frame() {
    use naivphys::perception::commands::{EvalInput, eval_command};
    use naivphys::perception::fit::FitParams;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/bop_naivphys");
    let out = std::env::temp_dir().join(format!("naivphys-eval-{}", std::process::id()));
    let input = first_images(&root, &out);
    let (s, metrics) = eval_with_metrics(&input);
    eprintln!("{metrics}");
    assert_eq!(s.images, 15);
    assert!(s.overall.ar >= 0.6, "{metrics}");
    assert!(s.by_condition["transparent"].ar >= 0.5, "{metrics}");
    assert!(s.overall.recognition >= 0.9, "{metrics}");
    // The same data with the models in BOP's usual z-up frame and the classes by their
    // labels only (issue 34): the fit finds how each model rests from its mesh, so it
    // finds what it found with the models given +Y up.
    use naivphys::perception::reframe::{Reframing, parse_turn, reframe_dataset};
    let z_up = std::env::temp_dir().join(format!("naivphys-zup-{}", std::process::id()));
    let how = Reframing {
        turn: parse_turn("x90").unwrap(),
        labels_only: true,
    };
    reframe_dataset(&root, &z_up, &how).unwrap();
    let classes = std::fs::read_to_string(z_up.join("models/models_classes.json")).unwrap();
    assert!(!classes.contains("iri"), "{classes}");
    let z_out = z_up.join("eval");
    let z = eval_command(
        common::gpu(),
        &ontology(),
        &EvalInput {
            dataset: &z_up,
            out: &z_out,
            ..input
        },
        &FitParams::default(),
    )
    .unwrap();
    let z_metrics = std::fs::read_to_string(z_out.join("metrics.json")).unwrap();
    eprintln!("z up: {z_metrics}");
    assert!(
        (z.overall.ar - s.overall.ar).abs() <= 0.02,
        "{metrics}\n{z_metrics}"
    );
    assert!(
        (z.overall.recognition - s.overall.recognition).abs() <= 0.02,
        "{z_metrics}"
    );
    let _ = std::fs::remove_dir_all(&z_up);
    // Its twin with a checkerboard table (`reference/bop_checker`: the same layouts,
    // cameras and ground truth): the support is its two colours and their blends, and
    // a plate of one square's colour breaks its texture. Measured on these 15 images:
    // AR 0.657 against 0.737 (the whole set: 0.640 against 0.721).
    let checker = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/bop_checker");
    let c_out = std::env::temp_dir().join(format!("naivphys-checker-{}", std::process::id()));
    let (c, c_metrics) = eval_with_metrics(&first_images(&checker, &c_out));
    eprintln!("checkerboard: {c_metrics}");
    assert!(c.overall.ar >= s.overall.ar - 0.1, "{metrics}\n{c_metrics}");
    assert!(c.overall.recognition >= 0.85, "{c_metrics}");
    let _ = std::fs::remove_dir_all(&c_out);
}

/// Perception must look at the data: each image's narrative fitted into another image's
/// observation finds poses that score near zero against this image's ground truth.
#[test]
fn a_shuffled_observation_explains_nothing() {
    use naivphys::perception::PerceptionKernels;
    use naivphys::perception::fit::FitParams;
    use naivphys::perception::observation::Observation;
    use naivphys::perception::{perceive::perceive_image, targets::targets_from_narrative};
    let d = dataset();
    let k = ontology();
    let models = dataset_models(&d, &k);
    let kernels = PerceptionKernels::new(common::gpu());
    let firsts: Vec<_> = d
        .images
        .iter()
        .filter(|im| im.im_id == 0 && im.depth.is_some())
        .take(4)
        .collect();
    let (mut images, mut truth_ests, mut shuffled_ests) = (Vec::new(), Vec::new(), Vec::new());
    let mut misses_looked = 0;
    for (n, im) in firsts.iter().enumerate() {
        let other = firsts[(n + 1) % firsts.len()];
        let targets = targets_from_narrative(&d.narratives[&im.scene_id], &k, &models, 0).unwrap();
        let params = FitParams::default();
        let seen = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
        let wrong = Observation::load(&other.rgb, other.depth.as_deref(), &im.camera).unwrap();
        let id = (im.scene_id, im.im_id);
        let fit = |obs: &Observation| {
            perceive_image(
                (common::gpu(), &kernels),
                obs,
                &targets,
                &models,
                &params,
                id,
            )
            .unwrap()
        };
        truth_ests.extend(fit(&seen).1);
        let (ex, ests) = fit(&wrong);
        shuffled_ests.extend(ests);
        // What was not found says where it was looked for and what each cue said there:
        // alone, the cues add up to the best fit the reason names.
        for n in &ex.not_found {
            let Some(looked) = &n.looked else { continue };
            let Some((_, named)) = n
                .reason
                .split_once("its best fit alone: log-likelihood ratio ")
            else {
                continue;
            };
            let named: f64 = named.trim_end_matches(')').parse().unwrap();
            let total = looked.cues.total();
            assert!(
                (total - named).abs() <= 0.01 * named.abs() + 1.0,
                "{}: cues {:?} against {named}",
                n.entity,
                looked.cues
            );
            misses_looked += 1;
        }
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
    assert!(
        misses_looked >= 2,
        "{misses_looked} misses with their best place"
    );
}

/// Glass returns holes or what is behind it: a score of depth agreement alone (no
/// sensor mixture, no colour, no outlines) does worse on the transparent scenes.
#[test]
fn depth_agreement_alone_does_worse_on_glass() {
    use naivphys::perception::commands::{EvalInput, eval_command};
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
            &EvalInput {
                dataset: &data,
                models: None,
                targets: None,
                out: &out,
                images_per_scene: Some(1),
                force: false,
                max_model_triangles: naivphys::perception::dataset::MAX_MODEL_TRIANGLES,
            },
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

/// The fit's score runs on the GPU (`shaders/fit_score.wgsl`); the CPU reference scores
/// the read-back targets pixel by pixel in double precision. Both must agree on every
/// hypothesis, with depth and without, opaque and glass, full and depth-only scoring,
/// with other objects already explained.
#[test]
fn the_gpu_fit_score_is_the_cpu_reference() {
    use glam::Vec3;
    use naivphys::perception::bop_frames::world_from_model;
    use naivphys::perception::evidence::figure_ground;
    use naivphys::perception::fit::{PoseScorer, Scoring};
    use naivphys::perception::observation::Observation;
    use naivphys::render::hypothesis_bench::perturbed_poses;
    let (d, models, kernels, conditions) = scoring_setup();
    let mut checked = (0, 0, 0);
    for condition in ["transparent", "rgb_only", "occlusion"] {
        let im = d
            .images
            .iter()
            .find(|im| conditions[im.scene_id.to_string()] == condition)
            .unwrap();
        let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
        let ev = figure_ground(&obs);
        let support = ev
            .support_height
            .or(Some(obs.camera.world_from_camera.translation.y - 0.6));
        let model_of = |g: &naivphys::perception::bop::GtInstance| {
            models.iter().find(|m| m.obj_id == g.obj_id).unwrap()
        };
        // The first object already explained, the others moving.
        let placed = [(
            model_of(&im.gt[0]),
            world_from_model(&obs.camera, &im.gt[0].pose),
        )];
        for g in &im.gt[1..] {
            let m = model_of(g);
            let truth = world_from_model(&obs.camera, &g.pose);
            let centre = truth.transform_point3(Vec3::new(0.0, 0.5 * m.height, 0.0));
            let (mut poses, _) = perturbed_poses(&[truth], centre, 24, 0.03, 0.3, 5);
            poses.push(glam::Affine3A::from_translation(Vec3::new(0.0, 0.0, -50.0)) * truth);
            let mut scorer =
                PoseScorer::new(common::gpu(), &kernels, &obs, support, &placed, m).unwrap();
            for scoring in [Scoring::Full, Scoring::DepthOnly] {
                let gpu = scorer.score(&obs, &ev, scoring, &poses).unwrap();
                let cpu = scorer.score_on_cpu(&obs, &ev, scoring, &poses).unwrap();
                for (n, (a, b)) in gpu.iter().zip(&cpu).enumerate() {
                    assert_eq!(
                        a.visible, b.visible,
                        "{condition} obj {} pose {n}: visible pixels",
                        g.obj_id
                    );
                    assert!(
                        (a.llr - b.llr).abs()
                            <= 1e-3 * (1.0 + b.llr.abs()) + 1e-4 * b.visible as f64,
                        "{condition} obj {} pose {n} {scoring:?}: GPU {} CPU {}",
                        g.obj_id,
                        a.llr,
                        b.llr
                    );
                }
                assert!(cpu[0].visible > 50, "the true pose is seen");
                assert_eq!(
                    cpu[poses.len() - 1],
                    naivphys::perception::explanation::Score::default(),
                    "a pose out of view scores nothing"
                );
                checked.0 += poses.len();
            }
            // Attention weighs each pixel's evidence: at 0.5 everywhere every score
            // halves; with the left half at 0.5 the GPU still gives the CPU's scores.
            let n = obs.width * obs.height;
            let full = scorer.score(&obs, &ev, Scoring::Full, &poses).unwrap();
            scorer.set_attention(&vec![0.5; n]);
            let half = scorer.score(&obs, &ev, Scoring::Full, &poses).unwrap();
            for (a, b) in full.iter().zip(&half) {
                assert_eq!(a.visible, b.visible);
                assert!(
                    (b.llr - 0.5 * a.llr).abs() <= 1e-3 * (1.0 + a.llr.abs()),
                    "{a:?} {b:?}"
                );
            }
            let split: Vec<f32> = (0..n)
                .map(|s| {
                    if s % obs.width < obs.width / 2 {
                        0.5
                    } else {
                        1.0
                    }
                })
                .collect();
            scorer.set_attention(&split);
            let gpu = scorer.score(&obs, &ev, Scoring::Full, &poses).unwrap();
            let cpu = scorer
                .score_on_cpu(&obs, &ev, Scoring::Full, &poses)
                .unwrap();
            for (a, b) in gpu.iter().zip(&cpu) {
                assert!(
                    (a.llr - b.llr).abs() <= 1e-3 * (1.0 + b.llr.abs()) + 1e-4 * b.visible as f64,
                    "{condition} obj {} with attention: GPU {} CPU {}",
                    g.obj_id,
                    a.llr,
                    b.llr
                );
            }
            scorer.set_attention(&[]);
            checked.1 += m.glass as usize;
            checked.2 += 1;
        }
    }
    eprintln!("{checked:?} (hypotheses, glass objects, objects)");
    assert!(checked.1 > 0, "a glass object was scored");
}

/// An object's own colours speak for it where it is seen: at its true pose, a model
/// coloured as the object looks scores above the same model without colours, and one
/// coloured otherwise below it; the GPU score is still the CPU reference's.
#[test]
fn an_objects_own_colours_speak_for_it_where_it_is_seen() {
    use naivphys::perception::appearance::ChromaDensity;
    use naivphys::perception::bop_frames::world_from_model;
    use naivphys::perception::evidence::figure_ground;
    use naivphys::perception::fit::{PoseScorer, Scoring};
    use naivphys::perception::likelihood::PixelModel;
    use naivphys::perception::observation::Observation;
    let (d, models, kernels, conditions) = scoring_setup();
    let im = d
        .images
        .iter()
        .find(|im| conditions[im.scene_id.to_string()] == "opaque_clutter")
        .unwrap();
    let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
    let ev = figure_ground(&obs);
    let mut checked = 0;
    for g in &im.gt {
        let m = models.iter().find(|m| m.obj_id == g.obj_id).unwrap();
        assert!(
            m.appearance.is_none(),
            "the project's models carry no colours"
        );
        let truth = world_from_model(&obs.camera, &g.pose);
        let score = |model: &naivphys::perception::fit::ObjectModel, clamp: f32| {
            let mut s =
                PoseScorer::new(common::gpu(), &kernels, &obs, ev.support_height, &[], model)
                    .unwrap();
            s.set_pixel_model(PixelModel {
                appearance_clamp: clamp,
                ..Default::default()
            });
            let gpu = s.score(&obs, &ev, Scoring::Full, &[truth]).unwrap()[0];
            let cpu = s.score_on_cpu(&obs, &ev, Scoring::Full, &[truth]).unwrap()[0];
            assert!(
                (gpu.llr - cpu.llr).abs()
                    <= 1e-3 * (1.0 + cpu.llr.abs()) + 1e-4 * cpu.visible as f64,
                "GPU {} CPU {}",
                gpu.llr,
                cpu.llr
            );
            (cpu, s.silhouettes(&obs, &[truth]).unwrap().remove(0))
        };
        let (plain, seen) = score(m, 2.0);
        let pixels: Vec<usize> = (0..seen.len()).filter(|&i| seen[i]).collect();
        if pixels.len() < 200 {
            continue;
        }
        let looks = pixels.iter().map(|&i| ev.blurred[i]).sum::<glam::Vec3>() / pixels.len() as f32;
        // A grey object's colour is the walls' and the table's: it says little.
        let chroma = naivphys::perception::appearance::chromaticity(looks).unwrap();
        if (chroma - glam::Vec2::splat(1.0 / 3.0)).length() < 0.08 {
            continue;
        }
        let coloured = |c: glam::Vec3| {
            let mut model = m.clone();
            model.appearance = ChromaDensity::of(vec![c; 10]);
            model
        };
        let (alike, _) = score(&coloured(looks), 2.0);
        // The same brightness, the channels turned: another hue.
        let (unlike, _) = score(&coloured(glam::Vec3::new(looks.z, looks.x, looks.y)), 2.0);
        let (off, _) = score(&coloured(looks), 0.0);
        let n = plain.visible as f64;
        assert!(
            alike.llr > plain.llr + 0.3 * n,
            "obj {}: {alike:?} {plain:?}",
            g.obj_id
        );
        assert!(
            unlike.llr < plain.llr - 0.3 * n,
            "obj {}: {unlike:?} {plain:?}",
            g.obj_id
        );
        eprintln!(
            "obj {}: {} pixels, per pixel alike {:+.2} unlike {:+.2}",
            g.obj_id,
            n,
            (alike.llr - plain.llr) / n,
            (unlike.llr - plain.llr) / n
        );
        assert_eq!(off.llr, plain.llr, "clamp 0 leaves appearance out");
        checked += 1;
    }
    assert!(checked >= 2, "{checked} objects checked");
}

/// What the explanation says carried each entity: the cues of a pose (depth, colour,
/// appearance, outline) add up to its score on the CPU, pixel for pixel; where there is
/// no depth, depth says nothing; the project's uncoloured models have no appearance,
/// and one coloured as the object looks gains by it; on RGB-D, depth carries an opaque
/// object well seen at its true pose.
#[test]
fn each_cue_says_its_part_of_a_poses_score() {
    use naivphys::perception::appearance::ChromaDensity;
    use naivphys::perception::bop_frames::world_from_model;
    use naivphys::perception::evidence::figure_ground;
    use naivphys::perception::fit::{PoseScorer, Scoring};
    use naivphys::perception::observation::Observation;
    let (d, models, kernels, conditions) = scoring_setup();
    let mut carried_by_depth = 0;
    for condition in ["opaque_clutter", "rgb_only"] {
        let im = d
            .images
            .iter()
            .find(|im| conditions[im.scene_id.to_string()] == condition)
            .unwrap();
        let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
        let ev = figure_ground(&obs);
        for g in &im.gt {
            let m = models.iter().find(|m| m.obj_id == g.obj_id).unwrap();
            let truth = world_from_model(&obs.camera, &g.pose);
            let cues_and_score = |model: &naivphys::perception::fit::ObjectModel| {
                let mut s =
                    PoseScorer::new(common::gpu(), &kernels, &obs, ev.support_height, &[], model)
                        .unwrap();
                let cpu = s.score_on_cpu(&obs, &ev, Scoring::Full, &[truth]).unwrap()[0];
                let cues = s.cues(&obs, &ev, truth).unwrap();
                assert_eq!(cues.pixels, cpu.visible);
                assert!(
                    (cues.total() - cpu.llr).abs() <= 1e-4 * (1.0 + cpu.llr.abs()),
                    "obj {}: {cues:?} against {cpu:?}",
                    g.obj_id
                );
                cues
            };
            let cues = cues_and_score(m);
            assert_eq!(cues.appearance, 0.0, "obj {}: {cues:?}", g.obj_id);
            if obs.depth.is_none() {
                assert_eq!(cues.depth, 0.0, "obj {}: {cues:?}", g.obj_id);
            } else if cues.pixels >= 200 && !m.glass {
                assert_eq!(
                    cues.carried_by(),
                    Some("depth"),
                    "obj {}: {cues:?}",
                    g.obj_id
                );
                carried_by_depth += 1;
            }
            if cues.pixels < 200 {
                continue;
            }
            let mut coloured = m.clone();
            coloured.appearance = ChromaDensity::of(vec![glam::Vec3::new(0.6, 0.2, 0.1); 10]);
            let seen = cues_and_score(&coloured);
            assert_ne!(seen.appearance, 0.0, "obj {}", g.obj_id);
            assert_eq!(
                (seen.depth, seen.colour, seen.outline),
                (cues.depth, cues.colour, cues.outline),
                "obj {}: appearance is a cue of its own",
                g.obj_id
            );
        }
    }
    assert!(carried_by_depth >= 2, "{carried_by_depth}");
}

/// Explained glass hides nothing behind it from the hypotheses, as it hides nothing from
/// the sensor: with a glass object of the transparent set explained, every other
/// object's true pose (and the object moved behind the glass) shows as many pixels as
/// with nothing explained, and the GPU score stays the CPU reference's (which predicts
/// the glass in front of an opaque object behind it).
#[test]
fn explained_glass_hides_nothing_from_the_hypotheses() {
    use glam::Vec3;
    use naivphys::perception::bop_frames::world_from_model;
    use naivphys::perception::evidence::figure_ground;
    use naivphys::perception::fit::{PoseScorer, Scoring};
    use naivphys::perception::observation::Observation;
    use naivphys::render::hypothesis_bench::perturbed_poses;
    let (d, models, kernels, conditions) = scoring_setup();
    let model_of = |id: u32| models.iter().find(|m| m.obj_id == id).unwrap();
    let (mut pairs, mut hidden_before) = (0, 0);
    for im in d
        .images
        .iter()
        .filter(|im| conditions[im.scene_id.to_string()] == "transparent")
        .take(4)
    {
        let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
        let ev = figure_ground(&obs);
        let support = ev.support_height;
        for glass in im.gt.iter().filter(|g| model_of(g.obj_id).glass) {
            let placed = [(
                model_of(glass.obj_id),
                world_from_model(&obs.camera, &glass.pose),
            )];
            for g in im.gt.iter().filter(|g| g.obj_id != glass.obj_id) {
                let m = model_of(g.obj_id);
                let truth = world_from_model(&obs.camera, &g.pose);
                let centre = truth.transform_point3(Vec3::new(0.0, 0.5 * m.height, 0.0));
                let (mut poses, _) = perturbed_poses(&[truth], centre, 8, 0.02, 0.2, 3);
                // And the object moved 12 cm behind the glass, as the camera sees it.
                let eye = Vec3::from(obs.camera.world_from_camera.translation);
                let at = Vec3::from(placed[0].1.translation);
                let away = ((at - eye) * Vec3::new(1.0, 0.0, 1.0)).normalize();
                let shift = at + 0.12 * away - Vec3::from(truth.translation);
                poses.push(
                    glam::Affine3A::from_translation(shift * Vec3::new(1.0, 0.0, 1.0)) * truth,
                );
                let mut alone =
                    PoseScorer::new(common::gpu(), &kernels, &obs, support, &[], m).unwrap();
                let mut with_glass =
                    PoseScorer::new(common::gpu(), &kernels, &obs, support, &placed, m).unwrap();
                let a = alone.score(&obs, &ev, Scoring::Full, &poses).unwrap();
                let b = with_glass.score(&obs, &ev, Scoring::Full, &poses).unwrap();
                let cpu = with_glass
                    .score_on_cpu(&obs, &ev, Scoring::Full, &poses)
                    .unwrap();
                for n in 0..poses.len() {
                    assert_eq!(
                        a[n].visible, b[n].visible,
                        "image {}/{} obj {} pose {n}: visible pixels alone and with glass obj {} explained",
                        im.scene_id, im.im_id, g.obj_id, glass.obj_id
                    );
                    assert!(
                        (b[n].llr - cpu[n].llr).abs()
                            <= 1e-3 * (1.0 + cpu[n].llr.abs()) + 1e-4 * cpu[n].visible as f64,
                        "obj {} pose {n}: GPU {} CPU {}",
                        g.obj_id,
                        b[n].llr,
                        cpu[n].llr
                    );
                }
                // Where the glass stands in front, the explanation changes the score.
                hidden_before += ((a[0].llr - b[0].llr).abs() > 1.0 && a[0].visible > 0) as usize;
                pairs += 1;
            }
        }
    }
    eprintln!("{pairs} pairs, {hidden_before} with the glass in front");
    assert!(
        pairs > 0 && hidden_before > 0,
        "{pairs} pairs, {hidden_before} behind glass"
    );
}

/// A vaguer word leaves the model open: "a rinse fluid bottle" with no model of its
/// own may be the large or the medium one. Each is fitted at the place found, and the
/// data decides: the medium bottle of scene 3 wins with most of the posterior, and the
/// explanation says why the large one lost.
#[test]
fn the_data_decides_what_a_vaguer_word_names() {
    use naivphys::perception::PerceptionKernels;
    use naivphys::perception::fit::FitParams;
    use naivphys::perception::observation::Observation;
    use naivphys::perception::perceive::perceive_image;
    use naivphys::perception::reports::explanation_json;
    use naivphys::perception::targets::targets_from_narrative;
    let d = dataset();
    let k = ontology();
    let mut models = dataset_models(&d, &k);
    let generic = models
        .iter()
        .position(|m| m.class == "rinse fluid bottle")
        .unwrap();
    models.remove(generic);
    let class_id = |c: &str| models.iter().find(|m| m.class == c).unwrap().obj_id;
    let (large, medium) = (
        class_id("large rinse fluid bottle"),
        class_id("medium rinse fluid bottle"),
    );
    let im = d
        .images
        .iter()
        .find(|im| im.scene_id == 3 && im.im_id == 0)
        .unwrap();
    assert!(im.gt.iter().any(|g| g.obj_id == medium) && !im.gt.iter().any(|g| g.obj_id == large));
    let text = d.narratives[&3].replace("medium rinse fluid bottle", "rinse fluid bottle");
    let targets = targets_from_narrative(&text, &k, &models, 0).unwrap();
    let bottle = targets
        .iter()
        .find(|t| t.class == "rinse fluid bottle")
        .unwrap();
    let ids: Vec<u32> = bottle
        .candidates
        .iter()
        .map(|&c| models[c].obj_id)
        .collect();
    assert!(ids.contains(&large) && ids.contains(&medium), "{ids:?}");
    let kernels = PerceptionKernels::new(common::gpu());
    let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
    let (ex, _) = perceive_image(
        (common::gpu(), &kernels),
        &obs,
        &targets,
        &models,
        &FitParams::default(),
        (3, 0),
    )
    .unwrap();
    // The robot observes the table: everything rests on what it looks at, and the
    // second round weighed the evidence fully on the table's region and the figure on
    // it, at half beyond (the wall behind it).
    use naivphys::perception::attention::{ATTENTION_FLOOR, Attended};
    assert!(targets.iter().all(|t| t.attended == Attended::OnLooked));
    assert_eq!(ex.attention.len(), obs.width * obs.height);
    for f in &ex.found {
        let centre = obs
            .project(glam::Vec3::from(f.world_from_object.translation))
            .unwrap();
        let s = centre.y.round() as usize * obs.width + centre.x.round() as usize;
        assert_eq!(ex.attention[s], 1.0, "{}", f.entity);
    }
    let floor = ex
        .attention
        .iter()
        .filter(|&&a| a == ATTENTION_FLOOR)
        .count();
    assert!(floor * 20 > ex.attention.len(), "{floor}");
    let json = explanation_json(&ex, &models, &obs);
    let found = json["found"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| {
            f["entity"]
                .as_str()
                .unwrap()
                .starts_with("rinse_fluid_bottle")
        })
        .unwrap_or_else(|| panic!("{json:#}"));
    eprintln!("{}\n{}", found["why"], found["class_posterior"]);
    assert_eq!(found["obj_id"], medium, "{found:#}");
    let posterior = found["class_posterior"].as_array().unwrap();
    assert_eq!(posterior[0]["obj_id"], medium, "{found:#}");
    assert!(posterior[0]["p"].as_f64().unwrap() > 0.5, "{found:#}");
    let total: f64 = posterior.iter().map(|p| p["p"].as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-9);
    assert!(
        found["why"]
            .as_str()
            .unwrap()
            .contains("rather than the large rinse fluid bottle"),
        "{found:#}"
    );
    // Why the large bottle lost: the cue it fell furthest behind on, by the difference
    // of the two fits' cues.
    let cue = |f: &serde_json::Value, k: &str| f[k].as_f64().unwrap();
    let (mine, theirs) = (&found["cues"], &found["runner_up"]["cues"]);
    let lost = &found["runner_up"]["lost_on"];
    let on = lost["cue"].as_str().unwrap();
    let by = lost["by"].as_f64().unwrap();
    assert!(
        (by - (cue(mine, on) - cue(theirs, on))).abs() < 1e-6,
        "{found:#}"
    );
    for k in ["depth", "colour", "appearance", "outline"] {
        assert!(cue(mine, k) - cue(theirs, k) <= by, "{found:#}");
    }
    assert!(
        found["why"]
            .as_str()
            .unwrap()
            .contains(&format!("losing most on {on}")),
        "{found:#}"
    );
}

/// The fit's plan, which its time estimate counts, bounds the hypotheses the fit scores
/// and is not far above them (an estimate off by more would refuse work that fits), in
/// every condition, RGB only (the support searched) among them.
#[test]
fn the_fits_plan_bounds_the_hypotheses_it_scores() {
    use naivphys::perception::evidence::figure_ground_on_gpu;
    use naivphys::perception::fit::{FitParams, explain_observation, planned_fit};
    use naivphys::perception::observation::Observation;
    use naivphys::perception::targets::targets_from_narrative;
    let d = dataset();
    let k = ontology();
    let models = dataset_models(&d, &k);
    let kernels = naivphys::perception::PerceptionKernels::new(common::gpu());
    let conditions: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.root.join("conditions.json")).unwrap())
            .unwrap();
    let mut seen = Vec::new();
    let params = FitParams::default();
    for im in &d.images {
        let condition = conditions[im.scene_id.to_string()].as_str().unwrap();
        if seen.contains(&condition) {
            continue;
        }
        seen.push(condition);
        let targets = targets_from_narrative(&d.narratives[&im.scene_id], &k, &models, 0).unwrap();
        let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
        let ev = figure_ground_on_gpu(common::gpu(), &kernels, &obs).unwrap();
        let plan = planned_fit(&obs, &ev, &targets, &models, &params);
        let ex = explain_observation(
            common::gpu(),
            &kernels,
            &obs,
            &ev,
            &targets,
            &models,
            &params,
        )
        .unwrap();
        eprintln!(
            "{condition}: planned {}, scored {}",
            plan.scored, ex.hypotheses
        );
        assert!(
            plan.scored >= ex.hypotheses,
            "{condition}: {plan:?} vs {}",
            ex.hypotheses
        );
        assert!(
            plan.scored <= 3 * ex.hypotheses,
            "{condition}: {} vs {}",
            plan.scored,
            ex.hypotheses
        );
        assert!(plan.batches.iter().sum::<usize>() > plan.scored);
    }
    assert_eq!(seen.len(), 5);
}

/// The first image of each of the dataset's five conditions, loaded.
fn first_image_of_each_condition() -> Vec<(String, naivphys::perception::observation::Observation)>
{
    let d = dataset();
    let conditions: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.root.join("conditions.json")).unwrap())
            .unwrap();
    let mut out: Vec<(String, naivphys::perception::observation::Observation)> = Vec::new();
    for im in &d.images {
        let condition = conditions[im.scene_id.to_string()].as_str().unwrap();
        if out.iter().all(|(c, _)| c != condition) {
            let obs = naivphys::perception::observation::Observation::load(
                &im.rgb,
                im.depth.as_deref(),
                &im.camera,
            )
            .unwrap();
            out.push((condition.to_string(), obs));
        }
    }
    assert_eq!(out.len(), 5);
    out
}

#[test]
fn the_gpu_edges_are_the_cpu_reference() {
    use naivphys::perception::PerceptionKernels;
    use naivphys::perception::edges::{
        EDGE_SURE, EdgeInputs, colour_gradient, edges_on_cpu, edges_on_gpu,
    };
    use naivphys::perception::evidence::{
        EDGE_DISTANCE_CAP, box_blur, edge_threshold, figure_ground, figure_ground_on_gpu,
    };
    let kernels = PerceptionKernels::new(common::gpu());
    for (condition, obs) in first_image_of_each_condition() {
        let condition = condition.as_str();
        let ev = figure_ground(&obs);
        let (w, h) = (obs.width, obs.height);
        let blurred = box_blur(&obs.rgb, w, h, 2);
        let inp = EdgeInputs {
            width: w,
            height: h,
            blurred: &blurred,
            figure: &ev.figure,
            depth: obs.depth.as_deref(),
            high: edge_threshold(&colour_gradient(&blurred, w, h), &ev.ground),
            depth_step: 0.02,
            cap: EDGE_DISTANCE_CAP,
        };
        let cpu = edges_on_cpu(&inp);
        let gpu = edges_on_gpu(common::gpu(), &kernels, &inp).unwrap();
        let n = w * h;
        let edges = cpu.states.iter().filter(|&&s| s == EDGE_SURE).count();
        // Enough edges to mean something, and not everything an edge.
        assert!(
            edges > n / 100 && edges < n / 4,
            "{condition}: {edges} edge pixels of {n}"
        );
        let differ = (0..n).filter(|&i| cpu.states[i] != gpu.states[i]).count();
        // Only float rounding (a fused multiply-add) may flip a pixel at a threshold.
        assert!(
            differ * 1000 <= n,
            "{condition}: {differ} of {n} edge pixels differ"
        );
        // Jump flooding is near exact: rare misses of at most a pixel.
        let err: Vec<f32> = (0..n)
            .map(|i| (gpu.distance[i] - cpu.distance[i]).abs())
            .collect();
        let off = err.iter().filter(|&&e| e > 0.01).count();
        let worst = err.iter().cloned().fold(0.0, f32::max);
        assert!(
            off * 100 <= n && worst <= 1.0 + 1e-3,
            "{condition}: {off} of {n} distances off, worst {worst}"
        );
        eprintln!(
            "{condition}: {edges} edge pixels, {differ} differ; {off} distances off, worst {worst}"
        );
        // The evidence built with the GPU's edges carries them.
        let on_gpu = figure_ground_on_gpu(common::gpu(), &kernels, &obs).unwrap();
        assert_eq!(on_gpu.edge_distance, gpu.distance, "{condition}");
        assert_eq!(on_gpu.figure, ev.figure);
    }
}

/// The narrative's attention: what the robot holds while it looks, what rests on or in
/// what it looks at, what stands elsewhere, and nothing stated without a word of
/// looking.
#[test]
fn the_narrative_attends_to_what_the_robot_looks_at() {
    use naivphys::perception::targets::targets_from_narrative;
    let d = dataset();
    let k = ontology();
    let models = dataset_models(&d, &k);
    use naivphys::perception::attention::Attended;
    let attended = |text: &str| -> Vec<(String, Attended)> {
        let mut t: Vec<(String, Attended)> = targets_from_narrative(text, &k, &models, 0)
            .unwrap()
            .into_iter()
            .map(|t| (t.class, t.attended))
            .collect();
        t.sort_by(|a, b| a.0.cmp(&b.0));
        t
    };
    let pair = |c: &str, a: Attended| (c.to_string(), a);
    assert_eq!(
        attended(
            "The robot looks at the tray. A cup is on the tray. A mug is on the table. The robot holds the beaker."
        ),
        vec![
            pair("beaker", Attended::Looked),
            pair("cup", Attended::OnLooked),
            pair("mug", Attended::Elsewhere)
        ]
    );
    assert_eq!(
        attended("A cup is on the table. A mug is on the table."),
        vec![
            pair("cup", Attended::Unstated),
            pair("mug", Attended::Unstated)
        ]
    );
}

/// The grouping kernels (the ground's parts for closure, the figure's parts and its
/// regions by proximity and similarity) give the CPU twins' bits on one image of each
/// condition, with the figure thinned to a sieve so that closure has holes to fill.
#[test]
fn the_gpu_regions_are_the_cpu_reference() {
    use naivphys::perception::PerceptionKernels;
    use naivphys::perception::edges::{EdgeInputs, colour_gradient};
    use naivphys::perception::evidence::{
        EDGE_DISTANCE_CAP, box_blur, edge_threshold, figure_ground,
    };
    use naivphys::perception::regions::{regions_on_cpu, regions_on_gpu};
    let kernels = PerceptionKernels::new(common::gpu());
    for (condition, obs) in first_image_of_each_condition() {
        let condition = condition.as_str();
        let ev = figure_ground(&obs);
        let (w, h) = (obs.width, obs.height);
        let blurred = box_blur(&obs.rgb, w, h, 2);
        // Every 7th pixel of the figure dropped: pinholes closure must fill.
        let sieve: Vec<bool> = (0..w * h).map(|i| ev.figure[i] && i % 7 != 3).collect();
        let inp = EdgeInputs {
            width: w,
            height: h,
            blurred: &blurred,
            figure: &sieve,
            depth: obs.depth.as_deref(),
            high: edge_threshold(&colour_gradient(&blurred, w, h), &ev.ground),
            depth_step: 0.02,
            cap: EDGE_DISTANCE_CAP,
        };
        let cpu = regions_on_cpu(&inp);
        let gpu = regions_on_gpu(common::gpu(), &kernels, &inp).unwrap();
        assert_eq!(gpu.closed, cpu.closed, "{condition}: closure");
        let differ = (0..w * h)
            .filter(|&i| gpu.labels[i] != cpu.labels[i])
            .count();
        assert_eq!(differ, 0, "{condition}: region labels");
        assert_eq!(gpu.objects, cpu.objects, "{condition}: connected parts");
        // A pinhole the sieve made inside the figure (all eight neighbours figure) is
        // enclosed: closure fills every one.
        let enclosed: Vec<usize> = (w + 1..w * h - w - 1)
            .filter(|&i| !sieve[i] && ev.figure[i] && i % w > 0 && i % w + 1 < w)
            .filter(|&i| {
                [
                    i - w - 1,
                    i - w,
                    i - w + 1,
                    i - 1,
                    i + 1,
                    i + w - 1,
                    i + w,
                    i + w + 1,
                ]
                .iter()
                .all(|&j| sieve[j])
            })
            .collect();
        let filled = enclosed.iter().filter(|&&i| cpu.closed[i]).count();
        let regions = cpu.members().len();
        let parts = naivphys::perception::regions::members(&cpu.objects).len();
        eprintln!(
            "{condition}: {regions} regions in {parts} parts, closure filled {filled} of {} enclosed pinholes",
            enclosed.len()
        );
        assert!(
            enclosed.len() > 50,
            "{condition}: {} pinholes",
            enclosed.len()
        );
        assert_eq!(filled, enclosed.len(), "{condition}");
        assert!(regions >= 2, "{condition}: {regions} regions");
    }
}

/// A fluid the narrative mentions needs a vessel it does not name: the graphs differ in
/// which (one of the narrative's objects, or an imagined flask, glass, vial, box ...);
/// fitted together, the data shows the flask standing where no named object is.
#[test]
fn the_data_decides_which_vessel_holds_a_fluid() {
    use naivphys::perception::PerceptionKernels;
    use naivphys::perception::emulations::{emulations_from_narrative, explain_emulations};
    use naivphys::perception::fit::FitParams;
    use naivphys::perception::observation::Observation;
    use naivphys::perception::reports::explanation_json;
    let d = dataset();
    let k = ontology();
    let models = dataset_models(&d, &k);
    let flask = models.iter().find(|m| m.class == "flask").unwrap().obj_id;
    let im = d
        .images
        .iter()
        .find(|im| im.scene_id == 3 && im.im_id == 0)
        .unwrap();
    assert!(im.gt.iter().any(|g| g.obj_id == flask));
    let text = d.narratives[&3].replace(
        "A flask is on the table.",
        "A yellow fluid is on the table.",
    );
    assert!(!text.contains("flask"), "{text}");
    let emulations = emulations_from_narrative(&text, &k, &models, 0).unwrap();
    assert!(emulations.len() > 2, "{emulations:#?}");
    let kernels = PerceptionKernels::new(common::gpu());
    let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
    let (ex, _) = explain_emulations(
        (common::gpu(), &kernels),
        &obs,
        &emulations,
        &models,
        &FitParams::default(),
        (3, 0),
    )
    .unwrap();
    let json = explanation_json(&ex, &models, &obs);
    let mut by = ex.emulations.clone();
    by.sort_by(|a, b| b.posterior.total_cmp(&a.posterior));
    eprintln!("{:#?}", &by[..3]);
    assert!(by[0].summary.contains("flask_1 (imagined)"), "{by:#?}");
    assert!(by[0].posterior > 0.5, "{by:#?}");
    let named = ex
        .emulations
        .iter()
        .find(|e| e.summary.contains("(the narrative's)"))
        .unwrap();
    assert!(named.posterior < 0.05 && named.prior > 0.1, "{named:#?}");
    assert_eq!(by.iter().map(|e| e.draws).sum::<usize>(), 32);
    let found = json["found"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["entity"] == "flask_1")
        .unwrap_or_else(|| panic!("{json:#}"));
    assert_eq!(found["obj_id"], flask, "{found:#}");
    assert!(json["not_found"].as_array().unwrap().is_empty(), "{json:#}");
}

/// The belief loop with an observation: the Emulator understands the scene's narrative,
/// imagines it, and explains the image by the emulations of its own context.
#[test]
fn the_emulator_explains_an_observation_of_its_context() {
    use naivphys::emulator::{ObservationInput, StepInput};

    use naivphys::perception::fit::FitParams;
    use naivphys::perception::observation::Observation;

    use naivphys::{Emulator, EmulatorConfig};
    let d = dataset();
    let k = ontology();
    let models = dataset_models(&d, &k);
    let im = d
        .images
        .iter()
        .find(|im| im.scene_id == 0 && im.im_id == 0)
        .unwrap();
    let obs = Observation::load(&im.rgb, im.depth.as_deref(), &im.camera).unwrap();
    let mut e = Emulator::new(&k, EmulatorConfig::default());
    let step = e
        .step(StepInput {
            narrative: Some(&d.narratives[&0]),
            observation: Some(ObservationInput {
                gpu: common::gpu(),
                kernels: &naivphys::perception::PerceptionKernels::new(common::gpu()),
                observation: &obs,
                models: &models,
                fit: FitParams::default(),
            }),
            ..Default::default()
        })
        .unwrap();
    let names: Vec<&str> = step.seconds.iter().map(|x| x.0).collect();
    assert_eq!(
        names,
        [
            "context understanding",
            "imagination",
            "observation explanation"
        ]
    );
    let ex = step.explanation.unwrap();
    let found: Vec<u32> = ex.found.iter().map(|f| models[f.model].obj_id).collect();
    let truth: Vec<u32> = im.gt.iter().map(|g| g.obj_id).collect();
    let right = found.iter().filter(|o| truth.contains(o)).count();
    assert!(right + 1 >= truth.len(), "found {found:?}, truth {truth:?}");
    // Every entity found is one of the context's.
    let g = &e.context().steps[0].graphs[0];
    assert!(
        ex.found.iter().all(|f| g.entity(&f.entity).is_some()),
        "{:?}",
        ex.found
    );
}

#[test]
fn a_models_class_may_be_any_label_of_k_and_an_unknown_word_names_the_nearest() {
    let d = dataset();
    let k = ontology();
    let kb = naivphys::context::Knowledge::new(&k);
    // The dataset's classes as labels only, in other cases, with no IRI.
    let dir = std::env::temp_dir().join(format!("naivphys-labels-{}", std::process::id()));
    copy_models(&d, &dir);
    let mut classes = d.classes.clone().unwrap();
    let expected: Vec<(String, String)> = classes
        .as_object()
        .unwrap()
        .iter()
        .map(|(id, c)| (id.clone(), c["iri"].as_str().unwrap().to_string()))
        .collect();
    for (_, c) in classes.as_object_mut().unwrap().iter_mut() {
        let label = c["class"].as_str().unwrap().to_uppercase();
        c["class"] = label.into();
        c.as_object_mut().unwrap().remove("iri");
    }
    let write = |v: &serde_json::Value| {
        std::fs::write(dir.join("models_classes.json"), v.to_string()).unwrap()
    };
    write(&classes);
    let eval = naivphys::perception::dataset::load_models(&dir).unwrap();
    let models = naivphys::perception::targets::load_object_models(
        &dir,
        &eval,
        &kb,
        naivphys::perception::fit::Rests::FromMesh,
    )
    .unwrap();
    // One model per way it rests: every obj_id is there, by its class.
    let ids: std::collections::BTreeSet<u32> = models.iter().map(|m| m.obj_id).collect();
    assert_eq!(ids.len(), expected.len());
    for m in &models {
        let want = &expected
            .iter()
            .find(|(id, _)| *id == m.obj_id.to_string())
            .unwrap()
            .1;
        assert_eq!(&m.iri, want, "obj {} ({})", m.obj_id, m.class);
    }
    // A local name and an IRI still name their class; a misspelt label is refused with
    // the nearest labels K has.
    assert!(kb.class_of_word("mug").unwrap().ends_with("#Mug"));
    assert!(
        kb.class_of_word(" Large rinse fluid BOTTLE ")
            .unwrap()
            .ends_with("#LargeRinseFluidBottle")
    );
    assert_eq!(
        kb.class_of_word("Mug").unwrap(),
        kb.class_of_word("mug").unwrap()
    );
    let mug = kb.class_of_word("mug").unwrap();
    assert_eq!(kb.class_of_word(&mug).unwrap(), mug);
    let near = kb.class_of_word("mugg").unwrap_err();
    assert!(near.iter().any(|l| l == "mug"), "{near:?}");
    let first = classes.as_object().unwrap().keys().next().unwrap().clone();
    classes[&first]["class"] = "mugg".into();
    write(&classes);
    let e = naivphys::perception::targets::load_object_models(
        &dir,
        &eval,
        &kb,
        naivphys::perception::fit::Rests::FromMesh,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("models_classes.json") && e.contains("'mugg'") && e.contains("'mug'"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 34: a class K lacks is declared in `models_classes.json` by its label and a
/// parent, and K gains it at run time, sized from the mesh; the narrative may then name
/// it. Without a parent, or with a parent K lacks, it is refused with the nearest labels.
#[test]
fn a_class_k_lacks_is_declared_by_label_and_parent_and_sized_from_its_mesh() {
    use naivphys::perception::declared::with_declared_classes;
    let d = dataset();
    let k = ontology();
    let dir = std::env::temp_dir().join(format!("naivphys-declared-{}", std::process::id()));
    copy_models(&d, &dir);
    let mut classes = d.classes.clone().unwrap();
    let write = |v: &serde_json::Value| {
        std::fs::write(dir.join("models_classes.json"), v.to_string()).unwrap()
    };
    // The mug (obj 18) as a "tea mug", a kind of cup K has never heard of.
    classes["18"] = serde_json::json!({"label": "tea mug", "parent": "cup", "material": "ceramic"});
    // And the pump, which rests two ways, as a "garden pump".
    classes["19"] = serde_json::json!({"label": "garden pump", "parent": "pump"});
    write(&classes);
    let eval = naivphys::perception::dataset::load_models(&dir).unwrap();
    let k2 = with_declared_classes(&k, &dir, &eval).unwrap();
    let kb = naivphys::context::Knowledge::new(&k2);
    let iri = kb.class_of_word("Tea mug").unwrap();
    assert!(iri.ends_with("#TeaMug"), "{iri}");
    assert!(kb.is_a(&iri, &kb.class_of_word("cup").unwrap()));
    // Sized from the mesh (+Y up, standing as it rests): its box, 15 % either way.
    let m = &eval[&18];
    let (lo, hi) = m.points.iter().fold(
        (
            glam::DVec3::splat(f64::INFINITY),
            glam::DVec3::splat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let extent = (hi - lo) * 1e-3;
    let (min, _) = kb.triple(&iri, "sizeMinMetres").unwrap();
    let (max, _) = kb.triple(&iri, "sizeMaxMetres").unwrap();
    for a in 0..3 {
        // The heading is free: x and z may swap.
        let e = if a == 1 { extent.y } else { extent[a] };
        let e2 = if a == 1 { extent.y } else { extent[2 - a] };
        let near = |want: f64, got: f64| (want - got).abs() < 2e-3;
        assert!(
            near(0.85 * e, min[a]) || near(0.85 * e2, min[a]),
            "axis {a}: min {} for extent {e}",
            min[a]
        );
        assert!(
            near(1.15 * e, max[a]) || near(1.15 * e2, max[a]),
            "axis {a}: max {}",
            max[a]
        );
    }
    let models = naivphys::perception::targets::load_object_models(
        &dir,
        &eval,
        &kb,
        naivphys::perception::fit::Rests::FromMesh,
    )
    .unwrap();
    assert!(models.iter().any(|m| m.obj_id == 18 && m.iri == iri));
    // Their sizes were measured on these meshes, so they do not choose among their
    // rests: every rest the other rules keep is searched.
    assert!(kb.class_of_word("garden pump").is_ok());
    for id in [18u32, 19] {
        let rests = naivphys::perception::stances::model_rests(
            &eval[&id],
            &Default::default(),
            naivphys::perception::stances::cache_dir().as_deref(),
        )
        .unwrap();
        let all = naivphys::perception::stances::searched_stances(&eval[&id], &rests, None).len();
        assert_eq!(
            models.iter().filter(|m| m.obj_id == id).count(),
            all,
            "obj {id}"
        );
    }
    assert!(models.iter().filter(|m| m.obj_id == 19).count() >= 2);
    // The narrative may name it now.
    let targets = naivphys::perception::targets::targets_from_narrative(
        "The tea mug is on the table.",
        &k2,
        &models,
        0,
    )
    .unwrap();
    let t = targets
        .iter()
        .find(|t| t.class == "tea mug")
        .expect("a target");
    assert!(t.candidates.iter().all(|&c| models[c].obj_id == 18) && !t.candidates.is_empty());
    // No parent: refused, saying what to add; a parent K lacks: refused with its nearest.
    classes["18"] = serde_json::json!({"label": "tea mug"});
    write(&classes);
    let e = with_declared_classes(&k, &dir, &eval)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'tea mug'") && e.contains("\"parent\"") && e.contains("obj_id 18"),
        "{e}"
    );
    classes["18"] = serde_json::json!({"label": "tea mug", "parent": "cupp"});
    write(&classes);
    let e = with_declared_classes(&k, &dir, &eval)
        .unwrap_err()
        .to_string();
    assert!(e.contains("'cupp'") && e.contains("'cup'"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 34: a BOP dataset with no narrative and no camera pose, as BOP ships its test
/// sets: `test_targets_bop19.json` says what to find, the support plane in depth says
/// where up is (within 2 degrees of the true pose's), and `eval` runs end to end; an
/// RGB-only image with no pose is refused saying what is missing.
#[test]
fn eval_runs_with_bop_targets_and_up_from_depth_when_no_narrative_and_no_pose_are_given() {
    use naivphys::perception::commands::{EvalInput, eval_command};
    use naivphys::perception::fit::FitParams;
    use naivphys::perception::gravity::UpSource;
    use naivphys::perception::observation::Observation;
    use naivphys::perception::reframe::{Reframing, reframe_dataset};
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/bop_naivphys");
    let dir = std::env::temp_dir().join(format!("naivphys-bop-task-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let copy = Reframing {
        turn: glam::DMat3::IDENTITY,
        labels_only: false,
    };
    reframe_dataset(&root, &dir, &copy).unwrap();
    // Opaque clutter, transparent, occlusion (depth, no pose) and RGB only (pose kept).
    let kept = [0u32, 3, 6, 9];
    let mut targets = Vec::new();
    for e in std::fs::read_dir(dir.join("test")).unwrap() {
        let scene = e.unwrap().path();
        let id: u32 = scene
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .parse()
            .unwrap();
        if !kept.contains(&id) {
            std::fs::remove_dir_all(&scene).unwrap();
            continue;
        }
        std::fs::remove_file(scene.join("narrative.acdl")).unwrap();
        let read = |f: &str| -> serde_json::Value {
            serde_json::from_str(&std::fs::read_to_string(scene.join(f)).unwrap()).unwrap()
        };
        if scene.join("depth").exists() {
            let mut cams = read("scene_camera.json");
            for (_, c) in cams.as_object_mut().unwrap().iter_mut() {
                let c = c.as_object_mut().unwrap();
                c.remove("cam_R_w2c");
                c.remove("cam_t_w2c");
            }
            std::fs::write(scene.join("scene_camera.json"), cams.to_string()).unwrap();
        }
        let (gt, info) = (read("scene_gt.json"), read("scene_gt_info.json"));
        for (im, instances) in gt.as_object().unwrap() {
            let mut counts = std::collections::BTreeMap::new();
            for (g, i) in instances
                .as_array()
                .unwrap()
                .iter()
                .zip(info[im].as_array().unwrap())
            {
                if i["visib_fract"].as_f64().unwrap() >= 0.1 {
                    *counts.entry(g["obj_id"].as_u64().unwrap()).or_insert(0) += 1;
                }
            }
            for (obj, n) in counts {
                targets.push(serde_json::json!({"scene_id": id, "im_id": im.parse::<u32>().unwrap(), "obj_id": obj, "inst_count": n}));
            }
        }
    }
    std::fs::write(
        dir.join("test_targets_bop19.json"),
        serde_json::Value::from(targets).to_string(),
    )
    .unwrap();
    // Up from depth agrees with the pose the dataset had.
    let given = load_dataset(&root).unwrap();
    let stripped = load_dataset(&dir).unwrap();
    for scene in [0u32, 3, 6] {
        let find = |d: &BopDataset| {
            d.images
                .iter()
                .find(|im| im.scene_id == scene && im.im_id == 0)
                .unwrap()
                .clone()
        };
        let (a, b) = (find(&given), find(&stripped));
        assert!(b.camera.camera_from_world.is_none());
        let truth = Observation::load(&a.rgb, a.depth.as_deref(), &a.camera).unwrap();
        let seen = Observation::load(&b.rgb, b.depth.as_deref(), &b.camera).unwrap();
        assert!(matches!(seen.up, UpSource::FromDepth(_)), "{:?}", seen.up);
        let up = |o: &Observation| {
            o.camera
                .world_from_camera
                .inverse()
                .transform_vector3(glam::Vec3::Y)
        };
        let off = up(&truth).angle_between(up(&seen)).to_degrees();
        assert!(off < 2.0, "scene {scene}: up {off:.2} degrees off");
    }
    let out = dir.join("eval");
    let input = first_images(&dir, &out);
    let (s, metrics) = eval_with_metrics(&input);
    eprintln!("no narrative, no pose: {metrics}");
    assert_eq!(s.images, 4);
    assert!(s.overall.ar >= 0.45, "{metrics}");
    // The same targets from a file outside the dataset (`eval --targets FILE`): the same
    // estimates; with neither the file nor narratives, refused.
    let file = std::env::temp_dir().join(format!("naivphys-targets-{}.json", std::process::id()));
    std::fs::rename(dir.join("test_targets_bop19.json"), &file).unwrap();
    let out3 = dir.join("eval3");
    let estimates = |o: &std::path::Path| {
        let csv = std::fs::read_to_string(o.join("results.csv")).unwrap();
        // Without the time column.
        csv.lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string())
            .collect::<Vec<_>>()
    };
    let from_file = EvalInput {
        targets: Some(&file),
        out: &out3,
        ..input
    };
    eval_command(
        common::gpu(),
        &ontology(),
        &from_file,
        &FitParams::default(),
    )
    .unwrap();
    assert_eq!(estimates(&out3), estimates(&out));
    let e = eval_command(
        common::gpu(),
        &ontology(),
        &EvalInput {
            out: &dir.join("eval4"),
            ..input
        },
        &FitParams::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("no narrative.acdl"), "{e}");
    std::fs::rename(&file, dir.join("test_targets_bop19.json")).unwrap();
    // RGB only and no pose: refused, naming what is missing.
    let cams = dir.join("test/000009/scene_camera.json");
    let mut c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&cams).unwrap()).unwrap();
    for (_, v) in c.as_object_mut().unwrap().iter_mut() {
        v.as_object_mut().unwrap().remove("cam_R_w2c");
        v.as_object_mut().unwrap().remove("cam_t_w2c");
    }
    std::fs::write(&cams, c.to_string()).unwrap();
    let e = match load_dataset(&dir) {
        Err(e) => e.to_string(),
        Ok(_) => {
            let out2 = dir.join("eval2");
            let e = eval_command(
                common::gpu(),
                &ontology(),
                &EvalInput {
                    out: &out2,
                    ..input
                },
                &FitParams::default(),
            )
            .unwrap_err();
            e.to_string()
        }
    };
    assert!(e.contains("no pose") && e.contains("no depth image"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
