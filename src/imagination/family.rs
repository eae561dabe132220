//! The shape library's vocabulary, parsed once from K: the shape family a class is
//! imagined with (`np:shapeFamily`) and the material class it is made of.

/// A shape family of the procedural library (K's `np:shapeFamily` values).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShapeFamily {
    /// A shell on a foot ring.
    Bowl,
    /// A round floor and a straight wall.
    Cup,
    /// A cup with a handle.
    Mug,
    /// A laboratory beaker.
    Beaker,
    /// A small laboratory vial.
    Vial,
    /// A drinking glass with a thick floor.
    DrinkingGlass,
    /// A bottle with a neck.
    Bottle,
    /// A laboratory flask.
    Flask,
    /// A flat plate.
    Plate,
    /// A plain cylinder (hollow when it contains something).
    Cylinder,
    /// A table top on legs.
    Table,
    /// An open box with low walls.
    Tray,
    /// An open box with high walls.
    Drawer,
    /// A box, hollow when it contains something.
    Box,
    /// A closed box.
    ClosedBox,
    /// A solid cuboid.
    Cuboid,
    /// A spoon.
    Spoon,
    /// A fork.
    Fork,
    /// A knife.
    Knife,
}

impl ShapeFamily {
    /// Every family, in the order of [`ShapeFamily::name`]'s list.
    pub const ALL: [ShapeFamily; 19] = [
        ShapeFamily::Bowl,
        ShapeFamily::Cup,
        ShapeFamily::Mug,
        ShapeFamily::Beaker,
        ShapeFamily::Vial,
        ShapeFamily::DrinkingGlass,
        ShapeFamily::Bottle,
        ShapeFamily::Flask,
        ShapeFamily::Plate,
        ShapeFamily::Cylinder,
        ShapeFamily::Table,
        ShapeFamily::Tray,
        ShapeFamily::Drawer,
        ShapeFamily::Box,
        ShapeFamily::ClosedBox,
        ShapeFamily::Cuboid,
        ShapeFamily::Spoon,
        ShapeFamily::Fork,
        ShapeFamily::Knife,
    ];

    /// The name K uses (`"drinking_glass"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ShapeFamily::Bowl => "bowl",
            ShapeFamily::Cup => "cup",
            ShapeFamily::Mug => "mug",
            ShapeFamily::Beaker => "beaker",
            ShapeFamily::Vial => "vial",
            ShapeFamily::DrinkingGlass => "drinking_glass",
            ShapeFamily::Bottle => "bottle",
            ShapeFamily::Flask => "flask",
            ShapeFamily::Plate => "plate",
            ShapeFamily::Cylinder => "cylinder",
            ShapeFamily::Table => "table",
            ShapeFamily::Tray => "tray",
            ShapeFamily::Drawer => "drawer",
            ShapeFamily::Box => "box",
            ShapeFamily::ClosedBox => "closed_box",
            ShapeFamily::Cuboid => "cuboid",
            ShapeFamily::Spoon => "spoon",
            ShapeFamily::Fork => "fork",
            ShapeFamily::Knife => "knife",
        }
    }

    /// The family K names `name`, if the library has it.
    pub fn parse(name: &str) -> Option<ShapeFamily> {
        ShapeFamily::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// What a body is made of, as far as its shape and rendering care (K's material classes
/// `np:Glass`, `np:Ceramic`, ...; a material K adds at run time is `Other`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MaterialKind {
    /// Glass: a dielectric, thin walls.
    Glass,
    /// Ceramic.
    Ceramic,
    /// Steel.
    Steel,
    /// Wood.
    Wood,
    /// Plastic.
    Plastic,
    /// A material the library has no special case for, or none.
    Other,
}

impl MaterialKind {
    /// The kind of the material class `iri_or_name` (an IRI or its local name).
    pub fn of_class(iri_or_name: &str) -> MaterialKind {
        let local = iri_or_name.rsplit(['#', '/']).next().unwrap_or(iri_or_name);
        match local {
            "Glass" => MaterialKind::Glass,
            "Ceramic" => MaterialKind::Ceramic,
            "Steel" => MaterialKind::Steel,
            "Wood" => MaterialKind::Wood,
            "Plastic" => MaterialKind::Plastic,
            _ => MaterialKind::Other,
        }
    }

    /// Wall thickness of a container made of this material, metres.
    pub fn wall_m(self) -> f32 {
        match self {
            MaterialKind::Glass => 0.003,
            MaterialKind::Ceramic => 0.005,
            MaterialKind::Steel => 0.0015,
            MaterialKind::Wood => 0.012,
            MaterialKind::Plastic | MaterialKind::Other => 0.003,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_family_parses_back_from_its_name() {
        for f in ShapeFamily::ALL {
            assert_eq!(ShapeFamily::parse(f.name()), Some(f));
        }
        assert_eq!(ShapeFamily::parse("teapot"), None);
    }

    #[test]
    fn a_material_is_known_by_its_iri_or_its_name() {
        assert_eq!(
            MaterialKind::of_class("http://www.naivphys.org/ont/naivphys.owl#Glass"),
            MaterialKind::Glass
        );
        assert_eq!(MaterialKind::of_class("Wood"), MaterialKind::Wood);
        assert_eq!(MaterialKind::of_class("Unobtainium"), MaterialKind::Other);
    }
}
