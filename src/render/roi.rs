//! The region of interest a hypothesis stage renders: which image pixels a target
//! covers and at what step, chosen once per step for all its hypotheses.

use super::RenderError;

/// A region of interest: the image pixels a target covers, and how many image pixels
/// along each axis one target pixel stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Roi {
    /// Left column, image pixels.
    pub x: u32,
    /// Top row, image pixels.
    pub y: u32,
    /// Width, image pixels.
    pub width: u32,
    /// Height, image pixels.
    pub height: u32,
    /// Image pixels per target pixel (1: full resolution).
    pub step: u32,
}

impl Roi {
    /// The whole `width` x `height` image at full resolution.
    pub fn full(width: u32, height: u32) -> Roi {
        Roi {
            x: 0,
            y: 0,
            width,
            height,
            step: 1,
        }
    }

    /// Target image size in target pixels.
    pub fn target_size(&self) -> (u32, u32) {
        (
            self.width.div_ceil(self.step),
            self.height.div_ceil(self.step),
        )
    }

    /// Refuses a region that is empty, has no step or leaves the `width` x `height`
    /// image.
    pub fn check_within(&self, width: u32, height: u32) -> Result<(), RenderError> {
        let inside = self.x as u64 + self.width as u64 <= width as u64
            && self.y as u64 + self.height as u64 <= height as u64;
        if self.width == 0 || self.height == 0 || self.step == 0 || !inside {
            return Err(RenderError::Input(format!(
                "the region {} x {} at ({}, {}) with step {} is not a non-empty part of the {width} x {height} image with a step of at least 1",
                self.width, self.height, self.x, self.y, self.step
            )));
        }
        Ok(())
    }

    /// Target pixels per image.
    pub fn target_pixels(&self) -> u64 {
        let (w, h) = self.target_size();
        w as u64 * h as u64
    }

    /// The smallest ROI holding the pixel box `lo..hi` (inclusive, may reach outside
    /// the image) grown by `margin` pixels, clamped to the `width` x `height` image.
    /// None when it lies wholly outside.
    pub fn around(
        lo: glam::Vec2,
        hi: glam::Vec2,
        margin: u32,
        step: u32,
        width: u32,
        height: u32,
    ) -> Option<Roi> {
        let m = margin as f32;
        let x0 = (lo.x - m).floor().max(0.0);
        let y0 = (lo.y - m).floor().max(0.0);
        let x1 = (hi.x + m).ceil().min(width as f32 - 1.0);
        let y1 = (hi.y + m).ceil().min(height as f32 - 1.0);
        if !(x0 <= x1 && y0 <= y1) {
            return None;
        }
        Some(Roi {
            x: x0 as u32,
            y: y0 as u32,
            width: (x1 - x0) as u32 + 1,
            height: (y1 - y0) as u32 + 1,
            step: step.max(1),
        })
    }

    /// The image pixel target pixel `(i, j)` shows (WGSL `image_pixel`).
    pub fn image_pixel(&self, i: u32, j: u32, width: u32, height: u32) -> (u32, u32) {
        let half = self.step / 2;
        (
            (self.x + i * self.step + half).min(width - 1),
            (self.y + j * self.step + half).min(height - 1),
        )
    }
}
