//! The embedded scenes under `scenes/`, generated from the shape library
//! (`naivphys scenes generate`), never edited by hand.
//!
//! Layout: the world is glTF's (+Y up, metres); tables stand on y = 0 and objects rest
//! on the table tops. Glass stands 1 mm above its support so that no two surfaces of
//! different materials coincide: a coplanar glass/table contact is ill-posed for any
//! ray tracer, and at a 0.1 mm gap Mitsuba 3.9.1 (Embree) already lost the light seen
//! through bottle floors (dark ellipses) where this renderer did not.

use super::shapes;
use crate::scene::{Camera, Intrinsics, Material, Mesh, Projection, Scene, Texture};
use glam::{Affine3A, Mat3, Quat, Vec3};

/// Lift of glass above its support, metres.
pub const GLASS_LIFT: f32 = 1e-3;

/// `world_from_camera` (OpenCV frame) of a camera at `eye` looking at `target`, +Y up.
pub fn look_at(eye: Vec3, target: Vec3) -> Affine3A {
    let forward = (target - eye).normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let down = forward.cross(right);
    Affine3A::from_mat3_translation(Mat3::from_cols(right, down, forward), eye)
}

/// Builder that keeps meshes, materials and instances of a scene in step.
struct SceneBuilder {
    scene: Scene,
}

impl SceneBuilder {
    fn new() -> Self {
        SceneBuilder {
            scene: Scene::default(),
        }
    }

    fn add(&mut self, name: &str, mesh: Mesh, material: Material, world_from_object: Affine3A) {
        self.scene.add_part(name, mesh, material, world_from_object);
    }

    fn camera(&mut self, name: &str, eye: Vec3, target: Vec3, projection: Projection) {
        self.scene.cameras.push(Camera {
            name: name.to_string(),
            world_from_camera: look_at(eye, target),
            projection,
        });
    }

    fn finish(self) -> Scene {
        self.scene
    }
}

fn at(x: f32, y: f32, z: f32) -> Affine3A {
    Affine3A::from_translation(Vec3::new(x, y, z))
}

fn perspective() -> Projection {
    Projection::Perspective {
        yfov: 50f32.to_radians(),
        aspect: Some(4.0 / 3.0),
    }
}

const TABLE_TOP: f32 = 0.75;

fn tabletop(with_glass: bool) -> Scene {
    let mut b = SceneBuilder::new();
    let wood = Material::opaque(Vec3::new(0.45, 0.30, 0.18));
    b.add(
        "table",
        shapes::table(Vec3::new(1.2, TABLE_TOP, 0.8), 0.04, 0.05),
        wood,
        Affine3A::IDENTITY,
    );
    b.add(
        "bowl",
        shapes::bowl(0.08, 0.06, 0.004),
        Material::opaque(Vec3::new(0.8, 0.05, 0.05)),
        at(0.0, TABLE_TOP, 0.0),
    );
    // The spoon leans in the bowl: scoop near the bottom, handle over the rim.
    let spoon_pose = Affine3A::from_rotation_translation(
        Quat::from_rotation_z(35f32.to_radians()),
        Vec3::new(-0.035, TABLE_TOP + 0.012, 0.0),
    );
    b.add(
        "spoon",
        shapes::spoon(0.17, 0.036, 0.003),
        Material::opaque(Vec3::new(0.6, 0.6, 0.63)),
        spoon_pose,
    );
    let mug_pose = Affine3A::from_rotation_translation(
        Quat::from_rotation_y(0.6),
        Vec3::new(0.25, TABLE_TOP, -0.05),
    );
    b.add(
        "mug",
        shapes::mug(0.04, 0.1, 0.005),
        Material::opaque(Vec3::new(0.2, 0.35, 0.7)),
        mug_pose,
    );
    if with_glass {
        b.add(
            "bottle",
            shapes::bottle(0.04, 0.25, 0.013, 0.003),
            Material::glass(1.5),
            at(-0.25, TABLE_TOP + GLASS_LIFT, 0.02),
        );
    }
    b.camera(
        "robot_head",
        Vec3::new(0.0, 1.25, 0.75),
        Vec3::new(0.0, 0.82, 0.0),
        perspective(),
    );
    // A BOP-style camera with explicit OpenCV intrinsics (LINEMOD's cam_K).
    let k = Intrinsics {
        fx: 572.4114,
        fy: 573.5704,
        cx: 325.2611,
        cy: 242.049,
    };
    b.camera(
        "bop_camera",
        Vec3::new(0.3, 1.1, 0.6),
        Vec3::new(0.0, 0.8, 0.0),
        Projection::OpenCv {
            intrinsics: k,
            width: 640,
            height: 480,
        },
    );
    b.finish()
}

/// A kitchen tabletop: a red plastic bowl with a spoon in it, a mug and a glass bottle.
pub fn kitchen_tabletop() -> Scene {
    tabletop(true)
}

/// The kitchen tabletop without the bottle: only opaque surfaces.
pub fn tabletop_opaque() -> Scene {
    tabletop(false)
}

/// A sterility-testing lab bench: large and medium rinse-fluid bottles, a beaker,
/// a canister and a drain tray.
pub fn lab_bench() -> Scene {
    let mut b = SceneBuilder::new();
    let top = 0.9;
    b.add(
        "bench",
        shapes::table(Vec3::new(1.6, top, 0.7), 0.04, 0.05),
        Material::opaque(Vec3::new(0.75, 0.75, 0.78)),
        Affine3A::IDENTITY,
    );
    let glass = Material::glass(1.5);
    b.add(
        "large_rinse_fluid_bottle",
        shapes::bottle(0.06, 0.3, 0.02, 0.003),
        glass.clone(),
        at(-0.3, top + GLASS_LIFT, 0.0),
    );
    b.add(
        "medium_rinse_fluid_bottle",
        shapes::bottle(0.045, 0.22, 0.016, 0.003),
        glass.clone(),
        at(-0.12, top + GLASS_LIFT, 0.08),
    );
    b.add(
        "beaker",
        shapes::beaker(0.04, 0.11, 0.002),
        glass,
        at(0.05, top + GLASS_LIFT, -0.05),
    );
    b.add(
        "canister",
        shapes::cylinder(0.035, 0.09),
        Material::opaque(Vec3::new(0.9, 0.85, 0.3)),
        at(0.2, top, 0.05),
    );
    b.add(
        "drain_tray",
        shapes::tray(Vec3::new(0.35, 0.04, 0.25), 0.008),
        Material::opaque(Vec3::new(0.25, 0.25, 0.28)),
        at(0.3, top, -0.15),
    );
    b.camera(
        "robot_head",
        Vec3::new(0.0, 1.4, 0.8),
        Vec3::new(0.0, 0.98, 0.0),
        perspective(),
    );
    b.finish()
}

/// A 9 x 9 checker texture: odd so that it is the same under u or v flips.
pub fn checker_texture(cells: u32) -> Texture {
    let mut rgba8 = Vec::with_capacity((cells * cells * 4) as usize);
    for y in 0..cells {
        for x in 0..cells {
            let v = if (x + y) % 2 == 0 { 230 } else { 30 };
            rgba8.extend_from_slice(&[v, v, v, 255]);
        }
    }
    Texture {
        width: cells,
        height: cells,
        rgba8,
    }
}

/// A solid glass sphere (IOR 1.5) over a checkerboard.
pub fn glass_sphere() -> Scene {
    let mut b = SceneBuilder::new();
    b.scene.textures.push(checker_texture(9));
    let board = Material::Opaque {
        base_color: Vec3::ONE,
        texture: Some(0),
    };
    b.add(
        "checkerboard",
        shapes::cuboid(Vec3::new(1.0, 0.02, 1.0)),
        board,
        at(0.0, -0.02, 0.0),
    );
    b.add(
        "glass_sphere",
        shapes::sphere(0.1),
        Material::glass(1.5),
        at(0.0, GLASS_LIFT, 0.0),
    );
    b.camera(
        "camera",
        Vec3::new(0.0, 0.35, 0.6),
        Vec3::new(0.0, 0.07, 0.0),
        perspective(),
    );
    b.finish()
}

/// Every embedded scene with its file name.
pub fn demo_scenes() -> Vec<(&'static str, Scene)> {
    vec![
        ("kitchen_tabletop.gltf", kitchen_tabletop()),
        ("tabletop_opaque.gltf", tabletop_opaque()),
        ("lab_bench.gltf", lab_bench()),
        ("glass_sphere.gltf", glass_sphere()),
    ]
}

/// Writes every embedded scene into `dir`.
pub fn generate(
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>, crate::scene::SceneError> {
    let mut written = Vec::new();
    for (name, scene) in demo_scenes() {
        let path = dir.join(name);
        crate::scene::gltf_write::write_gltf(&scene, &path)?;
        written.push(path);
    }
    Ok(written)
}
