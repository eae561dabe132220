//! The top-level BVH of a view: a binary tree over its instances' world boxes split by
//! the surface area heuristic, built on the host whenever poses change (a few
//! microseconds for tens of instances). Nodes use the mesh BVH's layout
//! ([`GpuBvhNode`]): an inner node's children are `first_index` and `first_index + 1`, a
//! leaf is one instance, `order[first_index]` (`prim_count` 1). The GPU walks
//! it threaded (no stack), near child first for the view's eye (`render/batch.rs`), so
//! its depth bounds nothing; equal boxes still split evenly.

use super::layout::GpuBvhNode;
use glam::Vec3;

/// Instances per leaf: one, which the GPU walk takes a leaf's `first_index` to be
/// (`intersect_view` in `shaders/scene.wgsl`), so that a leaf needs no loop over its
/// instances: a SIMD driver runs such a loop at least once in every top-level step.
const LEAF_SIZE: usize = 1;

/// A view's top-level BVH: its nodes and the instance order its leaves index.
#[derive(Clone, Debug, Default)]
pub struct Tlas {
    /// Nodes, root first; empty when there is no instance.
    pub nodes: Vec<GpuBvhNode>,
    /// Instance indices (into the boxes given to [`Tlas::build`]) in leaf order.
    pub order: Vec<u32>,
}

/// Surface area of a box (half of it: only ratios matter).
fn half_area(lo: Vec3, hi: Vec3) -> f32 {
    let d = (hi - lo).max(Vec3::ZERO);
    d.x * d.y + d.y * d.z + d.z * d.x
}

/// Sorts `range` along the axis of its best split and returns the split's position: the
/// surface area heuristic over every position of the three sorts by box centre (a
/// median split let one large instance, a floor, stretch the boxes of half the tree, so
/// every ray entered them).
fn sah_split(range: &mut [u32], boxes: &[(Vec3, Vec3)]) -> usize {
    let n = range.len();
    let centre = |i: u32| boxes[i as usize].0 + boxes[i as usize].1;
    let grow =
        |(lo, hi): (Vec3, Vec3), i: u32| (lo.min(boxes[i as usize].0), hi.max(boxes[i as usize].1));
    let empty = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    let mut best: Option<(f32, usize, usize)> = None;
    let mut suffix = vec![0.0f32; n];
    for axis in 0..3 {
        range.sort_by(|&a, &b| centre(a)[axis].total_cmp(&centre(b)[axis]).then(a.cmp(&b)));
        let mut acc = empty;
        for k in (1..n).rev() {
            acc = grow(acc, range[k]);
            suffix[k] = half_area(acc.0, acc.1) * (n - k) as f32;
        }
        let mut acc = empty;
        for k in 1..n {
            acc = grow(acc, range[k - 1]);
            let cost = half_area(acc.0, acc.1) * k as f32 + suffix[k];
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, axis, k));
            }
        }
    }
    let (_, axis, k) = best.expect("a range to split has two instances or more");
    range.sort_by(|&a, &b| centre(a)[axis].total_cmp(&centre(b)[axis]).then(a.cmp(&b)));
    k
}

impl Tlas {
    /// Builds the tree over `boxes` (world `(lo, hi)` per instance). Deterministic:
    /// ties are broken by instance index.
    pub fn build(boxes: &[(Vec3, Vec3)]) -> Tlas {
        let mut tlas = Tlas {
            nodes: Vec::with_capacity(2 * boxes.len()),
            order: (0..boxes.len() as u32).collect(),
        };
        if boxes.is_empty() {
            return tlas;
        }
        tlas.nodes.push(GpuBvhNode::default());
        // (node, first, count) still to split.
        let mut todo = vec![(0usize, 0usize, boxes.len())];
        while let Some((node, first, count)) = todo.pop() {
            let range = &mut tlas.order[first..first + count];
            let (lo, hi) = range.iter().fold(
                (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
                |(lo, hi), &i| (lo.min(boxes[i as usize].0), hi.max(boxes[i as usize].1)),
            );
            if count <= LEAF_SIZE {
                tlas.nodes[node] = GpuBvhNode {
                    lo: lo.into(),
                    prim_count: count as u32,
                    hi: hi.into(),
                    first_index: first as u32,
                };
                continue;
            }
            let half = sah_split(range, boxes);
            let children = tlas.nodes.len();
            tlas.nodes.push(GpuBvhNode::default());
            tlas.nodes.push(GpuBvhNode::default());
            tlas.nodes[node] = GpuBvhNode {
                lo: lo.into(),
                prim_count: 0,
                hi: hi.into(),
                first_index: children as u32,
            };
            todo.push((children, first, half));
            todo.push((children + 1, first + half, count - half));
        }
        tlas
    }

    /// Depth of the tree (a lone leaf is 1).
    pub fn depth(&self) -> usize {
        fn walk(nodes: &[GpuBvhNode], i: usize) -> usize {
            let n = nodes[i];
            if n.prim_count > 0 {
                1
            } else {
                1 + walk(nodes, n.first_index as usize).max(walk(nodes, n.first_index as usize + 1))
            }
        }
        if self.nodes.is_empty() {
            0
        } else {
            walk(&self.nodes, 0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_boxes(n: usize) -> Vec<(Vec3, Vec3)> {
        (0..n)
            .map(|i| {
                let p = Vec3::new((i % 7) as f32, (i / 7) as f32 * 0.5, (i % 3) as f32);
                (p, p + Vec3::splat(0.4))
            })
            .collect()
    }

    #[test]
    fn every_instance_is_in_exactly_one_leaf_inside_its_box() {
        for n in [1usize, 2, 3, 8, 64, 512, 4096] {
            let boxes = unit_boxes(n);
            let t = Tlas::build(&boxes);
            let mut seen = vec![0; n];
            let mut stack = vec![0usize];
            while let Some(i) = stack.pop() {
                let node = t.nodes[i];
                if node.prim_count > 0 {
                    assert_eq!(node.prim_count as usize, LEAF_SIZE, "n = {n}");
                    for k in node.first_index..node.first_index + node.prim_count {
                        let b = t.order[k as usize] as usize;
                        seen[b] += 1;
                        assert!(Vec3::from(node.lo).cmple(boxes[b].0).all());
                        assert!(Vec3::from(node.hi).cmpge(boxes[b].1).all());
                    }
                } else {
                    stack.push(node.first_index as usize);
                    stack.push(node.first_index as usize + 1);
                }
            }
            assert!(seen.iter().all(|&s| s == 1), "n = {n}: {seen:?}");
            // The surface area heuristic does not balance the tree, but keeps it far
            // from a chain.
            assert!(
                t.depth() <= (n as f64).log2().ceil() as usize + 3,
                "n = {n}: depth {}",
                t.depth()
            );
        }
    }
}
