//! A pose hypothesis in the search's own coordinates (position and heading), the pose
//! it stands for, and a search's result at one local optimum (`FitOption`).

use crate::perception::model::ObjectModel;
use crate::perception::model::Placement;
use glam::Affine3A;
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
            Placement::Held => m.upright_at(self.position, self.yaw),
        }
    }
}

/// One local optimum of a model's fit.
#[derive(Clone, Copy, Debug)]
pub(super) struct FitOption {
    pub(super) pose: SearchPose,
    pub(super) llr: f64,
    pub(super) visible: usize,
    /// Refinement steps that improved it by more than one log unit.
    pub(super) effort: usize,
    /// Spread of the near-best moves of its last step: position (m), yaw (degrees).
    pub(super) spread: (f32, f32),
}
