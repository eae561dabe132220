//! glTF round trips (writer then loader) and clear errors on unsupported input.

use naivphys::imagination::demo_scenes::demo_scenes;
use naivphys::scene::gltf_load::load_gltf;
use naivphys::scene::gltf_write::write_gltf;
use naivphys::scene::{Material, Projection};
use std::path::PathBuf;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("naivphys-gltf-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn embedded_scenes_round_trip_through_gltf() {
    let dir = temp("roundtrip");
    for (name, scene) in demo_scenes() {
        let path = dir.join(name);
        write_gltf(&scene, &path).unwrap();
        let back = load_gltf(&path).unwrap();
        assert_eq!(back.instances.len(), scene.instances.len(), "{name}");
        for (a, b) in scene.instances.iter().zip(&back.instances) {
            assert_eq!(a.name, b.name);
            assert_eq!(a.node, b.node, "{name}: node index");
            assert!(a.world_from_object.abs_diff_eq(b.world_from_object, 1e-6));
            assert_eq!(
                scene.meshes[a.mesh], back.meshes[b.mesh],
                "{name}: mesh of {}",
                a.name
            );
            assert_eq!(
                scene.materials[a.material], back.materials[b.material],
                "{name}: material of {}",
                a.name
            );
        }
        assert_eq!(back.cameras.len(), scene.cameras.len());
        for (a, b) in scene.cameras.iter().zip(&back.cameras) {
            assert_eq!(a.name, b.name);
            assert!(
                a.world_from_camera.abs_diff_eq(b.world_from_camera, 1e-5),
                "{name}: camera {}",
                a.name
            );
            assert_eq!(
                a.projection.intrinsics(640, 480),
                b.projection.intrinsics(640, 480)
            );
        }
        assert_eq!(back.textures, scene.textures);
    }
}

#[test]
fn committed_scenes_are_what_the_generator_writes() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for (name, scene) in demo_scenes() {
        let committed = std::fs::read_to_string(root.join(name))
            .unwrap_or_else(|_| panic!("scenes/{name} is missing: run `naivphys scenes generate`"));
        let fresh = naivphys::scene::gltf_write::gltf_json(&scene).unwrap();
        assert!(
            committed == fresh,
            "scenes/{name} is stale: run `naivphys scenes generate`"
        );
    }
}

#[test]
fn transmission_with_and_without_volume() {
    let dir = temp("materials");
    let json = |ext: &str| {
        format!(
            r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_materials_transmission","KHR_materials_volume","KHR_materials_ior"],
            "scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
            "materials":[{{"extensions":{{{ext}}}}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}}],
            "buffers":[{{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}}]}}"#
        )
    };
    let thick = dir.join("thick.gltf");
    std::fs::write(&thick, json(r#""KHR_materials_transmission":{"transmissionFactor":1},"KHR_materials_volume":{"thicknessFactor":0.01,"attenuationDistance":0.05,"attenuationColor":[0.9,0.5,0.2]},"KHR_materials_ior":{"ior":1.33}"#)).unwrap();
    let m = &load_gltf(&thick).unwrap().materials[0];
    assert_eq!(
        m,
        &Material::Dielectric {
            ior: 1.33,
            attenuation_color: glam::Vec3::new(0.9, 0.5, 0.2),
            attenuation_distance: 0.05
        }
    );
    let thin = dir.join("thin.gltf");
    std::fs::write(
        &thin,
        json(r#""KHR_materials_transmission":{"transmissionFactor":1}"#),
    )
    .unwrap();
    assert_eq!(
        load_gltf(&thin).unwrap().materials[0],
        Material::ThinDielectric { ior: 1.5 }
    );
}

#[test]
fn unsupported_input_is_a_clear_error_naming_file_and_node() {
    let dir = temp("errors");
    let points = dir.join("points.gltf");
    std::fs::write(
        &points,
        r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"name":"cloud","mesh":0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":0}]}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":1,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}],
        "bufferViews":[{"buffer":0,"byteLength":12}],
        "buffers":[{"byteLength":12,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAA"}]}"#,
    )
    .unwrap();
    let e = load_gltf(&points).unwrap_err().to_string();
    assert!(
        e.contains("points.gltf")
            && e.contains("node 0 'cloud'")
            && e.contains("Points")
            && e.contains("TRIANGLES"),
        "{e}"
    );

    let missing = dir.join("missing.gltf");
    std::fs::write(
        &missing,
        r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "buffers":[{"byteLength":36,"uri":"nowhere.bin"}]}"#,
    )
    .unwrap();
    let e = load_gltf(&missing).unwrap_err().to_string();
    assert!(
        e.contains("missing.gltf")
            && e.contains("'nowhere.bin' is missing")
            && e.contains("node 0"),
        "{e}"
    );

    let ortho = dir.join("ortho.gltf");
    std::fs::write(
        &ortho,
        r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"name":"top","camera":0}],
        "cameras":[{"type":"orthographic","orthographic":{"xmag":1,"ymag":1,"znear":0.1,"zfar":10}}]}"#,
    )
    .unwrap();
    let e = load_gltf(&ortho).unwrap_err().to_string();
    assert!(
        e.contains("ortho.gltf") && e.contains("node 0 'top'") && e.contains("orthographic"),
        "{e}"
    );

    let garbage = dir.join("garbage.gltf");
    std::fs::write(&garbage, "{ not json").unwrap();
    let e = load_gltf(&garbage).unwrap_err().to_string();
    assert!(e.contains("garbage.gltf"), "{e}");
}

#[test]
fn perspective_intrinsics_follow_yfov_and_aspect() {
    let p = Projection::Perspective {
        yfov: 60f32.to_radians(),
        aspect: Some(2.0),
    };
    let k = p.intrinsics(400, 300);
    // fy = (h / 2) / tan(yfov / 2); the aspect sets the horizontal field of view.
    assert!((k.fy - 150.0 / 30f32.to_radians().tan()).abs() < 1e-3);
    assert!((k.fx - 200.0 / (2.0 * 30f32.to_radians().tan())).abs() < 1e-3);
    assert_eq!((k.cx, k.cy), (200.0, 150.0));
}

#[test]
fn node_hierarchy_composes_transforms() {
    // Parent: translation (1, 2, 3); child: 90 degrees about +Y, scale 2, offset (1, 0, 0).
    let dir = temp("hierarchy");
    let path = dir.join("tree.gltf");
    std::fs::write(
        &path,
        r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
        "nodes":[{"name":"parent","translation":[1,2,3],"children":[1]},
                 {"name":"child","mesh":0,"translation":[1,0,0],"rotation":[0,0.70710678,0,0.70710678],"scale":[2,2,2]}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAA"}]}"#,
    )
    .unwrap();
    let scene = load_gltf(&path).unwrap();
    assert_eq!(scene.instances.len(), 1);
    let inst = &scene.instances[0];
    assert_eq!((inst.node, inst.name.as_str()), (1, "child"));
    // Object point (1, 0, 0): scaled to (2, 0, 0), rotated to (0, 0, -2), moved by (1, 0, 0) then (1, 2, 3).
    let p = inst.world_from_object.transform_point3(glam::Vec3::X);
    assert!((p - glam::Vec3::new(2.0, 2.0, 1.0)).length() < 1e-5, "{p}");
}

/// A one-triangle glTF with `mesh_extra` merged into its mesh node, `extra` into the
/// document: each case breaks one value.
fn broken_gltf(
    dir: &std::path::Path,
    name: &str,
    edit: impl FnOnce(&mut serde_json::Value),
) -> PathBuf {
    let mut v = serde_json::json!({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"name": "tri", "mesh": 0}, {"name": "eye", "camera": 0, "translation": [0, 0, 2]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "materials": [{"name": "glass", "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
            "KHR_materials_ior": {"ior": 1.5}}}],
        "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_ior"],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
            "min": [0, 0, 0], "max": [1, 1, 0]}],
        "bufferViews": [{"buffer": 0, "byteLength": 48}],
        "buffers": [{"byteLength": 48, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAgD8AAABA"}]
    });
    edit(&mut v);
    let path = dir.join(name);
    std::fs::write(&path, v.to_string()).unwrap();
    path
}

#[test]
fn values_the_renderer_cannot_draw_are_refused_with_their_place() {
    let dir = temp("broken_values");
    // The unbroken file loads: the cases below fail for their one change.
    let fine = broken_gltf(&dir, "fine.gltf", |_| {});
    let scene = load_gltf(&fine).unwrap();
    assert_eq!((scene.meshes.len(), scene.cameras.len()), (1, 1));
    type Edit = Box<dyn FnOnce(&mut serde_json::Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "yfov0",
            Box::new(|v| v["cameras"][0]["perspective"]["yfov"] = 0.0.into()),
            "yfov is 0",
        ),
        (
            "yfov_pi",
            Box::new(|v| v["cameras"][0]["perspective"]["yfov"] = 3.2.into()),
            "(0, pi)",
        ),
        (
            "yfov_neg",
            Box::new(|v| v["cameras"][0]["perspective"]["yfov"] = (-1.0).into()),
            "(0, pi)",
        ),
        (
            "zero_camera",
            Box::new(|v| v["nodes"][1]["matrix"] = serde_json::json!(vec![0; 16])),
            "degenerate",
        ),
        (
            "ior0",
            Box::new(|v| v["materials"][0]["extensions"]["KHR_materials_ior"]["ior"] = 0.0.into()),
            "index of refraction",
        ),
        (
            "ior_neg",
            Box::new(|v| {
                v["materials"][0]["extensions"]["KHR_materials_ior"]["ior"] = (-1.5).into()
            }),
            "material 0 'glass'",
        ),
        (
            "position_vec2",
            Box::new(|v| v["accessors"][0]["type"] = "VEC2".into()),
            "VEC3 of FLOAT",
        ),
        (
            "position_nan",
            Box::new(|v| {
                v["buffers"][0]["uri"] = "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAADAfwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAgD8AAABA".into()
            }),
            "vertex 1 of POSITION",
        ),
        (
            "float_indices",
            Box::new(|v| {
                v["accessors"]
                    .as_array_mut()
                    .unwrap()
                    .push(serde_json::json!(
                    {"bufferView": 1, "componentType": 5126, "count": 3, "type": "SCALAR"}));
                v["bufferViews"].as_array_mut().unwrap()[0]["byteLength"] = 36.into();
                v["bufferViews"]
                    .as_array_mut()
                    .unwrap()
                    .push(serde_json::json!(
                    {"buffer": 0, "byteOffset": 36, "byteLength": 12}));
                v["meshes"][0]["primitives"][0]["indices"] = 1.into();
            }),
            "UNSIGNED_INT",
        ),
        (
            "beyond_view",
            Box::new(|v| {
                v["accessors"][0]["count"] = 5.into();
            }),
            "bytes of buffer view 0",
        ),
        (
            "own_child",
            Box::new(|v| v["nodes"][0]["children"] = serde_json::json!([0])),
            "reached twice",
        ),
        (
            "two_node_cycle",
            Box::new(|v| {
                v["nodes"][0]["children"] = serde_json::json!([1]);
                v["nodes"][1]["children"] = serde_json::json!([0]);
                v["scenes"][0]["nodes"] = serde_json::json!([0]);
            }),
            "reached twice",
        ),
        (
            "dangling_accessor",
            Box::new(|v| v["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 7.into()),
            "meshes[0].primitives[0].attributes.POSITION is 7: expected an index into accessors (0 to 0)",
        ),
        (
            "no_accessors",
            Box::new(|v| {
                v.as_object_mut().unwrap().remove("accessors");
            }),
            "expected an index into accessors, but the file has no accessors",
        ),
        (
            "dangling_child",
            Box::new(|v| v["nodes"][0]["children"] = serde_json::json!([5])),
            "nodes[0].children[0] is 5",
        ),
    ];
    for (name, edit, says) in cases {
        let path = broken_gltf(&dir, &format!("{name}.gltf"), edit);
        let e = match std::panic::catch_unwind(|| load_gltf(&path)) {
            Ok(Ok(_)) => panic!("{name}: accepted"),
            Ok(Err(e)) => e.to_string(),
            Err(_) => panic!("{name}: panicked"),
        };
        assert!(
            e.contains(&format!("{name}.gltf")) && e.contains(says),
            "{name}: {e}"
        );
    }
}

/// `json` in a binary glTF container (one JSON chunk, padded with spaces).
fn as_glb(json: &[u8]) -> Vec<u8> {
    let mut chunk = json.to_vec();
    while !chunk.len().is_multiple_of(4) {
        chunk.push(b' ');
    }
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(12 + 8 + chunk.len() as u32).to_le_bytes());
    out.extend_from_slice(&(chunk.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&chunk);
    out
}

#[test]
fn a_binary_gltfs_indices_are_checked_as_a_text_ones() {
    let dir = temp("broken_glb");
    let fine = broken_gltf(&dir, "fine.gltf", |_| {});
    let glb = dir.join("fine.glb");
    std::fs::write(&glb, as_glb(&std::fs::read(&fine).unwrap())).unwrap();
    load_gltf(&glb).expect("the unbroken .glb loads");
    let broken = broken_gltf(&dir, "dangling.gltf", |v| {
        v["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 7.into()
    });
    let glb = dir.join("dangling.glb");
    std::fs::write(&glb, as_glb(&std::fs::read(&broken).unwrap())).unwrap();
    let e = match std::panic::catch_unwind(|| load_gltf(&glb)) {
        Ok(Ok(_)) => panic!("accepted"),
        Ok(Err(e)) => e.to_string(),
        Err(_) => panic!("panicked"),
    };
    assert!(
        e.contains("dangling.glb")
            && e.contains("meshes[0].primitives[0].attributes.POSITION is 7"),
        "{e}"
    );
}
