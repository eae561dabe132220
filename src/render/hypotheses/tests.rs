//! The hypothesis stage's unit tests.

use super::region::hull_vertices;
use crate::scene::Mesh;
use glam::Vec3;

#[test]
fn a_hull_keeps_the_corners_a_flat_mesh_its_outline_and_two_points_both() {
    let mut corners: Vec<Vec3> = (0..8)
        .map(|c| Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32))
        .collect();
    corners.push(Vec3::splat(0.5));
    let cube = Mesh {
        positions: corners.clone(),
        uvs: Vec::new(),
        colors: Vec::new(),
        triangles: Vec::new(),
    };
    let hull = hull_vertices(&cube);
    assert_eq!(hull.len(), 8, "{hull:?}");
    assert!(corners[..8].iter().all(|c| hull.contains(c)));
    // A flat mesh's hull is its outline; two points have none, so both are kept.
    let flat = Mesh {
        positions: corners.iter().map(|p| Vec3::new(p.x, p.y, 0.0)).collect(),
        ..cube
    };
    let outline = hull_vertices(&flat);
    assert_eq!(outline.len(), 4, "{outline:?}");
    assert!(
        outline
            .iter()
            .all(|p| p.z == 0.0 && p.x.fract() == 0.0 && p.y.fract() == 0.0)
    );
    let two = Mesh {
        positions: corners[..2].to_vec(),
        ..flat
    };
    assert_eq!(hull_vertices(&two), two.positions);
}
