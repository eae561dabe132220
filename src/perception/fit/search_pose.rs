//! A pose hypothesis in the search's own coordinates (position and heading) and the
//! pose it stands for.

use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use glam::Affine3A;
use glam::Quat;
use glam::Vec3;

/// A pose hypothesis in the search's own coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct SearchPose {
    /// Resting: (x, z) of the axis on the support; held: the model origin in the world.
    pub(super) position: Vec3,
    pub(super) yaw: f32,
}

impl SearchPose {
    pub(super) fn pose(&self, m: &ObjectModel, placement: Placement, support: f32) -> Affine3A {
        match placement {
            Placement::Resting => m.resting(support, self.position.x, self.position.z, self.yaw),
            Placement::Held => {
                Affine3A::from_rotation_translation(Quat::from_rotation_y(self.yaw), self.position)
            }
        }
    }
}
