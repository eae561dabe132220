//! The procedural shape library: closed triangle meshes of household and lab objects.
//!
//! Every shape is built in its own object frame: +Y up, resting on the plane y = 0
//! (thin parts lie flat on it), centred on the Y axis, sizes in metres. Containers are
//! surfaces of revolution of a closed profile, so their walls have real thickness and
//! the solid is closed: a dielectric container refracts twice through each wall.
//! All meshes come out with outward normals (checked by their signed volume).

use crate::scene::Mesh;
use glam::{Affine3A, Vec2, Vec3};
use std::f32::consts::{FRAC_PI_2, PI, TAU};

/// Segments around the axis of every surface of revolution.
pub const REVOLUTION_SEGMENTS: u32 = 48;

/// Revolves a profile of `(radius, height)` points about +Y.
///
/// An open profile must start and end on the axis (radius 0) so that the surface is
/// closed; a profile that never touches the axis is treated as a closed loop (a ring).
pub fn revolve(profile: &[Vec2], segments: u32) -> Mesh {
    let on_axis = |p: Vec2| p.x.abs() < 1e-7;
    let closed_loop = !profile.iter().any(|p| on_axis(*p));
    let mut mesh = Mesh::default();
    // Per profile point: the first vertex index and whether it is a single pole vertex.
    let mut rings = Vec::with_capacity(profile.len());
    for p in profile {
        let first = mesh.positions.len() as u32;
        if on_axis(*p) {
            mesh.positions.push(Vec3::new(0.0, p.y, 0.0));
            rings.push((first, true));
        } else {
            for j in 0..segments {
                let a = TAU * j as f32 / segments as f32;
                mesh.positions
                    .push(Vec3::new(p.x * a.cos(), p.y, -p.x * a.sin()));
            }
            rings.push((first, false));
        }
    }
    let count = profile.len();
    let spans = if closed_loop { count } else { count - 1 };
    for i in 0..spans {
        let (a, a_pole) = rings[i];
        let (b, b_pole) = rings[(i + 1) % count];
        for j in 0..segments {
            let k = (j + 1) % segments;
            match (a_pole, b_pole) {
                (true, true) => {}
                (true, false) => mesh.triangles.push([a, b + j, b + k]),
                (false, true) => mesh.triangles.push([a + j, b, a + k]),
                (false, false) => {
                    mesh.triangles.push([a + j, b + j, b + k]);
                    mesh.triangles.push([a + j, b + k, a + k]);
                }
            }
        }
    }
    orient_outward(mesh)
}

/// Flips every triangle when the mesh's signed volume is negative.
pub fn orient_outward(mut mesh: Mesh) -> Mesh {
    if mesh.signed_volume() < 0.0 {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
    }
    mesh
}

/// Points along the quarter ellipse from the bottom centre (0, y0) to (r, y0 + h).
fn quarter_ellipse(r: f32, h: f32, y0: f32, n: u32, reverse: bool) -> Vec<Vec2> {
    let mut pts: Vec<Vec2> = (0..=n)
        .map(|i| {
            let phi = FRAC_PI_2 * i as f32 / n as f32;
            Vec2::new(r * phi.sin(), y0 + h * (1.0 - phi.cos()))
        })
        .collect();
    if reverse {
        pts.reverse();
    }
    pts
}

/// A bowl: a half-ellipsoid shell of outer `radius` and `height`, wall `wall` thick.
pub fn bowl(radius: f32, height: f32, wall: f32) -> Mesh {
    let mut profile = quarter_ellipse(radius, height, 0.0, 16, false);
    profile.extend(quarter_ellipse(
        radius - wall,
        height - wall,
        wall,
        16,
        true,
    ));
    revolve(&profile, REVOLUTION_SEGMENTS)
}

/// An open tapered container: bottom radius `r_bottom`, top radius `r_top`,
/// side wall `wall`, bottom `floor` thick. Cups, drinking glasses, beakers and vials.
pub fn tapered_cup(r_bottom: f32, r_top: f32, height: f32, wall: f32, floor: f32) -> Mesh {
    let inner_at = |y: f32| r_bottom + (r_top - r_bottom) * (y / height) - wall;
    let profile = [
        Vec2::new(0.0, 0.0),
        Vec2::new(r_bottom, 0.0),
        Vec2::new(r_top, height),
        Vec2::new(r_top - wall, height),
        Vec2::new(inner_at(floor), floor),
        Vec2::new(0.0, floor),
    ];
    revolve(&profile, REVOLUTION_SEGMENTS)
}

/// A straight cup.
pub fn cup(radius: f32, height: f32, wall: f32) -> Mesh {
    tapered_cup(radius, radius, height, wall, wall)
}

/// A drinking glass: slightly tapered, with a thick base.
pub fn drinking_glass(radius: f32, height: f32, wall: f32) -> Mesh {
    tapered_cup(radius * 0.85, radius, height, wall, 3.0 * wall)
}

/// A laboratory beaker: a straight thin-walled cylinder.
pub fn beaker(radius: f32, height: f32, wall: f32) -> Mesh {
    tapered_cup(radius, radius, height, wall, wall)
}

/// A vial: a small straight tube with a flat bottom.
pub fn vial(radius: f32, height: f32, wall: f32) -> Mesh {
    tapered_cup(radius, radius, height, wall, wall)
}

/// A tube of radius `tube` swept along `path`, capped at both ends.
pub fn swept_tube(path: &[Vec3], tube: f32, sides: u32) -> Mesh {
    let mut mesh = Mesh::default();
    let n = path.len();
    for i in 0..n {
        let t = (path[(i + 1).min(n - 1)] - path[i.saturating_sub(1)]).normalize();
        let helper = if t.y.abs() < 0.9 { Vec3::Y } else { Vec3::X };
        let u = t.cross(helper).normalize();
        let v = t.cross(u);
        for j in 0..sides {
            let a = TAU * j as f32 / sides as f32;
            mesh.positions
                .push(path[i] + tube * (a.cos() * u + a.sin() * v));
        }
    }
    for i in 0..n as u32 - 1 {
        let (a, b) = (i * sides, (i + 1) * sides);
        for j in 0..sides {
            let k = (j + 1) % sides;
            mesh.triangles.push([a + j, b + j, b + k]);
            mesh.triangles.push([a + j, b + k, a + k]);
        }
    }
    for (end, ring) in [(path[0], 0u32), (path[n - 1], (n as u32 - 1) * sides)] {
        let c = mesh.positions.len() as u32;
        mesh.positions.push(end);
        for j in 0..sides {
            let k = (j + 1) % sides;
            if ring == 0 {
                mesh.triangles.push([c, ring + j, ring + k]);
            } else {
                mesh.triangles.push([c, ring + k, ring + j]);
            }
        }
    }
    orient_outward(mesh)
}

/// A mug: a straight cup with a C-shaped handle on +X whose ends sit inside the wall.
pub fn mug(radius: f32, height: f32, wall: f32) -> Mesh {
    let mut mesh = cup(radius, height, wall);
    mesh.append(&mug_handle(radius, height, wall));
    mesh
}

/// The handle of [`mug`] alone (a mug's part with its own node).
pub fn mug_handle(radius: f32, height: f32, wall: f32) -> Mesh {
    let reach = 0.3 * height;
    let centre = Vec3::new(radius - 0.5 * wall, 0.5 * height, 0.0);
    let path: Vec<Vec3> = (0..=16)
        .map(|i| {
            let phi = -FRAC_PI_2 + PI * i as f32 / 16.0;
            centre + Vec3::new(reach * phi.cos(), reach * phi.sin(), 0.0)
        })
        .collect();
    swept_tube(&path, 0.35 * wall.max(0.012), 12)
}

/// A bottle: cylindrical body, rounded shoulder and a neck with an open mouth.
pub fn bottle(radius: f32, height: f32, neck_radius: f32, wall: f32) -> Mesh {
    let body = 0.62 * height;
    let shoulder = 0.18 * height;
    let mut profile = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(radius, 0.0),
        Vec2::new(radius, body),
    ];
    let outer_shoulder = |k: f32, r_body: f32, r_neck: f32| {
        let phi = FRAC_PI_2 * k;
        Vec2::new(
            r_neck + (r_body - r_neck) * phi.cos(),
            body + shoulder * phi.sin(),
        )
    };
    for i in 1..=8 {
        profile.push(outer_shoulder(i as f32 / 8.0, radius, neck_radius));
    }
    profile.push(Vec2::new(neck_radius, height));
    profile.push(Vec2::new(neck_radius - wall, height));
    for i in (1..=8).rev() {
        let p = outer_shoulder(i as f32 / 8.0, radius - wall, neck_radius - wall);
        profile.push(p);
    }
    profile.push(Vec2::new(radius - wall, body));
    profile.push(Vec2::new(radius - wall, wall));
    profile.push(Vec2::new(0.0, wall));
    revolve(&profile, REVOLUTION_SEGMENTS)
}

/// An Erlenmeyer flask: conical body and a cylindrical neck.
pub fn flask(radius: f32, height: f32, neck_radius: f32, wall: f32) -> Mesh {
    let cone = 0.7 * height;
    let profile = [
        Vec2::new(0.0, 0.0),
        Vec2::new(radius, 0.0),
        Vec2::new(neck_radius, cone),
        Vec2::new(neck_radius, height),
        Vec2::new(neck_radius - wall, height),
        Vec2::new(neck_radius - wall, cone),
        Vec2::new(radius - 1.5 * wall, wall),
        Vec2::new(0.0, wall),
    ];
    revolve(&profile, REVOLUTION_SEGMENTS)
}

/// A closed cylinder (canister, can).
pub fn cylinder(radius: f32, height: f32) -> Mesh {
    let profile = [
        Vec2::ZERO,
        Vec2::new(radius, 0.0),
        Vec2::new(radius, height),
        Vec2::new(0.0, height),
    ];
    revolve(&profile, REVOLUTION_SEGMENTS)
}

/// A sphere of `radius` resting on y = 0.
pub fn sphere(radius: f32) -> Mesh {
    let profile: Vec<Vec2> = (0..=48)
        .map(|i| {
            let t = PI * i as f32 / 48.0;
            Vec2::new(radius * t.sin(), radius * (1.0 - t.cos()))
        })
        .collect();
    revolve(&profile, 96)
}

/// A plate: a flat disc with a raised rim.
pub fn plate(radius: f32, height: f32, thickness: f32) -> Mesh {
    let profile = [
        Vec2::new(0.0, 0.0),
        Vec2::new(0.6 * radius, 0.0),
        Vec2::new(radius, height),
        Vec2::new(radius - thickness, height),
        Vec2::new(0.6 * radius - thickness, thickness),
        Vec2::new(0.0, thickness),
    ];
    revolve(&profile, REVOLUTION_SEGMENTS)
}

/// An axis-aligned box of `size`, centred on the Y axis, resting on y = 0.
///
/// Each face has its own four vertices with texture coordinates spanning [0, 1].
pub fn cuboid(size: Vec3) -> Mesh {
    let h = 0.5 * size;
    let mut mesh = Mesh::default();
    // Each face: outward normal axis and two in-plane axes (u, v) with u x v = normal.
    let faces = [
        (Vec3::X, Vec3::NEG_Z, Vec3::Y),
        (Vec3::NEG_X, Vec3::Z, Vec3::Y),
        (Vec3::Y, Vec3::X, Vec3::NEG_Z),
        (Vec3::NEG_Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (Vec3::NEG_Z, Vec3::NEG_X, Vec3::Y),
    ];
    for (n, u, v) in faces {
        let base = mesh.positions.len() as u32;
        for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = (n + su * u + sv * v) * h + Vec3::new(0.0, h.y, 0.0);
            mesh.positions.push(p);
            // glTF's v runs downwards in the image.
            mesh.uvs.push(Vec2::new(0.5 * (su + 1.0), 0.5 * (1.0 - sv)));
        }
        mesh.triangles.push([base, base + 1, base + 2]);
        mesh.triangles.push([base, base + 2, base + 3]);
    }
    orient_outward(mesh)
}

fn cuboid_at(size: Vec3, bottom_centre: Vec3) -> Mesh {
    cuboid(size).transformed(Affine3A::from_translation(bottom_centre))
}

/// A table: a top of `size` (x, thickness y, z) on four legs; total height `size.y`.
pub fn table(size: Vec3, top_thickness: f32, leg: f32) -> Mesh {
    let leg_height = size.y - top_thickness;
    let mut mesh = cuboid_at(
        Vec3::new(size.x, top_thickness, size.z),
        Vec3::new(0.0, leg_height, 0.0),
    );
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let at = Vec3::new(sx * (0.5 * size.x - leg), 0.0, sz * (0.5 * size.z - leg));
        mesh.append(&cuboid_at(Vec3::new(leg, leg_height, leg), at));
    }
    mesh
}

/// An open box: a floor and four walls of `wall` thickness, outer `size`.
pub fn tray(size: Vec3, wall: f32) -> Mesh {
    let mut mesh = cuboid_at(Vec3::new(size.x, wall, size.z), Vec3::ZERO);
    let (hx, hz) = (0.5 * size.x - 0.5 * wall, 0.5 * size.z - 0.5 * wall);
    for (s, at) in [
        (Vec3::new(size.x, size.y, wall), Vec3::new(0.0, 0.0, hz)),
        (Vec3::new(size.x, size.y, wall), Vec3::new(0.0, 0.0, -hz)),
        (
            Vec3::new(wall, size.y, size.z - 2.0 * wall),
            Vec3::new(hx, 0.0, 0.0),
        ),
        (
            Vec3::new(wall, size.y, size.z - 2.0 * wall),
            Vec3::new(-hx, 0.0, 0.0),
        ),
    ] {
        mesh.append(&cuboid_at(s, at));
    }
    mesh
}

/// A drawer: an open box with a taller front panel on +Z.
pub fn drawer(size: Vec3, wall: f32) -> Mesh {
    let mut mesh = tray(size, wall);
    let front = Vec3::new(size.x + 2.0 * wall, 1.3 * size.y, 1.5 * wall);
    mesh.append(&cuboid_at(
        front,
        Vec3::new(0.0, 0.0, 0.5 * size.z + 0.75 * wall),
    ));
    mesh
}

/// A closed box.
pub fn closed_box(size: Vec3) -> Mesh {
    cuboid(size)
}

/// A spoon lying along +X: an elliptic shallow bowl at the origin and a flat handle.
pub fn spoon(length: f32, bowl_width: f32, thickness: f32) -> Mesh {
    let r = 0.5 * bowl_width;
    let depth = 0.35 * r;
    let mut profile = quarter_ellipse(r, depth, 0.0, 8, false);
    profile.extend(quarter_ellipse(
        r - thickness,
        depth - thickness,
        thickness,
        8,
        true,
    ));
    let scoop = revolve(&profile, 32).transformed(Affine3A::from_scale(Vec3::new(1.5, 1.0, 1.0)));
    let mut mesh = scoop;
    let handle_len = length - 2.5 * r;
    let handle = cuboid_at(
        Vec3::new(handle_len, thickness, 0.25 * bowl_width),
        Vec3::ZERO,
    )
    .transformed(Affine3A::from_translation(Vec3::new(
        1.3 * r + 0.5 * handle_len,
        depth - thickness,
        0.0,
    )));
    mesh.append(&handle);
    mesh
}

/// A fork lying along +X: a handle, a head and four tines.
pub fn fork(length: f32, width: f32, thickness: f32) -> Mesh {
    let tines = 0.25 * length;
    let head = 0.1 * length;
    let handle = length - tines - head;
    let mut mesh = cuboid_at(
        Vec3::new(handle, thickness, 0.4 * width),
        Vec3::new(tines + head + 0.5 * handle, 0.0, 0.0),
    );
    mesh.append(&cuboid_at(
        Vec3::new(head, thickness, width),
        Vec3::new(tines + 0.5 * head, 0.0, 0.0),
    ));
    let tine_w = width / 7.0;
    for i in 0..4 {
        let z = -0.5 * width + tine_w * (0.5 + 2.0 * i as f32);
        mesh.append(&cuboid_at(
            Vec3::new(tines, thickness, tine_w),
            Vec3::new(0.5 * tines, 0.0, z),
        ));
    }
    mesh
}

/// A table knife lying along +X: a thin blade and a thicker handle.
pub fn knife(length: f32, width: f32, thickness: f32) -> Mesh {
    let blade = 0.55 * length;
    let handle = length - blade;
    let mut mesh = cuboid_at(
        Vec3::new(blade, 0.5 * thickness, width),
        Vec3::new(0.5 * blade, 0.0, 0.0),
    );
    mesh.append(&cuboid_at(
        Vec3::new(handle, thickness, 0.8 * width),
        Vec3::new(blade + 0.5 * handle, 0.0, 0.0),
    ));
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_shapes() -> Vec<(&'static str, Mesh)> {
        vec![
            ("bowl", bowl(0.08, 0.06, 0.004)),
            ("cup", cup(0.04, 0.09, 0.004)),
            ("mug", mug(0.04, 0.1, 0.005)),
            ("glass", drinking_glass(0.035, 0.11, 0.002)),
            ("bottle", bottle(0.04, 0.25, 0.013, 0.003)),
            ("beaker", beaker(0.035, 0.1, 0.002)),
            ("flask", flask(0.05, 0.15, 0.015, 0.002)),
            ("vial", vial(0.008, 0.05, 0.001)),
            ("cylinder", cylinder(0.05, 0.1)),
            ("sphere", sphere(0.1)),
            ("plate", plate(0.12, 0.02, 0.004)),
            ("table", table(Vec3::new(1.2, 0.75, 0.8), 0.04, 0.05)),
            ("tray", tray(Vec3::new(0.4, 0.05, 0.3), 0.01)),
            ("drawer", drawer(Vec3::new(0.4, 0.12, 0.4), 0.012)),
            ("box", closed_box(Vec3::new(0.1, 0.2, 0.3))),
            ("spoon", spoon(0.16, 0.04, 0.002)),
            ("fork", fork(0.18, 0.025, 0.002)),
            ("knife", knife(0.2, 0.02, 0.003)),
        ]
    }

    #[test]
    fn every_shape_is_outward_with_positive_volume() {
        for (name, m) in all_shapes() {
            assert!(
                m.signed_volume() > 0.0,
                "{name}: volume {}",
                m.signed_volume()
            );
            assert!(!m.triangles.is_empty(), "{name}");
        }
    }

    #[test]
    fn surfaces_of_revolution_are_closed_manifolds() {
        for (name, m) in all_shapes().into_iter().take(11) {
            assert_eq!(m.open_edge_count(), 0, "{name} has open edges");
        }
    }

    #[test]
    fn cup_volume_matches_the_closed_form() {
        // Solid volume of a cylindrical cup: outer cylinder minus the cavity; a polygon of
        // n sides has area n/2 r^2 sin(2 pi / n).
        let (r, h, w) = (0.04f32, 0.09f32, 0.004f32);
        let n = REVOLUTION_SEGMENTS as f32;
        let area = |r: f32| 0.5 * n * r * r * (TAU / n).sin();
        let expected = area(r) * h - area(r - w) * (h - w);
        let got = cup(r, h, w).signed_volume();
        assert!((got - expected).abs() < 1e-9, "{got} vs {expected}");
    }

    #[test]
    fn sizes_follow_the_parameters() {
        let (lo, hi) = bottle(0.04, 0.25, 0.013, 0.003).bounds();
        assert!((hi.y - 0.25).abs() < 1e-6 && lo.y.abs() < 1e-6);
        assert!((hi.x - 0.04).abs() < 1e-6);
        let (lo, hi) = table(Vec3::new(1.2, 0.75, 0.8), 0.04, 0.05).bounds();
        assert!((hi - lo - Vec3::new(1.2, 0.75, 0.8)).length() < 1e-6);
    }
}
