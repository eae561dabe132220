//! Loads glTF 2.0 files (`.gltf` or `.glb`) into a [`Scene`].
//!
//! Supported: indexed or non-indexed triangle primitives, the node hierarchy with
//! matrix or TRS transforms, perspective cameras (plus OpenCV intrinsics in the camera's
//! `extras.opencv = {fx, fy, cx, cy, width, height}`), `baseColorFactor`, base colour
//! textures, and KHR_materials_transmission / _volume / _ior. Anything else that would
//! change the picture (points, lines, orthographic cameras) is an error naming the node.

use super::error::GltfError;
use super::{Camera, Instance, Intrinsics, Material, Mesh, Projection, Scene, Texture};
use glam::{Affine3A, Mat3, Mat4, Vec2, Vec3};
use std::collections::HashMap;
use std::path::Path;

fn node_label(node: &gltf::Node) -> String {
    match node.name() {
        Some(n) => format!("node {} '{n}'", node.index()),
        None => format!("node {}", node.index()),
    }
}

fn srgb8_rgba(data: &gltf::image::Data) -> Result<Vec<u8>, GltfError> {
    use gltf::image::Format;
    let px = &data.pixels;
    Ok(match data.format {
        Format::R8G8B8A8 => px.clone(),
        Format::R8G8B8 => px
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        Format::R8 => px.iter().flat_map(|&c| [c, c, c, 255]).collect(),
        Format::R8G8 => px
            .chunks_exact(2)
            .flat_map(|c| [c[0], c[0], c[0], c[1]])
            .collect(),
        other => {
            return Err(GltfError::content(format!(
                "base colour texture format {other:?} is not supported (use 8-bit PNG or JPEG)"
            )));
        }
    })
}

fn opencv_extras(cam: &gltf::Camera) -> Result<Option<(Intrinsics, u32, u32)>, GltfError> {
    let Some(raw) = cam.extras() else {
        return Ok(None);
    };
    let v: serde_json::Value =
        serde_json::from_str(raw.get()).map_err(|e| GltfError::content(e.to_string()))?;
    let Some(cv) = v.get("opencv") else {
        return Ok(None);
    };
    let num = |k: &str| {
        cv.get(k).and_then(|x| x.as_f64()).ok_or_else(|| {
            GltfError::content(format!("extras.opencv.{k} is missing or not a number"))
        })
    };
    let k = Intrinsics {
        fx: num("fx")? as f32,
        fy: num("fy")? as f32,
        cx: num("cx")? as f32,
        cy: num("cy")? as f32,
    };
    Ok(Some((k, num("width")? as u32, num("height")? as u32)))
}

fn material(m: &gltf::Material, tex_map: &HashMap<usize, usize>) -> Result<Material, GltfError> {
    let label = match (m.index(), m.name()) {
        (Some(i), Some(n)) => format!("material {i} '{n}'"),
        (Some(i), None) => format!("material {i}"),
        (None, _) => "the default material".to_string(),
    };
    if m.transmission()
        .is_some_and(|t| t.transmission_factor() > 0.0)
    {
        let ior = m.ior().unwrap_or(1.5);
        if !(ior.is_finite() && ior > 0.0) {
            return Err(GltfError::content(format!(
                "{label}: KHR_materials_ior.ior is {ior}; an index of refraction is a finite number > 0 (glass 1.5)"
            )));
        }
        return Ok(match m.volume().filter(|v| v.thickness_factor() > 0.0) {
            Some(v) => {
                let d = v.attenuation_distance();
                if d.is_nan() || d <= 0.0 {
                    return Err(GltfError::content(format!(
                        "{label}: KHR_materials_volume.attenuationDistance is {d}; it must be > 0 (leave it out for clear glass)"
                    )));
                }
                Material::Dielectric {
                    ior,
                    attenuation_color: Vec3::from(v.attenuation_color()),
                    attenuation_distance: d,
                }
            }
            None => Material::ThinDielectric { ior },
        });
    }
    let pbr = m.pbr_metallic_roughness();
    let c = pbr.base_color_factor();
    let texture = pbr
        .base_color_texture()
        .and_then(|info| tex_map.get(&info.texture().source().index()).copied());
    Ok(Material::Opaque {
        base_color: Vec3::new(c[0], c[1], c[2]),
        texture,
    })
}

/// A camera the renderer can project through: a field of view in (0, pi), a positive
/// aspect ratio and focal lengths, a pose that is a rotation (with scale) and a position.
fn check_camera(projection: &Projection, world_from_camera: &Mat4) -> Result<(), GltfError> {
    match *projection {
        Projection::Perspective { yfov, aspect } => {
            if !(yfov.is_finite() && yfov > 0.0 && yfov < std::f32::consts::PI) {
                return Err(GltfError::content(format!(
                    "perspective.yfov is {yfov} radians; it must lie in (0, pi), e.g. 0.8"
                )));
            }
            if let Some(a) = aspect.filter(|a| !(a.is_finite() && *a > 0.0)) {
                return Err(GltfError::content(format!(
                    "perspective.aspectRatio is {a}; it must be > 0"
                )));
            }
        }
        Projection::OpenCv {
            intrinsics: k,
            width,
            height,
        } => {
            let finite = [k.fx, k.fy, k.cx, k.cy].iter().all(|x| x.is_finite());
            if !finite || k.fx <= 0.0 || k.fy <= 0.0 || width == 0 || height == 0 {
                return Err(GltfError::content(format!(
                    "extras.opencv is fx {} fy {} cx {} cy {} for {width} x {height}: focal lengths must be > 0, the centre finite, the size at least 1 x 1",
                    k.fx, k.fy, k.cx, k.cy
                )));
            }
        }
    }
    let det = Mat3::from_mat4(*world_from_camera).determinant();
    if !det.is_finite() || det.abs() < 1e-12 {
        return Err(GltfError::content(format!(
            "the camera's world transform is degenerate (determinant {det}): a camera needs a rotation and a position"
        )));
    }
    Ok(())
}

/// An accessor's elements lie inside its buffer view, and the view inside its buffer.
fn check_accessor_fits(
    a: &gltf::Accessor,
    what: &str,
    buffers: &[gltf::buffer::Data],
) -> Result<(), GltfError> {
    let Some(view) = a.view() else {
        return Ok(());
    };
    let element = a.size();
    let stride = view.stride().unwrap_or(element);
    let needed =
        a.offset() + a.count().saturating_sub(1) * stride + element * (a.count() > 0) as usize;
    if needed > view.length() {
        return Err(GltfError::content(format!(
            "{what} (accessor {}: {} elements of {element} bytes from byte {}) needs {needed} bytes of buffer view {}, which holds {}",
            a.index(),
            a.count(),
            a.offset(),
            view.index(),
            view.length()
        )));
    }
    let buffer = buffers.get(view.buffer().index()).map_or(0, |b| b.0.len());
    if view.offset() + view.length() > buffer {
        return Err(GltfError::content(format!(
            "buffer view {} (bytes {}..{}) ends beyond buffer {}, which holds {buffer} bytes",
            view.index(),
            view.offset(),
            view.offset() + view.length(),
            view.buffer().index()
        )));
    }
    Ok(())
}

/// POSITION is VEC3 of FLOAT and indices SCALAR unsigned integers (as glTF requires;
/// anything else would be read as garbage or abort the reader), both inside their buffers.
fn check_primitive(
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
) -> Result<(), GltfError> {
    use gltf::accessor::{DataType, Dimensions};
    let position = prim
        .get(&gltf::Semantic::Positions)
        .ok_or(GltfError::content(
            "the primitive has no POSITION attribute".into(),
        ))?;
    if position.dimensions() != Dimensions::Vec3 || position.data_type() != DataType::F32 {
        return Err(GltfError::content(format!(
            "POSITION (accessor {}) is {:?} of {:?}; glTF requires VEC3 of FLOAT",
            position.index(),
            position.dimensions(),
            position.data_type()
        )));
    }
    check_accessor_fits(&position, "POSITION", buffers)?;
    if let Some(ix) = prim.indices() {
        if ix.dimensions() != Dimensions::Scalar
            || !matches!(ix.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
        {
            return Err(GltfError::content(format!(
                "the indices (accessor {}) are {:?} of {:?}; glTF requires SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT",
                ix.index(),
                ix.dimensions(),
                ix.data_type()
            )));
        }
        check_accessor_fits(&ix, "the indices", buffers)?;
    }
    Ok(())
}

/// The camera of `node`, checked (see [`check_camera`]).
fn camera_of(
    node: &gltf::Node,
    cam: &gltf::Camera,
    world_from_node: Mat4,
) -> Result<Camera, GltfError> {
    let name = cam
        .name()
        .or(node.name())
        .map(str::to_string)
        .unwrap_or(format!("camera_{}", cam.index()));
    let projection = match (opencv_extras(cam)?, cam.projection()) {
        (Some((k, w, h)), _) => Projection::OpenCv {
            intrinsics: k,
            width: w,
            height: h,
        },
        (None, gltf::camera::Projection::Perspective(p)) => Projection::Perspective {
            yfov: p.yfov(),
            aspect: p.aspect_ratio(),
        },
        (None, gltf::camera::Projection::Orthographic(_)) => {
            return Err(GltfError::content(
                "orthographic cameras are not supported; use a perspective camera".into(),
            ));
        }
    };
    check_camera(&projection, &world_from_node)?;
    Ok(Camera {
        name,
        world_from_camera: Affine3A::from_mat4(world_from_node)
            * super::gltf_camera_from_opencv_camera(),
        projection,
    })
}

/// The index checks of one glTF JSON document: every index that points into another
/// array is checked against that array's length before the gltf crate reads the file
/// (its validation indexes accessors unchecked and panics on a dangling one).
struct References<'d> {
    doc: &'d serde_json::Value,
}

impl<'d> References<'d> {
    fn len(&self, name: &str) -> usize {
        self.doc
            .get(name)
            .and_then(serde_json::Value::as_array)
            .map_or(0, Vec::len)
    }

    /// `v`, when present, is an index into `target`.
    fn check(
        &self,
        what: String,
        v: Option<&serde_json::Value>,
        target: &str,
    ) -> Result<(), GltfError> {
        let Some(v) = v else { return Ok(()) };
        let n = self.len(target);
        match v.as_u64() {
            Some(i) if (i as usize) < n => Ok(()),
            _ if n == 0 => Err(GltfError::content(format!(
                "{what} is {v}: expected an index into {target}, but the file has no {target}"
            ))),
            _ => Err(GltfError::content(format!(
                "{what} is {v}: expected an index into {target} (0 to {})",
                n - 1
            ))),
        }
    }

    fn items(&self, name: &str) -> Vec<(usize, &'d serde_json::Value)> {
        self.doc
            .get(name)
            .and_then(serde_json::Value::as_array)
            .map(|a| a.iter().enumerate().collect())
            .unwrap_or_default()
    }

    /// `array` of `v` (absent or not an array: empty), with its positions.
    fn each(
        v: &'d serde_json::Value,
        array: &str,
    ) -> impl Iterator<Item = (usize, &'d serde_json::Value)> {
        v.get(array)
            .and_then(serde_json::Value::as_array)
            .into_iter()
            .flatten()
            .enumerate()
    }

    fn meshes(&self) -> Result<(), GltfError> {
        for (m, mesh) in self.items("meshes") {
            for (p, prim) in Self::each(mesh, "primitives") {
                let at = format!("meshes[{m}].primitives[{p}]");
                let attributes = prim.get("attributes").and_then(|a| a.as_object());
                for (name, v) in attributes.into_iter().flatten() {
                    self.check(format!("{at}.attributes.{name}"), Some(v), "accessors")?;
                }
                self.check(format!("{at}.indices"), prim.get("indices"), "accessors")?;
                self.check(format!("{at}.material"), prim.get("material"), "materials")?;
            }
        }
        Ok(())
    }

    fn buffers(&self) -> Result<(), GltfError> {
        for (a, acc) in self.items("accessors") {
            let at = format!("accessors[{a}].bufferView");
            self.check(at, acc.get("bufferView"), "bufferViews")?;
        }
        for (b, view) in self.items("bufferViews") {
            self.check(
                format!("bufferViews[{b}].buffer"),
                view.get("buffer"),
                "buffers",
            )?;
        }
        Ok(())
    }

    fn nodes_and_scenes(&self) -> Result<(), GltfError> {
        for (n, node) in self.items("nodes") {
            self.check(format!("nodes[{n}].mesh"), node.get("mesh"), "meshes")?;
            self.check(format!("nodes[{n}].camera"), node.get("camera"), "cameras")?;
            for (c, child) in Self::each(node, "children") {
                self.check(format!("nodes[{n}].children[{c}]"), Some(child), "nodes")?;
            }
        }
        for (s, scene) in self.items("scenes") {
            for (i, node) in Self::each(scene, "nodes") {
                self.check(format!("scenes[{s}].nodes[{i}]"), Some(node), "nodes")?;
            }
        }
        self.check("scene".into(), self.doc.get("scene"), "scenes")
    }

    fn materials(&self) -> Result<(), GltfError> {
        for (t, tex) in self.items("textures") {
            self.check(format!("textures[{t}].source"), tex.get("source"), "images")?;
            self.check(
                format!("textures[{t}].sampler"),
                tex.get("sampler"),
                "samplers",
            )?;
        }
        for (m, mat) in self.items("materials") {
            let pbr = mat.get("pbrMetallicRoughness");
            let slots = [
                (
                    "pbrMetallicRoughness.baseColorTexture",
                    pbr.and_then(|p| p.get("baseColorTexture")),
                ),
                (
                    "pbrMetallicRoughness.metallicRoughnessTexture",
                    pbr.and_then(|p| p.get("metallicRoughnessTexture")),
                ),
                ("normalTexture", mat.get("normalTexture")),
                ("occlusionTexture", mat.get("occlusionTexture")),
                ("emissiveTexture", mat.get("emissiveTexture")),
            ];
            for (slot, tex) in slots {
                if let Some(tex) = tex {
                    let at = format!("materials[{m}].{slot}.index");
                    self.check(at, tex.get("index"), "textures")?;
                }
            }
        }
        Ok(())
    }
}

/// Every index of a glTF JSON document in range (see [`References`]).
fn check_references(doc: &serde_json::Value) -> Result<(), GltfError> {
    let r = References { doc };
    r.meshes()?;
    r.buffers()?;
    r.nodes_and_scenes()?;
    r.materials()
}

/// The JSON chunk of a binary glTF (`glTF`, version, length, then the first chunk's
/// length and type `JSON`); `None` for anything else.
fn glb_json(bytes: &[u8]) -> Option<&[u8]> {
    let word = |i: usize| -> Option<u32> {
        Some(u32::from_le_bytes(bytes.get(i..i + 4)?.try_into().ok()?))
    };
    if bytes.get(0..4)? != b"glTF" || bytes.get(16..20)? != b"JSON" {
        return None;
    }
    let len = word(12)? as usize;
    bytes.get(20..20usize.checked_add(len)?)
}

/// The glTF node indices of the nodes called `name` and of every node below them (what
/// moves with a group node that holds no mesh itself); empty where no node has that name.
/// An unnamed node is called `node_<index>`, as the instances it places.
pub fn nodes_under(path: &Path, name: &str) -> Result<Vec<u32>, GltfError> {
    let doc = gltf::Gltf::open(path).map_err(|e| GltfError {
        file: path.to_path_buf(),
        what: format!("cannot read its nodes: {e}"),
    })?;
    let called = |n: &gltf::Node| match n.name() {
        Some(own) => own == name,
        None => format!("node_{}", n.index()) == name,
    };
    let mut seen = vec![false; doc.nodes().len()];
    let mut stack: Vec<gltf::Node> = doc.nodes().filter(called).collect();
    let mut under = Vec::new();
    while let Some(n) = stack.pop() {
        if !std::mem::replace(&mut seen[n.index()], true) {
            under.push(n.index() as u32);
            stack.extend(n.children());
        }
    }
    under.sort_unstable();
    Ok(under)
}

/// Loads the default scene (or the first) of a glTF file.
pub fn load_gltf(path: &Path) -> Result<Scene, GltfError> {
    let err = |what: String| GltfError {
        file: path.to_path_buf(),
        what,
    };
    // A .gltf's JSON, or a .glb's JSON chunk (a malformed container or JSON is left to
    // the gltf crate, which reports it).
    if let Ok(json) = std::fs::read(path).map_err(|_| ()).and_then(|b| {
        serde_json::from_slice::<serde_json::Value>(glb_json(&b).unwrap_or(&b)).map_err(|_| ())
    }) {
        check_references(&json).map_err(|e| err(e.what))?;
    }
    let (doc, buffers, images) =
        gltf::import(path).map_err(|e| err(explain_import_error(path, e)))?;
    let root = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .ok_or_else(|| err("the file has no scene".into()))?;
    let mut loader = Loader {
        path,
        buffers: &buffers,
        images: &images,
        scene: Scene::default(),
        textures: HashMap::new(),
        materials: HashMap::new(),
        meshes: HashMap::new(),
    };
    let mut stack: Vec<(gltf::Node, Mat4)> = root.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    stack.reverse();
    // glTF's nodes form trees: a node reached twice is a cycle (or a shared child), which
    // would otherwise be walked forever.
    let mut reached = vec![false; doc.nodes().len()];
    while let Some((node, parent)) = stack.pop() {
        let label = node_label(&node);
        if std::mem::replace(&mut reached[node.index()], true) {
            return Err(err(format!(
                "{label} is reached twice: the node hierarchy has a cycle or a node with two parents (glTF nodes form trees)"
            )));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        if !local.is_finite() {
            return Err(err(format!(
                "{label}: its transform holds a non-finite number"
            )));
        }
        let world_from_node = parent * local;
        if let Some(cam) = node.camera() {
            let camera = camera_of(&node, &cam, world_from_node)
                .map_err(|e| err(format!("{label}: camera: {}", e.what)))?;
            loader.scene.cameras.push(camera);
        }
        if let Some(mesh) = node.mesh() {
            loader.add_mesh(&node, &mesh, Affine3A::from_mat4(world_from_node), &label)?;
        }
        let mut children: Vec<_> = node.children().map(|c| (c, world_from_node)).collect();
        children.reverse();
        stack.extend(children);
    }
    Ok(loader.scene)
}

/// The scene being read, with the textures, materials and meshes already read (by glTF
/// index) so that a part used twice is stored once.
struct Loader<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    images: &'a [gltf::image::Data],
    scene: Scene,
    textures: HashMap<usize, usize>,
    materials: HashMap<Option<usize>, usize>,
    meshes: HashMap<(usize, usize), usize>,
}

impl Loader<'_> {
    fn err(&self, what: String) -> GltfError {
        GltfError {
            file: self.path.to_path_buf(),
            what,
        }
    }

    /// One instance per primitive of `mesh`, placed by `node`.
    fn add_mesh(
        &mut self,
        node: &gltf::Node,
        mesh: &gltf::Mesh,
        world_from_object: Affine3A,
        label: &str,
    ) -> Result<(), GltfError> {
        for prim in mesh.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                return Err(self.err(format!(
                    "{label}: mesh {} has a primitive of mode {:?}; only TRIANGLES is supported",
                    mesh.index(),
                    prim.mode()
                )));
            }
            let material = self.material_index(&prim.material(), label)?;
            let mesh_index = self.mesh_index(mesh, &prim, label)?;
            self.scene.instances.push(Instance {
                name: node
                    .name()
                    .map(str::to_string)
                    .unwrap_or(format!("node_{}", node.index())),
                node: node.index() as u32,
                mesh: mesh_index,
                material,
                world_from_object,
            });
        }
        Ok(())
    }

    /// The scene's index of `mat` (read with its base colour texture the first time).
    fn material_index(&mut self, mat: &gltf::Material, label: &str) -> Result<usize, GltfError> {
        if let Some(&m) = self.materials.get(&mat.index()) {
            return Ok(m);
        }
        if let Some(tex) = mat.pbr_metallic_roughness().base_color_texture() {
            self.read_texture(tex.texture().source().index(), label)?;
        }
        let m =
            material(mat, &self.textures).map_err(|e| self.err(format!("{label}: {}", e.what)))?;
        self.scene.materials.push(m);
        self.materials
            .insert(mat.index(), self.scene.materials.len() - 1);
        Ok(self.scene.materials.len() - 1)
    }

    fn read_texture(&mut self, src: usize, label: &str) -> Result<(), GltfError> {
        if self.textures.contains_key(&src) {
            return Ok(());
        }
        let data = self
            .images
            .get(src)
            .ok_or_else(|| self.err(format!("{label}: image {src} is missing")))?;
        let rgba8 =
            srgb8_rgba(data).map_err(|e| self.err(format!("{label}: image {src}: {}", e.what)))?;
        self.scene.textures.push(Texture {
            width: data.width,
            height: data.height,
            rgba8,
        });
        self.textures.insert(src, self.scene.textures.len() - 1);
        Ok(())
    }

    /// The scene's index of primitive `prim` of `mesh` (read the first time).
    fn mesh_index(
        &mut self,
        mesh: &gltf::Mesh,
        prim: &gltf::Primitive,
        label: &str,
    ) -> Result<usize, GltfError> {
        let key = (mesh.index(), prim.index());
        if let Some(&m) = self.meshes.get(&key) {
            return Ok(m);
        }
        let m = read_primitive(prim, self.buffers)
            .map_err(|e| self.err(format!("{label}: mesh {}: {}", mesh.index(), e.what)))?;
        self.scene.meshes.push(m);
        self.meshes.insert(key, self.scene.meshes.len() - 1);
        Ok(self.scene.meshes.len() - 1)
    }
}

/// Says which external buffer is missing and which nodes need it.
fn explain_import_error(path: &Path, e: gltf::Error) -> String {
    if std::fs::metadata(path).is_ok_and(|m| m.len() == 0) {
        return "the file is empty (0 bytes): expected a glTF 2.0 document (.gltf JSON or .glb)"
            .to_string();
    }
    let Ok(doc) = gltf::Gltf::open(path) else {
        return format!("cannot read glTF: {e}");
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let uses = |p: &gltf::Primitive, buffer: usize| {
        p.attributes()
            .any(|(_, a)| a.view().is_some_and(|v| v.buffer().index() == buffer))
            || p.indices()
                .and_then(|a| a.view())
                .is_some_and(|v| v.buffer().index() == buffer)
    };
    let mut missing = Vec::new();
    for buffer in doc.buffers() {
        if let gltf::buffer::Source::Uri(uri) = buffer.source()
            && !uri.starts_with("data:")
            && !dir.join(uri).exists()
        {
            let users: Vec<String> = doc
                .nodes()
                .filter(|n| {
                    n.mesh()
                        .is_some_and(|m| m.primitives().any(|p| uses(&p, buffer.index())))
                })
                .map(|n| node_label(&n))
                .collect();
            let users = if users.is_empty() {
                "no node".to_string()
            } else {
                users.join(", ")
            };
            missing.push(format!(
                "buffer {} '{uri}' is missing (looked for {}); it holds the geometry of {users}",
                buffer.index(),
                dir.join(uri).display()
            ));
        }
    }
    if missing.is_empty() {
        format!("cannot read glTF: {e}")
    } else {
        missing.join("; ")
    }
}

fn read_primitive(
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
) -> Result<Mesh, GltfError> {
    check_primitive(prim, buffers)?;
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or(GltfError::content(
            "the primitive's POSITION data cannot be read".into(),
        ))?
        .map(Vec3::from)
        .collect();
    if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(GltfError::content(format!(
            "vertex {i} of POSITION is {p}: positions must be finite numbers"
        )));
    }
    let uvs: Vec<Vec2> = match reader.read_tex_coords(0) {
        Some(t) => t.into_f32().map(Vec2::from).collect(),
        None => Vec::new(),
    };
    let flat: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if !flat.len().is_multiple_of(3) {
        return Err(GltfError::content(format!(
            "{} indices is not a multiple of 3",
            flat.len()
        )));
    }
    if let Some(bad) = flat.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(GltfError::content(format!(
            "index {bad} is out of range for {} vertices",
            positions.len()
        )));
    }
    let triangles = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok(Mesh {
        positions,
        uvs,
        colors: Vec::new(),
        triangles,
    })
}
