//! The work list of render_and_score: one entry (hypothesis, block) per block of
//! [`BLOCK`] target pixels of the ROI that a hypothesis's screen rectangle overlaps, so
//! that a step dispatches one workgroup of eight invocations per entry and none for the
//! pixels a hypothesis cannot change.
//!
//! Why not dispatch every tile and return early: lavapipe (Mesa 22) runs a kernel's
//! branches by masking lanes, not by jumping, so a workgroup whose lanes have all
//! returned still runs the whole kernel with an empty mask, and every loop body once:
//! the mug's K = 1024 ROI hypotheses spent 43 % of a step's instructions
//! on a kernel that returned at once on every tile (callgrind).

/// Width and height of a block: eight pixels, one SIMD subgroup of lavapipe; a 4 x 2
/// block's rays walk more of the same nodes than a row of eight do.
pub const BLOCK: (u32, u32) = (4, 2);

/// Entry of padding, past the list's end: no hypothesis.
pub const NO_ENTRY: u32 = u32::MAX;

/// A rectangle of target pixels as `screen_rect` packs it, (x0 | y0 << 16, x1 | y1 << 16)
/// with x1 and y1 exclusive, as the ranges of block columns and rows it overlaps (both
/// empty for an empty rectangle).
pub fn rect_blocks(rect: [u32; 2]) -> ([u32; 2], [u32; 2]) {
    let (x0, y0) = (rect[0] & 0xffff, rect[0] >> 16);
    let (x1, y1) = (rect[1] & 0xffff, rect[1] >> 16);
    if x1 <= x0 || y1 <= y0 {
        return ([0, 0], [0, 0]);
    }
    let span = |a: u32, b: u32, n: u32| [a / n, b.div_ceil(n)];
    (span(x0, x1, BLOCK.0), span(y0, y1, BLOCK.1))
}

/// The entries (hypothesis, block column | block row << 16) of hypotheses with screen
/// rectangles `rects`, hypothesis by hypothesis.
pub fn block_entries(rects: &[[u32; 2]]) -> Vec<[u32; 2]> {
    let mut entries = Vec::new();
    for (h, &rect) in rects.iter().enumerate() {
        let ([c0, c1], [r0, r1]) = rect_blocks(rect);
        for row in r0..r1 {
            for col in c0..c1 {
                entries.push([h as u32, col | (row << 16)]);
            }
        }
    }
    entries
}

/// A two-dimensional grid of workgroups for `count` entries with at most `max_dim`
/// along each axis: (x, y) with x * y >= count and fewer than y padding entries, or
/// None when the device cannot dispatch that many.
pub fn entry_grid(count: u32, max_dim: u32) -> Option<(u32, u32)> {
    if count == 0 {
        return Some((0, 0));
    }
    let y = count.div_ceil(max_dim);
    let x = count.div_ceil(y);
    (y <= max_dim).then_some((x, y))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x0: u32, y0: u32, x1: u32, y1: u32) -> [u32; 2] {
        [x0 | (y0 << 16), x1 | (y1 << 16)]
    }

    #[test]
    fn a_rectangle_lists_exactly_the_blocks_it_overlaps() {
        // Columns 3..9 touch block columns 0, 1 and 2; rows 2..3 only block row 1.
        assert_eq!(rect_blocks(rect(3, 2, 9, 3)), ([0, 3], [1, 2]));
        assert_eq!(rect_blocks(rect(4, 0, 8, 2)), ([1, 2], [0, 1]));
        assert_eq!(rect_blocks(rect(5, 5, 5, 9)), ([0, 0], [0, 0]), "empty");
        let e = block_entries(&[rect(3, 2, 9, 3), rect(0, 0, 0, 0), rect(12, 0, 20, 1)]);
        let at = |c: u32, r: u32| c | (r << 16);
        assert_eq!(
            e,
            [
                [0, at(0, 1)],
                [0, at(1, 1)],
                [0, at(2, 1)],
                [2, at(3, 0)],
                [2, at(4, 0)]
            ]
        );
    }

    #[test]
    fn the_grid_covers_the_entries_with_little_padding() {
        assert_eq!(entry_grid(0, 65535), Some((0, 0)));
        assert_eq!(entry_grid(100, 65535), Some((100, 1)));
        for count in [65535u32, 65536, 200_001, 1 << 24] {
            let (x, y) = entry_grid(count, 65535).unwrap();
            assert!(
                x <= 65535 && x * y >= count && x * y - count < y,
                "{count}: {x} x {y}"
            );
        }
        assert_eq!(entry_grid(u32::MAX, 1000), None);
    }
}
