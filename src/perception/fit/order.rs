//! The order targets are explained in, each in the world of those before it.

use crate::perception::model::{ObjectModel, Placement, Target};

/// The order targets are explained in (each refined in the world of those before it):
/// held first (the gripper's pose is known), then what the narrative states before what
/// the imagination adds (an imagined vessel explains what the stated entities leave),
/// each largest first; an imagined entity's candidates range from a vial to a tray, so
/// its size is that of its smallest. Targets with no model are left out.
pub fn explanation_order<'t>(targets: &'t [Target], models: &[ObjectModel]) -> Vec<&'t Target> {
    let mut order: Vec<&Target> = targets
        .iter()
        .filter(|t| !t.candidates.is_empty())
        .collect();
    let size = |t: &Target| {
        let held = (t.placement == Placement::Held) as u8;
        let stated = t.stands_for.is_none() as u8;
        let volume = t
            .candidates
            .iter()
            .map(|&c| (models[c].radius * models[c].height * 1e6) as u64)
            .min()
            .unwrap_or(0);
        (held, stated, volume)
    };
    order.sort_by_key(|t| std::cmp::Reverse(size(t)));
    order
}
