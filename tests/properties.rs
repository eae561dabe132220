//! Property tests: generated narratives and mutated glTF files never panic; what is
//! refused is refused with an error that names the place (line and column, or the file),
//! and what is accepted is sane; a failing `render` leaves its `--out` as it was.

use naivphys::context::{UnderstandingParams, understand_context};
use naivphys::ontology::WorldOntology;
use naivphys::scene::gltf_load::load_gltf;
use proptest::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn k() -> &'static WorldOntology {
    // WorldOntology is not Sync (horned-owl's Rc): one per test thread, loaded once.
    thread_local! {
        static K: &'static WorldOntology = Box::leak(Box::new({
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("ontology/naivphys.ofn");
            WorldOntology::load(&path, &[]).expect("the project ontology loads")
        }));
    }
    K.with(|k| *k)
}

/// A fixed seed (the same cases on every run, as everything random here); more cases
/// with `NAIVPHYS_PROPTEST_CASES`.
fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(
            std::env::var("NAIVPHYS_PROPTEST_SEED")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(20261217),
        ),
        ..ProptestConfig::default()
    }
}

fn cases(default: u32) -> u32 {
    std::env::var("NAIVPHYS_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("naivphys-prop-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Words a narrative is made of, valid and not: the grammar's, K's nouns, numbers at
/// the edges, the step separator, stray punctuation and characters.
const WORDS: &[&str] = &[
    "The", "the", "a", "A", "an", "spoon", "bowl", "red", "plastic", "glass", "bottle", "table",
    "robot", "kitchen", "fridge", "cup", "mug", "milk", "is", "are", "in", "on", "near", "far",
    "from", "left", "right", "to", "of", "behind", "front", "looks", "at", "holds", "and", "this",
    "it", "large", "200", "g", "1e309", "-3", "0", "cm", ".", ",", "---", "\n", "\"", "?", "!",
    ";", "é", "\u{0}", "ß", "🙂", "rinse", "fluid", "yellow",
];

fn narrative() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(WORDS), 0..40).prop_map(|w| w.join(" "))
}

/// A replacement for one value of a glTF document.
fn odd_value(k: u8) -> Value {
    match k % 12 {
        0 => Value::from(-1),
        1 => Value::from(0),
        2 => Value::from(1e39),
        3 => Value::from(-1e39),
        4 => Value::from(4_294_967_296u64),
        5 => Value::from(0.5),
        6 => Value::from("x"),
        7 => Value::Null,
        8 => Value::Array(vec![]),
        9 => serde_json::json!({}),
        10 => Value::from(true),
        _ => Value::from(3),
    }
}

/// The paths to every value of `v` except the data URIs (whose mutation is only a
/// base64 error).
fn leaves(v: &Value, at: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (key, x) in m {
                if key == "uri" {
                    continue;
                }
                at.push(key.clone());
                out.push(at.clone());
                leaves(x, at, out);
                at.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                at.push(i.to_string());
                out.push(at.clone());
                leaves(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn at_mut<'v>(v: &'v mut Value, path: &[String]) -> Option<&'v mut Value> {
    let mut cur = v;
    for p in path {
        cur = match cur {
            Value::Object(m) => m.get_mut(p)?,
            Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// The document with one value replaced (or removed, `remove`), picked by `pick`.
fn mutated(doc: &Value, pick: usize, with: u8, remove: bool) -> Value {
    let mut all = Vec::new();
    leaves(doc, &mut Vec::new(), &mut all);
    let path = &all[pick % all.len()];
    let mut out = doc.clone();
    if remove {
        let (last, parent) = path.split_last().expect("a path has a last key");
        match at_mut(&mut out, parent) {
            Some(Value::Object(m)) => {
                m.remove(last);
            }
            Some(Value::Array(a)) => {
                let i: usize = last.parse().expect("an array index");
                a.remove(i);
            }
            _ => {}
        }
    } else if let Some(slot) = at_mut(&mut out, path) {
        *slot = odd_value(with);
    }
    out
}

fn small_scene() -> &'static Value {
    static DOC: OnceLock<Value> = OnceLock::new();
    DOC.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/glass_sphere.gltf");
        serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
    })
}

proptest! {
    #![proptest_config(config(cases(256)))]

    #[test]
    fn a_generated_narrative_is_understood_or_refused_at_a_place(text in narrative()) {
        let params = UnderstandingParams { samples: 2, max_graphs: 16, carried: 4, ..Default::default() };
        match understand_context(&text, k(), params) {
            Ok(cu) => {
                for step in &cu.steps {
                    // The M graphs are draws (a leaf may come twice): their distinct
                    // leaves' weights are probabilities that sum to at most 1.
                    let mut distinct = std::collections::BTreeMap::new();
                    for g in &step.graphs {
                        prop_assert!(g.weight.is_finite() && (0.0..=1.0 + 1e-9).contains(&g.weight),
                            "weight {} for {text:?}", g.weight);
                        distinct.insert(g.content_key(), g.weight);
                    }
                    let total: f64 = distinct.values().sum();
                    prop_assert!(total <= 1.0 + 1e-6, "distinct leaves weigh {total} for {text:?}");
                }
            }
            Err(diagnostics) => {
                prop_assert!(!diagnostics.is_empty(), "an error with no diagnostic for {text:?}");
                let lines = text.split('\n').count();
                for d in &diagnostics {
                    prop_assert!(d.line >= 1 && d.line <= lines && d.column >= 1,
                        "diagnostic at {}:{} outside {lines} lines of {text:?}", d.line, d.column);
                    prop_assert!(!d.message.is_empty());
                }
            }
        }
    }

    #[test]
    fn a_mutated_gltf_loads_sane_or_is_refused_naming_the_file(
        pick in any::<usize>(), with in any::<u8>(), remove in any::<bool>()
    ) {
        let dir = temp("gltf");
        let path = dir.join(format!("m{pick}_{with}_{remove}.gltf"));
        let doc = mutated(small_scene(), pick, with, remove);
        std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
        let result = load_gltf(&path);
        let _ = std::fs::remove_file(&path);
        match result {
            Ok(scene) => {
                for m in &scene.meshes {
                    prop_assert!(m.positions.iter().all(|p| p.is_finite()), "non-finite positions accepted");
                    let n = m.positions.len() as u32;
                    prop_assert!(m.triangles.iter().flatten().all(|&i| i < n), "an index past the positions accepted");
                }
                for i in &scene.instances {
                    prop_assert!(i.mesh < scene.meshes.len() && i.material < scene.materials.len());
                    prop_assert!(i.world_from_object.is_finite());
                }
            }
            Err(e) => {
                let text = e.to_string();
                prop_assert!(text.starts_with(&path.display().to_string()), "error without the file: {text}");
                prop_assert!(text.len() > path.display().to_string().len() + 4, "error without a reason: {text}");
            }
        }
    }

    #[test]
    fn a_truncated_gltf_is_refused_naming_the_file(cut in 0.0f64..1.0) {
        let dir = temp("cut");
        let bytes = serde_json::to_vec(small_scene()).unwrap();
        let n = (cut * bytes.len() as f64) as usize;
        let path = dir.join(format!("cut{n}.gltf"));
        std::fs::write(&path, &bytes[..n]).unwrap();
        let result = load_gltf(&path);
        let _ = std::fs::remove_file(&path);
        let e = result.err().map(|e| e.to_string());
        prop_assert!(e.as_ref().is_some_and(|t| t.starts_with(&path.display().to_string())),
            "a cut at byte {n} of {}: {e:?}", bytes.len());
    }
}

proptest! {
    #![proptest_config(config(cases(12)))]

    /// Through the command: a mutated scene renders all six files or fails with exit 1 and
    /// leaves `--out` as it was (here: absent); never a panic.
    #[test]
    fn render_of_a_mutated_gltf_writes_all_or_nothing(
        pick in any::<usize>(), with in any::<u8>(), remove in any::<bool>()
    ) {
        let dir = temp("render");
        let path = dir.join("scene.gltf");
        let out = dir.join(format!("out_{pick}_{with}_{remove}"));
        let _ = std::fs::remove_dir_all(&out);
        std::fs::write(&path, serde_json::to_vec(&mutated(small_scene(), pick, with, remove)).unwrap()).unwrap();
        let run = std::process::Command::new(env!("CARGO_BIN_EXE_naivphys"))
            .args(["render", path.to_str().unwrap(), "--width", "24", "--height", "16", "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        let code = run.status.code();
        let stderr = String::from_utf8_lossy(&run.stderr);
        prop_assert!(code == Some(0) || code == Some(1), "exit {code:?}: {stderr}");
        if code == Some(0) {
            let mut names: Vec<String> = std::fs::read_dir(&out).unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
            names.sort();
            prop_assert_eq!(names.len(), 6, "{:?}", names);
        } else {
            prop_assert!(!out.exists(), "a failed render left {}", out.display());
            prop_assert!(stderr.contains("scene.gltf") || stderr.contains("camera") || stderr.contains("GPU"),
                "an error that names neither the file nor the camera: {stderr}");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// One change to a graph's entities or relations, as the passes make them.
#[derive(Clone, Debug)]
enum Change {
    Relate(u8, u8, u8),
    Remove(u8),
    RetainWithout(u8),
    Resubject(u8, u8),
    AddEntity,
    DropEntity(u8),
    RenameEntity(u8),
    Fork,
}

fn change() -> impl Strategy<Value = Change> {
    prop_oneof![
        4 => (0u8..6, 0u8..4, 0u8..6).prop_map(|(a, p, b)| Change::Relate(a, p, b)),
        1 => any::<u8>().prop_map(Change::Remove),
        1 => (0u8..6).prop_map(Change::RetainWithout),
        1 => (any::<u8>(), 0u8..6).prop_map(|(i, a)| Change::Resubject(i, a)),
        2 => Just(Change::AddEntity),
        1 => any::<u8>().prop_map(Change::DropEntity),
        1 => any::<u8>().prop_map(Change::RenameEntity),
        1 => Just(Change::Fork),
    ]
}

const PREDICATES: [naivphys::context::Predicate; 4] = [
    naivphys::context::Predicate::In,
    naivphys::context::Predicate::On,
    naivphys::context::Predicate::LeftOf,
    naivphys::context::Predicate::Near,
];

fn apply(g: &mut naivphys::context::SceneGraph, c: &Change, fresh: &mut usize) {
    use naivphys::context::graph::Relation;
    let id = |a: u8| format!("e{a}");
    match *c {
        Change::Relate(a, p, b) => g.relations.push(
            Relation {
                subject: id(a),
                predicate: PREDICATES[p as usize],
                object: id(b),
                degree: Some(1.0),
                inferred: true,
                frame: None,
                statement: None,
                why: String::new(),
            }
            .into(),
        ),
        Change::Remove(i) if !g.relations.is_empty() => {
            g.relations.remove(i as usize % g.relations.len());
        }
        Change::RetainWithout(a) => g.relations.retain(|r| r.subject != id(a)),
        Change::Resubject(i, a) if !g.relations.is_empty() => {
            let n = i as usize % g.relations.len();
            g.relations
                .iter_mut()
                .nth(n)
                .expect("in range")
                .make_mut()
                .subject = id(a);
        }
        Change::AddEntity => {
            g.add_inferred("http://example.org/test#Thing", String::new());
        }
        Change::DropEntity(i) if !g.entities.is_empty() => {
            let gone = g.entities[i as usize % g.entities.len()].id.clone();
            g.entities.retain(|e| e.id != gone);
        }
        Change::RenameEntity(i) if !g.entities.is_empty() => {
            *fresh += 1;
            let n = i as usize % g.entities.len();
            g.entity_at_mut(n).id = format!("renamed_{fresh}");
        }
        _ => {}
    }
}

/// What the indexed lookups answer equals what a scan of the lists finds.
fn answers_as_scanned(g: &naivphys::context::SceneGraph) -> Result<(), TestCaseError> {
    for a in 0..6 {
        let x = format!("e{a}");
        let scanned = g
            .relations
            .iter()
            .find(|r| r.subject == x && r.predicate.is_placement())
            .map(|r| r.as_ptr());
        let looked_up = g.placement(&x).map(|r| r as *const _);
        prop_assert_eq!(looked_up, scanned, "placement of {}", x);
        for p in PREDICATES {
            for b in 0..6 {
                let y = format!("e{b}");
                let scanned = g
                    .relations
                    .iter()
                    .any(|r| r.subject == x && r.predicate == p && r.object == y);
                prop_assert_eq!(g.holds(&x, p, &y), scanned, "{} {:?} {}", x, p, y);
            }
        }
    }
    for e in &g.entities {
        let scanned = g.entities.iter().find(|x| x.id == e.id).map(|x| x.as_ptr());
        prop_assert_eq!(
            g.entity(&e.id).map(|x| x as *const _),
            scanned,
            "entity {}",
            e.id
        );
    }
    prop_assert!(g.entity("nobody").is_none());
    Ok(())
}

proptest! {
    #![proptest_config(config(cases(256)))]

    /// The id and subject indexes a graph keeps beside its lists stay true through any
    /// order of the changes the passes make, also between graphs cloned from one another
    /// (which share an index until one changes).
    #[test]
    fn a_graphs_indexes_answer_as_a_scan_of_its_lists(changes in prop::collection::vec(change(), 1..120)) {
        let mut graphs = vec![naivphys::context::SceneGraph::default()];
        let mut fresh = 0;
        for (k, c) in changes.iter().enumerate() {
            if let Change::Fork = c {
                let copy = graphs[k % graphs.len()].clone();
                graphs.push(copy);
                continue;
            }
            let n = graphs.len();
            apply(&mut graphs[k % n], c, &mut fresh);
            // Enough questions to cross from scanning to the index.
            for _ in 0..3 {
                for g in &graphs {
                    answers_as_scanned(g)?;
                }
            }
        }
    }
}

/// Scalar types a PLY property may have, with their sizes.
const PLY_TYPES: &[(&str, usize)] = &[
    ("uchar", 1),
    ("char", 1),
    ("ushort", 2),
    ("int", 4),
    ("uint", 4),
    ("float", 4),
    ("double", 8),
];

/// Counts at the edges: zero, small, the body's size, and the absurd ones a header may
/// claim (2^32 - 1, 10^11, 10^12).
fn ply_count() -> impl Strategy<Value = u64> {
    prop_oneof![
        0u64..6,
        Just(0xFFFF_FFFF),
        Just(100_000_000_000),
        Just(1_000_000_000_000),
        any::<u64>()
    ]
}

/// A PLY file: a header of vertex, face and extra elements with claimed counts and random
/// property lists, then a short body of random bytes (binary) or numbers (ASCII).
fn ply_file() -> impl Strategy<Value = Vec<u8>> {
    (
        any::<bool>(),
        ply_count(),
        ply_count(),
        ply_count(),
        prop::collection::vec(0usize..PLY_TYPES.len(), 0..4),
        0usize..3,
        prop::collection::vec(any::<u8>(), 0..400),
        any::<bool>(),
    )
        .prop_map(|(binary, nv, nf, nx, vprops, list, body, crlf)| {
            let mut h = String::from("ply\n");
            h += if binary {
                "format binary_little_endian 1.0\n"
            } else {
                "format ascii 1.0\n"
            };
            h += &format!("element vertex {nv}\n");
            for (n, &t) in vprops.iter().enumerate() {
                let name = ["x", "y", "z", "nx"][n];
                h += &format!("property {} {name}\n", PLY_TYPES[t].0);
            }
            h += &format!("element face {nf}\n");
            h += &format!(
                "property list {} {} vertex_indices\n",
                ["uchar", "int", "uint"][list],
                ["int", "uint", "float"][list]
            );
            h += &format!("element extra {nx}\n");
            h += "end_header\n";
            if crlf {
                h = h.replace('\n', "\r\n");
            }
            let mut bytes = h.into_bytes();
            if binary {
                bytes.extend(body);
            } else {
                let words: Vec<String> = body
                    .chunks(2)
                    .map(|c| match c {
                        [a, b] => format!("{}", (*a as i32 - 64) as f32 / (1 + *b % 7) as f32),
                        [a] => format!("{a}"),
                        _ => String::new(),
                    })
                    .collect();
                bytes.extend(words.join(" ").into_bytes());
            }
            bytes
        })
}

proptest! {
    #![proptest_config(config(cases(400)))]

    /// A PLY header's counts are checked against the bytes that follow before anything is
    /// allocated: whatever it claims, the reader answers at once (no abort allocating
    /// gigabytes, no hang over 10^12 empty entries) with a sane mesh or a reason.
    #[test]
    fn a_ply_header_claiming_anything_reads_sane_or_is_refused_at_once(bytes in ply_file()) {
        let start = std::time::Instant::now();
        let result = naivphys::scene::ply::parse_ply(&bytes, 0.001);
        prop_assert!(start.elapsed().as_secs_f64() < 1.0, "took {:?}", start.elapsed());
        match result {
            Ok(mesh) => {
                prop_assert!(!mesh.positions.is_empty() && !mesh.triangles.is_empty());
                prop_assert!(mesh.positions.iter().all(|p| p.is_finite()));
                let n = mesh.positions.len() as u32;
                prop_assert!(mesh.triangles.iter().flatten().all(|&i| i < n));
            }
            Err(e) => prop_assert!(e.to_string().len() > 10, "{e}"),
        }
    }

    /// Only a 16-bit greyscale PNG is a depth image: every other colour type and depth
    /// is refused with what it is and what was expected, never converted.
    #[test]
    fn only_a_16_bit_grey_png_is_read_as_depth(kind in 0usize..8, w in 1u32..9, h in 1u32..9, v in any::<u16>()) {
        use image::{DynamicImage, ImageBuffer, Luma, LumaA, Rgb, Rgba};
        let img: DynamicImage = match kind {
            0 => ImageBuffer::from_pixel(w, h, Luma([v])).into(),
            1 => ImageBuffer::from_pixel(w, h, Luma([v as u8])).into(),
            2 => ImageBuffer::from_pixel(w, h, LumaA([v as u8, 255])).into(),
            3 => ImageBuffer::from_pixel(w, h, Rgb([v as u8; 3])).into(),
            4 => ImageBuffer::from_pixel(w, h, Rgba([v as u8; 4])).into(),
            5 => ImageBuffer::from_pixel(w, h, LumaA([v, 65535])).into(),
            6 => ImageBuffer::from_pixel(w, h, Rgb([v; 3])).into(),
            _ => ImageBuffer::from_pixel(w, h, Rgba([v; 4])).into(),
        };
        let path = temp("depth-kinds").join(format!("d{kind}_{w}_{h}_{v}.png"));
        img.save(&path).unwrap();
        let result = naivphys::perception::dataset::read_depth_mm(&path, 0.5);
        let _ = std::fs::remove_file(&path);
        match result {
            Ok((rw, rh, mm)) => {
                prop_assert_eq!(kind, 0, "a {:?} image was read as depth", img.color());
                prop_assert_eq!((rw, rh), (w as usize, h as usize));
                prop_assert!(mm.iter().all(|&d| d == v as f64 * 0.5));
            }
            Err(e) => {
                prop_assert!(kind != 0, "{e}");
                let text = e.to_string();
                prop_assert!(text.contains(&path.display().to_string()) && text.contains("16-bit greyscale"), "{text}");
            }
        }
    }

    /// A camera entry is read only as the pinhole it must be: focal lengths in pixels of a
    /// real lens, no skew, the third row 0 0 1, a depth scale and a translation a sensor can
    /// have; anything else is refused naming the entry's field.
    #[test]
    fn a_camera_entry_reads_as_a_pinhole_in_range_or_is_refused(
        k in prop::collection::vec(prop_oneof![
            Just(0.0), Just(1.0), Just(-1.0), Just(319.5), Just(572.4), Just(1e-300), Just(1e300), Just(2e5), -1e3f64..1e3
        ], 9),
        fault in 0usize..12,
        bad_scale in prop_oneof![Just(0.1), Just(0.0), Just(-1.0), Just(1e300), Just(1e-300)],
        bad_t in prop_oneof![Just(0.0), Just(1e30), Just(-2e6)],
    ) {
        use naivphys::perception::bop::{parse_scene_camera, FOCAL_RANGE_PX};
        // Most cases are a valid pinhole with one entry replaced (single faults), the rest
        // nine random numbers.
        let mut cam_k = vec![k[0].abs().clamp(1.0, 1e5), 0.0, k[2], 0.0, k[4].abs().clamp(1.0, 1e5), k[5], 0.0, 0.0, 1.0];
        let (mut scale, mut t) = (1.0, 500.0);
        match fault {
            0..9 => cam_k[fault] = k[fault],
            9 => cam_k = k.clone(),
            10 => scale = bad_scale,
            _ => t = bad_t,
        }
        let entry = serde_json::json!({"0": {"cam_K": cam_k, "depth_scale": scale,
            "cam_R_w2c": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "cam_t_w2c": [0.0, 0.0, t]}});
        let path = Path::new("scene_camera.json");
        match parse_scene_camera(&entry, path) {
            Ok(cams) => {
                let c = &cams[&0];
                prop_assert!(FOCAL_RANGE_PX.contains(&c.k.fx) && FOCAL_RANGE_PX.contains(&c.k.fy));
                prop_assert!(cam_k[1] == 0.0 || cam_k[1].abs() <= 1e-6 * cam_k[0]);
                prop_assert!(cam_k[3] == 0.0 && cam_k[6] == 0.0 && cam_k[7] == 0.0 && cam_k[8] == 1.0);
                prop_assert!(c.depth_scale > 0.0 && c.depth_scale <= 100.0 && c.depth_scale >= 1e-4);
                prop_assert!(c.camera_from_world.unwrap().t.length() <= 1e6);
            }
            Err(e) => {
                let text = e.to_string();
                prop_assert!(text.contains("scene_camera.json") && text.contains("\"0\"/"), "{text}");
            }
        }
    }
}
