//! One entity as a physical body: its mesh from the shape library (sized by the graph's
//! `size_m`), the convex parts physics collides with, its cavity and its top surface.
//! Object frame as in `shapes`: +Y up, resting on y = 0, centred on the Y axis.

use super::family::ShapeFamily;
use super::shapes;
use crate::scene::Mesh;
use glam::{Affine3A, Quat, Vec2, Vec3};
use std::f32::consts::TAU;

/// A convex part of a body's collision shape, in the object frame.
#[derive(Clone, Debug, PartialEq)]
pub enum ColliderPart {
    /// A box of half extents `half` placed by `pose` (rigid).
    Cuboid {
        /// Half extents.
        half: Vec3,
        /// Object from part (rotation and translation only).
        pose: Affine3A,
    },
    /// The convex hull of points.
    Hull(Vec<Vec3>),
}

/// The open space inside a container, in the object frame: a frustum about +Y.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cavity {
    /// Inner radius at the floor.
    pub radius_bottom: f32,
    /// Inner radius at the rim.
    pub radius_top: f32,
    /// Height of the inner floor.
    pub floor: f32,
    /// Height of the rim.
    pub rim: f32,
    /// A bowl's half-ellipsoid (radius `radius_top`, depth `rim - floor`) instead of a frustum.
    pub rounded: bool,
}

impl Cavity {
    /// Inner radius at height `y`.
    pub fn radius_at(&self, y: f32) -> f32 {
        let depth = (self.rim - self.floor).max(1e-6);
        if self.rounded {
            let u = ((y - self.rim) / depth).clamp(-1.0, 0.0);
            return self.radius_top * (1.0 - u * u).max(0.0).sqrt();
        }
        let t = ((y - self.floor) / depth).clamp(0.0, 1.0);
        self.radius_bottom + t * (self.radius_top - self.radius_bottom)
    }

    /// Height of the inner surface at distance `rho` from the axis (the floor for a frustum).
    pub fn surface_at(&self, rho: f32) -> f32 {
        if self.rounded {
            let u = (rho / self.radius_top.max(1e-6)).min(1.0);
            return self.rim - (self.rim - self.floor) * (1.0 - u * u).max(0.0).sqrt();
        }
        self.floor
    }

    /// Whether object-frame point `p` is inside (tolerance `eps` metres; for a rounded
    /// cavity measured along the ellipsoid's smaller semi-axis).
    pub fn contains(&self, p: Vec3, eps: f32) -> bool {
        if self.rounded {
            let depth = (self.rim - self.floor).max(1e-6);
            let rho = Vec2::new(p.x, p.z).length() / self.radius_top.max(1e-6);
            let v = (p.y - self.rim) / depth;
            let grow = 1.0 + eps / depth.min(self.radius_top).max(1e-6);
            return p.y <= self.rim + eps && rho * rho + v * v <= grow * grow;
        }
        p.y >= self.floor - eps
            && p.y <= self.rim + eps
            && Vec2::new(p.x, p.z).length() <= self.radius_at(p.y) + eps
    }
}

/// The geometry of a body of one shape family.
#[derive(Clone, Debug)]
pub struct BodyShape {
    /// What is drawn.
    pub mesh: Mesh,
    /// What collides.
    pub colliders: Vec<ColliderPart>,
    /// Where contents go, for containers.
    pub cavity: Option<Cavity>,
    /// Height of the surface things rest on (the table top; an open container's floor).
    pub top: f32,
    /// Radius of the footprint on a support.
    pub footprint: f32,
    /// A closed box whose inside is hollow for physics (a fridge with things in it).
    pub hollow: bool,
}

fn cuboid_part(half: Vec3, centre: Vec3) -> ColliderPart {
    ColliderPart::Cuboid {
        half,
        pose: Affine3A::from_translation(centre),
    }
}

/// A ring of `n` wall boxes whose inner faces run from radius `r0` at height `y0` to
/// `r1` at `y1`; the boxes extend `wall` outwards along the profile's normal.
fn wall_ring(n: u32, r0: f32, y0: f32, r1: f32, y1: f32, wall: f32) -> Vec<ColliderPart> {
    let along = Vec2::new(r1 - r0, y1 - y0);
    let length = along.length();
    let tilt = along.x.atan2(along.y);
    let normal = Vec2::new(along.y, -along.x) / length.max(1e-9);
    let mid = Vec2::new(0.5 * (r0 + r1), 0.5 * (y0 + y1)) + normal * (0.5 * wall);
    let width = TAU * r0.max(r1).max(mid.x) / n as f32 * 1.1;
    (0..n)
        .map(|i| {
            let phi = TAU * i as f32 / n as f32;
            let radial = Vec3::new(phi.cos(), 0.0, phi.sin());
            // Box axes: x across the wall, y along it, z tangential.
            let rot = Quat::from_rotation_y(-phi) * Quat::from_rotation_z(-tilt);
            let centre = radial * mid.x + Vec3::Y * mid.y;
            ColliderPart::Cuboid {
                half: Vec3::new(0.5 * wall, 0.5 * length, 0.5 * width),
                pose: Affine3A::from_rotation_translation(rot, centre),
            }
        })
        .collect()
}

fn hull(mesh: &Mesh) -> Vec<ColliderPart> {
    vec![ColliderPart::Hull(mesh.positions.clone())]
}

/// Open box parts: a floor and four walls.
fn open_box(size: Vec3, wall: f32) -> Vec<ColliderPart> {
    let h = 0.5 * size;
    vec![
        cuboid_part(
            Vec3::new(h.x, 0.5 * wall, h.z),
            Vec3::new(0.0, 0.5 * wall, 0.0),
        ),
        cuboid_part(
            Vec3::new(h.x, h.y, 0.5 * wall),
            Vec3::new(0.0, h.y, h.z - 0.5 * wall),
        ),
        cuboid_part(
            Vec3::new(h.x, h.y, 0.5 * wall),
            Vec3::new(0.0, h.y, -h.z + 0.5 * wall),
        ),
        cuboid_part(
            Vec3::new(0.5 * wall, h.y, h.z),
            Vec3::new(h.x - 0.5 * wall, h.y, 0.0),
        ),
        cuboid_part(
            Vec3::new(0.5 * wall, h.y, h.z),
            Vec3::new(-h.x + 0.5 * wall, h.y, 0.0),
        ),
    ]
}

/// The body of shape family `family` with bounding `size` (x, y, z) and walls `wall`.
/// `hollow` asks a closed box for a hollow collider (it contains something).
pub fn body_shape(family: ShapeFamily, size: Vec3, wall: f32, hollow: bool) -> BodyShape {
    use ShapeFamily as F;
    match family {
        F::Bowl => bowl_body(size, wall),
        F::Cup | F::Mug | F::Beaker | F::Vial | F::DrinkingGlass => {
            open_vessel_body(family, size, wall)
        }
        F::Bottle => bottle_body(size, wall),
        F::Flask => flask_body(size, wall),
        F::Plate => plate_body(size, wall),
        F::Cylinder => cylinder_body(size, wall, hollow),
        F::Table => table_body(size),
        F::Tray | F::Drawer => tray_body(family, size, wall),
        F::Box | F::ClosedBox | F::Cuboid => box_body(size, wall, hollow),
        F::Spoon | F::Fork | F::Knife => cutlery_body(family, size),
    }
}

/// A round body (radius `r`, from the footprint) with a cavity.
fn round(mesh: Mesh, colliders: Vec<ColliderPart>, cavity: Cavity, top: f32, r: f32) -> BodyShape {
    BodyShape {
        mesh,
        colliders,
        cavity: Some(cavity),
        top,
        footprint: r,
        hollow: false,
    }
}

/// A bowl: a shell on a foot ring, its wall colliders following the inner ellipse.
fn bowl_body(size: Vec3, wall: f32) -> BodyShape {
    let r = 0.5 * size.x.min(size.z);
    let (h, w) = (size.y, wall);
    // A foot ring so that the bowl stands (the shell alone would rock on its pole).
    let foot_h = h - h * (1.0 - 0.3f32).sqrt();
    let mut mesh = shapes::bowl(r, h, w);
    let ring = [
        Vec2::new(0.5 * r, 0.0),
        Vec2::new(0.55 * r, 0.0),
        Vec2::new(0.55 * r, foot_h + 0.5 * w),
        Vec2::new(0.5 * r, foot_h + 0.5 * w),
    ];
    mesh.append(&shapes::orient_outward(shapes::revolve(
        &ring,
        shapes::REVOLUTION_SEGMENTS,
    )));
    // Rings of wall boxes follow the inner ellipse x²/(r-w)² + (y-h)²/(h-w)² = 1,
    // so that what rests inside touches where the drawn surface is.
    let x_in = |y: f32| (r - w) * (1.0 - ((y - h) / (h - w)).powi(2)).max(0.0).sqrt();
    let heights = [0.0, 0.04, 0.1, 0.2, 0.35, 0.55, 0.78, 1.0].map(|t| w + t * (h - w));
    // The foot as a disc under the shell (its top must not rise into the cavity).
    let mut c = vec![ColliderPart::Hull(shapes::cylinder(0.55 * r, w).positions)];
    for k in 0..heights.len() - 1 {
        let (y0, y1) = (heights[k], heights[k + 1]);
        c.extend(wall_ring(24, x_in(y0), y0, x_in(y1), y1, w));
    }
    let cavity = Cavity {
        radius_bottom: 0.0,
        radius_top: r - w,
        floor: w,
        rim: h,
        rounded: true,
    };
    round(mesh, c, cavity, w, r)
}

/// Cups, mugs, beakers, vials and drinking glasses: a round floor and a straight wall.
fn open_vessel_body(family: ShapeFamily, size: Vec3, wall: f32) -> BodyShape {
    let r = 0.5 * size.x.min(size.z);
    let (h, w) = (size.y, wall);
    let floor = if family == ShapeFamily::DrinkingGlass {
        3.0 * w
    } else {
        w
    };
    let (mesh, rb) = match family {
        ShapeFamily::Mug => (shapes::mug(0.8 * r, h, w), 0.8 * r),
        ShapeFamily::DrinkingGlass => (shapes::drinking_glass(r, h, w), 0.85 * r),
        ShapeFamily::Beaker => (shapes::beaker(r, h, w), r),
        ShapeFamily::Vial => (shapes::vial(r, h, w), r),
        _ => (shapes::cup(r, h, w), r),
    };
    let rt = if family == ShapeFamily::Mug {
        0.8 * r
    } else {
        r
    };
    // A round floor up to the walls (a square one left gaps where things sank).
    let mut c = vec![ColliderPart::Hull(shapes::cylinder(rb, floor).positions)];
    c.extend(wall_ring(16, rb - w, 0.0, rt - w, h, w));
    let cavity = Cavity {
        radius_bottom: rb - w,
        radius_top: rt - w,
        floor,
        rim: h,
        rounded: false,
    };
    round(mesh, c, cavity, floor, r)
}

/// A bottle: its hull (a closed neck holds nothing that rests inside).
fn bottle_body(size: Vec3, wall: f32) -> BodyShape {
    let r = 0.5 * size.x.min(size.z);
    let (h, w) = (size.y, wall);
    let mesh = shapes::bottle(r, h, 0.3 * r, w);
    let c = hull(&mesh);
    round(
        mesh,
        c,
        Cavity {
            radius_bottom: r - w,
            radius_top: r - w,
            floor: w,
            rim: 0.62 * h,
            rounded: false,
        },
        h,
        r,
    )
}

/// A flask: its hull, with the cavity of its bulb.
fn flask_body(size: Vec3, wall: f32) -> BodyShape {
    let r = 0.5 * size.x.min(size.z);
    let (h, w) = (size.y, wall);
    let mesh = shapes::flask(r, h, 0.3 * r, w);
    let c = hull(&mesh);
    round(
        mesh,
        c,
        Cavity {
            radius_bottom: r - 1.5 * w,
            radius_top: 0.35 * r,
            floor: w,
            rim: 0.7 * h,
            rounded: false,
        },
        h,
        r,
    )
}

/// A plate: a flat floor and a raised rim.
fn plate_body(size: Vec3, wall: f32) -> BodyShape {
    let r = 0.5 * size.x.min(size.z);
    let (h, w) = (size.y, wall);
    // A flat floor and a raised rim: what rests on the plate lies on its floor.
    let t = w.max(0.004);
    let mesh = shapes::plate(r, h, t);
    let mut colliders = vec![ColliderPart::Hull(shapes::cylinder(0.6 * r, t).positions)];
    colliders.extend(wall_ring(24, 0.6 * r - t, t, r - t, h, t));
    BodyShape {
        mesh,
        colliders,
        cavity: None,
        top: t,
        footprint: r,
        hollow: false,
    }
}

/// A cylinder (a can): its hull, hollow when asked.
fn cylinder_body(size: Vec3, wall: f32, hollow: bool) -> BodyShape {
    let r = 0.5 * size.x.min(size.z);
    let (h, w) = (size.y, wall);
    let mesh = shapes::cylinder(r, h);
    let c = hull(&mesh);
    let mut s = round(
        mesh,
        c,
        Cavity {
            radius_bottom: r - w,
            radius_top: r - w,
            floor: w,
            rim: h - w,
            rounded: false,
        },
        h,
        r,
    );
    s.hollow = hollow;
    s
}

/// A table: a top and four legs.
fn table_body(size: Vec3) -> BodyShape {
    let mesh = shapes::table(size, 0.04, 0.05);
    let leg_h = size.y - 0.04;
    let mut c = vec![cuboid_part(
        Vec3::new(0.5 * size.x, 0.02, 0.5 * size.z),
        Vec3::new(0.0, leg_h + 0.02, 0.0),
    )];
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        c.push(cuboid_part(
            Vec3::new(0.025, 0.5 * leg_h, 0.025),
            Vec3::new(
                sx * (0.5 * size.x - 0.05),
                0.5 * leg_h,
                sz * (0.5 * size.z - 0.05),
            ),
        ));
    }
    BodyShape {
        mesh,
        colliders: c,
        cavity: None,
        top: size.y,
        footprint: 0.5 * size.x.max(size.z),
        hollow: false,
    }
}

/// A tray or a drawer: an open box.
fn tray_body(family: ShapeFamily, size: Vec3, wall: f32) -> BodyShape {
    let w = wall;
    let mesh = if family == ShapeFamily::Tray {
        shapes::tray(size, w.max(0.004))
    } else {
        shapes::drawer(size, w.max(0.008))
    };
    BodyShape {
        mesh,
        colliders: open_box(size, w.max(0.004)),
        cavity: Some(Cavity {
            radius_bottom: 0.5 * size.x.min(size.z) - w,
            radius_top: 0.5 * size.x.min(size.z) - w,
            floor: w.max(0.004),
            rim: size.y,
            rounded: false,
        }),
        top: w.max(0.004),
        footprint: 0.5 * size.x.max(size.z),
        hollow: false,
    }
}

/// A box: closed, hollow (an open box with a lid) when asked.
fn box_body(size: Vec3, wall: f32, hollow: bool) -> BodyShape {
    let w = wall;
    let mesh = shapes::closed_box(size);
    let colliders = if hollow {
        let mut c = open_box(size, w.max(0.004));
        c.push(cuboid_part(
            Vec3::new(0.5 * size.x, 0.5 * w.max(0.004), 0.5 * size.z),
            Vec3::new(0.0, size.y - 0.5 * w.max(0.004), 0.0),
        ));
        c
    } else {
        hull(&mesh)
    };
    BodyShape {
        mesh,
        colliders,
        cavity: Some(Cavity {
            radius_bottom: 0.5 * size.x.min(size.z) - 2.0 * w,
            radius_top: 0.5 * size.x.min(size.z) - 2.0 * w,
            floor: w.max(0.004),
            rim: size.y - w.max(0.004),
            rounded: false,
        }),
        top: size.y,
        footprint: 0.5 * size.x.max(size.z),
        hollow,
    }
}

/// Spoons, forks and knives: their hulls.
fn cutlery_body(family: ShapeFamily, size: Vec3) -> BodyShape {
    let (length, width) = (size.x, size.z);
    let mesh = match family {
        ShapeFamily::Spoon => shapes::spoon(length, width, 0.0025),
        ShapeFamily::Fork => shapes::fork(length, width, 0.003),
        _ => shapes::knife(length, width, 0.004),
    };
    let c = hull(&mesh);
    let (lo, hi) = mesh.bounds();
    BodyShape {
        mesh,
        colliders: c,
        cavity: None,
        top: hi.y,
        footprint: 0.5 * (hi - lo).x.max((hi - lo).z),
        hollow: false,
    }
}

/// A liquid or granular filling of a cavity up to `fraction` of its depth, 1 mm off the
/// walls (a separate closed volume: the renderer takes every dielectric against air).
pub fn filling(cavity: &Cavity, fraction: f32) -> Mesh {
    let gap = 0.001;
    let top = cavity.floor + fraction.clamp(0.05, 1.0) * (cavity.rim - cavity.floor);
    let bottom = cavity.floor + gap;
    let mut profile = vec![Vec2::new(0.0, bottom)];
    for i in 0..=8 {
        let y = bottom + (top - bottom) * i as f32 / 8.0;
        profile.push(Vec2::new((cavity.radius_at(y) - gap).max(0.002), y));
    }
    profile.push(Vec2::new(0.0, top));
    shapes::revolve(&profile, shapes::REVOLUTION_SEGMENTS)
}
