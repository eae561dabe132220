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

/// An action program that cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum ActionError {
    /// The program text does not parse; the message names the step, the word and what
    /// was expected.
    #[error("{0}")]
    Parse(String),
    /// The gripper cannot act on the entity named (furniture, an agent, a room).
    #[error("{0}")]
    NotHoldable(String),
}

/// Whether the robot's gripper can act on `id` as `schema` asks: grasping or tilting
/// takes an object it can hold, not furniture, an agent (itself included) or a room
/// (what K says stands on the floor, `np:standsOnFloor`).
pub fn check_holdable(
    schema: &Schema,
    graph: &SceneGraph,
    kb: &Knowledge,
) -> Result<(), ActionError> {
    let (Schema::Grasp(id) | Schema::Tilt(id, _)) = schema else {
        return Ok(());
    };
    let Some(e) = graph.entity(id) else {
        return Ok(());
    };
    let verb = if matches!(schema, Schema::Grasp(_)) {
        "grasp"
    } else {
        "tilt"
    };
    let label = kb.label(&e.class_iri);
    let why = if kb.is_a(&e.class_iri, &np("Room")) {
        format!("a {label} is a room")
    } else if kb.flag(&e.class_iri, "standsOnFloor") {
        format!("a {label} stands on the floor (np:standsOnFloor: furniture and agents)")
    } else {
        return Ok(());
    };
    Err(ActionError::NotHoldable(format!(
        "the robot cannot {verb} {id}: {why}; {verb} takes an object the gripper can hold"
    )))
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

/// The longest duration of one schema, seconds (anticipation's horizon bound).
pub const MAX_SCHEMA_SECONDS: f32 = 600.0;

/// A duration `for N UNIT`: `ms`, `s` (also `sec`, `second(s)`, or glued: `1.5s`), `min`;
/// `None` when the words are no duration.
fn duration_seconds(number: &str, unit: Option<&str>) -> Option<(f32, usize)> {
    // A unit glued on ("200ms") is the letters that end the word after a number: "1e9"
    // is a number, "1e9s" one with a unit.
    let split = (1..number.len()).find(|&k| {
        number.is_char_boundary(k)
            && number[k..].chars().all(|c| c.is_ascii_alphabetic())
            && number[..k].parse::<f32>().is_ok()
    });
    let (n, glued) = match split {
        Some(k) => (&number[..k], Some(&number[k..])),
        None => (number, None),
    };
    let value: f32 = n.parse().ok()?;
    let (unit, used) = match glued {
        Some(u) => (u, 1),
        None => (unit?, 2),
    };
    let scale = match unit {
        "ms" => 1e-3,
        "s" | "sec" | "secs" | "second" | "seconds" => 1.0,
        "min" | "minute" | "minutes" => 60.0,
        _ => return None,
    };
    Some((value * scale, used))
}

/// A finite number within `range` (inclusive), or an error naming both.
fn number_in(word: &str, what: &str, range: (f32, f32)) -> Result<f32, ActionError> {
    let v: f32 = word
        .parse()
        .map_err(|_| ActionError::Parse(format!("{what} must be a number, not '{word}'")))?;
    if !v.is_finite() || v < range.0 || v > range.1 {
        return Err(ActionError::Parse(format!(
            "{what} must be a finite number in [{}, {}], not {word}",
            range.0, range.1
        )));
    }
    Ok(v)
}

/// Parses a program: schemata separated by `;`, each `verb [entity] [number]`:
/// `turn 30` (degrees, within +-360), `look-at bowl_1`, `reach spoon_1`, `grasp spoon_1`,
/// `lift 0.2` (metres, within +-2), `tilt bowl_1 70` (degrees, within +-180),
/// `place table_1`, `wait 1` (seconds); an optional `for N s` (or `ms`, `min`) sets the
/// duration, at most [`MAX_SCHEMA_SECONDS`]. Every word must be used: an extra one is an
/// error, not ignored.
pub fn parse_program(text: &str) -> Result<Program, ActionError> {
    let steps = text
        .split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .enumerate()
        .map(|(i, part)| parse_action(i, part))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Program { steps })
}

/// Action number `i` (from 0) of a program, `part`: a schema with its words and an
/// optional `for DURATION`.
fn parse_action(i: usize, part: &str) -> Result<Timed, ActionError> {
    let fail = |msg: String| ActionError::Parse(format!("action {} ('{part}'): {msg}", i + 1));
    if part.contains(',') {
        return Err(fail(
            "actions are separated by ';', not ',' (e.g. 'tilt bowl_1 55; wait 1')".into(),
        ));
    }
    let mut words: Vec<&str> = part.split_whitespace().collect();
    let seconds = take_duration(&mut words, &fail)?;
    let (schema, default, arity) = parse_schema(&words, &fail)?;
    if let Some(extra) = words.get(arity) {
        return Err(fail(format!(
            "unexpected '{extra}': '{}' takes {} word(s) after it",
            words[0],
            arity - 1
        )));
    }
    Ok(Timed {
        schema,
        seconds: seconds.unwrap_or(default),
    })
}

/// The `for DURATION` at the end of an action's `words`, taken off them.
fn take_duration(
    words: &mut Vec<&str>,
    fail: &dyn Fn(String) -> ActionError,
) -> Result<Option<f32>, ActionError> {
    let Some(pos) = words.iter().position(|w| *w == "for") else {
        return Ok(None);
    };
    let rest = &words[pos + 1..];
    let (value, used) = rest
        .first()
        .and_then(|n| duration_seconds(n, rest.get(1).copied()))
        .ok_or_else(|| fail("'for' needs a duration such as 'for 1.5 s' or 'for 200 ms'".into()))?;
    if let Some(extra) = rest.get(used) {
        return Err(fail(format!("unexpected '{extra}' after the duration")));
    }
    if !value.is_finite() || value <= 0.0 || value > MAX_SCHEMA_SECONDS {
        return Err(fail(format!(
            "the duration must be in (0, {MAX_SCHEMA_SECONDS}] seconds, not {value} s"
        )));
    }
    words.truncate(pos);
    Ok(Some(value))
}

/// The schema an action's `words` name, its default duration and how many words it
/// takes (the verb included).
fn parse_schema(
    words: &[&str],
    fail: &dyn Fn(String) -> ActionError,
) -> Result<(Schema, f32, usize), ActionError> {
    let verb = words.first().copied().unwrap_or("");
    let arg = |k: usize, what: &str| -> Result<String, ActionError> {
        words
            .get(k)
            .map(|w| w.to_string())
            .ok_or_else(|| fail(format!("'{verb}' needs {what}")))
    };
    let num = |k: usize, what: &str, range: (f32, f32)| -> Result<f32, ActionError> {
        number_in(&arg(k, what)?, what, range).map_err(|e| fail(e.to_string()))
    };
    Ok(match verb {
        "turn" => (
            Schema::TurnBase(num(1, "an angle in degrees", (-360.0, 360.0))?.to_radians()),
            1.0,
            2,
        ),
        "look-at" | "look_at" | "look" => (Schema::LookAt(arg(1, "an entity id")?), 0.5, 2),
        "reach" => (Schema::Reach(arg(1, "an entity id")?), 1.5, 2),
        "grasp" => (Schema::Grasp(arg(1, "an entity id")?), 0.3, 2),
        "lift" => (
            Schema::Lift(num(1, "a height in metres", (-2.0, 2.0))?),
            1.0,
            2,
        ),
        "tilt" | "pour" => (
            Schema::Tilt(
                arg(1, "an entity id")?,
                num(2, "an angle in degrees", (-180.0, 180.0))?.to_radians(),
            ),
            1.0,
            3,
        ),
        "place" => (Schema::Place(arg(1, "an entity id")?), 1.5, 2),
        "wait" if words.len() == 1 => (Schema::Wait, 1.0, 1),
        "wait" => (
            Schema::Wait,
            num(1, "seconds", (f32::MIN_POSITIVE, MAX_SCHEMA_SECONDS))?,
            2,
        ),
        other => {
            return Err(fail(format!(
                "unknown schema '{other}'; expected turn, look-at, reach, grasp, lift, tilt, place or wait"
            )));
        }
    })
}
