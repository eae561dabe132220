//! Writes a [`Scene`] as one self-contained glTF 2.0 file (`.gltf`, buffers and images
//! embedded as data URIs). Each instance becomes one node named by the instance, each
//! camera one node after them; dielectrics use KHR_materials_transmission, _volume, _ior.

use super::SceneError;
use super::{Camera, Material, Projection, Scene};
use base64::encode as b64;
use glam::{Affine3A, Mat4};
use serde_json::{Value, json};
use std::path::Path;

/// The node index [`write_gltf`] gives instance `i`.
pub fn node_of_instance(i: usize) -> u32 {
    i as u32
}

fn matrix(a: Affine3A) -> Vec<f32> {
    Mat4::from(a).to_cols_array().to_vec()
}

fn camera_json(camera: &Camera) -> Value {
    match camera.projection {
        Projection::Perspective { yfov, aspect } => {
            let mut p = json!({"yfov": yfov, "znear": 0.01});
            if let Some(a) = aspect {
                p["aspectRatio"] = json!(a);
            }
            json!({"type": "perspective", "name": camera.name, "perspective": p})
        }
        Projection::OpenCv {
            intrinsics: k,
            width,
            height,
        } => {
            let yfov = 2.0 * (0.5 * height as f32 / k.fy).atan();
            let aspect = (width as f32 / k.fx) / (height as f32 / k.fy);
            json!({"type": "perspective", "name": camera.name,
                "perspective": {"yfov": yfov, "aspectRatio": aspect, "znear": 0.01},
                "extras": {"opencv": {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                    "width": width, "height": height}}})
        }
    }
}

fn material_json(m: &Material, name: String) -> Value {
    match m {
        Material::Opaque {
            base_color,
            texture,
        } => {
            let mut pbr = json!({"baseColorFactor": [base_color.x, base_color.y, base_color.z, 1.0],
                "metallicFactor": 0.0, "roughnessFactor": 1.0});
            if let Some(t) = texture {
                pbr["baseColorTexture"] = json!({"index": t});
            }
            json!({"name": name, "pbrMetallicRoughness": pbr})
        }
        Material::Dielectric {
            ior,
            attenuation_color,
            attenuation_distance,
        } => {
            let mut volume = json!({"thicknessFactor": 0.003,
                "attenuationColor": [attenuation_color.x, attenuation_color.y, attenuation_color.z]});
            if attenuation_distance.is_finite() {
                volume["attenuationDistance"] = json!(attenuation_distance);
            }
            json!({"name": name, "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                    "metallicFactor": 0.0, "roughnessFactor": 0.0},
                "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                    "KHR_materials_volume": volume, "KHR_materials_ior": {"ior": ior}}})
        }
        Material::ThinDielectric { ior } => json!({"name": name,
            "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0},
            "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                "KHR_materials_ior": {"ior": ior}}}),
    }
}

/// Serialises `scene` to glTF JSON text.
pub fn gltf_json(scene: &Scene) -> Result<String, SceneError> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: &[u8], target: u32| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len(), "target": target}));
        bin.extend_from_slice(bytes);
        views.len() - 1
    };
    let mut meshes = Vec::new();
    // glTF binds materials to mesh primitives: one glTF mesh per (mesh, material) pair used.
    let mut mesh_of_pair = std::collections::HashMap::new();
    let mut nodes = Vec::new();
    for inst in &scene.instances {
        let key = (inst.mesh, inst.material);
        let gltf_mesh = if let Some(&m) = mesh_of_pair.get(&key) {
            m
        } else {
            let mesh = &scene.meshes[inst.mesh];
            let (lo, hi) = mesh.bounds();
            let pos = push_view(&mut bin, bytemuck::cast_slice(&mesh.positions), 34962);
            accessors.push(
                json!({"bufferView": pos, "componentType": 5126, "count": mesh.positions.len(),
                "type": "VEC3", "min": [lo.x, lo.y, lo.z], "max": [hi.x, hi.y, hi.z]}),
            );
            let mut attributes = json!({"POSITION": accessors.len() - 1});
            if !mesh.uvs.is_empty() {
                let uv = push_view(&mut bin, bytemuck::cast_slice(&mesh.uvs), 34962);
                accessors.push(json!({"bufferView": uv, "componentType": 5126, "count": mesh.uvs.len(), "type": "VEC2"}));
                attributes["TEXCOORD_0"] = json!(accessors.len() - 1);
            }
            let idx = push_view(&mut bin, bytemuck::cast_slice(&mesh.triangles), 34963);
            accessors.push(json!({"bufferView": idx, "componentType": 5125, "count": 3 * mesh.triangles.len(), "type": "SCALAR"}));
            meshes.push(json!({"name": format!("{}_mesh", inst.name), "primitives": [{"attributes": attributes,
                "indices": accessors.len() - 1, "material": inst.material, "mode": 4}]}));
            mesh_of_pair.insert(key, meshes.len() - 1);
            meshes.len() - 1
        };
        nodes.push(
            json!({"name": inst.name, "mesh": gltf_mesh, "matrix": matrix(inst.world_from_object)}),
        );
    }
    let (cameras, camera_nodes) = cameras_json(scene);
    nodes.extend(camera_nodes);
    let images = images_json(scene)?;
    let textures: Vec<Value> = (0..scene.textures.len())
        .map(|i| json!({"source": i, "sampler": 0}))
        .collect();
    let materials: Vec<Value> = scene
        .materials
        .iter()
        .enumerate()
        .map(|(i, m)| material_json(m, format!("material_{i}")))
        .collect();
    let mut root = json!({
        "asset": {"version": "2.0", "generator": "naivphys"},
        "extensionsUsed": ["KHR_materials_transmission", "KHR_materials_volume", "KHR_materials_ior"],
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes, "meshes": meshes, "materials": materials, "cameras": cameras,
        "accessors": accessors, "bufferViews": views,
        "buffers": [{"byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{}", b64(&bin))}],
    });
    if !images.is_empty() {
        root["images"] = json!(images);
        root["textures"] = json!(textures);
        // NEAREST filtering, REPEAT wrapping: what the renderer implements.
        root["samplers"] =
            json!([{"magFilter": 9728, "minFilter": 9728, "wrapS": 10497, "wrapT": 10497}]);
    }
    serde_json::to_string(&root).map_err(|e| SceneError::Encode(e.to_string()))
}

/// The scene's cameras as glTF cameras, and a node for each (glTF's camera frame).
fn cameras_json(scene: &Scene) -> (Vec<Value>, Vec<Value>) {
    let flip = super::gltf_camera_from_opencv_camera();
    scene
        .cameras
        .iter()
        .enumerate()
        .map(|(i, cam)| {
            let node =
                json!({"name": cam.name, "camera": i, "matrix": matrix(cam.world_from_camera * flip)});
            (camera_json(cam), node)
        })
        .unzip()
}

/// The scene's textures as glTF images, each a PNG in a data URI.
fn images_json(scene: &Scene) -> Result<Vec<Value>, SceneError> {
    let mut images = Vec::new();
    for t in &scene.textures {
        let mut png = Vec::new();
        let img = image::RgbaImage::from_raw(t.width, t.height, t.rgba8.clone()).ok_or(
            SceneError::Encode("texture size does not match its data".into()),
        )?;
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| SceneError::Encode(e.to_string()))?;
        images.push(json!({"uri": format!("data:image/png;base64,{}", b64(&png))}));
    }
    Ok(images)
}

/// Writes `scene` to `path` atomically.
pub fn write_gltf(scene: &Scene, path: &Path) -> Result<(), SceneError> {
    let text = gltf_json(scene)?;
    Ok(crate::io::write(path, text.as_bytes())?)
}
