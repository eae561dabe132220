//! The spatial passes of Algorithm 1: containment (in / on: `containment` for what was
//! said, `gaps` for what was left unsaid), direction (left / right / in front / behind,
//! relative to the observer) and proximity (near / far, with degree).

mod containment;
mod direction;
mod gaps;
mod lookup;
mod proximity;

pub use containment::{
    UNUSUAL_WEIGHT, placement_violation, unusual_containment, vessel_alternatives,
};
pub use direction::resolve_spatial_direction;
pub use lookup::{held_by, room_of};
pub use proximity::{distance_of_degree, draw_proximity_degrees, resolve_spatial_proximity};

use super::graph::SceneGraph;
use super::graph_index::GraphIndex;
use super::passes::{PassContext, Step, drive};
use containment::*;
use gaps::*;

/// ResolveSpatialContainment (line 17): stated `in` / `on` checked against K and
/// applied (a later step's placement replaces an earlier one: implicit negation); a
/// fluid gets a vessel; an aggregate's ingredients are where it is; everything that does
/// not stand on the floor gets a support; everything gets a room.
pub fn resolve_spatial_containment(
    graphs: Vec<SceneGraph>,
    cx: &mut PassContext,
) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        if let Some(s) = apply_placement_claims(g, cx) {
            return s;
        }
        if let Some(s) = place_by_events(g, cx) {
            return s;
        }
        if let Some(s) = place_ingredients(g, cx) {
            return s;
        }
        if !cx.guess {
            return Step::Done;
        }
        // What is missing, from one index of the graph (each give_ changes the graph
        // only when it returns a step).
        let (fluid, roots, support) = {
            let ix = GraphIndex::new(&cx.kb, g);
            (
                fluids_without_vessel(&cx.kb, g, &ix),
                unplaced_roots(&cx.kb, g, &ix),
                support_needed(&cx.kb, g, &ix),
            )
        };
        if let Some(s) = give_fluids_vessels(g, cx, fluid) {
            return s;
        }
        if let Some(s) = give_rooms(g, cx, roots) {
            return s;
        }
        if let Some(s) = give_supports(g, cx, support) {
            return s;
        }
        // Done only where nothing changed: the loop remembers that this graph is settled
        // for the pass.
        if drop_empty_vessels(g) {
            return Step::Again;
        }
        Step::Done
    })
}
