//! Where BOP data meets the renderer: the one place its conventions are converted.
//!
//! BOP: millimetres, a world with z up (REP 103) for the camera's known pose, OpenCV
//! intrinsics with pixel (u, v)'s centre at (u, v), x_camera = R x_model + t.
//! The renderer: metres, glTF's world (+Y up), the same OpenCV camera axes, pixel centres
//! at half-integers. So: the world turns by -90 degrees about x (z up to y up), lengths
//! scale by 1/1000, and the principal point moves by half a pixel.

use super::PerceptionError;
use super::bop::BopCamera;
use super::metrics::RigidPose;
use crate::scene::{Camera, Intrinsics, Mesh, Projection};
use glam::{Affine3A, DMat3, DVec3, Mat3, Vec3};

/// The renderer's world from BOP's z-up world (both in metres).
pub fn world_from_bop_world() -> Affine3A {
    Affine3A::from_rotation_x(-std::f32::consts::FRAC_PI_2)
}

fn affine_m(p: &RigidPose) -> Affine3A {
    let r = p.r.as_mat3();
    Affine3A::from_mat3_translation(r, (p.t * 1e-3).as_vec3())
}

/// The renderer's camera for a BOP image of `width` x `height` pixels (its pose from
/// `cam_R_w2c`, `cam_t_w2c`, which perception needs: it is where gravity points).
pub fn camera_of(cam: &BopCamera, width: u32, height: u32) -> Result<Camera, PerceptionError> {
    let camera_from_world = cam.camera_from_world.ok_or(PerceptionError::Input("the camera has no pose (cam_R_w2c, cam_t_w2c in scene_camera.json): perception needs it to know where up is".into(),))?;
    let world_from_camera = world_from_bop_world() * affine_m(&camera_from_world).inverse();
    Ok(Camera {
        name: "bop".into(),
        world_from_camera,
        projection: Projection::OpenCv {
            intrinsics: Intrinsics {
                fx: cam.k.fx as f32,
                fy: cam.k.fy as f32,
                cx: cam.k.cx as f32 + 0.5,
                cy: cam.k.cy as f32 + 0.5,
            },
            width,
            height,
        },
    })
}

/// The renderer's `world_from_object` of a model in BOP pose `camera_from_model` (mm)
/// seen by `camera` (from [`camera_of`]).
pub fn world_from_model(camera: &Camera, camera_from_model: &RigidPose) -> Affine3A {
    camera.world_from_camera * affine_m(camera_from_model)
}

/// The BOP pose (mm) of an object at `world_from_object` seen by `camera`.
pub fn bop_pose(camera: &Camera, world_from_object: Affine3A) -> RigidPose {
    let c = camera.world_from_camera.inverse() * world_from_object;
    let m = Mat3::from(c.matrix3);
    RigidPose {
        r: DMat3::from_cols(
            m.x_axis.as_dvec3(),
            m.y_axis.as_dvec3(),
            m.z_axis.as_dvec3(),
        ),
        t: Vec3::from(c.translation).as_dvec3() * 1000.0,
    }
}

/// A BOP model (vertices in mm) as a renderer mesh in metres.
pub fn mesh_from_model(points_mm: &[DVec3], triangles: &[[u32; 3]]) -> Mesh {
    Mesh {
        positions: points_mm.iter().map(|p| (*p * 1e-3).as_vec3()).collect(),
        uvs: Vec::new(),
        colors: Vec::new(),
        triangles: triangles.to_vec(),
    }
}

/// A BOP depth image (mm, 0 = no return) as the hypothesis stage's observation
/// (camera z in metres).
pub fn depth_in_metres(depth_mm: &[f64]) -> Vec<f32> {
    depth_mm.iter().map(|&d| (d * 1e-3) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::metrics::PinholeK;

    fn camera() -> BopCamera {
        // A camera 1.4 m up looking down at 40 degrees along world +x (BOP, z up).
        let down = 40f64.to_radians();
        let forward = DVec3::new(down.cos(), 0.0, -down.sin());
        let right = DVec3::new(0.0, -1.0, 0.0);
        let below = forward.cross(right);
        let world_from_camera = DMat3::from_cols(right, below, forward);
        let eye = DVec3::new(-900.0, 0.0, 1400.0);
        let r = world_from_camera.transpose();
        BopCamera {
            k: PinholeK {
                fx: 280.0,
                fy: 280.0,
                cx: 159.5,
                cy: 119.5,
            },
            depth_scale: 1.0,
            camera_from_world: Some(RigidPose { r, t: -(r * eye) }),
        }
    }

    #[test]
    fn a_model_point_projects_to_the_same_pixel_both_ways() {
        let cam = camera();
        let ours = camera_of(&cam, 320, 240).unwrap();
        let pose = RigidPose {
            r: DMat3::from_rotation_y(0.4),
            t: DVec3::new(30.0, -20.0, 1100.0),
        };
        let p = DVec3::new(12.0, 40.0, -5.0);
        // BOP: pixel centre at integers.
        let bop_px = cam.k.project(pose.apply(p));
        let world = world_from_model(&ours, &pose).transform_point3((p * 1e-3).as_vec3());
        let px = crate::imagination::compiler::project(&ours, world).unwrap();
        assert!(
            (px.as_dvec2() - (bop_px + 0.5)).length() < 1e-3,
            "{px} {bop_px}"
        );
        // The round trip gives the pose back.
        let back = bop_pose(&ours, world_from_model(&ours, &pose));
        assert!((back.t - pose.t).length() < 1e-3);
        assert!(
            (back.r - pose.r)
                .to_cols_array()
                .iter()
                .all(|x| x.abs() < 1e-6)
        );
        // BOP's up (+z) is the renderer's +Y.
        let up = world_from_bop_world().transform_vector3(Vec3::Z);
        assert!((up - Vec3::Y).length() < 1e-6);
        // The camera looks down: its forward axis has a negative Y in our world.
        assert!(ours.world_from_camera.transform_vector3(Vec3::Z).y < -0.6);
    }

    #[test]
    fn a_camera_without_a_pose_is_refused() {
        let mut cam = camera();
        cam.camera_from_world = None;
        assert!(
            camera_of(&cam, 320, 240)
                .unwrap_err()
                .to_string()
                .contains("cam_R_w2c")
        );
    }
}
