//! The region of interest a batch of hypotheses is rendered over: their projected
//! bounds (hull vertices of the moved meshes) on the image.

use super::HypothesisStage;
use crate::render::geometry::Roi;
use crate::render::geometry::target_rect;
use crate::scene::Mesh;
use glam::Affine3A;
use glam::Vec2;
use glam::Vec3;

/// The vertices of `mesh`'s convex hull (a flat mesh's outline), or all its vertices
/// where parry cannot build one (fewer than three points).
pub(super) fn hull_vertices(mesh: &Mesh) -> Vec<Vec3> {
    use rapier3d::parry::math::Vector3 as P;
    let points: Vec<P> = mesh
        .positions
        .iter()
        .map(|p| P::new(p.x, p.y, p.z))
        .collect();
    match rapier3d::parry::transformation::try_convex_hull(&points) {
        Ok((hull, _)) if !hull.is_empty() => {
            hull.iter().map(|p| Vec3::new(p.x, p.y, p.z)).collect()
        }
        _ => mesh.positions.clone(),
    }
}

impl HypothesisStage {
    /// The smallest ROI (grown by `margin` pixels) that holds the projected bounds of
    /// every moved instance in every hypothesis; the full frame when one reaches behind
    /// the camera. `world_from_object` holds K x M poses, hypothesis-major.
    pub fn fitted_roi(&self, world_from_object: &[Affine3A], margin: u32, step: u32) -> Roi {
        let m = self.moved.len();
        let boxes = world_from_object
            .iter()
            .enumerate()
            .map(|(n, p)| (*p, self.moved[n % m].0.mesh));
        let Some((lo, hi)) = self.projected_bounds(boxes, false) else {
            return Roi {
                step: step.max(1),
                ..Roi::full(self.width, self.height)
            };
        };
        Roi::around(lo, hi, margin, step, self.width, self.height).unwrap_or(Roi {
            x: 0,
            y: 0,
            width: 1,
            height: 1,
            step: 1,
        })
    }

    /// Image-pixel bounds of meshes placed at poses (world from object, mesh): of their
    /// boxes' corners, or with `vertices` of the points
    /// [`HypothesisStage::bound_by_vertices`] kept for a mesh (its corners where none were
    /// kept); None when one is not in front of the camera.
    pub(super) fn projected_bounds(
        &self,
        boxes: impl Iterator<Item = (Affine3A, usize)>,
        vertices: bool,
    ) -> Option<(Vec2, Vec2)> {
        let k = self.camera.projection.intrinsics(self.width, self.height);
        let camera_from_world = self.camera.world_from_camera.inverse();
        let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
        for (pose, mesh) in boxes {
            let camera_from_object = camera_from_world * pose;
            let mut project = |p: Vec3| {
                let q = camera_from_object.transform_point3(p);
                if q.z <= 1e-3 {
                    return false;
                }
                let px = k.pixel(q);
                lo = lo.min(px);
                hi = hi.max(px);
                true
            };
            let points = self
                .rect_points
                .get(mesh)
                .filter(|p| vertices && !p.is_empty());
            let all_in_front = match points {
                Some(points) => points.iter().all(|&p| project(p)),
                None => {
                    let (blo, bhi) = self.mesh_bounds[mesh];
                    crate::scene::box_corners(blo, bhi).into_iter().all(project)
                }
            };
            if !all_in_front {
                return None;
            }
        }
        Some((lo, hi))
    }

    /// From now on, a hypothesis's screen rectangle (the pixels render_and_score
    /// traces) bounds the projections of its moved meshes' convex hulls' vertices,
    /// `meshes` being the library's source, instead of their boxes' corners: a triangle
    /// in front of the camera covers only pixels within its corners' projections, and
    /// a box's corners stand out of most shapes. Costs a projection per hull vertex and
    /// hypothesis on the host (parry's hull; all vertices where it fails). Only the moved
    /// instances' own meshes get a hull (a large static mesh would cost its hull for
    /// nothing); a mesh given per pose keeps its box's corners. The ROI (`fitted_roi`)
    /// stays the boxes'.
    pub fn bound_by_vertices(&mut self, meshes: &[Mesh]) {
        let moved: Vec<usize> = self.moved.iter().map(|(inst, ..)| inst.mesh).collect();
        self.rect_points = meshes
            .iter()
            .enumerate()
            .map(|(i, m)| match moved.contains(&i) {
                true => hull_vertices(m),
                false => Vec::new(),
            })
            .collect();
    }

    /// The target pixels of `roi` whose rays can meet one hypothesis's moved instances
    /// (their poses and meshes), packed as render_and_score reads them: (x0 | y0 << 16,
    /// x1 | y1 << 16), x1 and y1 exclusive; the whole ROI when a box reaches behind the
    /// camera. Two image pixels of margin keep it conservative.
    pub(super) fn screen_rect(
        &self,
        boxes: impl Iterator<Item = (Affine3A, usize)>,
        roi: Roi,
    ) -> [u32; 2] {
        let (tw, th) = roi.target_size();
        let Some((lo, hi)) = self.projected_bounds(boxes, true) else {
            return [0, tw | (th << 16)];
        };
        target_rect(lo, hi, roi)
    }
}
