//! What the fit places: an object model (a mesh with what K says of its class), how an
//! entity is placed (resting on the support or held), and a target (an entity of the
//! narrative with the models its class admits).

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
    /// The mesh in metres, model frame (+Y up, resting on its lowest point).
    pub mesh: Mesh,
    /// Lowest y of the mesh.
    pub min_y: f32,
    /// Height, metres.
    pub height: f32,
    /// Largest horizontal distance of a vertex from the model's Y axis, metres.
    pub radius: f32,
    /// Whether turning about its up axis leaves it unchanged (a glass, not a mug).
    pub symmetric_about_up: bool,
}

impl ObjectModel {
    /// A model from BOP vertices (mm) and triangles.
    pub fn new(
        obj_id: u32,
        class: &str,
        iri: &str,
        glass: bool,
        mesh: Mesh,
        symmetric_about_up: bool,
    ) -> ObjectModel {
        let (lo, hi) = mesh.bounds();
        let radius = mesh
            .positions
            .iter()
            .map(|p| Vec2::new(p.x, p.z).length())
            .fold(0.0, f32::max);
        ObjectModel {
            obj_id,
            class: class.to_string(),
            iri: iri.to_string(),
            glass,
            mesh,
            min_y: lo.y,
            height: hi.y - lo.y,
            radius,
            symmetric_about_up,
        }
    }

    /// The pose of the model resting upright on the plane y = `support` with its axis
    /// at (x, z), turned by `yaw` about the vertical.
    pub fn resting(&self, support: f32, x: f32, z: f32, yaw: f32) -> Affine3A {
        Affine3A::from_rotation_translation(
            Quat::from_rotation_y(yaw),
            Vec3::new(x, support - self.min_y, z),
        )
    }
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
