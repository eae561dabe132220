//! One RGB-D (or RGB-only) image with its known camera: loading it from BOP files, the
//! half-size copy the coarse passes use, and the pinhole geometry (rays, projection,
//! points on a plane) every stage reads it through.

use super::PerceptionError;
use super::bop::BopCamera;
use super::bop_frames::camera_of;
use super::gravity::{INLIER_M, UpSource, camera_on_plane, support_plane};
use super::metrics::PinholeK;
use crate::scene::Camera;
use glam::{Affine3A, Vec2, Vec3};
use std::path::Path;

/// One RGB-D (or RGB-only) image with its known camera.
#[derive(Clone, Debug)]
pub struct Observation {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// BOP intrinsics (pixel centres at integers).
    pub k: PinholeK,
    /// The renderer's camera (its pose in the renderer's world).
    pub camera: Camera,
    /// sRGB colour in [0, 1], row-major from the top-left pixel.
    pub rgb: Vec<Vec3>,
    /// Camera z in metres (0: no return), or None without a depth image.
    pub depth: Option<Vec<f32>>,
    /// Where its up (the camera's pose) comes from.
    pub up: UpSource,
}

impl Observation {
    /// Reads an RGB PNG, an optional 16-bit depth PNG and the image's BOP camera.
    pub fn load(
        rgb: &Path,
        depth: Option<&Path>,
        cam: &BopCamera,
    ) -> Result<Observation, PerceptionError> {
        let img = image::open(rgb).map_err(|e| {
            PerceptionError::Image(format!("cannot read the RGB image {}: {e}", rgb.display()))
        })?;
        if !img.color().has_color() {
            return Err(PerceptionError::Image(format!(
                "{}: the RGB image is {:?}, greyscale{}; give the colour image (8- or 16-bit RGB or RGBA PNG)",
                rgb.display(),
                img.color(),
                if img.color() == image::ColorType::L16 {
                    ": is this the depth image?"
                } else {
                    ""
                }
            )));
        }
        let img = img.to_rgb8();
        let (w, h) = (img.width() as usize, img.height() as usize);
        cam.check_image_size(w, h)
            .map_err(|e| PerceptionError::Input(format!("{}: {e}", rgb.display())))?;
        let rgb_px = img
            .pixels()
            .map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0)
            .collect();
        let depth = match depth {
            None => None,
            Some(p) => {
                let (dw, dh, mm) = super::dataset::read_depth_mm(p, cam.depth_scale)?;
                if (dw, dh) != (w, h) {
                    return Err(PerceptionError::Input(format!(
                        "the depth image {} is {dw} x {dh}; the RGB image {} is {w} x {h}",
                        p.display(),
                        rgb.display()
                    )));
                }
                Some(super::bop_frames::depth_in_metres(&mm))
            }
        };
        let (cam, up) = match (&cam.camera_from_world, &depth) {
            (Some(_), _) => (cam.clone(), UpSource::Given),
            (None, Some(d)) => {
                let plane = support_plane(d, w, &cam.k, 0).ok_or_else(|| {
                    PerceptionError::Input(format!(
                        "{}: the camera has no pose (cam_R_w2c, cam_t_w2c in scene_camera.json) and its depth shows no support plane facing up the image (at least a tenth of the points within {:.0} mm of one): give the camera's pose",
                        rgb.display(),
                        INLIER_M * 1000.0
                    ))
                })?;
                (camera_on_plane(cam, &plane), UpSource::FromDepth(plane))
            }
            (None, None) => {
                return Err(PerceptionError::Input(format!(
                    "{}: the camera has no pose (cam_R_w2c, cam_t_w2c in scene_camera.json) and there is no depth image to find the support plane in: perception needs one of them to know where up is",
                    rgb.display()
                )));
            }
        };
        Ok(Observation {
            width: w,
            height: h,
            k: cam.k,
            camera: camera_of(&cam, w as u32, h as u32)?,
            rgb: rgb_px,
            depth,
            up,
        })
    }

    /// The observation at half the resolution: colours averaged over 2 x 2 pixels, the
    /// depth of their top-left pixel (averaging would invent surfaces between two), the
    /// intrinsics halved (BOP's pixel centres at integers: c' = (c + 0.5) / 2 - 0.5).
    pub fn half(&self) -> Observation {
        let (w, h) = (self.width / 2, self.height / 2);
        let at = |x: usize, y: usize| y * self.width + x;
        let rgb = (0..w * h)
            .map(|i| {
                let (x, y) = (2 * (i % w), 2 * (i / w));
                (self.rgb[at(x, y)]
                    + self.rgb[at(x + 1, y)]
                    + self.rgb[at(x, y + 1)]
                    + self.rgb[at(x + 1, y + 1)])
                    / 4.0
            })
            .collect();
        let depth = self.depth.as_ref().map(|d| {
            (0..w * h)
                .map(|i| d[at(2 * (i % w), 2 * (i / w))])
                .collect()
        });
        let k = PinholeK {
            fx: self.k.fx / 2.0,
            fy: self.k.fy / 2.0,
            cx: (self.k.cx + 0.5) / 2.0 - 0.5,
            cy: (self.k.cy + 0.5) / 2.0 - 0.5,
        };
        let camera = Camera {
            projection: crate::scene::Projection::OpenCv {
                intrinsics: crate::scene::Intrinsics {
                    fx: k.fx as f32,
                    fy: k.fy as f32,
                    cx: k.cx as f32 + 0.5,
                    cy: k.cy as f32 + 0.5,
                },
                width: w as u32,
                height: h as u32,
            },
            ..self.camera.clone()
        };
        Observation {
            width: w,
            height: h,
            k,
            camera,
            rgb,
            depth,
            up: self.up,
        }
    }

    /// Pixel (u, v)'s ray in the camera frame, scaled to camera z = 1.
    pub fn ray(&self, u: f32, v: f32) -> Vec3 {
        Vec3::new(
            (u - self.k.cx as f32) / self.k.fx as f32,
            (v - self.k.cy as f32) / self.k.fy as f32,
            1.0,
        )
    }

    /// The world point pixel `i` sees at camera depth `z`.
    pub fn world_point(&self, i: usize, z: f32) -> Vec3 {
        let (u, v) = ((i % self.width) as f32, (i / self.width) as f32);
        self.camera
            .world_from_camera
            .transform_point3(self.ray(u, v) * z)
    }

    /// The pixel (u, v) of world point `p`, if it is in front of the camera.
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        let c = self.camera.world_from_camera.inverse().transform_point3(p);
        (c.z > 1e-3).then(|| {
            Vec2::new(
                self.k.fx as f32 * c.x / c.z + self.k.cx as f32,
                self.k.fy as f32 * c.y / c.z + self.k.cy as f32,
            )
        })
    }

    /// Camera depth at which pixel `i`'s ray meets the horizontal plane y = `height`.
    pub fn plane_depth(&self, i: usize, height: f32) -> Option<f32> {
        let (u, v) = ((i % self.width) as f32, (i / self.width) as f32);
        let wfc: Affine3A = self.camera.world_from_camera;
        let dir = wfc.transform_vector3(self.ray(u, v));
        let eye = Vec3::from(wfc.translation);
        (dir.y.abs() > 1e-6)
            .then(|| (height - eye.y) / dir.y)
            .filter(|&z| z > 0.0)
    }
}
