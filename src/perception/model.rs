//! What the fit places: an object model (a mesh with what K says of its class), how an
//! entity is placed (resting on the support or held), and a target (an entity of the
//! narrative with the models its class admits).

use crate::perception::appearance::ChromaDensity;
use crate::perception::attention::Attended;
use crate::scene::Mesh;
use glam::Affine3A;
use glam::Quat;
use glam::Vec2;
use glam::Vec3;

/// An object model the fit can place: a BOP model with what K says of its class.
#[derive(Clone, Debug)]
pub struct ObjectModel {
    /// BOP object id.
    pub obj_id: u32,
    /// Class label ("medium rinse fluid bottle").
    pub class: String,
    /// Class IRI.
    pub iri: String,
    /// Transparent (glass): the sensor often returns nothing or what is behind it.
    pub glass: bool,
    /// The mesh in metres, in the model's own frame (whatever its author chose).
    pub mesh: Mesh,
    /// How this model is searched resting on the support: one of the ways it rests.
    pub stance: Stance,
    /// Lowest y of the mesh turned upright by its stance.
    pub min_y: f32,
    /// Height, metres, upright.
    pub height: f32,
    /// Largest horizontal distance of a vertex from the vertical through the model's
    /// origin, upright, metres.
    pub radius: f32,
    /// Whether turning about the vertical leaves it unchanged in this stance (a glass
    /// standing, not a mug, nor a glass lying).
    pub symmetric_about_up: bool,
    /// Its colours' chromaticities, when its model carries colours and it is not glass
    /// (glass shows what lies behind it): its appearance as evidence.
    pub appearance: Option<ChromaDensity>,
}

/// One way a model rests on a plane ([`crate::physics::resting`]): the turn that
/// brings the model's up direction to +Y, and the share of imagined drops ending so.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stance {
    /// Turns the model's frame so that the direction up when it rests so is +Y.
    pub upright_from_model: Quat,
    /// Share of the drops that came to rest so (1 for a model given upright).
    pub share: f64,
    /// Its rank among the model's searched stances (0: the most common).
    pub index: usize,
}

impl Default for Stance {
    fn default() -> Stance {
        Stance {
            upright_from_model: Quat::IDENTITY,
            share: 1.0,
            index: 0,
        }
    }
}

impl ObjectModel {
    /// A model (mesh in metres) whose own frame has +Y up: the stance it is given in.
    pub fn new(
        obj_id: u32,
        class: &str,
        iri: &str,
        glass: bool,
        mesh: Mesh,
        symmetric_about_up: bool,
    ) -> ObjectModel {
        ObjectModel {
            obj_id,
            class: class.to_string(),
            iri: iri.to_string(),
            glass,
            mesh,
            stance: Stance::default(),
            min_y: 0.0,
            height: 0.0,
            radius: 0.0,
            symmetric_about_up,
            appearance: None,
        }
        .in_stance(Stance::default(), symmetric_about_up)
    }

    /// The same model searched in `stance` (its extent measured upright in it).
    pub fn in_stance(mut self, stance: Stance, symmetric_about_up: bool) -> ObjectModel {
        let upright: Vec<Vec3> = self
            .mesh
            .positions
            .iter()
            .map(|p| stance.upright_from_model * *p)
            .collect();
        let (lo, hi) = upright.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        self.radius = upright
            .iter()
            .map(|p| Vec2::new(p.x, p.z).length())
            .fold(0.0, f32::max);
        self.min_y = lo.y;
        self.height = hi.y - lo.y;
        self.stance = stance;
        self.symmetric_about_up = symmetric_about_up;
        self
    }

    /// The pose of the model resting in its stance on the plane y = `support` with its
    /// origin above (x, z), turned by `yaw` about the vertical.
    pub fn resting(&self, support: f32, x: f32, z: f32, yaw: f32) -> Affine3A {
        self.upright_at(Vec3::new(x, support - self.min_y, z), yaw)
    }

    /// The pose of the model upright in its stance with its origin at `position`,
    /// turned by `yaw` about the vertical.
    pub fn upright_at(&self, position: Vec3, yaw: f32) -> Affine3A {
        Affine3A::from_rotation_translation(
            Quat::from_rotation_y(yaw) * self.stance.upright_from_model,
            position,
        )
    }
}

/// A key for seeding the fit of `models[c]` that names the model by what it is, not by
/// where its stances put it in the list: the number of models (first stances) before
/// it, and its stance's rank.
pub fn seed_key(models: &[ObjectModel], c: usize) -> u64 {
    let rank = models[..c].iter().filter(|m| m.stance.index == 0).count() as u64;
    rank ^ ((models[c].stance.index as u64) << 40)
}

/// How an entity is placed in the imagined world.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Upright on the support surface.
    Resting,
    /// In the robot's gripper, in front of its camera.
    Held,
}

/// An entity of the narrative to find.
#[derive(Clone, Debug)]
pub struct Target {
    /// Its id in the scene graph (`mug_1`).
    pub entity: String,
    /// Its class label as the narrative names it.
    pub class: String,
    /// The models its class admits (indices into the fit's models): a "bottle" may be
    /// the large or the medium one.
    pub candidates: Vec<usize>,
    /// Where the graph puts it.
    pub placement: Placement,
    /// The height range of its support's class in K (renderer world y: the floor of a
    /// z-up world is y = 0), used where depth cannot measure it.
    pub support_heights: Option<(f32, f32)>,
    /// For an entity the imagination added, what it stands for ("the vessel of
    /// fluid_1"): the graphs the narrative leaves open differ in what fills it.
    pub stands_for: Option<String>,
    /// What the narrative's observing events say of it ([`super::attention`]).
    pub attended: Attended,
}
