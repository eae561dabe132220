//! C, the context: Algorithm 1 of the paper, C(t) ~ P(C(t) | N(t), K(t), C(t-1)).
//!
//! A narrative step is parsed and grounded, added to each previous graph, then the
//! passes repeat until the graphs are semantically stable (or MaxIter): roles of
//! events, potential role players, concept refinement, coreference, event participants,
//! spatial containment, direction, proximity, object properties. Where K allows several
//! answers a pass branches (the tree of samples); leaf weights are the products of their
//! branch probabilities, normalised, and M graphs are drawn by weight.

pub mod content_key;
pub mod elements;
pub mod graph;
pub mod graph_index;
pub mod hashing;
pub mod knowledge;
pub mod output;
pub mod passes;
pub mod properties;
pub mod relations;
pub mod spatial;

pub use graph::{History, Predicate, SceneGraph, Verdict};
pub use knowledge::Knowledge;

use crate::narrative::{self, Diagnostic, Vocabulary, parse_narrative};
use crate::ontology::WorldOntology;
use graph::StatementRef;
use hashing::FastHash;
use knowledge::np;
use passes::PassContext;
use rand_core::SeedableRng;
use serde_json::{Value, json};
use std::collections::{BTreeMap, HashSet};

/// Probability of an entity changing room between steps with no statement that it moved.
pub const UNEXPLAINED_JUMP: f64 = 0.05;

/// The parameters of Algorithm 1.
#[derive(Clone, Debug)]
pub struct UnderstandingParams {
    /// M, graphs returned per step.
    pub samples: usize,
    /// p, samples per uncertain continuous element (sizes, masses, degrees).
    pub p: usize,
    /// MaxIter, bound on the passes' repetitions.
    pub max_iter: usize,
    /// The seed of every draw.
    pub seed: u64,
    /// Leaves of the sampling tree beyond which passes draw instead of expanding.
    pub max_graphs: usize,
    /// Statements a step's graphs hold (its own and every earlier step's) up to which it
    /// may expand `max_graphs` leaves; beyond, it expands proportionally fewer
    /// ([`UnderstandingParams::leaf_cap`]), so that a step's work, which grows with its
    /// leaves times what they hold, stays bounded: the fixed computation per update of a
    /// real-time particle filter.
    pub full_tree_statements: usize,
    /// Graphs carried from one step to the next (drawn from the step's leaves by
    /// systematic resampling, so a long run holds a belief of fixed size, as a particle
    /// filter does); at most the step's leaf cap.
    pub carried: usize,
    /// Drop offending statements (and say so) instead of only reporting them.
    pub autocorrect: bool,
}

impl Default for UnderstandingParams {
    fn default() -> UnderstandingParams {
        UnderstandingParams {
            samples: 16,
            p: 2,
            max_iter: 20,
            seed: 0,
            max_graphs: 256,
            full_tree_statements: FULL_TREE_STATEMENTS,
            carried: 32,
            autocorrect: false,
        }
    }
}

/// The default [`UnderstandingParams::full_tree_statements`]: graphs that hold up to
/// 500 statements may expand all 256 leaves, longer ones as many leaves times
/// statements as that (128,000 statement-leaves: about 0.7 s of passes on two cores,
/// whether 500 random statements in 256 leaves or 10,000 in 12).
pub const FULL_TREE_STATEMENTS: usize = 500;

impl UnderstandingParams {
    /// The leaves a step whose graphs hold `statements` statements may expand: `max_graphs` up to
    /// `full_tree_statements`, then `max_graphs × full_tree_statements / statements`
    /// (at least one).
    pub fn leaf_cap(&self, statements: usize) -> usize {
        if statements <= self.full_tree_statements {
            return self.max_graphs;
        }
        let cap = self.max_graphs as u128 * self.full_tree_statements as u128 / statements as u128;
        (cap as usize).max(1)
    }
}

/// The plausibility of a step's narrative.
#[derive(Clone, Debug, PartialEq)]
pub struct Plausibility {
    /// The worst problem found.
    pub verdict: Verdict,
    /// Every problem, with its reason.
    pub reasons: Vec<String>,
}

/// What understanding one step produced.
#[derive(Clone, Debug)]
pub struct StepUnderstanding {
    /// t.
    pub t: usize,
    /// The step's narrative.
    pub narrative: String,
    /// The M sampled graphs, weights normalised over the tree's leaves.
    pub graphs: Vec<SceneGraph>,
    /// Distinct leaves of the sampling tree.
    pub leaves: usize,
    /// The leaves the step could expand ([`UnderstandingParams::leaf_cap`] of the
    /// statements its graphs hold) beyond which its passes drew one branch of each choice.
    pub leaf_cap: usize,
    /// Whether the graphs held enough statements for `leaf_cap` to be below `max_graphs`.
    pub leaf_cap_lowered: bool,
    /// Distinct graphs carried to the next step, and what the resampling did (`None`
    /// when every leaf was carried).
    pub carried: (usize, Option<String>),
    /// Repetitions of the passes until stable.
    pub iterations: usize,
    /// Whether the graphs were stable before MaxIter.
    pub stable: bool,
    /// Problems of the narrative (before any autocorrection).
    pub plausibility: Plausibility,
    /// P(C(t) | C(t-1)) averaged over the leaves (1 at t = 0).
    pub transition_probability: f64,
    /// Unexplained changes from the previous step.
    pub warnings: Vec<String>,
    /// Statements autocorrection dropped, with the reason.
    pub dropped: Vec<String>,
}

/// Context understanding over time: holds K (which definitions in the narrative
/// change), the random source and the graphs of the last step.
pub struct ContextUnderstanding {
    k: WorldOntology,
    params: UnderstandingParams,
    rng: rand_chacha::ChaCha8Rng,
    texts: Vec<Vec<String>>,
    previous: Vec<SceneGraph>,
    /// What the next step refines: `previous`, resampled to at most `params.carried`.
    carried: Vec<SceneGraph>,
    /// The steps understood so far.
    pub steps: Vec<StepUnderstanding>,
}

impl ContextUnderstanding {
    /// Starts with K and no previous context (C0 = ∅, w0 = 1).
    pub fn new(k: &WorldOntology, params: UnderstandingParams) -> ContextUnderstanding {
        ContextUnderstanding {
            k: k.clone(),
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(params.seed),
            params,
            texts: Vec::new(),
            previous: Vec::new(),
            carried: Vec::new(),
            steps: Vec::new(),
        }
    }

    /// Every distinct leaf of the last step's sampling tree, weights normalised: the
    /// distribution the M graphs are drawn from.
    pub fn leaves(&self) -> &[SceneGraph] {
        &self.previous
    }

    /// K as the narrative's definitions left it.
    pub fn ontology(&self) -> &WorldOntology {
        &self.k
    }

    /// K to change at run time (learning); the next step understands with it.
    pub fn ontology_mut(&mut self) -> &mut WorldOntology {
        &mut self.k
    }

    /// Parses with definitions ("A pitcher is a glassy container.") added to K first.
    fn parse(&mut self, text: &str) -> Result<Vec<narrative::Statement>, Vec<Diagnostic>> {
        let mut applied = 0;
        loop {
            let (statements, diagnostics) =
                parse_narrative(text, &Vocabulary::from_ontology(&self.k));
            let defs: Vec<&narrative::Statement> = statements
                .iter()
                .filter(|s| matches!(s.predicate, narrative::Predicate::Definition(_)))
                .collect();
            if defs.len() > applied {
                for d in &defs[applied..] {
                    for c in narrative::definition_components(d).unwrap_or_default() {
                        self.k.add(c);
                    }
                }
                applied = defs.len();
                continue;
            }
            if diagnostics.is_empty() {
                return Ok(statements);
            }
            return Err(diagnostics);
        }
    }

    /// C(t) for the next step's narrative: the passes over every previous graph.
    pub fn understand_step(&mut self, text: &str) -> Result<&StepUnderstanding, Vec<Diagnostic>> {
        let statements = self.parse(text)?;
        let t = self.steps.len();
        let mut kept: Vec<usize> = (0..statements.len()).collect();
        let mut dropped: Vec<String> = Vec::new();
        let mut first_plausibility = None;
        let texts: Vec<String> = statements.iter().map(|s| s.text.clone()).collect();
        self.texts.truncate(t);
        self.texts.push(texts);
        loop {
            let chosen: Vec<(StatementRef, narrative::Statement)> = kept
                .iter()
                .map(|i| (StatementRef { step: t, index: *i }, statements[*i].clone()))
                .collect();
            let cap = self.params.leaf_cap(self.statements_held(t, chosen.len()));
            let (leaves, iterations, stable) = self.run_passes(t, &chosen, cap);
            // What the narrative as told deserves, before any autocorrection.
            first_plausibility.get_or_insert_with(|| plausibility_of(&leaves));
            let offending: Vec<(usize, String)> = leaves
                .iter()
                .flat_map(|g| g.issues.iter())
                .filter_map(|i| i.statement.map(|s| (s.index, i.reason.clone())))
                .collect();
            if self.params.autocorrect && !offending.is_empty() {
                for (i, reason) in offending {
                    if let Some(pos) = kept.iter().position(|k| *k == i) {
                        kept.remove(pos);
                        dropped.push(format!("dropped '{}': {reason}", statements[i].text));
                    }
                }
                continue;
            }
            let plausibility = first_plausibility.expect("set");
            let tree = (iterations, stable, cap);
            let result = self.finish_step(t, text, leaves, tree, plausibility, dropped);
            self.steps.push(result);
            return Ok(self.steps.last().expect("pushed"));
        }
    }

    /// The statements step `t`'s graphs hold: every earlier step's and its own `now`
    /// (what a pass walks grows with all of them, not with the step's alone).
    fn statements_held(&self, t: usize, now: usize) -> usize {
        self.texts[..t].iter().map(Vec::len).sum::<usize>() + now
    }

    /// The passes of step `t` over `statements`, expanding at most `leaf_cap` leaves.
    fn run_passes(
        &mut self,
        t: usize,
        statements: &[(StatementRef, narrative::Statement)],
        leaf_cap: usize,
    ) -> (Vec<SceneGraph>, usize, bool) {
        let kb = Knowledge::new(&self.k);
        let mut cx = PassContext {
            kb,
            rng: self.rng.clone(),
            p: self.params.p,
            max_graphs: leaf_cap,
            step: t,
            texts: self.texts.clone(),
            guess: false,
            in_flight: 0,
            held: 0,
        };
        let start: Vec<SceneGraph> = if self.carried.is_empty() {
            vec![SceneGraph::default()]
        } else {
            self.carried
                .iter()
                .cloned()
                .map(|mut g| {
                    g.issues.clear();
                    g.transition.clear();
                    g.explanation.freeze();
                    g.explain(format!(
                        "--- t = {t}: C(t-1) with weight {:.4} refined by the new statements",
                        g.weight
                    ));
                    g
                })
                .collect()
        };
        let before: Vec<SceneGraph> = start.clone();
        let parsed: Vec<narrative::Statement> = statements.iter().map(|s| s.1.clone()).collect();
        let e1 = passes::syntactic_parsing(&parsed);
        let graphs: Vec<SceneGraph> = start
            .into_iter()
            .enumerate()
            .map(|(i, mut g)| {
                g.explanation.extend(e1.iter().cloned());
                g.origin = i;
                g
            })
            .collect();
        let graphs = passes::symbol_grounding(graphs, statements);
        let (graphs, iterations, stable) = repeat_passes(graphs, &mut cx, self.params.max_iter);
        let graphs = spatial::draw_proximity_degrees(graphs, &mut cx);
        let mut graphs = properties::fill_object_properties(graphs, &mut cx);
        check_transitions(&cx.kb, &mut graphs, &before, t);
        self.rng = cx.rng;
        (graphs, iterations, stable)
    }

    fn finish_step(
        &mut self,
        t: usize,
        text: &str,
        leaves: Vec<SceneGraph>,
        (iterations, stable, leaf_cap): (usize, bool, usize),
        plausibility: Plausibility,
        dropped: Vec<String>,
    ) -> StepUnderstanding {
        // Transition probability: the weight kept after the factors, over the weight before.
        let (mut kept, mut total) = (0.0, 0.0);
        let mut warnings: Vec<String> = Vec::new();
        for g in &leaves {
            let f: f64 = g.transition.iter().map(|x| x.0).product();
            if f > 0.0 {
                total += g.weight / f;
                kept += g.weight;
            }
            for (_, w) in &g.transition {
                if !warnings.contains(w) {
                    warnings.push(w.clone());
                }
            }
        }
        let transition_probability = if total > 0.0 { kept / total } else { 1.0 };
        let merged = normalize_graph_weight(leaves);
        let n = merged.len();
        let sampled = weighted_graph_sampling(&merged, self.params.samples, &mut self.rng);
        // No more carried than the step could expand: each carried graph is refined
        // whole, so past the leaf cap the carried graphs would be the step's cost.
        let draws = self.params.carried.min(leaf_cap);
        let (carried, note) = carry_belief(&merged, draws, &mut self.rng);
        // The previous step's graphs are dropped in parallel: freeing thousands of
        // entities and relations took a twentieth of a long run on one thread.
        let old = (
            std::mem::replace(&mut self.carried, carried),
            std::mem::replace(&mut self.previous, merged),
        );
        drop_in_parallel(old.0.into_iter().chain(old.1).collect());
        StepUnderstanding {
            t,
            narrative: text.trim().to_string(),
            graphs: sampled,
            leaves: n,
            leaf_cap,
            leaf_cap_lowered: leaf_cap < self.params.max_graphs,
            carried: (self.carried.len(), note),
            iterations,
            stable,
            plausibility,
            transition_probability,
            warnings,
            dropped,
        }
    }
}

/// A pass of the repeated loop.
type Pass = fn(Vec<SceneGraph>, &mut PassContext) -> Vec<SceneGraph>;

/// The passes of lines 4-22, in the order they repeat.
const PASSES: [Pass; 9] = [
    passes::infer_role_in_event,
    passes::infer_potential_role_player,
    passes::refine_concept_definition,
    passes::resolve_coreference,
    passes::resolve_event_participant,
    spatial::resolve_spatial_containment,
    spatial::resolve_spatial_direction,
    spatial::resolve_spatial_proximity,
    properties::resolve_object_properties,
];

/// Per graph, what [`repeat_passes`] remembers of it: passes in a row that left it
/// unchanged; its content key when known (a pass's key after is the next pass's key
/// before); what the containment pass read when it last left the graph as it was (it is
/// the costliest pass, and the passes before it mostly change what it does not read:
/// role candidates).
#[derive(Clone, Copy)]
struct Track {
    quiet: usize,
    key: Option<u64>,
    contained: Option<u64>,
}

/// One pass over every graph not yet quiet (a graph the pass may fork into several),
/// with the graphs' tracks brought along.
fn apply_pass(
    pass: Pass,
    is_containment: bool,
    graphs: Vec<SceneGraph>,
    tracks: Vec<Track>,
    cx: &mut PassContext,
) -> (Vec<SceneGraph>, Vec<Track>) {
    let n = graphs.len();
    let mut out = Vec::with_capacity(n);
    let mut out_tracks = Vec::with_capacity(n);
    for (i, (g, t)) in graphs.into_iter().zip(tracks).enumerate() {
        if t.quiet >= PASSES.len() {
            out.push(g);
            out_tracks.push(t);
            continue;
        }
        let key = t.key.unwrap_or_else(|| g.content_key());
        if is_containment && t.contained == Some(content_key::containment_input_key(&g)) {
            out.push(g);
            out_tracks.push(Track {
                quiet: t.quiet + 1,
                key: Some(key),
                ..t
            });
            continue;
        }
        cx.held = out.len() + (n - i - 1);
        let mut children = pass(vec![g], cx);
        let single = children.len() == 1;
        for child in &children {
            let after = single.then(|| child.content_key());
            out_tracks.push(Track {
                quiet: if after == Some(key) { t.quiet + 1 } else { 0 },
                key: after,
                // Each child's drive ended where the pass had nothing to do.
                contained: if is_containment {
                    Some(content_key::containment_input_key(child))
                } else {
                    t.contained
                },
            });
        }
        out.append(&mut children);
    }
    cx.held = 0;
    (out, out_tracks)
}

/// The passes repeated until the graphs are stable (lines 3-22), first on what was said,
/// then with gap filling on (`cx.guess`): (graphs, repetitions, stable before MaxIter).
///
/// A graph is stable once every pass in a row has left it as it was (same content
/// key), so a pass is not run again on a graph that it and every pass after it have
/// already seen unchanged: a graph changed last by pass j needs only the passes before
/// j in the next repetition to show it is stable (repeating the whole round cost most
/// of the time of a long run). Each graph goes through a pass on its own, in order,
/// with the other graphs counted against the leaf cap, as when they went together.
fn repeat_passes(
    mut graphs: Vec<SceneGraph>,
    cx: &mut PassContext,
    max_iter: usize,
) -> (Vec<SceneGraph>, usize, bool) {
    let containment: Pass = spatial::resolve_spatial_containment;
    let fresh = Track {
        quiet: 0,
        key: None,
        contained: None,
    };
    let mut tracks: Vec<Track> = vec![fresh; graphs.len()];
    let mut iterations = 0;
    while iterations < max_iter {
        iterations += 1;
        for pass in PASSES {
            let is_containment = std::ptr::fn_addr_eq(pass, containment);
            let (out, out_tracks) = apply_pass(pass, is_containment, graphs, tracks, cx);
            graphs = out;
            tracks = out_tracks;
            if tracks.iter().all(|t| t.quiet >= PASSES.len()) {
                if cx.guess {
                    return (graphs, iterations, true);
                }
                // What was said is stable: now fill the gaps (and the containment pass
                // reads the graph anew: it fills gaps only now).
                cx.guess = true;
                tracks.iter_mut().for_each(|t| {
                    *t = Track {
                        key: t.key,
                        ..fresh
                    }
                });
                break;
            }
        }
    }
    (graphs, iterations, false)
}

/// P(C(t) | C(t-1)) of every leaf against the graph it refines (`before`, by
/// `origin`): each leaf's transition factors found and multiplied into its weight.
fn check_transitions(kb: &Knowledge, graphs: &mut [SceneGraph], before: &[SceneGraph], t: usize) {
    if t > 0 {
        let before_ix: Vec<graph_index::GraphIndex> = before
            .iter()
            .map(|g| graph_index::GraphIndex::new(kb, g))
            .collect();
        // The placement relations of each previous graph, by address: `before` keeps
        // them, so a leaf's placement at another address is new or changed.
        let before_placements: Vec<HashSet<usize, FastHash>> = before
            .iter()
            .map(|g| {
                g.relations
                    .iter()
                    .filter(|r| r.predicate.is_placement())
                    .map(|r| r.as_ptr() as usize)
                    .collect()
            })
            .collect();
        // The check reads K and changes nothing but each leaf's own factors: the leaves
        // in parallel, in runs, one Knowledge (same K, same generation) per run.
        use rayon::prelude::*;
        let run = graphs.len().div_ceil(rayon::current_num_threads()).max(1);
        let kbs: Vec<Knowledge> = graphs.chunks(run).map(|_| kb.sibling()).collect();
        graphs.par_chunks_mut(run).zip(kbs).for_each(|(run, kb)| {
            for g in run {
                let o = g.origin;
                let was = (&before[o], &before_ix[o], &before_placements[o]);
                transition_check(&kb, g, was, t);
            }
        });
    }
    for g in graphs {
        let f: f64 = g.transition.iter().map(|x| x.0).product();
        g.weight *= f;
    }
}

/// An entity whose own placement changed and whose room changed, with no navigation of
/// its own to explain it, jumped: a low transition probability and a warning. `was` is
/// the previous graph, its index and the addresses of its placements: an entity's first
/// placement can only have changed where one of its placements is at a new address or
/// one of the old ones is gone, and rooms are walked only for the entities whose
/// placement did change: most did not.
fn transition_check(
    kb: &Knowledge,
    g: &mut SceneGraph,
    was: (
        &SceneGraph,
        &graph_index::GraphIndex,
        &HashSet<usize, FastHash>,
    ),
    t: usize,
) {
    let (before, bix, kept) = was;
    let mut jumped: Vec<(String, String, String)> = Vec::new();
    {
        let now: HashSet<usize, FastHash> = g
            .relations
            .iter()
            .filter(|r| r.predicate.is_placement())
            .map(|r| r.as_ptr() as usize)
            .collect();
        let added = g
            .relations
            .iter()
            .filter(|r| r.predicate.is_placement() && !kept.contains(&(r.as_ptr() as usize)));
        let gone = before
            .relations
            .iter()
            .filter(|r| r.predicate.is_placement() && !now.contains(&(r.as_ptr() as usize)));
        let mut candidates: Vec<&str> = added.chain(gone).map(|r| r.subject.as_str()).collect();
        candidates.sort_unstable();
        candidates.dedup();
        let mut ix = None;
        for id in candidates {
            let Some(p0) = bix.placement(id) else {
                continue;
            };
            let Some(p1) = g.placement(id) else {
                continue;
            };
            if p0.object == p1.object && p0.predicate == p1.predicate {
                continue;
            }
            let ix = ix.get_or_insert_with(|| graph_index::GraphIndex::new(kb, g));
            let (Some(room), Some(room2)) = (bix.room_of(id), ix.room_of(id)) else {
                continue;
            };
            if room2 != room {
                jumped.push((id.to_string(), room.to_string(), room2.to_string()));
            }
        }
    }
    // In the order of the ids, as the warnings always came.
    for (id, room, room2) in jumped {
        let moved = g.events.iter().any(|e| {
            kb.is_a(&e.class_iri, &np("Navigating"))
                && e.participants.get("agent") == Some(&id)
                && e.statement.is_some_and(|s| s.step == t)
        });
        if !moved {
            g.transition.push((
                UNEXPLAINED_JUMP,
                format!(
                    "{id} was in {room} at t={} and is in {room2} at t={t}, with no statement that it moved",
                    t - 1
                ),
            ));
        }
    }
}

/// Drops `graphs`, spread over the threads.
fn drop_in_parallel(graphs: Vec<SceneGraph>) {
    use rayon::prelude::*;
    graphs.into_par_iter().for_each(drop);
}

/// NormalizeGraphWeight (line 23): equal leaves merged (weights added), weights summing to 1.
pub fn normalize_graph_weight(leaves: Vec<SceneGraph>) -> Vec<SceneGraph> {
    use rayon::prelude::*;
    // The keys in parallel first (each graph's elements remember theirs).
    let keys: Vec<u64> = leaves.par_iter().map(SceneGraph::content_key).collect();
    let mut merged: Vec<SceneGraph> = Vec::new();
    let mut index: BTreeMap<u64, usize> = BTreeMap::new();
    let mut duplicates = Vec::new();
    for (g, key) in leaves.into_iter().zip(keys) {
        match index.get(&key) {
            Some(&i) => {
                merged[i].weight += g.weight;
                duplicates.push(g);
            }
            None => {
                index.insert(key, merged.len());
                merged.push(g);
            }
        }
    }
    drop_in_parallel(duplicates);
    let total: f64 = merged.iter().map(|g| g.weight).sum();
    if total > 0.0 {
        for g in &mut merged {
            g.weight /= total;
        }
    }
    merged
}

/// The belief a step hands to the next: every leaf when there are at most `n`, else `n`
/// draws by systematic resampling (one uniform offset, `n` evenly spaced pointers into
/// the cumulative weights: each leaf gets within one of `n` times its weight), equal
/// draws merged, weight the share of draws. Each carried graph says so in its
/// explanation; the note says what was pruned.
pub fn carry_belief(
    leaves: &[SceneGraph],
    n: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> (Vec<SceneGraph>, Option<String>) {
    let n = n.max(1);
    if leaves.len() <= n {
        return (leaves.to_vec(), None);
    }
    let total: f64 = leaves.iter().map(|g| g.weight).sum();
    let weights: Vec<f64> = leaves.iter().map(|g| g.weight).collect();
    let counts = crate::random::systematic_counts(&weights, n, rng);
    let mut kept_weight = 0.0;
    let mut carried = Vec::new();
    for (g, &c) in leaves.iter().zip(&counts) {
        if c == 0 {
            continue;
        }
        kept_weight += g.weight / total;
        let mut g = g.clone();
        g.explain(format!(
            "carried to the next step by systematic resampling: {c} of {n} draws (weight {:.4} of the step's leaves)",
            g.weight / total
        ));
        g.weight = c as f64 / n as f64;
        carried.push(g);
    }
    let note = format!(
        "{} of {} leaves carried to the next step by systematic resampling ({n} draws); the {} pruned held {:.3} of the weight",
        carried.len(),
        leaves.len(),
        leaves.len() - carried.len(),
        1.0 - kept_weight
    );
    (carried, Some(note))
}

/// WeightedGraphSampling (lines 25-27): M graphs drawn with replacement by weight.
pub fn weighted_graph_sampling(
    graphs: &[SceneGraph],
    m: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Vec<SceneGraph> {
    if graphs.is_empty() {
        return Vec::new();
    }
    let mut cdf = Vec::with_capacity(graphs.len());
    let mut acc = 0.0;
    for g in graphs {
        acc += g.weight;
        cdf.push(acc);
    }
    (0..m)
        .map(|_| {
            let u = crate::random::unit_f64(rng) * acc;
            let i = cdf.partition_point(|c| *c <= u).min(graphs.len() - 1);
            graphs[i].clone()
        })
        .collect()
}

fn plausibility_of(leaves: &[SceneGraph]) -> Plausibility {
    let mut verdict = Verdict::Plausible;
    let mut reasons: Vec<String> = Vec::new();
    for g in leaves {
        for i in &g.issues {
            verdict = verdict.max(i.verdict);
            let r = format!("{}: {}", i.verdict.name(), i.reason);
            if !reasons.contains(&r) {
                reasons.push(r);
            }
        }
    }
    Plausibility { verdict, reasons }
}

/// Understands every step of a narrative (steps separated by lines `---`): C(0), C(1), ...
/// Errors are the parse diagnostics of the first step that has some, lines counted in
/// the whole text; a narrative with no statement at all is an error too.
pub fn understand_context(
    text: &str,
    k: &WorldOntology,
    params: UnderstandingParams,
) -> Result<ContextUnderstanding, Vec<Diagnostic>> {
    let said: String = crate::narrative::split_steps(text)
        .into_iter()
        .map(|(_, s)| s)
        .collect();
    if let Some(d) = crate::narrative::states_nothing(&said) {
        return Err(vec![d]);
    }
    let mut cu = ContextUnderstanding::new(k, params);
    for (line0, step) in crate::narrative::split_steps(text) {
        if let Err(mut d) = cu.understand_step(&step) {
            for x in &mut d {
                x.line += line0;
            }
            return Err(d);
        }
    }
    Ok(cu)
}

impl StepUnderstanding {
    /// The step as JSON (`naivphys understand --json`), its graphs' whole explanations.
    pub fn to_json(&self, kb: &Knowledge) -> Value {
        self.to_json_with(kb, History::Full)
    }

    /// The step as JSON with the explanations `history` asks for.
    pub fn to_json_with(&self, kb: &Knowledge, history: History) -> Value {
        json!({"t": self.t, "narrative": self.narrative,
            "graphs": self.graphs.iter().map(|g| g.to_json_with(kb, history)).collect::<Vec<_>>(),
            "plausibility": {"verdict": self.plausibility.verdict.name(), "reasons": self.plausibility.reasons},
            "transition": {"probability": self.transition_probability, "warnings": self.warnings},
            "autocorrected": self.dropped,
            "tree": {"leaves": self.leaves, "leaf_cap": self.leaf_cap, "iterations": self.iterations, "stable": self.stable,
                "carried": self.carried.0, "resampling": self.carried.1}})
    }

    /// The step as readable text with the explanations `history` asks for.
    pub fn to_text_with(&self, kb: &Knowledge, history: History) -> String {
        let mut s = format!("t = {}: {}\n", self.t, self.narrative.replace('\n', " "));
        s.push_str(&format!(
            "  plausibility: {}\n",
            self.plausibility.verdict.name()
        ));
        for r in &self.plausibility.reasons {
            s.push_str(&format!("    - {r}\n"));
        }
        for d in &self.dropped {
            s.push_str(&format!("  autocorrect: {d}\n"));
        }
        if self.t > 0 {
            s.push_str(&format!(
                "  transition probability: {:.3}\n",
                self.transition_probability
            ));
        }
        for w in &self.warnings {
            s.push_str(&format!("  warning: {w}\n"));
        }
        s.push_str(&format!(
            "  tree: {} leaves after {} iterations{}{}\n",
            self.leaves,
            self.iterations,
            if self.stable {
                ""
            } else {
                " (MaxIter reached)"
            },
            if self.leaf_cap_lowered {
                format!(
                    " (at most {}: graphs that hold many statements expand fewer leaves, see --full-tree-statements)",
                    self.leaf_cap
                )
            } else {
                String::new()
            }
        ));
        if let Some(note) = &self.carried.1 {
            s.push_str(&format!("  belief: {note}\n"));
        }
        for (i, g) in self.graphs.iter().enumerate() {
            s.push_str(&format!("  graph {} (weight {:.4})\n", i + 1, g.weight));
            s.push_str(&g.to_text_with(kb, history));
        }
        s
    }
}
