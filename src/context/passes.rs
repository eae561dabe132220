//! The passes of Algorithm 1. Each is a function of (graphs, K) that returns new graphs
//! and writes its part of the explanation; where K allows several answers a pass
//! branches, multiplying the branch's probability into the graph weight.

use super::graph::*;
use super::knowledge::{Knowledge, axiom_text, np, short};
use crate::narrative;
use crate::ontology::RestrictionKind;
use rand_chacha::ChaCha8Rng;
use std::ops::ControlFlow;
// The passes' maps hash with the fixed fast hasher: SipHash cost more than the lookups.
use crate::context::hashing::{FastMap as HashMap, FastSet as HashSet};

/// The state the passes share: K, the random source, the limits of the sampling tree.
pub struct PassContext<'a> {
    /// K.
    pub kb: Knowledge<'a>,
    /// The seeded random source (every draw of a run comes from it, in a fixed order).
    pub rng: ChaCha8Rng,
    /// Samples drawn per uncertain continuous element (sizes, masses, degrees).
    pub p: usize,
    /// Leaves beyond which a branching pass draws one branch instead of expanding all.
    pub max_graphs: usize,
    /// The time step being understood.
    pub step: usize,
    /// The statements of every step so far, as text.
    pub texts: Vec<Vec<String>>,
    /// Whether passes may fill gaps with K's defaults and uniform guesses; off until
    /// what the narrative and K's definitions say is stable, so that a guess never
    /// preempts evidence (a room guessed before the event that names the kitchen).
    pub guess: bool,
    /// Graphs the running pass holds besides the one it is applied to (set by [`drive`]):
    /// with `max_graphs`, what decides whether a fork may expand.
    pub in_flight: usize,
    /// Graphs of the step outside the running pass's input (the others of a
    /// repetition, when a pass runs on one graph at a time): counted in `in_flight`.
    pub held: usize,
}

impl PassContext<'_> {
    /// A uniform number in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        crate::random::unit_f64(&mut self.rng)
    }

    /// A uniform number in [lo, hi].
    pub fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Index drawn with probabilities `w` (not necessarily normalised).
    pub fn draw(&mut self, w: &[f64]) -> usize {
        let total: f64 = w.iter().sum();
        let mut u = self.uniform() * total;
        for (i, x) in w.iter().enumerate() {
            if u < *x {
                return i;
            }
            u -= x;
        }
        w.len() - 1
    }

    /// The branches of a fork with probabilities `w` to build, each with the factor its
    /// child's weight gets: every branch (factor its probability) while the sampling tree
    /// has room for them, else one drawn by probability, keeping its parent's weight
    /// (ancestral sampling: the leaves keep the distribution the final weighted sampling
    /// sees), so that a fork beyond the cap builds one child, not all of them.
    pub fn branches(&mut self, w: &[f64]) -> Vec<(usize, f64)> {
        if w.len() <= 1 || self.in_flight + w.len() <= self.max_graphs {
            return w.iter().copied().enumerate().collect();
        }
        vec![(self.draw(w), 1.0)]
    }

    /// "'The spoon is in the bowl.' (t=0, #1)".
    pub fn quote(&self, s: StatementRef) -> String {
        let text = self
            .texts
            .get(s.step)
            .and_then(|t| t.get(s.index))
            .map(String::as_str)
            .unwrap_or("?");
        format!("'{text}' (t={}, #{})", s.step, s.index + 1)
    }
}

/// What one application of a pass to one graph did.
pub enum Step {
    /// Nothing left to do in this graph.
    Done,
    /// Changed the graph; apply the pass again.
    Again,
    /// Uncertain: children with the factors of their weights (from
    /// [`PassContext::branches`]); each is processed further.
    Fork(Vec<(f64, SceneGraph)>),
}

/// Applies `step` to every graph until it is done, expanding forks (beyond `max_graphs`
/// leaves a fork holds the one branch [`PassContext::branches`] drew).
pub fn drive(
    graphs: Vec<SceneGraph>,
    cx: &mut PassContext,
    mut step: impl FnMut(&mut SceneGraph, &mut PassContext) -> Step,
) -> Vec<SceneGraph> {
    // A pass that keeps changing a graph (two rules undoing each other) must not hang the
    // run: past this many applications the graph is taken as it is, and says so.
    const MAX_APPLICATIONS: usize = 100_000;
    let mut done = Vec::new();
    let mut work: Vec<SceneGraph> = graphs.into_iter().rev().collect();
    let mut applications = 0;
    while let Some(mut g) = work.pop() {
        applications += 1;
        if applications > MAX_APPLICATIONS {
            g.explain(format!(
                "a pass stopped after {MAX_APPLICATIONS} applications without settling"
            ));
            done.push(g);
            continue;
        }
        cx.in_flight = cx.held + done.len() + work.len();
        match step(&mut g, cx) {
            Step::Done => done.push(g),
            Step::Again => work.push(g),
            Step::Fork(children) => {
                for (factor, mut child) in children.into_iter().rev() {
                    child.weight = g.weight * factor;
                    work.push(child);
                }
            }
        }
    }
    done
}

/// The p joint draws of a pass's continuous elements: p children of weight 1/p, each
/// drawn by `draw` (in order, from the one random stream) and explained by `what`.
pub fn fork_draws(
    g: &mut SceneGraph,
    cx: &mut PassContext,
    what: &str,
    mut draw: impl FnMut(&mut SceneGraph, &mut PassContext),
) -> Step {
    let p = cx.p.max(1);
    let w = 1.0 / p as f64;
    let branches = cx.branches(&vec![w; p]);
    fork_each(g, branches, |child, _| {
        draw(child, cx);
        child.explain(format!("{what} ({p} samples, p = {w:.3} each)"));
    })
}

/// The children of a fork, `make` applied to a copy of `g` for each branch (index,
/// factor); a fork of one branch (beyond the leaf cap, where it holds the branch drawn)
/// changes `g` itself instead of a copy: copying the graph cost more than the change.
pub fn fork_each(
    g: &mut SceneGraph,
    branches: Vec<(usize, f64)>,
    mut make: impl FnMut(&mut SceneGraph, usize),
) -> Step {
    if let [(b, factor)] = branches[..] {
        make(g, b);
        g.weight *= factor;
        return Step::Again;
    }
    Step::Fork(
        branches
            .into_iter()
            .map(|(b, factor)| {
                let mut child = g.fork();
                make(&mut child, b);
                (factor, child)
            })
            .collect(),
    )
}

/// Syntactic parsing (line 2): the statements and their triples, as explanation E1.
pub fn syntactic_parsing(statements: &[narrative::Statement]) -> Vec<String> {
    statements
        .iter()
        .map(|s| {
            let t: Vec<String> = s
                .triples()
                .iter()
                .map(|(a, b, c)| format!("({a}, {b}, {c})"))
                .collect();
            format!("SyntacticParsing: '{}' → {}", s.text, t.join(" "))
        })
        .collect()
}

/// Symbol grounding (line 3): every noun phrase becomes a mention of its ontology class,
/// every relation a claim, every event verb an event; added to each graph (C(t-1) ∪ R2).
pub fn symbol_grounding(
    graphs: Vec<SceneGraph>,
    statements: &[(StatementRef, narrative::Statement)],
) -> Vec<SceneGraph> {
    let mut table: Vec<String> = Vec::new();
    for (_, s) in statements {
        let mut nps = vec![&s.subject];
        if let narrative::Predicate::Relation { object, .. }
        | narrative::Predicate::Event { object, .. } = &s.predicate
        {
            nps.push(object);
        }
        for np in nps {
            let line = format!("'{}' → {}", np.noun, short(&np.class_iri));
            if !table.contains(&line) {
                table.push(line);
            }
        }
    }
    graphs
        .into_iter()
        .map(|mut g| {
            // Event ids numbered from one scan per stem: the graph's largest number
            // asked per event made a long narrative of events quadratic.
            let mut numbers = HashMap::default();
            for (at, s) in statements {
                ground_statement(&mut g, *at, s, &mut numbers);
            }
            g.explain(format!("SymbolGrounding: {}", table.join(", ")));
            g
        })
        .collect()
}

fn mention(g: &mut SceneGraph, np: &narrative::NounPhrase, at: StatementRef) -> String {
    g.next_mention += 1;
    let id = format!("?m{}", g.next_mention);
    g.push_entity(Entity {
        id: id.clone(),
        class_iri: np.class_iri.clone(),
        inferred: false,
        why: String::new(),
        part_of: None,
        inferred_for: None,
        mention: Some(Mention {
            determiner: np.determiner.clone(),
            noun: np.noun.clone(),
            statement: at,
        }),
        stated: np
            .attributes
            .iter()
            .map(|a| StatedAttribute {
                class: a.class,
                iri: a.iri.clone(),
                mass_kg: a.mass_kg,
                text: a.text.clone(),
                statement: at,
                predicative: false,
            })
            .collect(),
        properties: Properties::default(),
        facts: Memo::default(),
    });
    id
}

fn ground_statement(
    g: &mut SceneGraph,
    at: StatementRef,
    s: &narrative::Statement,
    numbers: &mut HashMap<String, usize>,
) {
    if matches!(s.predicate, narrative::Predicate::Definition(_)) {
        return;
    }
    let subject = mention(g, &s.subject, at);
    match &s.predicate {
        narrative::Predicate::Relation {
            property_iri,
            object,
            ..
        } => {
            let object = mention(g, object, at);
            g.claims.push(
                Claim {
                    subject,
                    property: property_iri.clone(),
                    object,
                    statement: at,
                    predicate: Predicate::from_property(property_iri),
                    vessel_order: Memo::default(),
                }
                .into(),
            );
        }
        narrative::Predicate::Event {
            event_iri, object, ..
        } => {
            let object = mention(g, object, at);
            let id = g.new_id_counted(&id_stem(event_iri), numbers);
            g.events.push(Event {
                id,
                class_iri: event_iri.clone(),
                stated_players: Some((subject, object)),
                roles: Vec::new(),
                participants: Default::default(),
                steps: Vec::new(),
                inferred: false,
                statement: Some(at),
                why: vec![format!(
                    "stated by statement t={} #{}",
                    at.step,
                    at.index + 1
                )],
            });
        }
        narrative::Predicate::Attributes(list) => {
            let e = g.entity_mut(&subject).expect("just added");
            e.stated.extend(list.iter().map(|a| StatedAttribute {
                class: a.class,
                iri: a.iri.clone(),
                mass_kg: a.mass_kg,
                text: a.text.clone(),
                statement: at,
                predicative: true,
            }));
        }
        narrative::Predicate::Definition(_) => {}
    }
}

/// Roles of an event class from K: restrictions on properties that carry `np:roleName`,
/// merged per property when one filler refines another.
pub fn roles_of(kb: &Knowledge, class: &str) -> (Vec<Role>, Vec<String>) {
    let mut roles: Vec<Role> = Vec::new();
    let mut steps: Vec<(f64, String)> = Vec::new();
    for r in kb.k.restrictions_of(class) {
        let Some(name) = kb.role_name(&r.property) else {
            continue;
        };
        let Some(filler) = r.fillers.first().cloned() else {
            continue;
        };
        if name == "step" {
            let order = crate::ontology::WorldOntology::restriction_number(r, &np("stepOrder"))
                .unwrap_or(f64::MAX);
            if !steps.iter().any(|s| s.1 == filler) {
                steps.push((order, filler));
            }
            continue;
        }
        let (min, max) = match r.kind {
            RestrictionKind::Some => (1, None),
            RestrictionKind::Exact(n) => (n, Some(n)),
            RestrictionKind::Min(n) => (n, None),
            RestrictionKind::Max(n) => (0, Some(n)),
            _ => continue,
        };
        if let Some(existing) = roles.iter_mut().find(|x| {
            x.property == r.property && (kb.is_a(&x.filler, &filler) || kb.is_a(&filler, &x.filler))
        }) {
            if kb.is_a(&filler, &existing.filler) {
                existing.filler = filler;
            }
            existing.min = existing.min.max(min);
            existing.max = match (existing.max, max) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            existing.axiom = format!("{}; {}", existing.axiom, axiom_text(r));
            continue;
        }
        roles.push(Role {
            name,
            property: r.property.clone(),
            filler,
            min,
            max,
            candidates: Vec::new(),
            axiom: axiom_text(r),
        });
    }
    // Several roles on one property are told apart by their fillers ("tool_bowl").
    let names: Vec<String> = roles.iter().map(|r| r.property.clone()).collect();
    for r in &mut roles {
        if names.iter().filter(|p| **p == r.property).count() > 1 {
            r.name = format!("{}_{}", r.name, id_stem(&r.filler));
        }
    }
    // The agent first: stated subjects are matched against roles in this order.
    roles.sort_by_key(|r| r.name != "agent");
    steps.sort_by(|a, b| a.0.total_cmp(&b.0));
    (roles, steps.into_iter().map(|s| s.1).collect())
}

/// InferRoleInEvent (line 12): the participant roles and multiplicities of each event.
pub fn infer_role_in_event(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        let mut lines = Vec::new();
        for e in &mut g.events {
            let (mut roles, steps) = roles_of(&cx.kb, &e.class_iri);
            for r in &mut roles {
                if let Some(old) = e.roles.iter().find(|o| o.name == r.name) {
                    r.candidates = old.candidates.clone();
                }
            }
            if roles != e.roles || steps != e.steps {
                lines.push(format!(
                    "{}: roles {} from {}{}",
                    e.id,
                    roles
                        .iter()
                        .map(|r| format!(
                            "{} ({}, {}..{})",
                            r.name,
                            short(&r.filler),
                            r.min,
                            r.max.map(|m| m.to_string()).unwrap_or("n".into())
                        ))
                        .collect::<Vec<_>>()
                        .join(", "),
                    short(&e.class_iri),
                    if steps.is_empty() {
                        String::new()
                    } else {
                        format!(
                            "; plan steps {}",
                            steps
                                .iter()
                                .map(|s| short(s))
                                .collect::<Vec<_>>()
                                .join(" → ")
                        )
                    }
                ));
                e.roles = roles;
                e.steps = steps;
            }
        }
        for l in lines {
            g.explain(format!("InferRoleInEvent: {l}"));
        }
        Step::Done
    })
}

/// InferPotentialRolePlayer (line 13): the entities that could play each role.
pub fn infer_potential_role_player(
    graphs: Vec<SceneGraph>,
    cx: &mut PassContext,
) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        let mut lines = Vec::new();
        let resolved: Vec<(&str, &str)> = g
            .entities
            .iter()
            .filter(|e| !is_mention(&e.id) && e.part_of.is_none())
            .map(|e| (e.id.as_str(), e.class_iri.as_str()))
            .collect();
        // Candidates that changed, by (event, role) index: the entities are borrowed
        // while the events are read, then the events are changed.
        let mut changed: Vec<(usize, usize, Vec<String>)> = Vec::new();
        for (i, e) in g.events.iter().enumerate() {
            for (j, r) in e.roles.iter().enumerate() {
                let c: Vec<&str> = resolved
                    .iter()
                    .filter(|(_, class)| cx.kb.is_a(class, &r.filler))
                    .map(|(id, _)| *id)
                    .collect();
                if !c
                    .iter()
                    .copied()
                    .eq(r.candidates.iter().map(String::as_str))
                {
                    changed.push((i, j, c.into_iter().map(str::to_string).collect()));
                }
            }
        }
        drop(resolved);
        for (i, j, c) in changed {
            let e = &mut g.events[i];
            let r = &mut e.roles[j];
            lines.push(format!(
                "{}.{}: {}",
                e.id,
                r.name,
                if c.is_empty() {
                    "no candidate yet".to_string()
                } else {
                    c.join(", ")
                }
            ));
            r.candidates = c;
        }
        for l in lines {
            g.explain(format!("InferPotentialRolePlayer: {l}"));
        }
        Step::Done
    })
}

/// Event classification: the first event whose players satisfy a subclass's
/// restrictions becomes the deepest such subclass (and says so); whether one did.
fn refine_event_class(g: &mut SceneGraph, kb: &Knowledge) -> bool {
    for i in 0..g.events.len() {
        let class = g.events[i].class_iri.clone();
        let mut best: Option<(String, String)> = None;
        for sub in kb.subclasses(&class) {
            let mut satisfied = None;
            let mut violated = false;
            for r in kb.k.restrictions().iter().filter(|r| r.class == sub) {
                if r.kind != RestrictionKind::Some || kb.role_name(&r.property).is_none() {
                    continue;
                }
                let Some(f) = r.fillers.first() else { continue };
                let player = g.events[i]
                    .roles
                    .iter()
                    .filter(|ro| ro.property == r.property)
                    .filter_map(|ro| g.events[i].participants.get(&ro.name))
                    .next()
                    .cloned();
                if let Some(p) = player {
                    if kb.is_a(g.class_of(&p), f) {
                        satisfied = Some(axiom_text(r));
                    } else {
                        violated = true;
                    }
                }
            }
            if let (Some(ax), false) = (satisfied, violated) {
                let deeper = best.as_ref().is_none_or(|(b, _)| kb.is_a(&sub, b));
                if deeper {
                    best = Some((sub, ax));
                }
            }
        }
        if let Some((sub, ax)) = best {
            let e = &mut g.events[i];
            let line = format!(
                "{} is {} rather than {}: its players satisfy {ax}",
                e.id,
                short(&sub),
                short(&e.class_iri)
            );
            e.why.push(line.clone());
            e.class_iri = sub;
            g.explain(format!("RefineConceptDefinition: {line}"));
            return true;
        }
    }
    false
}

/// RefineConceptDefinition (line 14): an event becomes its most specific subclass whose
/// restrictions its players satisfy (making with a breakfast as product is making
/// breakfast); entities get the parts and ingredients their class requires.
pub fn refine_concept_definition(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        if refine_event_class(g, &cx.kb) {
            return Step::Again;
        }
        // Decomposition: parts and ingredients, of the entities whose class has any;
        // first asked without copying anything (most applications find none missing).
        if decomposition_complete(g, &cx.kb) {
            return Step::Done;
        }
        let ids: Vec<(String, String)> = g
            .entities
            .iter()
            .filter(|e| !is_mention(&e.id) && cx.kb.entity_facts(e).decomposed)
            .map(|e| (e.id.clone(), e.class_iri.clone()))
            .collect();
        // The entities present now, in order, each given all it lacks in one visit; the
        // parts added (at the end of the list) get theirs in the next.
        let mut parts = Decomposition::new(g);
        let props = part_properties();
        for (id, class) in &ids {
            let _ = each_required_part(&cx.kb, &props, class, |pred, n, r| {
                let filler = &r.fillers[0];
                for _ in parts.count(&cx.kb, g, id, pred, filler)..n {
                    add_part(g, cx, &mut parts, id, pred, r, filler);
                }
                ControlFlow::Continue(())
            });
        }
        if parts.added { Step::Again } else { Step::Done }
    })
}

/// The decomposing properties, with the relation each gives.
type PartProperties = [(String, Predicate); 2];

fn part_properties() -> PartProperties {
    [
        (np("hasPart"), Predicate::HasPart),
        (np("hasIngredient"), Predicate::HasIngredient),
    ]
}

/// The parts and ingredients `class` asks for, each restriction with how many of its
/// first filler it asks for, calling `f` until it breaks.
fn each_required_part<'a>(
    kb: &Knowledge<'a>,
    props: &PartProperties,
    class: &str,
    mut f: impl FnMut(Predicate, u32, &'a crate::ontology::Restriction) -> ControlFlow<()>,
) -> ControlFlow<()> {
    for (prop, pred) in props {
        if !kb.has_restrictions(class, prop) {
            continue;
        }
        for r in kb.restrictions(class, prop) {
            let n = match r.kind {
                RestrictionKind::Some => 1,
                RestrictionKind::Exact(n) | RestrictionKind::Min(n) => n,
                _ => continue,
            };
            if !r.fillers.is_empty() {
                f(*pred, n, r)?;
            }
        }
    }
    ControlFlow::Continue(())
}

/// Whether every decomposed entity already has every part and ingredient its class
/// asks for: the question [`refine_concept_definition`] answers by adding what is
/// missing, asked first on the graph as it is.
fn decomposition_complete(g: &SceneGraph, kb: &Knowledge) -> bool {
    let props = part_properties();
    let mut had: HashMap<(&str, Predicate), Vec<&str>> = HashMap::default();
    let mut indexed = false;
    for e in g.entities.iter() {
        if is_mention(&e.id) || !kb.entity_facts(e).decomposed {
            continue;
        }
        if !indexed {
            for x in g.relations.iter() {
                if matches!(x.predicate, Predicate::HasPart | Predicate::HasIngredient) {
                    had.entry((x.subject.as_str(), x.predicate))
                        .or_default()
                        .push(x.object.as_str());
                }
            }
            indexed = true;
        }
        let complete = each_required_part(kb, &props, &e.class_iri, |pred, n, r| {
            let have = had
                .get(&(e.id.as_str(), pred))
                .into_iter()
                .flatten()
                .filter(|o| kb.is_a(g.class_of(o), &r.fillers[0]))
                .count() as u32;
            if have < n {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        if complete.is_break() {
            return false;
        }
    }
    true
}

/// The parts and ingredients each whole has, and the entities free to be an ingredient
/// (by filler class, asked once per class), kept true while one visit adds parts.
struct Decomposition {
    had: HashMap<(String, Predicate), Vec<String>>,
    ingredients: HashSet<String>,
    free: HashMap<String, Vec<String>>,
    added: bool,
    /// The number each part's id stem was given last in this visit.
    numbers: HashMap<String, usize>,
}

impl Decomposition {
    fn new(g: &SceneGraph) -> Decomposition {
        let mut had: HashMap<(String, Predicate), Vec<String>> = HashMap::default();
        let mut ingredients = HashSet::default();
        for x in g
            .relations
            .iter()
            .filter(|x| matches!(x.predicate, Predicate::HasPart | Predicate::HasIngredient))
        {
            had.entry((x.subject.clone(), x.predicate))
                .or_default()
                .push(x.object.clone());
            if x.predicate == Predicate::HasIngredient {
                ingredients.insert(x.object.clone());
            }
        }
        Decomposition {
            had,
            ingredients,
            free: HashMap::default(),
            added: false,
            numbers: Default::default(),
        }
    }

    /// How many of `whole`'s parts (or ingredients) are a `filler`.
    fn count(
        &self,
        kb: &Knowledge,
        g: &SceneGraph,
        whole: &str,
        pred: Predicate,
        filler: &str,
    ) -> u32 {
        self.had
            .get(&(whole.to_string(), pred))
            .into_iter()
            .flatten()
            .filter(|o| kb.is_a(g.class_of(o), filler))
            .count() as u32
    }

    /// The first entity (in graph order) of `filler`, no part and no ingredient yet.
    fn free_ingredient(&mut self, kb: &Knowledge, g: &SceneGraph, filler: &str) -> Option<String> {
        let free = self.free.entry(filler.to_string()).or_insert_with(|| {
            g.entities
                .iter()
                .filter(|e| !is_mention(&e.id) && e.part_of.is_none())
                .filter(|e| kb.is_a(&e.class_iri, filler))
                .map(|e| e.id.clone())
                .collect()
        });
        let taken = &self.ingredients;
        free.retain(|id| !taken.contains(id));
        free.first().cloned()
    }
}

/// The part or ingredient `r` (`Mug ⊑ ∃hasPart.Handle`) requires of `id`: an unused
/// entity of the filler class for an ingredient, else a new inferred one.
fn add_part(
    g: &mut SceneGraph,
    cx: &PassContext,
    parts: &mut Decomposition,
    id: &str,
    pred: Predicate,
    r: &crate::ontology::Restriction,
    filler: &str,
) {
    let ax = axiom_text(r);
    let reuse = (pred == Predicate::HasIngredient)
        .then(|| parts.free_ingredient(&cx.kb, g, filler))
        .flatten();
    let (part, how) = match reuse {
        Some(p) => (p, "the narrative's"),
        None => {
            let p = g.add_inferred_counted(
                filler,
                format!("{} {} of {id}: {ax}", pred.name(), short(filler)),
                &mut parts.numbers,
            );
            if pred == Predicate::HasPart {
                g.entity_mut(&p).expect("added").part_of = Some(id.to_string());
            }
            (p, "inferred")
        }
    };
    g.relations.push(
        Relation {
            subject: id.to_string(),
            predicate: pred,
            object: part.clone(),
            degree: Some(1.0),
            inferred: true,
            frame: None,
            statement: None,
            why: ax.clone(),
        }
        .into(),
    );
    g.explain(format!(
        "RefineConceptDefinition: {id} {} {how} {part} ({ax})",
        pred.name()
    ));
    if pred == Predicate::HasIngredient {
        parts.ingredients.insert(part.clone());
    }
    parts
        .had
        .entry((id.to_string(), pred))
        .or_default()
        .push(part);
    parts.added = true;
}

const DEFINITE: [&str; 5] = ["the", "this", "that", "these", "those"];

/// Whether mention attributes fit what is known of entity `e`.
fn attributes_fit(kb: &Knowledge, e: &Entity, attrs: &[StatedAttribute]) -> bool {
    // Only attributive adjectives pick an entity ("the blue bowl"); a predicative one
    // ("the bowl is blue") says something new of it.
    attrs.iter().filter(|a| !a.predicative).all(|a| {
        let Some(iri) = &a.iri else { return true };
        let known: Vec<&str> = e
            .stated
            .iter()
            .filter(|s| s.class == a.class)
            .filter_map(|s| s.iri.as_deref())
            .chain(
                e.properties
                    .slot(a.class)
                    .and_then(|v| v.as_ref())
                    .map(|v| v.value.as_str()),
            )
            .collect();
        known.iter().all(|k| *k == iri || !kb.are_disjoint(k, iri))
    })
}

/// ResolveCoreference (line 15): a definite noun phrase ("the bowl", "this robot",
/// "the machine") is the latest entity of its class (or a subclass) whose known
/// attributes fit; an indefinite one ("a robot") is a new entity.
pub fn resolve_coreference(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        if g.entities.iter().all(|e| e.mention.is_none()) {
            return Step::Done;
        }
        // Every mention in one application, in order, each against the entities known
        // before it; claims and events are renamed once at the end (one rescan per
        // statement made understanding quadratic in the narrative's length).
        let mut renamed: HashMap<String, String> = Default::default();
        // Mentions merged into a known entity, by index (increasing).
        let mut merged: Vec<usize> = Vec::new();
        // Entities a definite mention may refer to, in order of appearance.
        let mut known: Vec<usize> = Vec::new();
        let mut next_id: HashMap<String, usize> = Default::default();
        for i in 0..g.entities.len() {
            let Some(mention) = g.entities[i].mention.clone() else {
                if g.entities[i].part_of.is_none() {
                    known.push(i);
                }
                continue;
            };
            let m = g.entities[i].clone();
            let definite = mention
                .determiner
                .as_deref()
                .is_none_or(|d| DEFINITE.contains(&d));
            let target = definite
                .then(|| {
                    known.iter().rev().copied().find(|&k| {
                        let e = &g.entities[k];
                        cx.kb.is_a(&e.class_iri, &m.class_iri)
                            && attributes_fit(&cx.kb, e, &m.stated)
                    })
                })
                .flatten();
            let quote = cx.quote(mention.statement);
            let final_id = match target {
                Some(k) => {
                    merged.push(i);
                    let e = g.entity_at_mut(k);
                    e.stated.extend(m.stated.clone());
                    let t = e.id.clone();
                    g.explain(format!(
                        "ResolveCoreference: '{}' in {quote} is {t} ({} noun phrase of a {} already known)",
                        mention.noun,
                        mention.determiner.as_deref().unwrap_or("bare"),
                        cx.kb.label(&m.class_iri)
                    ));
                    t
                }
                None => {
                    let fresh = (&mut next_id, &mut known);
                    mention_as_new_entity(g, i, (&mention, &quote, definite), fresh)
                }
            };
            renamed.insert(m.id.clone(), final_id);
        }
        merge_mentions(g, &merged, &renamed);
        // Every mention renamed or merged: one new id map now, not one scan per new id
        // at its first lookup in each graph forked from this one.
        g.reindex_entities();
        Step::Again
    })
}

/// The mention at `i` made a new entity: the next free id of its class's stem, its
/// reason, and (not a part) one a later definite mention may refer to. Returns the id.
fn mention_as_new_entity(
    g: &mut SceneGraph,
    i: usize,
    (mention, quote, definite): (&Mention, &str, bool),
    (next_id, known): (&mut HashMap<String, usize>, &mut Vec<usize>),
) -> String {
    let stem = id_stem(&g.entities[i].class_iri);
    let n = match next_id.get(&stem) {
        Some(&n) => n,
        None => g.largest_id_number(&stem),
    };
    next_id.insert(stem.clone(), n + 1);
    let id = format!("{stem}_{}", n + 1);
    let e = g.entity_at_mut(i);
    e.id = id.clone();
    e.mention = None;
    e.why = format!("stated: '{}' in {quote}", mention.noun);
    if e.part_of.is_none() {
        known.push(i);
    }
    g.explain(format!(
        "ResolveCoreference: '{}' in {quote} is a new entity {id}{}",
        mention.noun,
        if definite {
            ""
        } else {
            " (indefinite article)"
        }
    ));
    id
}

/// The mentions at `merged` (indices, increasing) dropped for the entities they refer
/// to, and every claim and event renamed by `renamed` (mention id to entity id).
fn merge_mentions(g: &mut SceneGraph, merged: &[usize], renamed: &HashMap<String, String>) {
    let mut k = 0;
    g.entities.retain(|_| {
        k += 1;
        merged.binary_search(&(k - 1)).is_err()
    });
    let rename = |x: &mut String| {
        if let Some(to) = renamed.get(x.as_str()) {
            *x = to.clone();
        }
    };
    for c in &mut g.claims {
        if renamed.contains_key(c.subject.as_str()) || renamed.contains_key(c.object.as_str()) {
            let c = c.make_mut();
            rename(&mut c.subject);
            rename(&mut c.object);
        }
    }
    for ev in &mut g.events {
        if let Some((s, o)) = &mut ev.stated_players {
            rename(s);
            rename(o);
        }
    }
}

/// Whether `class` is something a role can be given as a new inferred entity.
fn concrete(kb: &Knowledge, class: &str) -> bool {
    kb.is_a(class, &np("Room"))
        || kb.inherited(class, "shapeFamily").is_some()
        || kb.is_a(class, &np("Fluid"))
        || kb.is_aggregate(class)
}

/// ResolveEventParticipant (line 16): the stated subject and object take the roles
/// whose fillers they belong to; required roles still empty take a candidate or a new
/// inferred entity of the filler class (an agent: the robot).
pub fn resolve_event_participant(graphs: Vec<SceneGraph>, cx: &mut PassContext) -> Vec<SceneGraph> {
    drive(graphs, cx, |g, cx| {
        let mut changed = false;
        for i in 0..g.events.len() {
            if g.events[i].roles.is_empty() {
                continue;
            }
            let ev = &g.events[i];
            if let Some((s, o)) = &ev.stated_players {
                if is_mention(s) || is_mention(o) {
                    continue;
                }
                if !ev.participants.values().any(|p| p == s || p == o) {
                    let (s, o) = (s.clone(), o.clone());
                    assign_stated_players(g, cx, i, &s, &o);
                    changed = true;
                    continue;
                }
            }
            if fill_required_role(g, cx, i) {
                changed = true;
            }
        }
        if changed { Step::Again } else { Step::Done }
    })
}

/// The stated subject and object of event `i` take the first free roles whose fillers
/// they belong to (the subject an agent role); one that fits none is implausible.
fn assign_stated_players(g: &mut SceneGraph, cx: &PassContext, i: usize, s: &str, o: &str) {
    let at = g.events[i].statement;
    let mut placed = Vec::new();
    for (who, first) in [(s, true), (o, false)] {
        let class = g.class_of(who).to_string();
        let ev = &g.events[i];
        let role = ev
            .roles
            .iter()
            .filter(|r| (r.name == "agent") == first)
            .filter(|r| !ev.participants.contains_key(&r.name))
            .find(|r| cx.kb.admits(std::slice::from_ref(&r.filler), &class));
        match role {
            Some(r) => placed.push((r.name.clone(), who.to_string(), r.axiom.clone())),
            None => {
                let wanted = ev
                    .roles
                    .iter()
                    .filter(|r| (r.name == "agent") == first)
                    .map(|r| format!("{} ({})", r.name, r.axiom))
                    .collect::<Vec<_>>()
                    .join(", ");
                let reason = format!(
                    "{}: a {} cannot take part in {} as its {}: it is not what {wanted} requires",
                    at.map(|a| cx.quote(a)).unwrap_or_default(),
                    cx.kb.label(&class),
                    short(&ev.class_iri),
                    if first { "agent" } else { "object" }
                );
                g.flag(Verdict::Implausible, reason, at);
            }
        }
    }
    let ev = &mut g.events[i];
    let id = ev.id.clone();
    let mut lines = Vec::new();
    for (role, who, ax) in placed {
        ev.why.push(format!("{who} is the {role}: stated ({ax})"));
        lines.push(format!("{id}.{role} = {who} (stated; {ax})"));
        ev.participants.insert(role, who);
    }
    if ev.participants.is_empty() {
        // Nothing fits: the event cannot be represented.
        ev.stated_players = None;
    }
    for l in lines {
        g.explain(format!("ResolveEventParticipant: {l}"));
    }
}

/// The first required role of event `i` left empty takes a candidate or a new inferred
/// entity of its filler class; whether one did.
fn fill_required_role(g: &mut SceneGraph, cx: &PassContext, i: usize) -> bool {
    let Some((k, candidate)) = required_role_fill(g, cx, i) else {
        return false;
    };
    let ev = &g.events[i];
    let (ev_id, r) = (ev.id.clone(), ev.roles[k].clone());
    let (who, how) = match candidate {
        Ok(c) => (c, "the only fitting entity known"),
        Err(class) => {
            let id = g.add_inferred(&class, format!("the {} of {ev_id} ({})", r.name, r.axiom));
            (id, "inferred: no fitting entity known")
        }
    };
    let e = &mut g.events[i];
    e.why
        .push(format!("{who} is the {}: {how} ({})", r.name, r.axiom));
    e.participants.insert(r.name.clone(), who.clone());
    g.explain(format!(
        "ResolveEventParticipant: {ev_id}.{} = {who} ({how}; {})",
        r.name, r.axiom
    ));
    true
}

/// What [`fill_required_role`] would do to event `i`, read without changing the graph
/// (asked of every event at every application): the role's index and its candidate
/// (`Ok`) or the class of the entity to infer (`Err`).
fn required_role_fill(
    g: &SceneGraph,
    cx: &PassContext,
    i: usize,
) -> Option<(usize, Result<String, String>)> {
    let ev = &g.events[i];
    for (k, r) in ev.roles.iter().enumerate() {
        if r.min == 0 || ev.participants.contains_key(&r.name) {
            continue;
        }
        if ev
            .stated_players
            .as_ref()
            .is_some_and(|(s, o)| is_mention(s) || is_mention(o))
        {
            return None;
        }
        let taken: Vec<&String> = ev.participants.values().collect();
        let candidate = r
            .candidates
            .iter()
            .rev()
            .find(|c| !taken.contains(c) && g.entity(c).is_some());
        if let Some(c) = candidate {
            return Some((k, Ok(c.clone())));
        }
        if concrete(&cx.kb, &r.filler) {
            return Some((k, Err(r.filler.clone())));
        }
        if cx.kb.is_a(&np("Robot"), &r.filler) {
            return Some((k, Err(np("Robot"))));
        }
    }
    None
}
