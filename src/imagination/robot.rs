//! The robot: a mobile manipulator with a round base, a torso, a pan-tilt head carrying
//! an OpenCV camera, and one arm (shoulder pan and lift, elbow, wrist) with a gripper.
//!
//! Base frame: origin on the floor under the base centre, +Y up, the robot faces -Z.
//! At pan = tilt = 0 the camera looks along the base's -Z with +X to its right.

use super::shapes;
use crate::scene::{Intrinsics, Mesh, Projection};
use glam::{Affine3A, Mat3, Quat, Vec3};

/// Joint values in radians (and metres for the gripper opening).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Joints {
    /// Head rotation about the vertical axis, positive to the robot's left.
    pub head_pan: f32,
    /// Head rotation about its horizontal axis, positive up.
    pub head_tilt: f32,
    /// Arm rotation about the vertical axis at the shoulder.
    pub shoulder_pan: f32,
    /// Upper arm elevation above the horizontal.
    pub shoulder_lift: f32,
    /// Forearm angle relative to the upper arm.
    pub elbow: f32,
    /// Gripper angle relative to the forearm.
    pub wrist: f32,
    /// Gripper opening in metres.
    pub gripper: f32,
}

/// The robot model: where it stands, its dimensions and its joint values.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Entity id (`robot_1`).
    pub id: String,
    /// World from base.
    pub world_from_base: Affine3A,
    /// Overall height in metres (the camera sits just below).
    pub height: f32,
    /// Joint values.
    pub joints: Joints,
    /// Camera intrinsics at `image_size`.
    pub intrinsics: Intrinsics,
    /// Native image size of the camera.
    pub image_size: (u32, u32),
}

/// Upper arm and forearm lengths.
pub const ARM_LINKS: (f32, f32) = (0.35, 0.32);
/// Base radius.
pub const BASE_RADIUS: f32 = 0.25;
const BASE_HEIGHT: f32 = 0.3;
const GRIPPER_LENGTH: f32 = 0.08;

impl Robot {
    /// A robot `height` tall standing at `position` (on the floor) facing `yaw` (radians
    /// about +Y; 0 faces -Z), with a 640x480 camera of 525 px focal length (Kinect-like).
    pub fn new(id: &str, position: Vec3, yaw: f32, height: f32) -> Robot {
        Robot {
            id: id.to_string(),
            world_from_base: Affine3A::from_rotation_translation(
                Quat::from_rotation_y(yaw),
                position,
            ),
            height,
            joints: Joints {
                gripper: 0.06,
                // Tucked: the arm hangs beside the torso, out of the camera's view.
                shoulder_lift: -1.5,
                elbow: 0.0,
                ..Default::default()
            },
            intrinsics: Intrinsics::KINECT,
            image_size: Intrinsics::KINECT_SIZE,
        }
    }

    fn head_pivot(&self) -> Vec3 {
        Vec3::new(0.0, self.height - 0.12, 0.0)
    }

    fn shoulder(&self) -> Vec3 {
        Vec3::new(0.2, 0.72 * self.height, 0.08)
    }

    /// Base from head (after pan and tilt).
    fn base_from_head(&self) -> Affine3A {
        Affine3A::from_translation(self.head_pivot())
            * Affine3A::from_quat(Quat::from_rotation_y(self.joints.head_pan))
            * Affine3A::from_quat(Quat::from_rotation_x(self.joints.head_tilt))
    }

    /// World from camera in the OpenCV frame (x right, y down, z forward).
    pub fn world_from_camera(&self) -> Affine3A {
        let head_from_camera = Affine3A::from_mat3_translation(
            Mat3::from_diagonal(Vec3::new(1.0, -1.0, -1.0)),
            Vec3::new(0.0, 0.02, -0.09),
        );
        self.world_from_base * self.base_from_head() * head_from_camera
    }

    /// The camera's projection.
    pub fn projection(&self) -> Projection {
        Projection::OpenCv {
            intrinsics: self.intrinsics,
            width: self.image_size.0,
            height: self.image_size.1,
        }
    }

    /// Points the head camera at world point `target` (the look-at schema).
    pub fn look_at(&mut self, target: Vec3) {
        let d = self.world_from_base.inverse().transform_point3(target) - self.head_pivot();
        let rho = (d.x * d.x + d.z * d.z).sqrt();
        self.joints.head_pan = (-d.x).atan2(-d.z);
        self.joints.head_tilt = d.y.atan2(rho);
    }

    /// Base from shoulder (after the shoulder pan).
    fn base_from_shoulder(&self) -> Affine3A {
        Affine3A::from_translation(self.shoulder())
            * Affine3A::from_quat(Quat::from_rotation_y(self.joints.shoulder_pan))
    }

    /// Arm points in the shoulder frame: shoulder, elbow, wrist, gripper tip.
    fn arm_points(&self) -> [Vec3; 4] {
        let (l1, l2) = ARM_LINKS;
        let j = &self.joints;
        let dir = |a: f32| Vec3::new(0.0, a.sin(), -a.cos());
        let a1 = j.shoulder_lift;
        let a2 = a1 + j.elbow;
        let a3 = a2 + j.wrist;
        let elbow = dir(a1) * l1;
        let wrist = elbow + dir(a2) * l2;
        let tip = wrist + dir(a3) * GRIPPER_LENGTH;
        [Vec3::ZERO, elbow, wrist, tip]
    }

    /// World from gripper: at the gripper's centre, its -Z along the gripper.
    pub fn world_from_gripper(&self) -> Affine3A {
        let [_, _, wrist, tip] = self.arm_points();
        let along = (tip - wrist).normalize();
        let rot = Quat::from_rotation_arc(Vec3::NEG_Z, along);
        self.world_from_base
            * self.base_from_shoulder()
            * Affine3A::from_rotation_translation(rot, 0.5 * (wrist + tip))
    }

    /// Reaches: joint values that put the gripper centre at world point `target`, the
    /// gripper horizontal (planar two-link inverse kinematics after the shoulder pan).
    /// Returns false (and stretches towards it) when the target is out of reach.
    pub fn reach(&mut self, target: Vec3) -> bool {
        let (l1, l2) = ARM_LINKS;
        let p = (self.world_from_base * Affine3A::from_translation(self.shoulder()))
            .inverse()
            .transform_point3(target);
        self.joints.shoulder_pan = (-p.x).atan2(-p.z);
        // The wrist sits half a gripper behind the target, the gripper horizontal.
        let rho = (p.x * p.x + p.z * p.z).sqrt() - 0.5 * GRIPPER_LENGTH;
        let y = p.y;
        let c2 = (rho * rho + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        let reachable = (-1.0..=1.0).contains(&c2);
        let a2 = -c2.clamp(-1.0, 1.0).acos();
        let a1 = y.atan2(rho) - (l2 * a2.sin()).atan2(l1 + l2 * a2.cos());
        self.joints.shoulder_lift = a1;
        self.joints.elbow = a2;
        self.joints.wrist = -(a1 + a2);
        reachable
    }

    /// The robot's surface in the base frame for its current joints (one mesh: the robot
    /// is one node).
    pub fn mesh(&self) -> Mesh {
        let mut m = shapes::cylinder(BASE_RADIUS, BASE_HEIGHT);
        let torso_h = self.height - BASE_HEIGHT - 0.2;
        m.append(&shapes::cuboid(Vec3::new(0.24, torso_h, 0.24)).transformed(
            Affine3A::from_translation(Vec3::new(0.0, BASE_HEIGHT, 0.05)),
        ));
        m.append(&shapes::cuboid(Vec3::new(0.18, 0.12, 0.14)).transformed(
            self.base_from_head() * Affine3A::from_translation(Vec3::new(0.0, -0.04, 0.0)),
        ));
        let pts = self.arm_points();
        let from = self.base_from_shoulder();
        for (i, w) in [(0usize, 0.07f32), (1, 0.06), (2, 0.05)] {
            let (a, b) = (pts[i], pts[i + 1]);
            let len = (b - a).length();
            let rot = Quat::from_rotation_arc(Vec3::Y, (b - a) / len);
            let link = shapes::cuboid(Vec3::new(w, len, w))
                .transformed(from * Affine3A::from_rotation_translation(rot, a));
            m.append(&link);
        }
        m
    }
}
