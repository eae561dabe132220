//! The `naivphys` command as a user runs it: help, render outputs and their formats, a
//! glTF file written by another tool (trimesh), and clear errors.

mod common;

use common::json_find;
use std::path::PathBuf;
use std::process::Command;

fn naivphys() -> Command {
    Command::new(env!("CARGO_BIN_EXE_naivphys"))
}

/// Runs `cmd` and asserts that it succeeds, showing its standard error otherwise.
fn succeed(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("naivphys-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn every_command_has_help() {
    for args in [
        vec!["--help"],
        vec!["render", "--help"],
        vec!["scenes", "generate", "--help"],
        vec!["demo", "--help"],
        vec!["parse", "--help"],
        vec!["understand", "--help"],
        vec!["bench", "--help"],
        vec!["bench", "hypotheses", "--help"],
        vec!["perceive", "--help"],
        vec!["eval", "--help"],
        vec!["models", "export", "--help"],
        vec!["sensor", "depth", "--help"],
    ] {
        let out = naivphys().args(&args).output().unwrap();
        assert!(out.status.success(), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("Usage"),
            "{args:?}"
        );
    }
}

fn png16(path: &std::path::Path) -> (u32, u32, Vec<u16>) {
    let img = image::open(path).unwrap();
    assert_eq!(
        img.color(),
        image::ColorType::L16,
        "{} must be 16-bit grey",
        path.display()
    );
    let g = img.into_luma16();
    (g.width(), g.height(), g.into_raw())
}

#[test]
fn render_writes_the_six_images_in_their_formats() {
    let out = temp("render");
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/kitchen_tabletop.gltf");
    let status = naivphys()
        .args([
            "render",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--width",
            "96",
            "--height",
            "72",
            "--shading",
            "lambert",
            "--spp",
            "4",
        ])
        .status()
        .unwrap();
    assert!(status.success());
    for f in [
        "rgb.exr",
        "rgb.png",
        "depth.exr",
        "depth.png",
        "instance.png",
        "normal.exr",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let (w, h, depth_mm) = png16(&out.join("depth.png"));
    assert_eq!((w, h), (96, 72));
    let (_, _, depth_m) =
        naivphys::render::image_files::read_exr_channel(&out.join("depth.exr"), "Z").unwrap();
    for (mm, m) in depth_mm.iter().zip(&depth_m) {
        assert_eq!(
            *mm,
            (m * 1000.0).round() as u16,
            "depth.png is depth.exr in millimetres"
        );
    }
    let (_, _, ids) = png16(&out.join("instance.png"));
    let scene_ids: Vec<u16> = (1..=5).collect();
    assert!(ids.iter().all(|i| *i == 0 || scene_ids.contains(i)));
    assert!(
        scene_ids.iter().filter(|i| ids.contains(i)).count() >= 4,
        "most nodes are visible"
    );
    let rgb = image::open(out.join("rgb.png")).unwrap();
    assert_eq!(rgb.color(), image::ColorType::Rgb8);
}

#[test]
fn renders_a_gltf_written_by_trimesh() {
    let dir = temp("trimesh");
    let (glb, expect) = trimesh_glb(&dir);
    let out = dir.join("out");
    let r = naivphys()
        .args([
            "render",
            glb.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (w, _, ids) = png16(&out.join("instance.png"));
    let (_, _, depth) =
        naivphys::render::image_files::read_exr_channel(&out.join("depth.exr"), "Z").unwrap();
    let (_, _, red) =
        naivphys::render::image_files::read_exr_channel(&out.join("rgb.exr"), "R").unwrap();
    for (node, name) in [(1u16, "red_box"), (2u16, "sphere")] {
        let e = &expect[name];
        let (u, v) = (e["u"].as_f64().unwrap(), e["v"].as_f64().unwrap());
        let px = (v.floor() as usize) * w as usize + u.floor() as usize;
        assert_eq!(
            ids[px], node,
            "{name}: the pixel trimesh projects its centre to"
        );
        // The visible surface lies in front of the centre by at most the object's radius.
        let dc = e["depth_centre"].as_f64().unwrap() as f32;
        assert!(
            depth[px] < dc && depth[px] > dc - 0.18,
            "{name}: depth {} vs centre {dc}",
            depth[px]
        );
    }
    let box_px: Vec<f32> = red
        .iter()
        .zip(&ids)
        .filter(|(_, i)| **i == 1)
        .map(|(r, _)| *r)
        .collect();
    assert!(
        box_px.iter().all(|r| (r - 200.0 / 255.0).abs() < 1e-3),
        "unlit box shows its base colour"
    );
}

#[test]
fn bad_input_gives_clear_errors() {
    let out = temp("errors");
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/glass_sphere.gltf");
    let r = naivphys()
        .args([
            "render",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--spp",
            "5",
        ])
        .output()
        .unwrap();
    assert!(!r.status.success());
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        e.contains("--spp 5 is not a square") && e.contains("try 4 or 9"),
        "{e}"
    );
    let r = naivphys()
        .args([
            "render",
            "/nonexistent/scene.gltf",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("/nonexistent/scene.gltf"));
    let r = naivphys()
        .args([
            "render",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--camera",
            "nope",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && e.contains("no camera named 'nope'") && e.contains("camera"),
        "{e}"
    );
    let r = naivphys()
        .args([
            "render",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--background",
            "1,2",
        ])
        .output()
        .unwrap();
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("R,G,B"));
    assert!(!r.status.success() && String::from_utf8_lossy(&r.stderr).contains("three numbers"));
    // Refused before anything runs, each with the reason; exit code 1 or 2, no panic.
    let refused = |args: &[&str], says: &str| {
        let r = naivphys().args(args).output().unwrap();
        let e = String::from_utf8_lossy(&r.stderr);
        assert!(
            matches!(r.status.code(), Some(1 | 2)) && e.contains(says),
            "{args:?}: exit {:?}, {e}",
            r.status.code()
        );
    };
    let o = out.to_str().unwrap();
    let s = scene.to_str().unwrap();
    refused(
        &["render", s, "--out", o, "--background", "nan,0,0"],
        "finite number >= 0",
    );
    refused(&["understand", "--text", "  \n "], "The narrative is empty");
    let latin1 = out.join("latin1.acdl");
    std::fs::write(
        &latin1,
        b"The spoon is in the bowl.\nThe \xff bowl is here.",
    )
    .unwrap();
    refused(
        &["understand", latin1.to_str().unwrap()],
        "latin1.acdl: line 2, column 5 (byte 30): byte 0xff is not UTF-8",
    );
    for (action, says) in [
        ("tilt bowl_1 NaN", "finite number in [-180, 180]"),
        ("wait 1 2 3", "unexpected '2'"),
        (
            "grasp table_1",
            "cannot grasp table_1: a table stands on the floor",
        ),
        (
            "tilt kitchen_1 30",
            "cannot tilt kitchen_1: a kitchen is a room",
        ),
    ] {
        let args = [
            "anticipate",
            "--text",
            "The spoon is in the bowl.",
            "--out",
            o,
        ];
        refused(&[&args[..], &["--action", action]].concat(), says);
    }
}

#[test]
fn parse_prints_triples_and_locates_errors() {
    let out = naivphys()
        .args([
            "parse",
            "--text",
            "The spoon is in the red plastic bowl. The machine looks at the bowl.",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("(spoon, in, bowl)") && text.contains("(machine, looks_at, bowl)"),
        "{text}"
    );
    let out = naivphys()
        .args([
            "parse",
            "--json",
            "--text",
            "The spoon is in the bowl.\nThe spon is on the table.",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success(), "errors give a failing exit status");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["statements"][0]["triples"][0],
        serde_json::json!(["spoon", "in", "bowl"])
    );
    assert_eq!(
        (
            v["errors"][0]["line"].as_u64(),
            v["errors"][0]["column"].as_u64()
        ),
        (Some(2), Some(5))
    );
    // Steps as `understand` takes them; an error's line counts in the whole text.
    let out = naivphys()
        .args([
            "parse",
            "--json",
            "--text",
            "The spoon is in the bowl.\n---\nThe bowl is on the table.\n---\nThe spon is here.",
        ])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["statements"][1]["step"], 1, "{v}");
    assert_eq!(
        v["statements"][1]["triples"][0],
        serde_json::json!(["bowl", "on", "table"])
    );
    assert_eq!(v["errors"][0]["line"], 5, "{v}");
    assert!(
        naivphys()
            .args(["parse", "--help"])
            .output()
            .unwrap()
            .status
            .success()
    );
}

#[test]
fn understand_prints_the_specified_json_and_locates_errors() {
    let dir = temp("understand");
    let file = dir.join("story.acdl");
    std::fs::write(
        &file,
        "The spoon is in the red plastic bowl. The machine looks at the bowl.\n---\nThe spoon is on the table.\n",
    )
    .unwrap();
    let run = |seed: &str| {
        let out = succeed(
            naivphys()
                .args(["understand", "--json", "--samples", "3", "--seed", seed])
                .arg(&file),
        );
        out.stdout
    };
    let a = run("4");
    assert_eq!(a, run("4"), "same seed, same JSON");
    let v: serde_json::Value = serde_json::from_slice(&a).unwrap();
    let steps = v["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 2);
    let g = &steps[0]["graphs"][0];
    assert_eq!(steps[0]["graphs"].as_array().unwrap().len(), 3);
    assert!(g["weight"].as_f64().unwrap() > 0.0);
    let bowl = json_find(&g["entities"], "id", "bowl_1");
    assert_eq!(bowl["class"], "Bowl");
    assert_eq!(bowl["inferred"], false);
    assert_eq!(bowl["properties"]["color"], "Red");
    assert_eq!(bowl["properties"]["material"], "Plastic");
    assert_eq!(bowl["properties"]["size_m"].as_array().unwrap().len(), 3);
    assert!(bowl["properties"]["mass_kg"].as_f64().is_some());
    let rel = |step: &serde_json::Value, s: &str, p: &str, o: &str| {
        step["graphs"][0]["relations"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["subject"] == s && r["predicate"] == p && r["object"] == o)
    };
    assert!(rel(&steps[0], "spoon_1", "in", "bowl_1"));
    assert!(rel(&steps[1], "spoon_1", "on", "table_1"));
    assert!(!rel(&steps[1], "spoon_1", "in", "bowl_1"));
    assert_eq!(g["events"][0]["participants"]["agent"], "robot_1");
    assert_eq!(steps[0]["plausibility"]["verdict"], "plausible");
    // Text output with the explanation; located errors for a bad narrative.
    let out = naivphys()
        .args([
            "understand",
            "--samples",
            "1",
            "--text",
            "The robot is in the fridge.",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("plausibility: implausible") && text.contains("explanation:"),
        "{text}"
    );
    let out = naivphys()
        .args([
            "understand",
            "--text",
            "The spoon is in the bowl.\nThe spon is on the table.",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("line 2, column 5") && err.contains("spoon"),
        "{err}"
    );
    let out = naivphys()
        .args(["understand", "--samples", "0", "--text", "The bowl is red."])
        .output()
        .unwrap();
    assert!(!out.status.success());
}

#[test]
fn imagine_and_anticipate_write_particles_events_and_views() {
    let dir = temp("imagine");
    let text = "The spoon is in the bowl. The bowl is on the table. The robot looks at the bowl.";
    succeed(
        naivphys()
            .args([
                "imagine",
                "--text",
                text,
                "--particles",
                "3",
                "--width",
                "48",
                "--height",
                "36",
                "--out",
            ])
            .arg(&dir),
    );
    for i in 0..3 {
        let gltf = dir.join(format!("particles/particle_{i:03}.gltf"));
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&gltf).unwrap()).unwrap();
        let names: Vec<&str> = v["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|n| n["name"].as_str())
            .collect();
        for id in ["bowl_1", "spoon_1", "table_1", "robot_1", "kitchen_1"] {
            assert!(names.contains(&id), "{id} not in {names:?}");
        }
        assert!(dir.join(format!("views/particle_{i:03}/rgb.png")).exists());
    }
    for f in [
        "belief.png",
        "belief_rgb.png",
        "belief.exr",
        "particles.json",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // A particle file renders with `naivphys render` like any glTF scene.
    let view = dir.join("rendered");
    succeed(
        naivphys()
            .args(["render", "--width", "32", "--height", "24", "--out"])
            .arg(&view)
            .arg(dir.join("particles/particle_000.gltf")),
    );
    assert!(view.join("instance.png").exists());
    // Anticipation: the tilt makes the spoon leave the bowl, with a probability.
    let ev = temp("anticipate");
    succeed(
        naivphys()
            .args([
                "anticipate",
                "--text",
                text,
                "--particles",
                "4",
                "--no-render",
                "--horizon",
                "2",
                "--action",
                "tilt bowl_1 120 for 1 s",
                "--out",
            ])
            .arg(&ev),
    );
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ev.join("events.json")).unwrap()).unwrap();
    let a = v["anticipations"].as_array().unwrap();
    let leave = a
        .iter()
        .find(|x| x["event"] == "leaves_container" && x["subject"] == "spoon_1")
        .expect("spoon leaves the bowl");
    let p = leave["probability"].as_f64().unwrap();
    assert!(p > 0.5 && p <= 1.0, "{p}");
    assert!(leave["text"].as_str().unwrap().contains("p = "));
    // Bad actions are clear errors.
    let out = naivphys()
        .args([
            "anticipate",
            "--text",
            text,
            "--no-render",
            "--action",
            "tilt cup_9 30",
            "--out",
        ])
        .arg(&ev)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cup_9"));
    let out = naivphys()
        .args([
            "anticipate",
            "--text",
            text,
            "--no-render",
            "--action",
            "jump bowl_1",
            "--out",
        ])
        .arg(&ev)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown schema 'jump'"));
    for sub in ["imagine", "anticipate"] {
        assert!(
            naivphys()
                .args([sub, "--help"])
                .output()
                .unwrap()
                .status
                .success()
        );
    }
}

/// A GLB written by trimesh (not by naivphys), for the commands that read scenes, and
/// what trimesh's own camera model says its nodes project to.
fn trimesh_glb(dir: &std::path::Path) -> (PathBuf, serde_json::Value) {
    trimesh_glb_with(dir, &[])
}

/// As [`trimesh_glb`], with the script's extra arguments.
fn trimesh_glb_with(dir: &std::path::Path, extra: &[&str]) -> (PathBuf, serde_json::Value) {
    let glb = dir.join("scene.glb");
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/trimesh_scene.py");
    let python = std::env::var("NAIVPHYS_PYTHON").unwrap_or_else(|_| "python3".into());
    let py = Command::new(&python)
        .arg(&script)
        .arg(&glb)
        .args(extra)
        .output()
        .expect("python3 is needed (make test installs trimesh)");
    assert!(
        py.status.success(),
        "trimesh failed: {}",
        String::from_utf8_lossy(&py.stderr)
    );
    (glb, serde_json::from_slice(&py.stdout).unwrap())
}

#[test]
fn bench_hypotheses_ranks_the_true_pose_first_on_a_trimesh_scene() {
    let dir = temp("bench-hypotheses");
    let (glb, _) = trimesh_glb(&dir);
    for roi in [false, true] {
        let mut cmd = naivphys();
        cmd.args([
            "bench",
            "hypotheses",
            glb.to_str().unwrap(),
            "--node",
            "sphere",
            "--k",
            "48",
            "--width",
            "96",
            "--height",
            "72",
            "--seed",
            "4",
            "--repeats",
            "1",
            "--json",
        ]);
        if roi {
            // The ROI run splats, the full frame rasterises (the default).
            cmd.args(["--roi", "--method", "splat"]);
        }
        let out = succeed(&mut cmd);
        let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for key in ["hypotheses_per_second", "rays_per_second"] {
            assert!(r[key].as_f64().unwrap() > 0.0, "{key}");
        }
        assert_eq!(
            (r["k"].as_u64(), r["width"].as_u64(), r["height"].as_u64()),
            (Some(48), Some(96), Some(72))
        );
        let best = r["best"].as_array().unwrap();
        assert_eq!(best.len(), 5);
        assert_eq!(best[0]["index"], 0, "the true pose scores best: {best:?}");
        assert_eq!(best[0]["rotation_error_deg"].as_f64(), Some(0.0));
        assert!(
            best.windows(2)
                .all(|w| w[0]["score"].as_f64() >= w[1]["score"].as_f64())
        );
        for b in best {
            assert!(b["translation_error_m"].as_f64().unwrap() <= 0.02 + 1e-6);
            assert!(b["rotation_error_deg"].as_f64().unwrap() <= 10.0 + 1e-3);
        }
        let region = r["roi"]["width"].as_u64().unwrap();
        assert_eq!(region < 96, roi, "the ROI crops the frame: {}", r["roi"]);
    }
    let bad = naivphys()
        .args([
            "bench",
            "hypotheses",
            glb.to_str().unwrap(),
            "--node",
            "teapot",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("no node named 'teapot'") && err.contains("sphere"),
        "{err}"
    );
}

#[test]
fn bench_hypotheses_moves_a_group_node_with_the_meshes_below_it() {
    let dir = temp("bench-hypotheses-group");
    let (glb, _) = trimesh_glb_with(&dir, &["--group"]);
    let bench = |node: &str| {
        let out = succeed(naivphys().args([
            "bench",
            "hypotheses",
            glb.to_str().unwrap(),
            "--node",
            node,
            "--k",
            "32",
            "--width",
            "96",
            "--height",
            "72",
            "--repeats",
            "1",
            "--roi",
            "--method",
            "walk",
            "--json",
        ]));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let group = bench("ball_group");
    let mut moved: Vec<&str> = group["moved"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    moved.sort_unstable();
    assert_eq!(
        moved,
        ["ball_cap", "sphere"],
        "the group moves its two meshes"
    );
    assert_eq!(group["best"][0]["index"], 0, "{}", group["best"]);
    let one = bench("sphere");
    assert_eq!(one["moved"], serde_json::json!(["sphere"]));
    let width = |r: &serde_json::Value| r["roi"]["width"].as_u64().unwrap();
    assert!(
        width(&group) > width(&one) + 2,
        "the block beside the sphere makes the group's region wider: {} against {}",
        group["roi"],
        one["roi"]
    );
    let out_of_view = naivphys()
        .args([
            "bench",
            "hypotheses",
            glb.to_str().unwrap(),
            "--node",
            "far_block",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out_of_view.stderr);
    assert!(
        !out_of_view.status.success() && err.contains("'far_block' covers no pixel"),
        "{err}"
    );
}

#[test]
fn models_export_writes_a_bop_models_folder_that_reads_back() {
    use naivphys::perception::bop::{parse_models_info, read_json};
    let dir = temp("models");
    succeed(naivphys().args(["models", "export", dir.to_str().unwrap()]));
    let info_path = dir.join("models_info.json");
    let info = parse_models_info(&read_json(&info_path).unwrap(), &info_path).unwrap();
    let classes = read_json(&dir.join("models_classes.json")).unwrap();
    assert!(info.len() >= 10, "{} models", info.len());
    let mut names = Vec::new();
    for (id, m) in &info {
        let mesh =
            naivphys::scene::ply::read_ply(&dir.join(format!("obj_{id:06}.ply")), 1.0).unwrap();
        // The diameter is the largest vertex distance, in mm, and the box holds the mesh.
        let mut far = 0.0f64;
        for a in &mesh.positions {
            for b in &mesh.positions {
                far = far.max(a.distance(*b) as f64);
            }
        }
        assert!((far - m.diameter).abs() < 1e-3 * m.diameter, "obj {id}");
        assert!(
            m.size.min_element() > 1.0 && m.size.max_element() < 1000.0,
            "obj {id} in mm"
        );
        names.push(
            classes[id.to_string()]["class"]
                .as_str()
                .unwrap()
                .to_string(),
        );
    }
    let find = |name: &str| {
        let id = names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("{name} in {names:?}"))
            + 1;
        (&info[&(id as u32)], &classes[id.to_string()])
    };
    // Revolved glassware is symmetric about its axis; a mug (its handle) and a knife are not.
    let (bottle, bottle_class) = find("large rinse fluid bottle");
    assert_eq!(bottle.symmetries.continuous.len(), 1);
    assert_eq!(bottle_class["material"], "glass");
    assert!(find("mug").0.symmetries.continuous.is_empty());
    assert!(find("knife").0.symmetries.continuous.is_empty());
    // A large bottle is larger than a medium one.
    assert!(bottle.size.y > find("medium rinse fluid bottle").0.size.y);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sensor_depth_turns_geometry_into_a_bop_depth_image() {
    use naivphys::render::image_files::write_exr_channels;
    let dir = temp("sensor");
    std::fs::create_dir_all(&dir).unwrap();
    let (w, h) = (64u32, 48u32);
    let n = (w * h) as usize;
    // Left half glass at 0.8 m in front of a wall at 1.2 m; right half the wall, one row
    // of it seen at a grazing angle.
    let glass = |i: usize| (i % w as usize) < 32;
    let z: Vec<f32> = (0..n).map(|i| if glass(i) { 0.8 } else { 1.2 }).collect();
    let t: Vec<f32> = (0..n).map(|i| glass(i) as u8 as f32).collect();
    let c: Vec<f32> = (0..n)
        .map(|i| if i / w as usize == 10 { 0.05 } else { 1.0 })
        .collect();
    let raw = dir.join("raw.exr");
    write_exr_channels(
        &raw,
        w,
        h,
        vec![("Z", z), ("B", vec![1.2; n]), ("T", t), ("C", c)],
    )
    .unwrap();
    let out = dir.join("depth.png");
    let run = |seed: &str, out: &std::path::Path| {
        succeed(naivphys().args([
            "sensor",
            "depth",
            "--input",
            raw.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--seed",
            seed,
            "--depth-scale",
            "0.5",
        ]));
        image::open(out).unwrap().into_luma16().into_raw()
    };
    let d = run("3", &out);
    assert_eq!(
        d,
        run("3", &dir.join("again.png")),
        "the same seed, the same image"
    );
    // Depth in units of 0.5 mm; the glass returns nothing or the wall behind it.
    let wall: Vec<f64> = (0..n)
        .filter(|&i| !glass(i) && d[i] > 0)
        .map(|i| d[i] as f64 * 0.5)
        .collect();
    let mean = wall.iter().sum::<f64>() / wall.len() as f64;
    assert!((mean - 1200.0).abs() < 2.0, "{mean}");
    let holes = (0..n).filter(|&i| glass(i) && d[i] == 0).count() as f64 / (n / 2) as f64;
    assert!((0.6..0.8).contains(&holes), "{holes}");
    assert!(
        (0..n)
            .filter(|&i| glass(i) && d[i] > 0)
            .all(|i| (d[i] as f64 * 0.5 - 1200.0).abs() < 40.0)
    );
    assert!((32..64).all(|x| d[10 * w as usize + x] == 0), "grazing row");
    let bad = naivphys()
        .args([
            "sensor",
            "depth",
            "--input",
            dir.join("missing.exr").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("missing.exr"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sizes_and_counts_out_of_range_are_refused_with_the_range_or_the_memory() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/glass_sphere.gltf");
    let out = temp("ranges");
    let text = "The spoon is in the red plastic bowl.";
    let scene_s = scene.to_str().unwrap();
    let out_s = out.to_str().unwrap();
    let refused = |args: &[&str], code: i32, says: &str| {
        let o = naivphys().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    };
    // These panicked, exhausted memory or ran for minutes before.
    refused(
        &["understand", "--p", "18446744073709551615", "--text", text],
        2,
        "1..=16",
    );
    refused(
        &["understand", "--samples", "1000000", "--text", text],
        2,
        "1..=1000",
    );
    refused(
        &[
            "imagine",
            "--no-render",
            "--particles",
            "100000",
            "--out",
            out_s,
            "--text",
            text,
        ],
        2,
        "1..=4096",
    );
    refused(
        &[
            "render",
            scene_s,
            "--out",
            out_s,
            "--width",
            "4294967295",
            "--height",
            "1",
        ],
        2,
        "1..=16384",
    );
    refused(
        &["render", scene_s, "--out", out_s, "--spp", "1000000"],
        2,
        "1..=1024",
    );
    refused(
        &[
            "render", scene_s, "--out", out_s, "--width", "16384", "--height", "16384",
        ],
        1,
        "MiB of pixel buffer",
    );
    for horizon in ["inf", "NaN", "-1", "1e9"] {
        let h = format!("--horizon={horizon}");
        refused(
            &[
                "anticipate",
                "--no-render",
                "--out",
                out_s,
                &h,
                "--text",
                text,
            ],
            2,
            "(0, 600]",
        );
    }
    // No Mesa complaint about a missing runtime folder on a machine without a session.
    let o = naivphys()
        .env_remove("XDG_RUNTIME_DIR")
        .args([
            "render", scene_s, "--out", out_s, "--width", "32", "--height", "24",
        ])
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("XDG_RUNTIME_DIR"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::remove_dir_all(&out).ok();
}

/// One scene of the perception test set copied into a dataset folder of its own.
fn one_scene_dataset(name: &str, scene: &str) -> PathBuf {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/bop_naivphys");
    let dir = temp(name);
    let copy = common::copy_files;
    copy(&src.join("models"), &dir.join("models"));
    let s = src.join("test").join(scene);
    copy(&s, &dir.join("test").join(scene));
    for sub in ["rgb", "depth"] {
        if s.join(sub).exists() {
            copy(&s.join(sub), &dir.join("test").join(scene).join(sub));
        }
    }
    dir
}

#[test]
fn perceive_and_eval_write_bop_results_explanations_and_reports() {
    use naivphys::perception::bop::{parse_results_csv, read_json};
    let data = one_scene_dataset("perceive-data", "000002");
    let scene = data.join("test/000002");
    // One image's camera entry, as a robot would write it.
    let cams = read_json(&scene.join("scene_camera.json")).unwrap();
    let camera = temp("perceive-camera").join("scene_camera_entry.json");
    std::fs::write(&camera, serde_json::to_string(&cams["0"]).unwrap()).unwrap();
    let out = temp("perceive-out");
    let args = |out: &std::path::Path| {
        vec![
            "perceive".to_string(),
            "--narrative".into(),
            scene.join("narrative.acdl").to_str().unwrap().into(),
            "--rgb".into(),
            scene.join("rgb/000000.png").to_str().unwrap().into(),
            "--depth".into(),
            scene.join("depth/000000.png").to_str().unwrap().into(),
            "--camera".into(),
            camera.to_str().unwrap().into(),
            "--models".into(),
            data.join("models").to_str().unwrap().into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let printed = succeed(naivphys().args(args(&out)));
    assert!(String::from_utf8_lossy(&printed.stdout).contains("What the robot sees"));
    let csv = out.join("estimates.csv");
    let est = parse_results_csv(&std::fs::read_to_string(&csv).unwrap(), &csv).unwrap();
    let ex = read_json(&out.join("explanation.json")).unwrap();
    let found = ex["found"].as_array().unwrap();
    // The narrative names four objects; each one found is one BOP row with its obj_id.
    assert_eq!(found.len(), est.len());
    assert!(est.len() >= 3, "{ex}");
    for (f, e) in found.iter().zip(&est) {
        assert_eq!(f["obj_id"].as_u64().unwrap() as u32, e.obj_id);
        assert!(e.pose.t.z > 300.0 && e.pose.t.z < 3000.0, "{:?}", e.pose);
        assert!(f["why"].as_str().unwrap().contains("log-likelihood ratio"));
        // Each cue's part adds up to the score the fit found (the explanation's cues
        // are summed on the CPU at full resolution, the fit's score on the GPU).
        let cues = &f["cues"];
        let total: f64 = ["depth", "colour", "appearance", "outline"]
            .iter()
            .map(|k| cues[k].as_f64().unwrap())
            .sum();
        let llr = f["log_likelihood_ratio"].as_f64().unwrap();
        assert!((total - llr).abs() <= 0.01 * llr.abs() + 1.0, "{f}");
        let carried = cues["carried_by"].as_str().unwrap();
        assert!(
            f["why"]
                .as_str()
                .unwrap()
                .contains(&format!("carried by its {carried}")),
            "{f}"
        );
    }
    assert!(ex["support"]["height_m"].as_f64().unwrap() > 0.6);
    assert!(image::open(out.join("overlay.png")).is_ok());
    // The evidence image: where the fitted objects are seen, the data is mostly better
    // explained with them (green) than without (red).
    let evidence = image::open(out.join("evidence.png")).unwrap().to_rgb8();
    let (mut green, mut red) = (0, 0);
    for p in evidence.pixels() {
        let [r, g, b] = p.0;
        green += (g >= 80 && g > 2 * r.max(b)) as usize;
        red += (r >= 80 && r > 2 * g.max(b)) as usize;
    }
    assert!(green > 500 && green > 3 * red, "green {green}, red {red}");
    assert!(
        std::fs::read_to_string(out.join("explanation.md"))
            .unwrap()
            .contains("**")
    );

    // eval over the same scene's first image: the files and a per-condition-free report.
    let eval_out = temp("eval-out");
    let printed = succeed(naivphys().args([
        "eval",
        data.to_str().unwrap(),
        "--out",
        eval_out.to_str().unwrap(),
        "--images-per-scene",
        "1",
    ]));
    assert!(String::from_utf8_lossy(&printed.stdout).contains("overall"));
    let metrics = read_json(&eval_out.join("metrics.json")).unwrap();
    let ar = metrics["overall"]["AR"].as_f64().unwrap();
    assert!(
        (0.0..=1.0).contains(&ar) && metrics["images"] == 1,
        "{metrics}"
    );
    let results = eval_out.join("results.csv");
    assert!(
        !parse_results_csv(&std::fs::read_to_string(&results).unwrap(), &results)
            .unwrap()
            .is_empty()
    );
    let html = std::fs::read_to_string(eval_out.join("report.html")).unwrap();
    assert!(html.contains("overlays/000002_000000.png") && html.contains("AR_MSSD"));
    // Each image's explanation, as perceive writes it: one entry per estimate.
    let ex = read_json(&eval_out.join("explanations/000002_000000.json")).unwrap();
    let rows = parse_results_csv(&std::fs::read_to_string(&results).unwrap(), &results).unwrap();
    assert_eq!(ex["found"].as_array().unwrap().len(), rows.len(), "{ex}");

    // A camera without its pose: up comes from the support plane in depth, and the
    // explanation says so; without depth too, a clear error and nothing written.
    let no_pose = temp("perceive-camera-no-pose").join("entry.json");
    let mut c = cams["0"].clone();
    c.as_object_mut().unwrap().remove("cam_R_w2c");
    c.as_object_mut().unwrap().remove("cam_t_w2c");
    std::fs::write(&no_pose, serde_json::to_string(&c).unwrap()).unwrap();
    let plane_out = temp("perceive-plane").join("out");
    let mut from_depth = args(&plane_out);
    from_depth[8] = no_pose.to_str().unwrap().into();
    succeed(naivphys().args(&from_depth));
    let ex = read_json(&plane_out.join("explanation.json")).unwrap();
    assert!(
        ex["up"]["from"].as_str().unwrap().contains("plane"),
        "{}",
        ex["up"]
    );
    assert!(
        ex["up"]["camera_height_m"].as_f64().unwrap() > 0.3,
        "{}",
        ex["up"]
    );
    let bad_out = temp("perceive-bad").join("out");
    let mut bad = args(&bad_out);
    bad[8] = no_pose.to_str().unwrap().into();
    // No --depth.
    let at = bad.iter().position(|a| a == "--depth").unwrap();
    bad.drain(at..at + 2);
    let r = naivphys().args(&bad).output().unwrap();
    assert!(!r.status.success());
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(
        stderr.contains("cam_R_w2c") && stderr.contains("no depth image"),
        "{stderr}"
    );
    assert!(!bad_out.join("estimates.csv").exists());
    // Models without models_classes.json: the error says what the file must hold.
    let bare = temp("perceive-bare-models");
    std::fs::create_dir_all(&bare).unwrap();
    for e in std::fs::read_dir(data.join("models")).unwrap() {
        let e = e.unwrap();
        if e.file_name() != "models_classes.json" {
            std::fs::copy(e.path(), bare.join(e.file_name())).unwrap();
        }
    }
    let mut bad = args(&bad_out);
    bad[10] = bare.to_str().unwrap().into();
    let r = naivphys().args(&bad).output().unwrap();
    assert!(!r.status.success());
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("models_classes.json"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
}

#[test]
fn a_failed_command_leaves_its_output_folder_as_it_was() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/glass_sphere.gltf");
    let listing = |d: &std::path::Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let render = |out: &std::path::Path| {
        naivphys()
            .args([
                "render",
                scene.to_str().unwrap(),
                "--width",
                "32",
                "--height",
                "24",
                "--force",
                "--out",
            ])
            .arg(out)
            .output()
            .unwrap()
    };
    // A folder where render's depth.png goes: render fails, and none of its files appear.
    let out = temp("half_render");
    std::fs::create_dir_all(out.join("depth.png")).unwrap();
    let r = render(&out);
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        r.status.code() == Some(1) && e.contains("depth.png") && e.contains("in the way"),
        "{e}"
    );
    assert_eq!(listing(&out), vec!["depth.png"]);
    // The same for imagine: no particles/ or particles.json without the views.
    let out = temp("half_imagine");
    std::fs::create_dir_all(out.join("belief.png")).unwrap();
    let r = naivphys()
        .args([
            "imagine",
            "--text",
            "The spoon is in the bowl.",
            "--particles",
            "2",
            "--width",
            "32",
            "--height",
            "24",
            "--force",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        r.status.code() == Some(1) && e.contains("belief.png"),
        "{e}"
    );
    assert_eq!(listing(&out), vec!["belief.png"]);
    // An --out that is a file is named as such.
    let file = temp("out_is_file").join("file");
    std::fs::write(&file, "x").unwrap();
    let r = naivphys()
        .args(["render", scene.to_str().unwrap(), "--out"])
        .arg(&file)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        !r.status.success() && e.contains("is a file, not a folder"),
        "{e}"
    );
    // perceive too: its estimates and explanations appear only when all are written.
    let data = one_scene_dataset("half-perceive-data", "000002");
    let scene_dir = data.join("test/000002");
    let cams = naivphys::perception::bop::read_json(&scene_dir.join("scene_camera.json")).unwrap();
    let camera = temp("half-perceive-camera").join("camera.json");
    std::fs::write(&camera, serde_json::to_string(&cams["0"]).unwrap()).unwrap();
    let out = temp("half_perceive");
    std::fs::create_dir_all(out.join("evidence.png")).unwrap();
    let r = naivphys()
        .arg("perceive")
        .arg("--narrative")
        .arg(scene_dir.join("narrative.acdl"))
        .arg("--rgb")
        .arg(scene_dir.join("rgb/000000.png"))
        .arg("--camera")
        .arg(&camera)
        .arg("--models")
        .arg(data.join("models"))
        .args([
            "--refine-hypotheses",
            "8",
            "--refine-steps",
            "0",
            "--force",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        r.status.code() == Some(1) && e.contains("evidence.png") && e.contains("in the way"),
        "{e}"
    );
    assert_eq!(listing(&out), vec!["evidence.png"]);
    // An empty glTF is named and called empty (was 'failed to fill whole buffer').
    let empty = temp("empty_gltf").join("empty.gltf");
    std::fs::write(&empty, "").unwrap();
    let r = naivphys()
        .arg("render")
        .arg(&empty)
        .arg("--out")
        .arg(temp("empty_gltf_out"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(
        r.status.code() == Some(1) && e.contains("empty.gltf") && e.contains("empty (0 bytes)"),
        "{e}"
    );
    // A forced run that succeeds replaces the earlier run's files.
    let out = temp("rerun");
    for _ in 0..2 {
        let r = render(&out);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    assert_eq!(listing(&out).len(), 6, "{:?}", listing(&out));
}

#[test]
fn output_closed_early_ends_the_command_quietly() {
    // A reader that stops early (`| head`): the command must not panic on the closed
    // pipe. The text is long enough to fill the pipe's buffer before it is read.
    let text = "The spoon is in the bowl. The bowl is on the table. ".repeat(200);
    for args in [
        vec!["understand", "--text", text.as_str()],
        vec!["parse", "--text", text.as_str()],
    ] {
        let mut child = naivphys()
            .args(&args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{}: {stderr}", args[0]);
        assert!(!stderr.contains("panicked"), "{}: {stderr}", args[0]);
    }
}

#[test]
fn earlier_steps_print_only_their_own_explanation_lines() {
    // Every step's graphs repeated every earlier step's lines: the output of a long
    // narrative grew with the square of its steps. By default only the last step keeps
    // the whole history; --full-history gives it to every step.
    let text = "The spoon is in the bowl.\n---\nThe bowl is on the table.\n---\nThe robot looks at the bowl.\n";
    let run = |extra: &[&str]| -> serde_json::Value {
        let out = succeed(
            naivphys()
                .args(["understand", "--json", "--samples", "2", "--text", text])
                .args(extra),
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (short, full) = (run(&[]), run(&["--full-history"]));
    let steps = |v: &serde_json::Value| v["steps"].as_array().unwrap().clone();
    let (s, f) = (steps(&short), steps(&full));
    assert_eq!(s.len(), 3);
    let lines = |g: &serde_json::Value| -> Vec<String> {
        g["explanation"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| l.as_str().unwrap().to_string())
            .collect()
    };
    for t in 0..3 {
        for (gs, gf) in s[t]["graphs"]
            .as_array()
            .unwrap()
            .iter()
            .zip(f[t]["graphs"].as_array().unwrap())
        {
            let (own, whole) = (lines(gs), lines(gf));
            assert!(gf.get("explanation_omitted").is_none());
            let omitted = gs["explanation_omitted"].as_u64().unwrap_or(0) as usize;
            if t == 0 || t == 2 {
                assert_eq!(omitted, 0, "step {t}");
                assert_eq!(own, whole, "step {t}");
            } else {
                // The step's lines are the tail of the whole explanation, from its
                // own "--- t = 1" line on.
                assert!(omitted > 0, "step {t}");
                assert_eq!(own.len() + omitted, whole.len());
                assert_eq!(own[..], whole[omitted..]);
                assert!(own[0].starts_with("--- t = 1"), "{}", own[0]);
            }
            assert_eq!(gs["entities"], gf["entities"]);
        }
    }
    // The text output says what it left out.
    let out = succeed(naivphys().args(["understand", "--samples", "1", "--text", text]));
    let t = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        t.matches("lines of earlier steps left out").count(),
        1,
        "{t}"
    );
}
