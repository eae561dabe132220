//! The scene compiler, X(t) | C(t): a scene graph becomes a physical scene. One body per
//! entity from the shape library, sized by the graph; a material from its properties; a
//! pose sampled so that the graph's relations hold (`on` a support's top, `in` a cavity,
//! directions as the robot's camera sees them, near/far at the degree's distance).
//! Settling under gravity is the physics module's job.

use super::bodies::{BodyShape, Cavity, ColliderPart, body_shape, filling};
use super::family::{MaterialKind, ShapeFamily};
use super::robot::Robot;
use super::shapes;
use crate::context::Knowledge;
use crate::context::graph::{Entity, Predicate, SceneGraph};
use crate::context::knowledge::np;
use crate::context::spatial::distance_of_degree;
use crate::scene::{Camera, Material, Mesh, Scene};
use glam::{Affine3A, Quat, Vec2, Vec3};
use rand_chacha::ChaCha8Rng;
use rand_core::SeedableRng;

/// How a body moves.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Never moves (floor, furniture).
    Fixed,
    /// Moved by physics.
    Dynamic,
    /// Rides on another body (a fluid in its vessel): `parent_from_object` stays fixed.
    Attached {
        /// The body it rides on.
        to: String,
        /// Its pose in the parent's object frame.
        parent_from_object: Affine3A,
    },
}

/// One imagined entity.
#[derive(Clone, Debug)]
pub struct Body {
    /// Entity id from the graph.
    pub id: String,
    /// Class IRI.
    pub class_iri: String,
    /// Drawn surface, object frame.
    pub mesh: Mesh,
    /// Its material.
    pub material: Material,
    /// Pose.
    pub world_from_object: Affine3A,
    /// Convex parts for physics, object frame (empty: no collisions).
    pub colliders: Vec<ColliderPart>,
    /// Fixed, dynamic or attached.
    pub motion: Motion,
    /// Mass in kg.
    pub mass_kg: f32,
    /// Coulomb friction coefficient.
    pub friction: f32,
    /// Restitution.
    pub restitution: f32,
    /// K's ranges for what physics draws per particle, read once here.
    pub ranges: PhysicalRanges,
    /// The graph's placement of it: (in/on, parent id).
    pub placement: Option<(Predicate, String)>,
    /// Its cavity, for containers.
    pub cavity: Option<Cavity>,
    /// Height of its top surface in the object frame.
    pub top: f32,
    /// Footprint radius.
    pub footprint: f32,
}

/// A physical scene imagined from one graph: one particle's initial state.
#[derive(Clone, Debug)]
pub struct ImaginedScene {
    /// Bodies in graph order (furniture first where the graph has it later).
    pub bodies: Vec<Body>,
    /// The robot, if the graph has one.
    pub robot: Option<Robot>,
    /// A camera when there is no robot: where an observer of the scene would stand.
    pub observer: Camera,
    /// The graph's weight.
    pub weight: f64,
}

fn rgb_of(kb: &Knowledge, e: &Entity) -> Vec3 {
    e.properties
        .color
        .as_ref()
        .and_then(|c| kb.triple(&c.value, "rgb"))
        .map(|(v, _)| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
        .unwrap_or(Vec3::splat(0.6))
}

fn material_kind(e: &Entity) -> MaterialKind {
    e.properties
        .material
        .as_ref()
        .map_or(MaterialKind::Other, |m| MaterialKind::of_class(&m.value))
}

/// The entity's shape family, if K gave it one the library has.
fn family_of(e: &Entity) -> Option<ShapeFamily> {
    ShapeFamily::parse(&e.properties.shape_family.as_ref()?.value)
}

/// The render material of an entity: glass is a dielectric of K's index of refraction,
/// tinted by a colour other than white; everything else opaque in its colour.
pub fn material_of(kb: &Knowledge, e: &Entity) -> Material {
    let rgb = rgb_of(kb, e);
    let fluid = kb.is_a(&e.class_iri, &np("Fluid"));
    if material_kind(e) == MaterialKind::Glass || (fluid && !kb.is_a(&e.class_iri, &np("Milk"))) {
        let ior = e
            .properties
            .material
            .as_ref()
            .and_then(|m| kb.number(&m.value, "indexOfRefraction"))
            .map(|v| v.0 as f32)
            .unwrap_or(if fluid { 1.33 } else { 1.5 });
        let clear = rgb.min_element() > 0.85;
        return Material::Dielectric {
            ior,
            attenuation_color: if clear { Vec3::ONE } else { rgb },
            attenuation_distance: if clear { f32::INFINITY } else { 0.1 },
        };
    }
    Material::opaque(rgb)
}

/// K's ranges of a body's physical parameters: friction and restitution from its
/// material (`np:frictionMin/Max`, `np:restitutionMin/Max`), mass from its class
/// (`np:massMinKg/MaxKg`); physics draws each particle's values inside them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicalRanges {
    /// Coulomb friction, (min, max).
    pub friction: (f32, f32),
    /// Restitution, (min, max).
    pub restitution: (f32, f32),
    /// Mass in kg, (min, max); (0, infinity) when K gives none.
    pub mass_kg: (f32, f32),
}

fn ranges_of(kb: &Knowledge, e: &Entity) -> PhysicalRanges {
    let material = e.properties.material.as_ref().map(|m| m.value.as_str());
    let pair = |iri: Option<&str>, lo: &str, hi: &str, default: (f32, f32)| {
        let Some(iri) = iri else { return default };
        match (kb.number(iri, lo), kb.number(iri, hi)) {
            (Some(a), Some(b)) => (a.0 as f32, b.0 as f32),
            _ => default,
        }
    };
    PhysicalRanges {
        friction: pair(material, "frictionMin", "frictionMax", (0.4, 0.7)),
        restitution: pair(material, "restitutionMin", "restitutionMax", (0.0, 0.2)),
        mass_kg: pair(
            Some(&e.class_iri),
            "massMinKg",
            "massMaxKg",
            (0.0, f32::INFINITY),
        ),
    }
}

fn physical(kb: &Knowledge, e: &Entity) -> (f32, f32) {
    let m = e
        .properties
        .material
        .as_ref()
        .map(|m| m.value.clone())
        .unwrap_or_default();
    let mid = |lo: &str, hi: &str, d: f32| match (kb.number(&m, lo), kb.number(&m, hi)) {
        (Some(a), Some(b)) => 0.5 * (a.0 + b.0) as f32,
        _ => d,
    };
    (
        mid("frictionMin", "frictionMax", 0.5),
        mid("restitutionMin", "restitutionMax", 0.1),
    )
}

fn size_of(e: &Entity) -> Option<Vec3> {
    e.properties
        .size_m
        .as_ref()
        .map(|s| Vec3::new(s.value[0] as f32, s.value[1] as f32, s.value[2] as f32))
}

struct Compiler<'a, 'k> {
    kb: &'a Knowledge<'k>,
    g: &'a SceneGraph,
    rng: ChaCha8Rng,
    bodies: Vec<Body>,
}

impl Compiler<'_, '_> {
    fn uniform(&mut self) -> f32 {
        crate::random::unit_f32(&mut self.rng)
    }

    fn between(&mut self, lo: f32, hi: f32) -> f32 {
        crate::random::between_f32(&mut self.rng, lo, hi)
    }

    fn body(&self, id: &str) -> Option<&Body> {
        self.bodies.iter().find(|b| b.id == id)
    }

    fn contains_something(&self, id: &str) -> bool {
        self.g
            .relations
            .iter()
            .any(|r| r.object == id && r.predicate == Predicate::In)
    }

    fn shape_of(&self, e: &Entity) -> Option<BodyShape> {
        let family = family_of(e)?;
        let size = size_of(e)?;
        let wall = material_kind(e).wall_m();
        Some(body_shape(
            family,
            size,
            wall,
            self.contains_something(&e.id),
        ))
    }

    fn push(&mut self, e: &Entity, shape: BodyShape, pose: Affine3A, motion: Motion) {
        let (friction, restitution) = physical(self.kb, e);
        let placement = self
            .g
            .placement(&e.id)
            .map(|r| (r.predicate, r.object.clone()));
        self.bodies.push(Body {
            id: e.id.clone(),
            class_iri: e.class_iri.clone(),
            mesh: shape.mesh,
            material: material_of(self.kb, e),
            world_from_object: pose,
            colliders: shape.colliders,
            motion,
            mass_kg: e
                .properties
                .mass_kg
                .as_ref()
                .map(|m| m.value as f32)
                .unwrap_or(1.0),
            friction,
            restitution,
            ranges: ranges_of(self.kb, e),
            placement,
            cavity: shape.cavity,
            top: shape.top,
            footprint: shape.footprint,
        });
    }
}

/// Things the compiler places itself, before any movable: rooms and what stands on the floor.
fn stands_on_floor(kb: &Knowledge, class: &str) -> bool {
    kb.flag(class, "standsOnFloor")
}

/// Compiles `graph` into one particle's physical scene; `seed` draws the poses.
pub fn imagine_scene(graph: &SceneGraph, kb: &Knowledge, seed: u64) -> ImaginedScene {
    const ATTEMPTS: u64 = 64;
    let attempt = |a: u64| compile_once(graph, kb, seed.wrapping_mul(0x9E37_79B9).wrapping_add(a));
    (0..ATTEMPTS - 1)
        .map(attempt)
        .find(|scene| directions_hold(graph, scene))
        .unwrap_or_else(|| attempt(ATTEMPTS - 1))
}

fn compile_once(graph: &SceneGraph, kb: &Knowledge, seed: u64) -> ImaginedScene {
    let mut c = Compiler {
        kb,
        g: graph,
        rng: ChaCha8Rng::seed_from_u64(seed),
        bodies: Vec::new(),
    };
    place_rooms(&mut c);
    place_furniture(&mut c);
    place_movables(&mut c);
    let (robot, observer) = robot_and_observer(&c);
    ImaginedScene {
        bodies: c.bodies,
        robot,
        observer,
        weight: graph.weight,
    }
}

/// Rooms: a floor slab whose top is y = 0.
fn place_rooms(c: &mut Compiler) {
    let (kb, g) = (c.kb, c.g);
    let room_class = np("Room");
    for e in g
        .entities
        .iter()
        .filter(|e| kb.is_a(&e.class_iri, &room_class))
    {
        let size = size_of(e).unwrap_or(Vec3::new(5.0, 2.8, 5.0));
        let slab = Vec3::new(size.x, 0.05, size.z);
        let shape = BodyShape {
            mesh: shapes::cuboid(slab),
            colliders: vec![ColliderPart::Cuboid {
                half: 0.5 * slab,
                pose: Affine3A::from_translation(Vec3::new(0.0, 0.025, 0.0)),
            }],
            cavity: None,
            top: 0.05,
            footprint: 0.5 * size.x.max(size.z),
            hollow: false,
        };
        c.push(
            e,
            shape,
            Affine3A::from_translation(Vec3::new(0.0, -0.05, 0.0)),
            Motion::Fixed,
        );
    }
}

/// Furniture along x: the first (the main support) at the origin.
fn place_furniture(c: &mut Compiler) {
    let (kb, g) = (c.kb, c.g);
    let room_class = np("Room");
    let mut right_edge: Option<f32> = None;
    for e in g.entities.iter().filter(|e| {
        stands_on_floor(kb, &e.class_iri)
            && !kb.is_a(&e.class_iri, &room_class)
            && !kb.is_a(&e.class_iri, &np("Agent"))
    }) {
        let Some(shape) = c.shape_of(e) else { continue };
        let half = shape.footprint;
        let (x, z) = match right_edge {
            None => (0.0, 0.0),
            Some(edge) => (edge + half, -0.3),
        };
        right_edge = Some(x + half + 0.4);
        c.push(
            e,
            shape,
            Affine3A::from_translation(Vec3::new(x, 0.0, z)),
            Motion::Fixed,
        );
    }
}

/// The robot in front of the main support, facing it (or what it is said to look at),
/// and the observer camera behind it.
fn robot_and_observer(c: &Compiler) -> (Option<Robot>, Camera) {
    let (kb, graph) = (c.kb, c.g);
    let room_class = np("Room");
    let main = c
        .bodies
        .iter()
        .find(|b| matches!(b.motion, Motion::Fixed) && !kb.is_a(&b.class_iri, &room_class));
    let (centre, half, top) = main
        .map(|b| {
            (
                Vec3::from(b.world_from_object.translation),
                b.footprint,
                b.top,
            )
        })
        .unwrap_or((Vec3::ZERO, 0.4, 0.75));
    let depth = main
        .and_then(|b| graph.entity(&b.id))
        .and_then(size_of)
        .map(|s| 0.5 * s.z)
        .unwrap_or(half);
    let target = centre + Vec3::new(0.0, top, 0.0);
    let robot_entity = graph
        .entities
        .iter()
        .find(|e| kb.is_a(&e.class_iri, &np("Robot")));
    let robot = robot_entity.map(|e| {
        let h = size_of(e).map(|s| s.y).unwrap_or(1.4);
        let mut r = Robot::new(
            &e.id,
            Vec3::new(centre.x, 0.0, centre.z + depth + 0.45),
            0.0,
            h,
        );
        let looked = graph
            .events
            .iter()
            .filter(|ev| {
                kb.is_a(&ev.class_iri, &np("Observing"))
                    && ev.participants.get("agent") == Some(&e.id)
            })
            .find_map(|ev| ev.participants.get("object"))
            .and_then(|o| c.body(o))
            .map(|b| {
                b.world_from_object
                    .transform_point3(Vec3::new(0.0, 0.5 * b.top.max(0.02), 0.0))
            });
        r.look_at(looked.unwrap_or(target));
        r
    });
    let eye = Vec3::new(centre.x, 1.35, centre.z + depth + 0.55);
    let observer = Camera {
        name: "observer".into(),
        world_from_camera: super::demo_scenes::look_at(eye, target),
        projection: crate::scene::Projection::OpenCv {
            intrinsics: crate::scene::Intrinsics::KINECT,
            width: crate::scene::Intrinsics::KINECT_SIZE.0,
            height: crate::scene::Intrinsics::KINECT_SIZE.1,
        },
    };
    (robot, observer)
}

/// A part with a mesh of its own (a mug's handle) becomes its own body riding on the
/// whole, whose mesh loses that part; parts without geometry stay in the whole.
fn place_part(c: &mut Compiler, e: &Entity, whole: &str) {
    let Some(i) = c.bodies.iter().position(|b| b.id == whole) else {
        return;
    };
    let Some(we) = c.g.entity(whole) else { return };
    let Some(size) = size_of(we) else { return };
    if family_of(we) != Some(ShapeFamily::Mug) || !c.kb.is_a(&e.class_iri, &np("Handle")) {
        return;
    }
    let (r, h, w) = (0.4 * size.x.min(size.z), size.y, material_kind(we).wall_m());
    c.bodies[i].mesh = shapes::cup(r, h, w);
    let pose = c.bodies[i].world_from_object;
    let shape = BodyShape {
        mesh: shapes::mug_handle(r, h, w),
        colliders: Vec::new(),
        cavity: None,
        top: 0.0,
        footprint: 0.0,
        hollow: false,
    };
    c.push(
        e,
        shape,
        pose,
        Motion::Attached {
            to: whole.to_string(),
            parent_from_object: Affine3A::IDENTITY,
        },
    );
}

/// Places every entity that has no body yet (not agents), parents before children.
fn place_movables(c: &mut Compiler) {
    let (kb, graph) = (c.kb, c.g);
    let room_class = np("Room");
    let mut pending: Vec<&Entity> = graph
        .entities
        .iter()
        .filter(|e| c.body(&e.id).is_none() && !kb.is_a(&e.class_iri, &np("Agent")))
        .map(|e| &**e)
        .collect();
    let mut guard = 0;
    while !pending.is_empty() && guard < 1000 {
        guard += 1;
        let e = pending.remove(0);
        let parent = graph
            .placement(&e.id)
            .map(|r| (r.predicate, r.object.clone()));
        if let Some((_, p)) = &parent {
            let placeable_parent = graph.entity(p).is_some_and(|pe| {
                pe.properties.shape_family.is_some() || kb.is_a(&pe.class_iri, &room_class)
            });
            if placeable_parent && c.body(p).is_none() && pending.iter().any(|x| x.id == *p) {
                pending.push(e);
                continue;
            }
        }
        place_movable(c, e, parent);
    }
}

/// Incremental imagination: bodies for the entities of `graph` that `scene` does not
/// have yet (a later narrative's additions), placed among the bodies already there,
/// which stay as they are.
pub fn imagine_additions(
    scene: &ImaginedScene,
    graph: &SceneGraph,
    kb: &Knowledge,
    seed: u64,
) -> Vec<Body> {
    let mut c = Compiler {
        kb,
        g: graph,
        rng: ChaCha8Rng::seed_from_u64(seed),
        bodies: scene.bodies.clone(),
    };
    let before = c.bodies.len();
    place_movables(&mut c);
    c.bodies.split_off(before)
}

/// Where an entity goes: on a support's top, in a cavity, or (a fluid, a filling) as the
/// content of its vessel.
fn place_movable(c: &mut Compiler, e: &Entity, parent: Option<(Predicate, String)>) {
    let kb = c.kb;
    if let Some(whole) = &e.part_of {
        place_part(c, e, whole);
        return;
    }
    let fluid = kb.is_a(&e.class_iri, &np("Fluid"));
    let bulk = e.properties.shape_family.is_none()
        && e.part_of.is_none()
        && !kb.is_aggregate(&e.class_iri);
    if fluid || bulk {
        if let Some((Predicate::In, p)) = parent {
            place_filling(c, e, &p);
        }
        return;
    }
    let Some(shape) = c.shape_of(e) else { return };
    let flat = e
        .properties
        .shape_family
        .as_ref()
        .is_some_and(|f| matches!(f.value.as_str(), "spoon" | "fork" | "knife"));
    let pose = match &parent {
        Some((Predicate::On, s)) if c.body(s).is_some() => pose_on_support(c, e, s, &shape),
        Some((Predicate::In, p)) if c.body(p).and_then(|b| b.cavity).is_some() => {
            let pb = c.body(p).expect("checked").clone();
            let cav = pb.cavity.expect("checked");
            let azimuth = c.between(-std::f32::consts::PI, std::f32::consts::PI);
            if flat {
                pb.world_from_object * leaning_in(c, &cav, &shape, azimuth)
            } else {
                let room = (cav.radius_at(cav.floor + 0.01) - shape.footprint).max(0.0);
                let r = room * c.uniform().sqrt();
                pb.world_from_object
                    * Affine3A::from_rotation_translation(
                        Quat::from_rotation_y(azimuth),
                        Vec3::new(r, cav.floor + LIFT, 0.0),
                    )
            }
        }
        _ => {
            // No support known: on the floor in front of the origin.
            Affine3A::from_translation(Vec3::new(c.between(-0.5, 0.5), LIFT, c.between(0.6, 1.0)))
        }
    };
    c.push(e, shape, pose, Motion::Dynamic);
}

/// How far above its support or floor a body starts (physics settles it).
const LIFT: f32 = 0.002;

/// A fluid or a filling: a mesh filling its container `p`'s cavity, riding on it.
fn place_filling(c: &mut Compiler, e: &Entity, p: &str) {
    let Some(pb) = c.body(p) else { return };
    let Some(cav) = pb.cavity else { return };
    let fraction = e
        .properties
        .fill_fraction
        .as_ref()
        .map(|f| f.value as f32)
        .unwrap_or(0.4);
    let shape = BodyShape {
        mesh: filling(&cav, fraction),
        colliders: Vec::new(),
        cavity: None,
        top: 0.0,
        footprint: 0.0,
        hollow: false,
    };
    let pose = pb.world_from_object;
    c.push(
        e,
        shape,
        pose,
        Motion::Attached {
            to: p.to_string(),
            parent_from_object: Affine3A::IDENTITY,
        },
    );
}

/// On support `s`'s top, at a free spot its relations allow, turned at random.
fn pose_on_support(c: &mut Compiler, e: &Entity, s: &str, shape: &BodyShape) -> Affine3A {
    let sb = c.body(s).expect("a support body").clone();
    let half = (sb.footprint - shape.footprint - 0.02).max(0.0);
    let depth_half =
        c.g.entity(s)
            .and_then(size_of)
            .map(|z| (0.5 * z.z - shape.footprint - 0.02).max(0.0))
            .unwrap_or(half);
    let local = position_on(c, e, s, half, depth_half, shape.footprint);
    let yaw = c.between(-std::f32::consts::PI, std::f32::consts::PI);
    // The spot is for the footprint's centre, which is not the origin of cutlery (it lies
    // along +X from its scoop or tines).
    let (lo, hi) = shape.mesh.bounds();
    let centre = Vec3::new(0.5 * (lo.x + hi.x), 0.0, 0.5 * (lo.z + hi.z));
    sb.world_from_object
        * Affine3A::from_rotation_translation(
            Quat::from_rotation_y(yaw),
            Vec3::new(local.x, sb.top + LIFT, local.y),
        )
        * Affine3A::from_translation(-centre)
}

/// Cutlery in a cavity, in the container's frame: leaning, the scoop (the object origin)
/// on the bottom towards one side, the handle across the axis against the far rim, so
/// that the centre of mass stays over the cavity (a spoon in a narrow cup stands steep).
fn leaning_in(c: &mut Compiler, cav: &Cavity, shape: &BodyShape, azimuth: f32) -> Affine3A {
    let side = if cav.rounded {
        0.3 * cav.radius_top
    } else {
        0.5 * cav.radius_bottom
    };
    // Steep enough that the scoop's length fits across the floor.
    let (lo, hi) = shape.mesh.bounds();
    let scoop = 1.5 * (hi.z - lo.z);
    let fit = if cav.rounded {
        0.0
    } else {
        (1.8 * cav.radius_bottom / scoop).min(1.0).acos()
    };
    let lean = ((cav.rim - cav.floor) / (side + cav.radius_top).max(0.01))
        .atan()
        .max(fit)
        .clamp(0.2, 1.3)
        + c.between(0.0, 0.1);
    // The scoop's far end must stay off the wall it leans from.
    let side = if cav.rounded {
        side
    } else {
        (cav.radius_bottom - 0.5 * scoop * lean.cos() - 0.003).clamp(0.0, side)
    };
    let turn = Quat::from_rotation_y(azimuth) * Quat::from_rotation_z(lean);
    let offset = Quat::from_rotation_y(azimuth) * Vec3::new(-side, 0.0, 0.0);
    // As low as the inner surface allows under every vertex, plus 3 mm.
    let y0 = shape
        .mesh
        .positions
        .iter()
        .map(|v| turn * *v + offset)
        .filter(|v| Vec2::new(v.x, v.z).length() < cav.radius_top)
        .map(|v| cav.surface_at(Vec2::new(v.x, v.z).length()) - v.y)
        .fold(cav.floor, f32::max)
        + 0.003;
    Affine3A::from_rotation_translation(turn, offset + Vec3::new(0.0, y0, 0.0))
}

/// What stands on support `s` already: (id, position on its top (x, z), footprint radius).
fn siblings_on(c: &Compiler, s: &str) -> Vec<(String, Vec2, f32)> {
    c.bodies
        .iter()
        .filter(|b| {
            b.placement
                .as_ref()
                .is_some_and(|(p, o)| *p == Predicate::On && o == s)
        })
        .map(|b| {
            let sb = c.body(s).unwrap();
            let local = sb
                .world_from_object
                .inverse()
                .transform_point3(b.world_from_object.translation.into());
            (b.id.clone(), Vec2::new(local.x, local.z), b.footprint)
        })
        .collect()
}

/// The direction relations between `e` and the `siblings`, as (their position, axis,
/// +1 when `e` must have the larger coordinate, margin).
fn direction_constraints(
    c: &Compiler,
    e: &Entity,
    siblings: &[(String, Vec2, f32)],
    radius: f32,
) -> Vec<(Vec2, usize, f32, f32)> {
    // Directions: the robot stands at +z looking towards -z, so its right is +x and
    // "in front of" is +z; signs (axis, +1 when e must have the larger coordinate).
    c.g.relations
        .iter()
        .filter(|r| r.predicate.is_direction())
        .filter_map(|r| {
            let (other, flip) = if r.subject == e.id {
                (&r.object, 1.0)
            } else if r.object == e.id {
                (&r.subject, -1.0)
            } else {
                return None;
            };
            let (_, at, ro) = siblings.iter().find(|x| x.0 == *other)?;
            let (axis, sign) = match r.predicate {
                Predicate::LeftOf => (0, -1.0),
                Predicate::RightOf => (0, 1.0),
                Predicate::InFrontOf => (1, 1.0),
                _ => (1, -1.0),
            };
            Some((*at, axis, sign * flip, 0.5 * (radius + ro)))
        })
        .collect()
}

/// A position (x, z) on support `s`'s top for entity `e`: free of the things already on
/// it, at the distance its near/far relations ask for.
fn position_on(c: &mut Compiler, e: &Entity, s: &str, hx: f32, hz: f32, radius: f32) -> Vec2 {
    let siblings = siblings_on(c, s);
    // Near/far: the gap between footprints is the degree's distance.
    let proximity: Vec<(Vec2, f32)> =
        c.g.relations
            .iter()
            .filter(|r| matches!(r.predicate, Predicate::Near | Predicate::Far))
            .filter_map(|r| {
                let other = if r.subject == e.id {
                    &r.object
                } else if r.object == e.id {
                    &r.subject
                } else {
                    return None;
                };
                let (_, at, ro) = siblings.iter().find(|x| x.0 == *other)?;
                let d = distance_of_degree(c.kb, r.predicate, r.degree?)? as f32;
                Some((*at, d + radius + ro))
            })
            .collect();
    let directions = direction_constraints(c, e, &siblings, radius);
    // Far from something not yet placed: keep to the edge so that it can go far.
    let far_pending = c.g.relations.iter().any(|r| {
        r.predicate == Predicate::Far
            && (r.subject == e.id || r.object == e.id)
            && !siblings.iter().any(|x| x.0 == r.subject || x.0 == r.object)
    });
    let mut best = Vec2::ZERO;
    let mut best_cost = f32::INFINITY;
    for n in 0..400 {
        // Half the candidates at the asked distance, half anywhere on the top (a far
        // distance the top cannot hold ends up as far as it allows).
        let p = if let (Some((at, d)), true) = (proximity.first(), n % 2 == 0) {
            let phi = c.between(0.0, std::f32::consts::TAU);
            *at + Vec2::new(phi.cos(), phi.sin()) * *d
        } else {
            Vec2::new(c.between(-hx, hx), c.between(-hz, hz))
        };
        let outside = (p.x.abs() - hx).max(0.0) + (p.y.abs() - hz).max(0.0);
        let overlap: f32 = siblings
            .iter()
            .map(|(_, q, r)| (radius + r + 0.01 - p.distance(*q)).max(0.0))
            .sum();
        let miss: f32 = proximity
            .iter()
            .map(|(at, d)| (p.distance(*at) - d).abs())
            .sum();
        let wrong: f32 = directions
            .iter()
            .map(|(at, axis, sign, margin)| (margin - sign * (p[*axis] - at[*axis])).max(0.0))
            .sum();
        let edge = if far_pending { -p.length() } else { 0.0 };
        let cost = 10.0 * outside + 10.0 * overlap + 10.0 * wrong + miss + edge;
        if cost < best_cost {
            best_cost = cost;
            best = p;
        }
        if cost < 1e-3 && !far_pending {
            break;
        }
    }
    Vec2::new(best.x.clamp(-hx, hx), best.y.clamp(-hz, hz))
}

/// The camera the scene is seen through: the robot's head camera, else the observer.
pub fn camera_of(scene: &ImaginedScene) -> Camera {
    match &scene.robot {
        Some(r) => Camera {
            name: format!("{}/head_camera", r.id),
            world_from_camera: r.world_from_camera(),
            projection: r.projection(),
        },
        None => scene.observer.clone(),
    }
}

/// Pixel column of world point `p` in `camera` (OpenCV projection at native size).
pub fn project(camera: &Camera, p: Vec3) -> Option<Vec2> {
    let q = camera.world_from_camera.inverse().transform_point3(p);
    if q.z <= 1e-4 {
        return None;
    }
    let k = match camera.projection {
        crate::scene::Projection::OpenCv { intrinsics, .. } => intrinsics,
        other => other.intrinsics(640, 480),
    };
    Some(k.pixel(q))
}

/// The lowest vertex of a body's drawn surface in the world.
pub fn lowest_point(b: &Body) -> Vec3 {
    b.mesh
        .positions
        .iter()
        .map(|v| b.world_from_object.transform_point3(*v))
        .min_by(|a, c| a.y.total_cmp(&c.y))
        .unwrap_or(b.world_from_object.translation.into())
}

/// Centre of a body's drawn surface in the world.
pub fn centre_of(b: &Body) -> Vec3 {
    let (lo, hi) = b.mesh.bounds();
    b.world_from_object.transform_point3(0.5 * (lo + hi))
}

/// Whether every direction relation of the graph holds in the camera's image (left /
/// right by pixel column, front / behind by camera depth).
pub fn directions_hold(graph: &SceneGraph, scene: &ImaginedScene) -> bool {
    let cam = camera_of(scene);
    let find = |id: &str| scene.bodies.iter().find(|b| b.id == id).map(centre_of);
    graph
        .relations
        .iter()
        .filter(|r| r.predicate.is_direction())
        .all(|r| {
            let (Some(a), Some(b)) = (find(&r.subject), find(&r.object)) else {
                return true;
            };
            let (Some(pa), Some(pb)) = (project(&cam, a), project(&cam, b)) else {
                return false;
            };
            let za = cam.world_from_camera.inverse().transform_point3(a).z;
            let zb = cam.world_from_camera.inverse().transform_point3(b).z;
            match r.predicate {
                Predicate::LeftOf => pa.x < pb.x - 2.0,
                Predicate::RightOf => pa.x > pb.x + 2.0,
                Predicate::InFrontOf => za < zb - 0.01,
                Predicate::Behind => za > zb + 0.01,
                _ => true,
            }
        })
}

impl ImaginedScene {
    /// The scene for the renderer and the glTF writer: one instance (node) per body named
    /// by its entity id, the robot as one node, its head camera.
    pub fn to_scene(&self) -> Scene {
        let mut s = Scene::default();
        for b in &self.bodies {
            s.add_part(
                &b.id,
                b.mesh.clone(),
                b.material.clone(),
                b.world_from_object,
            );
        }
        if let Some(r) = &self.robot {
            s.add_part(
                &r.id,
                r.mesh(),
                Material::opaque(Vec3::splat(0.45)),
                r.world_from_base,
            );
        }
        s.cameras.push(camera_of(self));
        s
    }

    /// Per node of [`ImaginedScene::to_scene`]: whether it is a movable thing (not the
    /// floor, furniture or the robot): what a belief view counts.
    pub fn movable_nodes(&self) -> Vec<bool> {
        let mut nodes: Vec<bool> = self
            .bodies
            .iter()
            .map(|b| !matches!(b.motion, Motion::Fixed))
            .collect();
        if self.robot.is_some() {
            nodes.push(false);
        }
        nodes
    }

    /// The body of entity `id`.
    pub fn body(&self, id: &str) -> Option<&Body> {
        self.bodies.iter().find(|b| b.id == id)
    }
}
