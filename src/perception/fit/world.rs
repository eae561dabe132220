//! The world a model is fitted into: what was seen and what is explained so far.

use crate::perception::evidence::Evidence;
use crate::perception::model::ObjectModel;
use crate::perception::observation::Observation;
use glam::Affine3A;

/// What a model is fitted into: the observation, its evidence, the support, the
/// entities explained before it and the attention.
#[derive(Clone, Copy)]
pub(super) struct ExplainedWorld<'a> {
    pub(super) obs: &'a Observation,
    pub(super) ev: &'a Evidence,
    /// The support's height.
    pub(super) support: f32,
    /// The entities explained before this one.
    pub(super) placed: &'a [(&'a ObjectModel, Affine3A)],
    /// Per image pixel, the attention the evidence is weighed by (empty: 1).
    pub(super) attention: &'a [f32],
}
