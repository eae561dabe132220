//! U(t) | C(t): mental behavioural schemata as small programs over the robot's joints and
//! the objects it handles. A program is a list of timed schemata; the physics module
//! applies them step by step to every particle.

use crate::context::Knowledge;
use crate::context::graph::SceneGraph;
use crate::context::knowledge::np;

/// One schema with its parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum Schema {
    /// Turn the base about the vertical by an angle (radians, positive left).
    TurnBase(f32),
    /// Point the head camera at an entity.
    LookAt(String),
    /// Move the gripper to an entity (just above it).
    Reach(String),
    /// Close the gripper on an entity: from now on it moves with the gripper (in hand).
    Grasp(String),
    /// Lift what is held by a height in metres.
    Lift(f32),
    /// Tilt an entity about the horizontal axis through its rim on the side away from
    /// the robot, by an angle in radians (pouring).
    Tilt(String, f32),
    /// Put what is held down on an entity and open the gripper.
    Place(String),
    /// Do nothing.
    Wait,
}

impl Schema {
    /// The entity the schema acts on or towards, if it names one.
    pub fn entity(&self) -> Option<&str> {
        match self {
            Schema::LookAt(e)
            | Schema::Reach(e)
            | Schema::Grasp(e)
            | Schema::Tilt(e, _)
            | Schema::Place(e) => Some(e),
            _ => None,
        }
    }
}

/// A schema with its duration in seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Timed {
    /// What.
    pub schema: Schema,
    /// How long.
    pub seconds: f32,
}

/// A program: schemata run one after the other.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Program {
    /// The schemata in order.
    pub steps: Vec<Timed>,
}

impl Program {
    /// The schema active at time `t` and its progress in [0, 1]; `None` after the end.
    pub fn at(&self, t: f32) -> Option<(usize, &Schema, f32)> {
        let mut start = 0.0;
        for (i, s) in self.steps.iter().enumerate() {
            if t < start + s.seconds {
                return Some((
                    i,
                    &s.schema,
                    ((t - start) / s.seconds.max(1e-6)).clamp(0.0, 1.0),
                ));
            }
            start += s.seconds;
        }
        None
    }

    /// Total duration.
    pub fn duration(&self) -> f32 {
        self.steps.iter().map(|s| s.seconds).sum()
    }
}

/// The program a graph's events imply: an observation is a look-at.
pub fn program_from_events(graph: &SceneGraph, kb: &Knowledge) -> Program {
    let mut steps = Vec::new();
    for e in &graph.events {
        if kb.is_a(&e.class_iri, &np("Observing"))
            && let Some(o) = e.participants.get("object")
        {
            steps.push(Timed {
                schema: Schema::LookAt(o.clone()),
                seconds: 0.5,
            });
        }
    }
    Program { steps }
}

/// Parses a program: schemata separated by `;`, each `verb [entity] [number]`:
/// `turn 30` (degrees), `look-at bowl_1`, `reach spoon_1`, `grasp spoon_1`, `lift 0.2`,
/// `tilt bowl_1 70` (degrees), `place table_1`, `wait 1`; an optional `for N s` sets
/// the duration.
pub fn parse_program(text: &str) -> Result<Program, String> {
    let mut steps = Vec::new();
    for (i, part) in text
        .split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .enumerate()
    {
        let mut words: Vec<&str> = part.split_whitespace().collect();
        let mut seconds = None;
        if let Some(pos) = words.iter().position(|w| *w == "for") {
            let n = words
                .get(pos + 1)
                .and_then(|w| w.trim_end_matches('s').parse::<f32>().ok());
            seconds = Some(n.ok_or_else(|| {
                format!(
                    "action {} ('{part}'): 'for' needs a duration such as 'for 1.5 s'",
                    i + 1
                )
            })?);
            words.truncate(pos);
        }
        let arg = |k: usize, what: &str| -> Result<String, String> {
            words
                .get(k)
                .map(|w| w.to_string())
                .ok_or_else(|| format!("action {} ('{part}'): '{}' needs {what}", i + 1, words[0]))
        };
        let num = |k: usize, what: &str| -> Result<f32, String> {
            arg(k, what)?
                .parse::<f32>()
                .map_err(|_| format!("action {} ('{part}'): {what} must be a number", i + 1))
        };
        let verb = words.first().copied().unwrap_or("");
        let (schema, default) = match verb {
            "turn" => (
                Schema::TurnBase(num(1, "an angle in degrees")?.to_radians()),
                1.0,
            ),
            "look-at" | "look_at" | "look" => (Schema::LookAt(arg(1, "an entity id")?), 0.5),
            "reach" => (Schema::Reach(arg(1, "an entity id")?), 1.5),
            "grasp" => (Schema::Grasp(arg(1, "an entity id")?), 0.3),
            "lift" => (Schema::Lift(num(1, "a height in metres")?), 1.0),
            "tilt" | "pour" => (
                Schema::Tilt(
                    arg(1, "an entity id")?,
                    num(2, "an angle in degrees")?.to_radians(),
                ),
                1.0,
            ),
            "place" => (Schema::Place(arg(1, "an entity id")?), 1.5),
            "wait" => (Schema::Wait, num(1, "seconds").unwrap_or(1.0)),
            other => {
                return Err(format!(
                    "action {} ('{part}'): unknown schema '{other}'; expected turn, look-at, reach, grasp, lift, tilt, place or wait",
                    i + 1
                ));
            }
        };
        steps.push(Timed {
            schema,
            seconds: seconds.unwrap_or(default),
        });
    }
    Ok(Program { steps })
}
