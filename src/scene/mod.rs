//! The physical scene X: meshes, materials, instances and cameras.
//!
//! Conventions (written once, see ARCHITECTURE.md): the world frame is glTF's,
//! right-handed, +Y up, metres. Transforms are named `a_from_b`: `world_from_object`
//! maps object-space points into the world. Cameras store `world_from_camera` in the
//! OpenCV camera frame (x right, y down, z forward), whatever the source format.
//! Triangle meshes are closed and wound counter-clockwise seen from outside, so that
//! geometric normals point out of the solid; dielectrics rely on this.

pub mod error;
pub mod gltf_load;
pub mod gltf_write;
pub mod ply;

pub use error::{GltfError, SceneError};
pub use gltf_load::nodes_under;

use glam::{Affine3A, Mat3, Vec2, Vec3};

/// An indexed triangle mesh in object space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions in metres.
    pub positions: Vec<Vec3>,
    /// Texture coordinates, one per vertex, or empty.
    pub uvs: Vec<Vec2>,
    /// Vertex colours as a model file stores them (sRGB, 0 to 1), one per vertex, or
    /// empty.
    pub colors: Vec<Vec3>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Appends `other` to this mesh (a union of components, not a boolean union).
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        let n = self.positions.len();
        let need_uvs = !self.uvs.is_empty() || !other.uvs.is_empty();
        let need_colors = !self.colors.is_empty() || !other.colors.is_empty();
        self.positions.extend_from_slice(&other.positions);
        if need_uvs {
            extend_per_vertex(
                &mut self.uvs,
                n,
                &other.uvs,
                other.positions.len(),
                Vec2::ZERO,
            );
        }
        if need_colors {
            // A part without colours is grey, as an uncoloured model renders.
            let grey = Vec3::splat(0.5);
            extend_per_vertex(
                &mut self.colors,
                n,
                &other.colors,
                other.positions.len(),
                grey,
            );
        }
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }

    /// Returns the mesh with every vertex mapped by `object_from_part`.
    pub fn transformed(mut self, object_from_part: Affine3A) -> Mesh {
        for p in &mut self.positions {
            *p = object_from_part.transform_point3(*p);
        }
        if object_from_part.matrix3.determinant() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
        self
    }

    /// Signed volume (positive for a closed mesh with outward normals).
    pub fn signed_volume(&self) -> f32 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Axis-aligned bounds `(min, max)`; `(0, 0)` for an empty mesh.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        if self.positions.is_empty() {
            return (Vec3::ZERO, Vec3::ZERO);
        }
        self.positions.iter().fold(
            (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        )
    }

    /// Number of edges used by other than exactly two triangles (0 for a closed 2-manifold).
    pub fn open_edge_count(&self) -> usize {
        let mut edges = std::collections::HashMap::<(u32, u32), i32>::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                // +1 for a->b, -1 for b->a: a consistently oriented closed mesh sums to 0.
                let key = (a.min(b), a.max(b));
                *edges.entry(key).or_default() += if a < b { 1 } else { -1 };
            }
        }
        edges.values().filter(|v| **v != 0).count()
    }
}

/// Per-vertex values of a mesh of `n` vertices (padded with `fill` when it had none)
/// followed by those of a part of `m` vertices (`fill` when it has none).
fn extend_per_vertex<T: Copy>(values: &mut Vec<T>, n: usize, part: &[T], m: usize, fill: T) {
    values.resize(n, fill);
    if part.is_empty() {
        values.resize(n + m, fill);
    } else {
        values.extend_from_slice(part);
    }
}

/// Index into [`Scene::textures`].
pub type TextureId = usize;

/// An sRGB-encoded RGBA8 texture, sampled with nearest filtering and repeat wrapping.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Row-major RGBA8 texels, first row at v = 0 (glTF's convention).
    pub rgba8: Vec<u8>,
}

/// A surface material. The family is closed: the renderer matches on it once.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    /// An opaque surface with a linear-RGB base colour, optionally times a texture.
    Opaque {
        /// Linear RGB base colour (glTF `baseColorFactor`).
        base_color: Vec3,
        /// Base colour texture, multiplied with `base_color`.
        texture: Option<TextureId>,
    },
    /// A closed refracting dielectric (glTF transmission + volume): glass, clear plastic, water.
    Dielectric {
        /// Index of refraction inside; the outside is air (1.0).
        ior: f32,
        /// Linear RGB colour that white light has after `attenuation_distance` inside.
        attenuation_color: Vec3,
        /// Distance in metres; infinite means no absorption.
        attenuation_distance: f32,
    },
    /// A thin-walled dielectric (glTF transmission without volume): light passes
    /// without bending, reflected with the slab's total Fresnel reflectance.
    ThinDielectric {
        /// Index of refraction of the sheet.
        ior: f32,
    },
}

impl Material {
    /// An opaque, untextured material.
    pub fn opaque(base_color: Vec3) -> Material {
        Material::Opaque {
            base_color,
            texture: None,
        }
    }

    /// Clear glass of the given IOR.
    pub fn glass(ior: f32) -> Material {
        Material::Dielectric {
            ior,
            attenuation_color: Vec3::ONE,
            attenuation_distance: f32::INFINITY,
        }
    }

    /// Beer-Lambert absorption coefficient per metre, per channel.
    pub fn absorption_per_metre(&self) -> Vec3 {
        match self {
            Material::Dielectric {
                attenuation_color,
                attenuation_distance,
                ..
            } if attenuation_distance.is_finite() && *attenuation_distance > 0.0 => {
                -attenuation_color.max(Vec3::splat(1e-6)).ln() / *attenuation_distance
            }
            _ => Vec3::ZERO,
        }
    }
}

/// One drawable part of the scene: a mesh with a material placed in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// Name of the glTF node (or entity id) the part belongs to.
    pub name: String,
    /// The glTF node index; renders write `node + 1` into instance images.
    pub node: u32,
    /// Index into [`Scene::meshes`].
    pub mesh: usize,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// Object to world transform.
    pub world_from_object: Affine3A,
}

/// The eight corners of the box `lo..hi`, corner c taking x from `hi` where bit 0 of c
/// is set, y where bit 1 is, z where bit 2 is.
pub fn box_corners(lo: Vec3, hi: Vec3) -> [Vec3; 8] {
    std::array::from_fn(|c| {
        Vec3::new(
            if c & 1 == 0 { lo.x } else { hi.x },
            if c & 2 == 0 { lo.y } else { hi.y },
            if c & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// A pinhole camera with OpenCV intrinsics for a given image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length in pixels along x.
    pub fx: f32,
    /// Focal length in pixels along y.
    pub fy: f32,
    /// Principal point x in pixels (pixel centres at half-integers).
    pub cx: f32,
    /// Principal point y in pixels.
    pub cy: f32,
}

impl Intrinsics {
    /// The pixel (continuous, OpenCV: pixel centres at half-integers) a camera-frame
    /// point in front of the camera (z > 0) projects to.
    pub fn pixel(&self, q: Vec3) -> Vec2 {
        Vec2::new(self.fx * q.x / q.z + self.cx, self.fy * q.y / q.z + self.cy)
    }

    /// The Kinect-class camera the project imagines with when none is given: 640x480
    /// pixels (see [`Intrinsics::KINECT_SIZE`]), f = 525 px, principal point at the centre.
    pub const KINECT: Intrinsics = Intrinsics {
        fx: 525.0,
        fy: 525.0,
        cx: 319.5,
        cy: 239.5,
    };
    /// The image size of [`Intrinsics::KINECT`].
    pub const KINECT_SIZE: (u32, u32) = (640, 480);
}

/// How a camera's intrinsics are defined, so that they can follow the render size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// glTF perspective: vertical field of view in radians and optional aspect ratio.
    Perspective {
        /// Vertical field of view, radians.
        yfov: f32,
        /// Width over height; `None` means that of the image.
        aspect: Option<f32>,
    },
    /// Explicit OpenCV intrinsics for an image of `width` x `height` (BOP's `cam_K`).
    OpenCv {
        /// The intrinsics at the native size.
        intrinsics: Intrinsics,
        /// Native width in pixels.
        width: u32,
        /// Native height in pixels.
        height: u32,
    },
}

impl Projection {
    /// The intrinsics for an image of `width` x `height`; explicit intrinsics scale with the size.
    ///
    /// ```
    /// use naivphys::scene::Projection;
    /// let p = Projection::Perspective { yfov: std::f32::consts::FRAC_PI_2, aspect: None };
    /// let k = p.intrinsics(640, 480);
    /// assert!((k.fy - 240.0).abs() < 1e-3 && (k.fx - 240.0).abs() < 1e-3);
    /// assert_eq!((k.cx, k.cy), (320.0, 240.0));
    /// ```
    pub fn intrinsics(&self, width: u32, height: u32) -> Intrinsics {
        let (w, h) = (width as f32, height as f32);
        match *self {
            Projection::Perspective { yfov, aspect } => {
                let t = (0.5 * yfov).tan();
                let aspect = aspect.unwrap_or(w / h);
                Intrinsics {
                    fx: w / (2.0 * aspect * t),
                    fy: h / (2.0 * t),
                    cx: 0.5 * w,
                    cy: 0.5 * h,
                }
            }
            Projection::OpenCv {
                intrinsics: k,
                width: nw,
                height: nh,
            } => {
                let (sx, sy) = (w / nw as f32, h / nh as f32);
                Intrinsics {
                    fx: k.fx * sx,
                    fy: k.fy * sy,
                    cx: k.cx * sx,
                    cy: k.cy * sy,
                }
            }
        }
    }
}

/// A named camera placed in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Camera name (glTF camera or node name).
    pub name: String,
    /// Camera (OpenCV frame) to world.
    pub world_from_camera: Affine3A,
    /// Projection model.
    pub projection: Projection,
}

/// glTF's camera frame looks along -Z with +Y up; OpenCV's along +Z with +Y down.
pub fn gltf_camera_from_opencv_camera() -> Affine3A {
    Affine3A::from_mat3(Mat3::from_diagonal(Vec3::new(1.0, -1.0, -1.0)))
}

/// A whole scene: the mesh library, materials, textures, instances and cameras.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// Meshes, referenced by instances.
    pub meshes: Vec<Mesh>,
    /// Materials, referenced by instances.
    pub materials: Vec<Material>,
    /// Textures, referenced by materials.
    pub textures: Vec<Texture>,
    /// Placed parts.
    pub instances: Vec<Instance>,
    /// Cameras, in file order.
    pub cameras: Vec<Camera>,
}

impl Scene {
    /// Adds a part with its own mesh and material and returns its instance index, which is
    /// also its node index (as the glTF writer numbers nodes).
    pub fn add_part(
        &mut self,
        name: &str,
        mesh: Mesh,
        material: Material,
        world_from_object: Affine3A,
    ) -> usize {
        self.meshes.push(mesh);
        self.materials.push(material);
        self.instances.push(Instance {
            name: name.to_string(),
            node: self.instances.len() as u32,
            mesh: self.meshes.len() - 1,
            material: self.materials.len() - 1,
            world_from_object,
        });
        self.instances.len() - 1
    }

    /// The camera named `name`, or the first camera when `name` is `None`.
    pub fn camera(&self, name: Option<&str>) -> Result<&Camera, SceneError> {
        match name {
            None => self
                .cameras
                .first()
                .ok_or_else(|| SceneError::NoCamera("the scene has no camera".to_string())),
            Some(n) => self.cameras.iter().find(|c| c.name == n).ok_or_else(|| {
                let names: Vec<_> = self.cameras.iter().map(|c| c.name.as_str()).collect();
                SceneError::NoCamera(format!(
                    "no camera named '{n}'; the scene has: {}",
                    names.join(", ")
                ))
            }),
        }
    }
}
