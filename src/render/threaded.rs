//! Threaded BVHs: the layout the GPU walks without a stack. A binary BVH (root 0, an
//! inner node's children at `first_index` and `first_index + 1`, as obvhs and
//! [`super::tlas::Tlas`] build them) is rewritten in depth-first order: an inner node's
//! first child is the node right after it and its `first_index` becomes its skip link,
//! the node after its subtree; leaves keep their primitive range. A ray that enters a
//! node, or finishes a leaf, goes on to the next node; one that misses an inner node
//! jumps to its skip link; the walk ends past the last node.
//!
//! Why: the ordered stack walk keeps two private arrays per invocation, which a SIMD
//! driver such as lavapipe turns into per-lane gathers and scatters; measured on the
//! kitchen scene, the threaded walk traces more rays per second (see the commit and
//! README). It visits children in build order, not nearest first.

use super::layout::GpuBvhNode;

/// `nodes` (binary layout, root 0) in threaded form, children in build order; empty
/// input gives empty output.
pub fn thread_bvh(nodes: &[GpuBvhNode]) -> Vec<GpuBvhNode> {
    thread_bvh_ordered(nodes, |_, _| true)
}

/// Threaded form of `nodes` for rays from one point: the child whose box centre is
/// nearer to `eye` comes first, so a first hit is found early and farther boxes are
/// culled by it (used where the camera is fixed, as in the hypothesis stage).
pub fn thread_bvh_for_eye(nodes: &[GpuBvhNode], eye: glam::Vec3) -> Vec<GpuBvhNode> {
    let distance = |n: &GpuBvhNode| {
        (0.5 * (glam::Vec3::from(n.lo) + glam::Vec3::from(n.hi)) - eye).length_squared()
    };
    thread_bvh_ordered(nodes, |a, b| distance(a) <= distance(b))
}

/// Threaded form of `nodes`; `a_first(a, b)` says whether child a is walked before b.
pub fn thread_bvh_ordered(
    nodes: &[GpuBvhNode],
    a_first: impl Fn(&GpuBvhNode, &GpuBvhNode) -> bool,
) -> Vec<GpuBvhNode> {
    let mut out = Vec::with_capacity(nodes.len());
    if nodes.is_empty() {
        return out;
    }
    // (node, slot of its copy in `out` once emitted and its subtree done).
    let mut todo: Vec<(usize, Option<usize>)> = vec![(0, None)];
    while let Some((i, done)) = todo.pop() {
        if let Some(slot) = done {
            out[slot].first_index = out.len() as u32;
            continue;
        }
        let n = nodes[i];
        out.push(n);
        if n.prim_count == 0 {
            let slot = out.len() - 1;
            let a = n.first_index as usize;
            let (first, second) = if a_first(&nodes[a], &nodes[a + 1]) {
                (a, a + 1)
            } else {
                (a + 1, a)
            };
            todo.push((i, Some(slot)));
            todo.push((second, None));
            todo.push((first, None));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(prim_count: u32, first_index: u32, x: f32) -> GpuBvhNode {
        GpuBvhNode {
            lo: [x; 3],
            prim_count,
            hi: [x + 1.0; 3],
            first_index,
        }
    }

    #[test]
    fn depth_first_order_with_skip_links() {
        // root(0) -> a(1), b(2); a -> leaves 3, 4; b is a leaf.
        let binary = [
            node(0, 1, 0.0),
            node(0, 3, 1.0),
            node(2, 10, 2.0),
            node(1, 0, 3.0),
            node(1, 1, 4.0),
        ];
        let t = thread_bvh(&binary);
        let order: Vec<f32> = t.iter().map(|n| n.lo[0]).collect();
        assert_eq!(order, [0.0, 1.0, 3.0, 4.0, 2.0]);
        assert_eq!(t[0].first_index, 5, "root skips past everything");
        assert_eq!(t[1].first_index, 4, "a skips to b");
        assert_eq!((t[2].prim_count, t[2].first_index), (1, 0));
        assert_eq!((t[4].prim_count, t[4].first_index), (2, 10));
        // Ordered for an eye near b: b's subtree comes first, a's skip ends the walk.
        let near_b = thread_bvh_for_eye(&binary, glam::Vec3::splat(2.5));
        let order: Vec<f32> = near_b.iter().map(|n| n.lo[0]).collect();
        assert_eq!(order, [0.0, 2.0, 1.0, 3.0, 4.0]);
        assert_eq!((near_b[0].first_index, near_b[2].first_index), (5, 5));
        let lone = thread_bvh(&binary[3..4]);
        assert_eq!(
            bytemuck::cast_slice::<_, u8>(&lone),
            bytemuck::bytes_of(&binary[3])
        );
    }
}
