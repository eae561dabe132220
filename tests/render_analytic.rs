//! Renders checked against closed forms: pinhole projection and camera-z depth under
//! explicit OpenCV intrinsics, Beer-Lambert absorption with Fresnel inter-reflections in a
//! tinted slab, and the unbent transmission of a thin-walled sheet.

mod common;

use glam::{Affine3A, Vec3};
use naivphys::imagination::demo_scenes::look_at;
use naivphys::imagination::shapes::cuboid;
use naivphys::render::{RenderSettings, Shading};
use naivphys::scene::{Camera, Intrinsics, Material, Projection, Scene};

fn add(scene: &mut Scene, name: &str, size: Vec3, material: Material, bottom_centre: Vec3) {
    scene.add_part(
        name,
        cuboid(size),
        material,
        Affine3A::from_translation(bottom_centre),
    );
}

/// A camera at height `height` over the origin looking straight down (image x = world x).
fn top_down_camera(height: f32, yfov_degrees: f32) -> Camera {
    let eye = Vec3::new(0.0, height, 0.0);
    Camera {
        name: "top".into(),
        world_from_camera: Affine3A::from_mat3_translation(
            glam::Mat3::from_cols(Vec3::X, Vec3::Z, Vec3::NEG_Y),
            eye,
        ),
        projection: Projection::Perspective {
            yfov: yfov_degrees.to_radians(),
            aspect: None,
        },
    }
}

const K: Intrinsics = Intrinsics {
    fx: 500.0,
    fy: 520.0,
    cx: 150.3,
    cy: 100.7,
};

/// A wall whose front face is 2 m in front of a BOP-style camera, and a small marker cube.
fn projection_scene(marker: Vec3) -> Scene {
    let mut s = Scene::default();
    let eye = Vec3::new(0.1, 1.0, 0.2);
    add(
        &mut s,
        "wall",
        Vec3::new(8.0, 8.0, 0.1),
        Material::opaque(Vec3::splat(0.5)),
        Vec3::new(0.1, -3.0, 0.2 - 2.0 - 0.05),
    );
    add(
        &mut s,
        "marker",
        Vec3::splat(0.04),
        Material::opaque(Vec3::X),
        marker - Vec3::new(0.0, 0.02, 0.0),
    );
    s.cameras.push(Camera {
        name: "bop".into(),
        world_from_camera: look_at(eye, eye - Vec3::Z),
        projection: Projection::OpenCv {
            intrinsics: K,
            width: 320,
            height: 240,
        },
    });
    s
}

#[test]
fn opencv_intrinsics_project_and_depth_is_camera_z() {
    let marker = Vec3::new(0.25, 1.12, -1.0);
    let scene = projection_scene(marker);
    // Through the glTF writer and loader, so the intrinsics travel in extras.opencv.
    let dir = std::env::temp_dir().join(format!("naivphys-proj-{}", std::process::id()));
    let path = dir.join("bop.gltf");
    naivphys::scene::gltf_write::write_gltf(&scene, &path).unwrap();
    let loaded = naivphys::scene::gltf_load::load_gltf(&path).unwrap();
    let img = common::render_one(
        &loaded,
        &RenderSettings {
            width: 320,
            height: 240,
            ..Default::default()
        },
    );
    // Every wall pixel: camera z is exactly 2 m (the wall is fronto-parallel).
    let wall: Vec<f32> = img
        .depth
        .iter()
        .zip(&img.instance)
        .filter(|(_, id)| **id == 1)
        .map(|(d, _)| *d)
        .collect();
    assert!(wall.len() > 60_000, "{}", wall.len());
    assert!(
        wall.iter().all(|d| (d - 2.0).abs() < 2e-6),
        "wall depth off by {}",
        wall.iter().map(|d| (d - 2.0).abs()).fold(0.0, f32::max)
    );
    // The marker's mask centroid is K times its centre (camera: x right, y down, z forward).
    let c = loaded.cameras[0]
        .world_from_camera
        .inverse()
        .transform_point3(marker);
    let (u, v) = (K.fx * c.x / c.z + K.cx, K.fy * c.y / c.z + K.cy);
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for (i, id) in img.instance.iter().enumerate() {
        if *id == 2 {
            su += (i % 320) as f32 + 0.5;
            sv += (i / 320) as f32 + 0.5;
            n += 1.0;
        }
    }
    assert!(n > 50.0, "marker covers {n} pixels");
    assert!(
        (su / n - u).abs() < 0.3 && (sv / n - v).abs() < 0.3,
        "centroid ({}, {}) vs projection ({u}, {v})",
        su / n,
        sv / n
    );
}

/// A glass slab of `thickness` between a narrow camera and an emitting white wall.
fn slab_scene(glass: Material, thickness: f32) -> Scene {
    let mut s = Scene::default();
    add(
        &mut s,
        "white_wall",
        Vec3::new(4.0, 4.0, 0.1),
        Material::opaque(Vec3::ONE),
        Vec3::new(0.0, -2.0, -3.0),
    );
    add(
        &mut s,
        "slab",
        Vec3::new(1.0, 1.0, thickness),
        glass,
        Vec3::new(0.0, -0.5, -1.0),
    );
    s.cameras.push(Camera {
        name: "cam".into(),
        world_from_camera: look_at(Vec3::ZERO, -Vec3::Z),
        projection: Projection::Perspective {
            yfov: 2f32.to_radians(),
            aspect: None,
        },
    });
    s
}

fn centre_radiance(scene: &Scene) -> Vec3 {
    let settings = RenderSettings {
        width: 8,
        height: 8,
        shading: Shading::Unlit,
        max_bounces: 16,
        ..Default::default()
    };
    let img = common::render_one(scene, &settings);
    Vec3::from(img.rgb[4 * 8 + 4])
}

#[test]
fn tinted_slab_follows_beer_lambert_with_fresnel_interreflections() {
    let (d, dist) = (0.02f32, 0.01f32);
    let colour = Vec3::new(0.5, 0.8, 1.0);
    let glass = Material::Dielectric {
        ior: 1.5,
        attenuation_color: colour,
        attenuation_distance: dist,
    };
    let got = centre_radiance(&slab_scene(glass, d));
    let r = 0.04f32;
    for k in 0..3 {
        // One pass transmits e^{-sigma d} = colour^(d / dist); internal reflections add a geometric series.
        let a = colour[k].powf(d / dist);
        let expected = (1.0 - r).powi(2) * a / (1.0 - r * r * a * a);
        assert!(
            (got[k] - expected).abs() < 1e-3,
            "channel {k}: {} vs {expected}",
            got[k]
        );
    }
}

#[test]
fn thin_walled_box_is_two_unbent_sheets_with_slab_reflectance() {
    let got = centre_radiance(&slab_scene(Material::ThinDielectric { ior: 1.5 }, 0.02));
    // Each face of the closed box is one thin sheet: R_s = 2R / (1 + R), T_s = 1 - R_s, and
    // light bounces between the two sheets: T = T_s^2 / (1 - R_s^2).
    let r = 0.04f32;
    let rs = 2.0 * r / (1.0 + r);
    let expected = (1.0 - rs).powi(2) / (1.0 - rs * rs);
    assert!(
        (got - Vec3::splat(expected)).abs().max_element() < 1e-4,
        "{got} vs {expected}"
    );
}

#[test]
fn looking_down_into_a_glass_beaker_its_floor_is_a_slab() {
    // Straight down through the open mouth onto the beaker's 2 mm floor, lifted 1 mm over a
    // white emitting table, under a uniform background sky.
    let mut s = Scene::default();
    add(
        &mut s,
        "table",
        Vec3::new(2.0, 0.1, 2.0),
        Material::opaque(Vec3::ONE),
        Vec3::new(0.0, -0.1, 0.0),
    );
    let beaker = naivphys::imagination::shapes::beaker(0.04, 0.1, 0.002);
    s.add_part(
        "beaker",
        beaker,
        Material::glass(1.5),
        Affine3A::from_translation(Vec3::new(0.0, 0.001, 0.0)),
    );
    s.cameras.push(top_down_camera(0.6, 1.0));
    let sky = Vec3::new(0.2, 0.4, 0.8);
    let settings = RenderSettings {
        width: 8,
        height: 8,
        shading: Shading::Unlit,
        background: sky,
        max_bounces: 16,
        ..Default::default()
    };
    let img = common::render_one(&s, &settings);
    assert_eq!(
        img.instance[4 * 8 + 4],
        2,
        "the centre ray hits the beaker floor"
    );
    let got = Vec3::from(img.rgb[4 * 8 + 4]);
    let r = 0.04f32;
    let rs = 2.0 * r / (1.0 + r);
    let expected = sky * rs + Vec3::ONE * (1.0 - rs);
    assert!(
        (got - expected).abs().max_element() < 1e-3,
        "{got} vs {expected}"
    );
}

#[test]
fn lambert_mode_is_cosine_lit_with_hard_shadows() {
    // A grey floor (top at y = 0) under a small raised box, seen from straight above.
    let mut s = Scene::default();
    add(
        &mut s,
        "floor",
        Vec3::new(4.0, 0.1, 4.0),
        Material::opaque(Vec3::splat(0.5)),
        Vec3::new(0.0, -0.1, 0.0),
    );
    let box_centre = Vec3::new(0.0, 0.3, 0.0);
    add(
        &mut s,
        "occluder",
        Vec3::splat(0.1),
        Material::opaque(Vec3::new(0.2, 0.6, 0.9)),
        box_centre - Vec3::new(0.0, 0.05, 0.0),
    );
    s.cameras.push(top_down_camera(2.0, 40.0));
    let settings = RenderSettings {
        width: 200,
        height: 200,
        shading: Shading::Lambert,
        ..Default::default()
    };
    let (l, e, ambient) = (
        settings.light_dir.normalize(),
        settings.light_irradiance,
        settings.ambient,
    );
    let img = common::render_one(&s, &settings);
    let k = s.cameras[0].projection.intrinsics(200, 200);
    let pixel_of = |p: Vec3| {
        let c = s.cameras[0].world_from_camera.inverse().transform_point3(p);
        let (u, v) = (k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy);
        (v as usize) * 200 + u as usize
    };
    let lit = |albedo: Vec3, cos: f32| albedo * (ambient + Vec3::splat(e * cos));
    // The box's shadow: its centre projected along the light onto the floor.
    let shadow = pixel_of(box_centre - l * (box_centre.y / l.y));
    assert_eq!(img.instance[shadow], 1, "the shadow falls on the floor");
    assert!(
        (Vec3::from(img.rgb[shadow]) - Vec3::splat(0.5) * ambient)
            .abs()
            .max_element()
            < 1e-5,
        "shadowed floor is ambient only: {:?}",
        img.rgb[shadow]
    );
    // A floor point away from the shadow, and the box's top face: ambient plus E cos(theta).
    let open = pixel_of(Vec3::new(-0.3, 0.0, -0.3));
    assert!(
        (Vec3::from(img.rgb[open]) - lit(Vec3::splat(0.5), l.y))
            .abs()
            .max_element()
            < 1e-5,
        "{:?}",
        img.rgb[open]
    );
    let top = pixel_of(box_centre + Vec3::new(0.0, 0.05, 0.0));
    assert_eq!(img.instance[top], 2);
    assert!(
        (Vec3::from(img.rgb[top]) - lit(Vec3::new(0.2, 0.6, 0.9), l.y))
            .abs()
            .max_element()
            < 1e-5,
        "{:?}",
        img.rgb[top]
    );
}
