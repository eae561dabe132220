//! Nothing lost, nothing misread: the commands as a careless or unlucky user runs them.
//! Outputs never take a user's files, never stay half written, leave no staging folder
//! behind a kill; inputs that are not what they claim (depth images, cameras, PLY
//! headers, models_info.json, datasets, narratives) are refused with the file and what
//! was expected.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn naivphys() -> Command {
    Command::new(env!("CARGO_BIN_EXE_naivphys"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("naivphys-safety-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn listing(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a refusal with exit code 1 or 2 whose message holds every one of `words`.
fn refused(o: &Output, words: &[&str]) {
    let e = stderr(o);
    assert!(
        matches!(o.status.code(), Some(1 | 2)),
        "expected a refusal, got {:?}: {e}",
        o.status
    );
    for w in words {
        assert!(e.contains(w), "'{w}' missing from: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

/// The first image of the project's dataset scene 0: its files and its camera entry.
struct Image {
    dir: PathBuf,
    camera: PathBuf,
}

fn image(name: &str) -> Image {
    let dir = root().join("reference/bop_naivphys/test/000000");
    let cams: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scene_camera.json")).unwrap())
            .unwrap();
    let camera = temp(&format!("{name}-camera")).join("camera.json");
    std::fs::write(&camera, cams["0"].to_string()).unwrap();
    Image { dir, camera }
}

impl Image {
    /// `perceive` of this image with a short refinement (8 hypotheses, no steps).
    fn perceive(&self, narrative: &Path, out: &Path, extra: &[&str]) -> Command {
        let mut args = vec!["--refine-hypotheses", "8", "--refine-steps", "0"];
        args.extend(extra);
        self.perceive_with(narrative, out, &args)
    }

    /// `perceive` of this image with the fit's settings `args`.
    fn perceive_with(&self, narrative: &Path, out: &Path, args: &[&str]) -> Command {
        let mut c = naivphys();
        c.arg("perceive")
            .arg("--narrative")
            .arg(narrative)
            .arg("--rgb")
            .arg(self.dir.join("rgb/000000.png"))
            .arg("--depth")
            .arg(self.dir.join("depth/000000.png"))
            .arg("--camera")
            .arg(&self.camera)
            .args(args)
            .arg("--out")
            .arg(out);
        c
    }
}

#[test]
fn perceive_never_replaces_a_users_models_and_eval_never_writes_into_its_dataset() {
    let im = image("models");
    let out = temp("users-models");
    std::fs::create_dir_all(out.join("models")).unwrap();
    std::fs::write(out.join("models/my_model.ply"), "mine").unwrap();
    let narrative = im.dir.join("narrative.acdl");
    // Not empty: refused, nothing touched.
    let r = im.perceive(&narrative, &out, &[]).output().unwrap();
    refused(&r, &["--out", "models", "--force"]);
    assert_eq!(listing(&out), vec!["models"]);
    // Forced: its files appear beside the user's; the user's models stay, and the
    // project's models it exported for itself are not written there.
    let r = im
        .perceive(&narrative, &out, &["--force"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(
        std::fs::read_to_string(out.join("models/my_model.ply")).unwrap(),
        "mine"
    );
    assert_eq!(listing(&out.join("models")), vec!["my_model.ply"]);
    assert!(out.join("estimates.csv").exists() && out.join("explanation.md").exists());
    assert!(
        !listing(&out).iter().any(|n| n.starts_with('.')),
        "{:?}",
        listing(&out)
    );
    // An output that holds an input is refused, forced or not.
    let data = root().join("reference/bop_naivphys");
    let r = naivphys()
        .arg("eval")
        .arg(&data)
        .arg("--out")
        .arg(&data)
        .arg("--force")
        .output()
        .unwrap();
    refused(&r, &["DATASET", "inside the output folder"]);
    let r = im
        .perceive(&narrative, &im.dir, &["--force"])
        .output()
        .unwrap();
    refused(&r, &["inside the output folder"]);
}

#[test]
fn a_killed_run_leaves_staging_that_the_next_run_removes() {
    let scene = root().join("scenes/glass_sphere.gltf");
    let out = temp("killed");
    let mut child = naivphys()
        .arg("render")
        .arg(&scene)
        .args(["--width", "1024", "--height", "768", "--spp", "64", "--out"])
        .arg(&out)
        .spawn()
        .unwrap();
    let staged = |d: &Path| {
        d.exists()
            && listing(d)
                .iter()
                .any(|n| n.starts_with(naivphys::io::STAGING_PREFIX))
    };
    let start = std::time::Instant::now();
    while !staged(&out) {
        assert!(
            start.elapsed().as_secs() < 120 && child.try_wait().unwrap().is_none(),
            "the render ended before its staging folder was seen"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(staged(&out), "the kill left no staging folder to clean");
    // The next run into the same folder removes the dead run's staging and writes.
    let r = naivphys()
        .arg("render")
        .arg(&scene)
        .args(["--width", "16", "--height", "12", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    let names = listing(&out);
    assert!(!staged(&out), "{names:?}");
    assert_eq!(names.len(), 6, "{names:?}");
}

#[test]
fn models_export_and_scenes_generate_write_all_or_nothing() {
    let dir = temp("export");
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let export = |force: bool| {
        let mut c = naivphys();
        c.args(["models", "export"]).arg(&dir);
        if force {
            c.arg("--force");
        }
        c.output().unwrap()
    };
    refused(&export(false), &["DIR", "notes.txt", "--force"]);
    // A folder where the third model goes: nothing of the export appears.
    std::fs::create_dir_all(dir.join("obj_000003.ply")).unwrap();
    refused(&export(true), &["obj_000003.ply", "in the way"]);
    assert_eq!(listing(&dir), vec!["notes.txt", "obj_000003.ply"]);
    std::fs::remove_dir(dir.join("obj_000003.ply")).unwrap();
    let r = export(true);
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(dir.join("obj_000025.ply").exists() && dir.join("models_info.json").exists());
    let scenes = temp("scenes");
    std::fs::create_dir_all(scenes.join("kitchen_tabletop.gltf")).unwrap();
    let r = naivphys()
        .args(["scenes", "generate", "--force", "--out"])
        .arg(&scenes)
        .output()
        .unwrap();
    refused(&r, &["kitchen_tabletop.gltf", "in the way"]);
    assert_eq!(listing(&scenes), vec!["kitchen_tabletop.gltf"]);
}

/// The obj_id of each class is K's, not its place in a list: `models export` gives the
/// project's dataset (made before two classes were added) the ids it was made with.
#[test]
fn exported_obj_ids_are_the_datasets_for_every_class_it_has() {
    let dir = temp("ids").join("models");
    let r = naivphys()
        .args(["models", "export"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    let read = |p: PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let ours = read(dir.join("models_classes.json"));
    let theirs = read(root().join("reference/bop_naivphys/models/models_classes.json"));
    let by_iri = |v: &serde_json::Value| -> std::collections::BTreeMap<String, String> {
        v.as_object()
            .unwrap()
            .iter()
            .map(|(id, e)| (e["iri"].as_str().unwrap().to_string(), id.clone()))
            .collect()
    };
    let (ours, theirs) = (by_iri(&ours), by_iri(&theirs));
    assert!(theirs.len() >= 20, "{theirs:?}");
    for (iri, id) in &theirs {
        assert_eq!(ours.get(iri), Some(id), "{iri}");
    }
    assert!(
        ours.len() > theirs.len(),
        "the project's newer classes are exported too"
    );
}

/// A dataset of scene 0 of the project's dataset, to be broken by the test.
fn dataset_copy(name: &str) -> PathBuf {
    let src = root().join("reference/bop_naivphys");
    let dir = temp(name);
    let copy_files = common::copy_files;
    copy_files(&src.join("models"), &dir.join("models"));
    let s = src.join("test/000000");
    let d = dir.join("test/000000");
    copy_files(&s, &d);
    for sub in ["rgb", "depth"] {
        copy_files(&s.join(sub), &d.join(sub));
    }
    dir
}

fn eval(data: &Path, name: &str) -> Output {
    naivphys()
        .arg("eval")
        .arg(data)
        .args([
            "--images-per-scene",
            "1",
            "--refine-hypotheses",
            "8",
            "--refine-steps",
            "0",
            "--out",
        ])
        .arg(temp(&format!("{name}-out")).join("out"))
        .output()
        .unwrap()
}

fn edit_json(path: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(path, v.to_string()).unwrap();
}

#[test]
fn an_evaluation_of_nothing_or_of_the_wrong_models_is_an_error_not_a_score() {
    // Ground truth naming a model the dataset lacks.
    let data = dataset_copy("gt-no-model");
    edit_json(&data.join("test/000000/scene_gt.json"), |v| {
        v["0"][0]["obj_id"] = 99.into()
    });
    refused(
        &eval(&data, "gt-no-model"),
        &["scene_gt.json", "obj_id 99", "no model"],
    );
    // No images.
    let data = dataset_copy("no-images");
    std::fs::write(data.join("test/000000/scene_camera.json"), "{}").unwrap();
    refused(
        &eval(&data, "no-images"),
        &["scene_camera.json", "no images"],
    );
    // No targets.
    let data = dataset_copy("no-targets");
    edit_json(&data.join("test/000000/scene_gt.json"), |v| {
        for (_, list) in v.as_object_mut().unwrap() {
            *list = serde_json::json!([]);
        }
    });
    refused(&eval(&data, "no-targets"), &["nothing to evaluate"]);
    // conditions.json as an array.
    let data = dataset_copy("conditions-array");
    std::fs::write(data.join("conditions.json"), r#"["transparent"]"#).unwrap();
    refused(
        &eval(&data, "conditions-array"),
        &["conditions.json", "expected an object"],
    );
    // A narrative that is not UTF-8 is named as such (it was "no narrative.acdl").
    let data = dataset_copy("latin1");
    std::fs::write(
        data.join("test/000000/narrative.acdl"),
        b"A cup is on the caf\xe9 table.",
    )
    .unwrap();
    refused(
        &eval(&data, "latin1"),
        &["narrative.acdl", "not UTF-8", "line 1"],
    );
    // The project's models used for a dataset whose own do not say their classes must be
    // its models: two swapped are an error (was AR 0.75 -> 0.50).
    let data = dataset_copy("swapped");
    std::fs::remove_file(data.join("models/models_classes.json")).unwrap();
    let m = data.join("models");
    std::fs::rename(m.join("obj_000002.ply"), m.join("tmp.ply")).unwrap();
    std::fs::rename(m.join("obj_000003.ply"), m.join("obj_000002.ply")).unwrap();
    std::fs::rename(m.join("tmp.ply"), m.join("obj_000003.ply")).unwrap();
    edit_json(&m.join("models_info.json"), |v| {
        let two = v["2"].clone();
        v["2"] = v["3"].clone();
        v["3"] = two;
    });
    refused(
        &eval(&data, "swapped"),
        &["models_classes.json", "obj_id 2", "--models"],
    );
    // A class IRI that K does not know.
    let data = dataset_copy("iri");
    edit_json(&data.join("models/models_classes.json"), |v| {
        v["2"]["iri"] = "http://example.org/NoSuchBowl".into()
    });
    refused(
        &eval(&data, "iri"),
        &[
            "models_classes.json",
            "obj_id 2",
            "NoSuchBowl",
            "no class of K",
        ],
    );
    // Models past the triangle bound (raisable), or in no unit an object has.
    let data = dataset_copy("triangles");
    let r = naivphys()
        .arg("eval")
        .arg(&data)
        .args(["--max-model-triangles", "10", "--out"])
        .arg(temp("triangles-out").join("out"))
        .output()
        .unwrap();
    refused(
        &r,
        &["obj_000001.ply", "triangles", "--max-model-triangles"],
    );
    let data = dataset_copy("huge");
    std::fs::write(
        data.join("models/obj_000001.ply"),
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1e30 0 0\n0 1 0\n3 0 1 2\n",
    )
    .unwrap();
    refused(
        &eval(&data, "huge"),
        &["obj_000001.ply", "spans", "millimetres"],
    );
}

#[test]
fn images_and_cameras_that_are_not_what_they_claim_are_refused() {
    let im = image("inputs");
    let narrative = im.dir.join("narrative.acdl");
    let out = temp("inputs-out").join("out");
    // The colour image given as depth.
    let c = im.perceive(&narrative, &out, &[]);
    let args: Vec<_> = c.get_args().map(|a| a.to_owned()).collect();
    let depth_at = args.iter().position(|a| a == "--depth").unwrap() + 1;
    let mut args2 = args.clone();
    args2[depth_at] = im.dir.join("rgb/000000.png").into_os_string();
    let r = naivphys().args(&args2).output().unwrap();
    refused(&r, &["000000.png", "16-bit greyscale", "colour image"]);
    // The depth image given as colour.
    let rgb_at = args.iter().position(|a| a == "--rgb").unwrap() + 1;
    let mut args3 = args.clone();
    args3[rgb_at] = im.dir.join("depth/000000.png").into_os_string();
    let r = naivphys().args(&args3).output().unwrap();
    refused(&r, &["greyscale", "depth image"]);
    // A whole scene_camera.json: which image's camera is this?
    let cam_at = args.iter().position(|a| a == "--camera").unwrap() + 1;
    let mut args4 = args.clone();
    args4[cam_at] = im.dir.join("scene_camera.json").into_os_string();
    let r = naivphys().args(&args4).output().unwrap();
    refused(&r, &["scene_camera.json", "--image-id", "0, 1, 2, 3"]);
    args4.insert(1, "--image-id".into());
    args4.insert(2, "7".into());
    let r = naivphys().args(&args4).output().unwrap();
    refused(&r, &["no entry for --image-id 7"]);
    // Cameras outside physical ranges.
    let cam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&im.camera).unwrap()).unwrap();
    for (key, index, value, words) in [
        ("cam_K", Some(1), 5.0, vec!["skew"]),
        ("cam_K", Some(8), 2.0, vec!["pinhole form"]),
        ("cam_K", Some(0), 1e300, vec!["focal lengths"]),
        ("cam_K", Some(4), 1e-300, vec!["focal lengths"]),
        ("cam_K", Some(2), 5000.0, vec!["principal point", "outside"]),
        ("depth_scale", None, 1e300, vec!["depth_scale"]),
        ("cam_t_w2c", Some(2), 1e30, vec!["cam_t_w2c"]),
    ] {
        let mut c = cam.clone();
        match index {
            Some(i) => c[key][i] = value.into(),
            None => c[key] = value.into(),
        }
        std::fs::write(&im.camera, c.to_string()).unwrap();
        let r = naivphys().args(&args).output().unwrap();
        let mut w = vec!["camera.json"];
        if key == "cam_K" && index == Some(2) {
            w = vec!["000000.png"];
        }
        w.extend(words);
        refused(&r, &w);
    }
    std::fs::write(&im.camera, cam.to_string()).unwrap();
    assert!(!out.exists(), "no refusal may create its output folder");
}

#[test]
fn narratives_that_say_nothing_and_durations_out_of_range_are_named() {
    for text in [".", ", , , , ,", "", "---"] {
        for cmd in ["parse", "understand"] {
            let r = naivphys()
                .args([cmd, &format!("--text={text}")])
                .output()
                .unwrap();
            refused(&r, &["nothing to understand"]);
        }
        let r = naivphys()
            .args(["imagine", "--no-render", &format!("--text={text}"), "--out"])
            .arg(temp("say-nothing").join("out"))
            .output()
            .unwrap();
        refused(&r, &["nothing to understand"]);
    }
    let r = naivphys()
        .args([
            "anticipate",
            "--no-render",
            "--text",
            "The spoon is in the bowl.",
            "--action",
            "tilt bowl_1 55 for 1e9 s",
            "--out",
        ])
        .arg(temp("1e9").join("out"))
        .output()
        .unwrap();
    refused(&r, &["(0, 600]", "1000000000 s"]);
}

#[test]
fn the_hypothesis_bench_refuses_counts_it_cannot_hold() {
    let scene = root().join("scenes/kitchen_tabletop.gltf");
    let bench = |extra: &[&str]| {
        naivphys()
            .args(["bench", "hypotheses"])
            .arg(&scene)
            .args(["--node", "mug", "--width", "64", "--height", "48"])
            .args(extra)
            .output()
            .unwrap()
    };
    refused(&bench(&["--k", "18446744073709551615"]), &["--k"]);
    refused(&bench(&["--k", "0"]), &["--k"]);
    refused(&bench(&["--repeats", "0"]), &["--repeats"]);
    refused(&bench(&["--repeats", "1000000000"]), &["--repeats"]);
    refused(
        &bench(&["--k", "1000000", "--repeats", "1"]),
        &["--k 1000000", "MiB", "--max-memory-mib"],
    );
    refused(
        &bench(&["--k", "4096", "--max-memory-mib", "1"]),
        &["MiB of device memory"],
    );
}

/// wgpu's out-of-memory and validation errors come back as errors, not panics.
#[test]
fn a_buffer_too_large_for_the_device_is_an_error() {
    let gpu = naivphys::render::GpuContext::new().unwrap();
    let too_big = gpu.limits.max_buffer_size.saturating_add(1 << 20);
    let r: Result<(), naivphys::render::gpu::GpuError> =
        gpu.catching_errors("allocate a test buffer", || {
            let _b = gpu.buffer("too big", too_big, wgpu::BufferUsages::STORAGE);
            Ok(())
        });
    let e = r.unwrap_err().to_string();
    assert!(e.contains("allocate a test buffer"), "{e}");
    let ok: Result<u32, naivphys::render::gpu::GpuError> =
        gpu.catching_errors("allocate a small one", || {
            let _b = gpu.buffer("small", 1024, wgpu::BufferUsages::STORAGE);
            Ok(7)
        });
    assert_eq!(ok.unwrap(), 7);
}

/// A binary run outside the checkout reads the K built into it; one run in a folder
/// with its own `ontology/naivphys.ofn` reads that one.
#[test]
fn the_default_ontology_is_built_in_or_the_working_directorys() {
    let elsewhere = temp("no-k");
    let r = naivphys()
        .current_dir(&elsewhere)
        .args(["parse", "--text", "The mug is on the table."])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    assert!(String::from_utf8_lossy(&r.stdout).contains("(mug, on, table)"));
    let local = temp("own-k");
    std::fs::create_dir_all(local.join("ontology")).unwrap();
    for e in std::fs::read_dir(root().join("ontology")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), local.join("ontology").join(e.file_name())).unwrap();
    }
    // The local K calls a mug a "tankard" too.
    let core = local.join("ontology/naivphys-core.ofn");
    let text = std::fs::read_to_string(&core).unwrap();
    let i = text.rfind(')').unwrap();
    std::fs::write(
        &core,
        format!(
            "{}AnnotationAssertion(skos:altLabel np:Mug \"tankard\")\n)",
            &text[..i]
        ),
    )
    .unwrap();
    let parse = |dir: &Path| {
        naivphys()
            .current_dir(dir)
            .args(["parse", "--text", "The tankard is on the table."])
            .output()
            .unwrap()
    };
    assert!(parse(&local).status.success(), "{}", stderr(&parse(&local)));
    assert!(!parse(&elsewhere).status.success());
    let k = naivphys::ontology::WorldOntology::embedded().unwrap();
    let file = naivphys::ontology::WorldOntology::load(&root().join("ontology/naivphys.ofn"), &[])
        .unwrap();
    assert_eq!(k.axioms(), file.axioms());
}

/// "A fork is on the table." of an image with no fork: the best place for a fork is a
/// sliver of the (unmentioned) bowl, which nothing found explains as a whole; the fork is
/// not found, and the reason says so. The image's own narrative still finds its objects.
#[test]
fn an_object_the_image_does_not_show_is_not_found_in_a_sliver_of_another() {
    let im = image("fork");
    let dir = temp("fork");
    let fork = dir.join("fork.acdl");
    std::fs::write(&fork, "A fork is on the table.").unwrap();
    let read = |out: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join("explanation.json")).unwrap())
            .unwrap()
    };
    let out = dir.join("out");
    let r = im.perceive(&fork, &out, &[]).output().unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    let ex = read(&out);
    assert_eq!(ex["found"].as_array().unwrap().len(), 0, "{ex}");
    let why = ex["not_found"][0]["reason"].as_str().unwrap();
    assert!(why.contains("larger than a fork"), "{why}");
    let out = dir.join("own");
    let r = im
        .perceive_with(&im.dir.join("narrative.acdl"), &out, &[])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    let own = read(&out);
    let found: Vec<&str> = own["found"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["class"].as_str().unwrap())
        .collect();
    for class in ["bowl", "cup", "carton"] {
        assert!(found.contains(&class), "{found:?}");
    }
}

/// The image of scene 0 at four times its size (1280x960, pixels repeated, the
/// intrinsics scaled), in `dir`: returns its RGB, depth and camera.
fn image_four_times_larger(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let src = root().join("reference/bop_naivphys/test/000000");
    let big = |name: &str| -> PathBuf {
        let img = image::open(src.join(name).join("000000.png")).unwrap();
        let (w, h) = (img.width() * 4, img.height() * 4);
        let out = dir.join(format!("{name}.png"));
        img.resize_exact(w, h, image::imageops::FilterType::Nearest)
            .save(&out)
            .unwrap();
        out
    };
    let cams: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(src.join("scene_camera.json")).unwrap())
            .unwrap();
    let mut cam = cams["0"].clone();
    let k: Vec<f64> = cam["cam_K"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // BOP's pixel centres at integers: c' = 4 (c + 0.5) - 0.5.
    cam["cam_K"] = serde_json::json!([
        4.0 * k[0],
        0.0,
        4.0 * k[2] + 1.5,
        0.0,
        4.0 * k[4],
        4.0 * k[5] + 1.5,
        0.0,
        0.0,
        1.0
    ]);
    let camera = dir.join("camera.json");
    std::fs::write(&camera, cam.to_string()).unwrap();
    (big("rgb"), big("depth"), camera)
}

#[test]
fn long_work_is_estimated_and_refused_past_a_bound_the_user_can_raise() {
    let im = image("budget");
    let dir = temp("budget");
    let narrative = im.dir.join("narrative.acdl");
    let out = dir.join("out");
    let r = im
        .perceive(&narrative, &out, &["--max-seconds", "0.001"])
        .output()
        .unwrap();
    refused(
        &r,
        &[
            "the fit of this image would take about",
            "hypotheses",
            "measured here",
            "--max-seconds 0.001",
        ],
    );
    assert!(
        !out.exists() || listing(&out).is_empty(),
        "{:?}",
        listing(&out)
    );
    let r = im
        .perceive(&narrative, &out, &["--max-memory-mib", "1"])
        .output()
        .unwrap();
    refused(&r, &["would need about", "scorers", "--max-memory-mib 1"]);
    let r = im
        .perceive(&narrative, &out, &["--max-seconds", "0"])
        .output()
        .unwrap();
    refused(&r, &["--max-seconds", "positive"]);
    let r = im
        .perceive(
            &narrative,
            &out,
            &["--max-seconds", "600", "--max-memory-mib", "4096"],
        )
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    // A large image: its evidence is measured small and refused before it is computed.
    let (rgb, depth, camera) = image_four_times_larger(&dir);
    let r = naivphys()
        .arg("perceive")
        .arg("--narrative")
        .arg(&narrative)
        .args([
            &"--rgb".into(),
            &rgb,
            &"--depth".into(),
            &depth,
            &"--camera".into(),
            &camera,
        ])
        .args(["--max-seconds", "0.5", "--out"])
        .arg(dir.join("big"))
        .output()
        .unwrap();
    refused(
        &r,
        &[
            "the figure-ground evidence of this image",
            "extrapolated to 1280x960",
            "--max-seconds 0.5",
        ],
    );
    let r = naivphys()
        .args([
            "demo",
            "--particles",
            "2",
            "--max-seconds",
            "0.001",
            "--out",
        ])
        .arg(dir.join("demo"))
        .output()
        .unwrap();
    refused(
        &r,
        &[
            "rendering the particles' views would take about",
            "one view at one sample took",
        ],
    );
    assert!(!dir.join("demo").exists() || listing(&dir.join("demo")).is_empty());
}
