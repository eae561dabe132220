//! The demo's report: `report.html` (self-contained: its images lie beside it in
//! `images/`, its graphs are inline SVG, nothing is fetched), one section per inference
//! task titled by its name, and `summary.json`, the same numbers keyed as the report's
//! `data-key` attributes name them (so a test can check the page says what the run did).

use super::demo::{DemoRun, ObservationRecord, ScenarioRun, UnderstandingRecord, ViewsRecord};
use super::error::EmulatorError;
use super::ground_truth::FoundRecord;
use crate::context::SceneGraph;
use crate::context::knowledge::short;
use serde_json::{Map, Value, json};
use std::fmt::Write;
use std::path::Path;

/// The report's sections, in order: the paper's inference tasks.
pub const SECTIONS: [&str; 6] = [
    "Context understanding",
    "Imagination",
    "Anticipation",
    "Observation explanation",
    "State explanation",
    "Learning",
];

/// Writes `report.html` and `summary.json` into `out`.
pub fn write_report(run: &DemoRun, out: &Path) -> Result<(), EmulatorError> {
    let mut page = Page::default();
    page.html(run);
    let summary = serde_json::to_string_pretty(&Value::Object(page.numbers))?;
    crate::io::write(&out.join("summary.json"), summary.as_bytes())?;
    crate::io::write(&out.join("report.html"), page.text.as_bytes())?;
    Ok(())
}

/// What the demo did, in a few lines per scenario (what `naivphys demo` prints).
pub fn summary_text(run: &DemoRun) -> String {
    let mut s = String::new();
    for sc in &run.scenarios {
        let _ = writeln!(s, "{}", sc.title);
        for u in &sc.understanding {
            let _ = writeln!(
                s,
                "  context understanding, t = {}: '{}' is {} ({} leaves, {:.3} s)",
                u.t,
                u.narrative,
                u.plausibility.verdict.name(),
                u.leaves,
                u.seconds
            );
        }
        for c in &sc.checks {
            let _ = writeln!(
                s,
                "  caught: '{}' is {}: {}",
                c.narrative,
                c.plausibility.verdict.name(),
                c.plausibility
                    .reasons
                    .first()
                    .map(String::as_str)
                    .unwrap_or("")
            );
        }
        for i in &sc.imagination {
            let _ = writeln!(
                s,
                "  imagination, t = {}: {} particles imagined and settled in {:.3} s",
                i.t, i.particles, i.seconds
            );
        }
        for a in &sc.anticipation {
            let events: Vec<String> = a.anticipations.iter().map(|x| x.sentence()).collect();
            let _ = writeln!(
                s,
                "  anticipation of '{}' ({:.2} s): {}",
                a.program,
                a.seconds,
                if events.is_empty() {
                    "nothing happens".into()
                } else {
                    events.join("; ")
                }
            );
        }
        for o in &sc.observation {
            let _ = writeln!(s, "{}", observation_line(o));
        }
        for st in &sc.state {
            let text = st
                .explanation
                .as_ref()
                .map_or("the data shows no change", |x| x.text.as_str());
            let _ = writeln!(
                s,
                "  state explanation ({:.2} s; the world really ran '{}'): {text}",
                st.seconds, st.happened
            );
        }
        for l in &sc.learning {
            for u in &l.updates {
                let _ = writeln!(s, "  learning: {}", u.why);
            }
            for n in &l.notes {
                let _ = writeln!(s, "  learning: {n}");
            }
        }
    }
    let _ = writeln!(s, "{:.1} s in all on {}", run.seconds, run.adapter);
    s
}

/// One observation explanation in the printed summary.
fn observation_line(o: &ObservationRecord) -> String {
    let found: Vec<String> = o.found.iter().map(found_phrase).collect();
    let not_found: Vec<&str> = o.not_found.iter().map(|n| n.entity.as_str()).collect();
    format!(
        "  observation explanation, t = {} ({:.2} s, {} of {} glass pixels with depth): found {}{}",
        o.t,
        o.seconds,
        o.glass_pixels.1,
        o.glass_pixels.0,
        if found.is_empty() {
            "nothing".into()
        } else {
            found.join(", ")
        },
        if not_found.is_empty() {
            String::new()
        } else {
            format!("; not found: {}", not_found.join(", "))
        }
    )
}

/// "cup_1 as cup (wrong: the real one is a carton, 3.8 cm away)".
fn found_phrase(f: &FoundRecord) -> String {
    let truth = match (&f.truth_class, f.position_error_cm) {
        (None, _) => " (nothing there in the real world)".to_string(),
        (Some(c), Some(e)) if *c == f.class => format!(" ({e:.1} cm from the truth)"),
        (Some(c), e) => format!(
            " (wrong: the real one is a {c}{})",
            e.map(|e| format!(", {e:.1} cm away")).unwrap_or_default()
        ),
    };
    format!("{} as {}{truth}", f.entity, f.class)
}

/// `s` safe inside HTML text and attributes.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A scene graph drawn as SVG: entities on a circle (inferred ones dashed), relations
/// as arrows labelled with their predicate (inferred ones grey).
pub fn graph_svg(g: &SceneGraph) -> String {
    let (w, h) = (560.0f64, 380.0f64);
    let n = g.entities.len().max(1);
    let at = |i: usize| {
        let a = std::f64::consts::TAU * i as f64 / n as f64 - std::f64::consts::FRAC_PI_2;
        (w / 2.0 + 200.0 * a.cos(), h / 2.0 + 140.0 * a.sin())
    };
    let index = |id: &str| g.entities.iter().position(|e| e.id == id);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" class=\"graph\">\
         <defs><marker id=\"arrow\" viewBox=\"0 0 10 10\" refX=\"10\" refY=\"5\" markerWidth=\"7\" markerHeight=\"7\" orient=\"auto-start-reverse\"><path d=\"M 0 0 L 10 5 L 0 10 z\" fill=\"#555\"/></marker></defs>"
    );
    for r in g.relations.iter() {
        let (Some(a), Some(b)) = (index(&r.subject), index(&r.object)) else {
            continue;
        };
        let ((x0, y0), (x1, y1)) = (at(a), at(b));
        let len = ((x1 - x0).powi(2) + (y1 - y0).powi(2)).sqrt().max(1.0);
        // Stop the arrow at the node's ellipse rather than its centre.
        let (ux, uy) = ((x1 - x0) / len, (y1 - y0) / len);
        let (x0, y0, x1, y1) = (
            x0 + 30.0 * ux,
            y0 + 14.0 * uy,
            x1 - 30.0 * ux,
            y1 - 14.0 * uy,
        );
        let colour = if r.inferred { "#999" } else { "#222" };
        let degree = r
            .degree
            .filter(|d| *d < 1.0)
            .map(|d| format!(" {d:.2}"))
            .unwrap_or_default();
        let _ = write!(
            s,
            "<line x1=\"{x0:.1}\" y1=\"{y0:.1}\" x2=\"{x1:.1}\" y2=\"{y1:.1}\" stroke=\"{colour}\" marker-end=\"url(#arrow)\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" font-size=\"10\" fill=\"{colour}\" text-anchor=\"middle\">{}{degree}</text>",
            (x0 + x1) / 2.0,
            (y0 + y1) / 2.0 - 3.0,
            escape(r.predicate.name())
        );
    }
    for (i, e) in g.entities.iter().enumerate() {
        let (x, y) = at(i);
        let dash = if e.inferred {
            " stroke-dasharray=\"4 3\""
        } else {
            ""
        };
        let _ = write!(
            s,
            "<ellipse cx=\"{x:.1}\" cy=\"{y:.1}\" rx=\"62\" ry=\"20\" fill=\"#f4f1e8\" stroke=\"#444\"{dash}/>\
             <text x=\"{x:.1}\" y=\"{:.1}\" font-size=\"11\" text-anchor=\"middle\">{}</text>\
             <text x=\"{x:.1}\" y=\"{:.1}\" font-size=\"9\" fill=\"#555\" text-anchor=\"middle\">{}</text>",
            y - 2.0,
            escape(&e.id),
            y + 10.0,
            escape(&short(&e.class_iri))
        );
    }
    s.push_str("</svg>");
    s
}

/// The page as it is written, and the numbers it shows by key.
#[derive(Default)]
struct Page {
    text: String,
    numbers: Map<String, Value>,
}

impl Page {
    /// A number shown and recorded under `key`.
    fn number(&mut self, key: String, value: f64, decimals: usize) -> String {
        self.numbers.insert(key.clone(), json!(value));
        format!(
            "<span class=\"n\" data-key=\"{}\">{value:.decimals$}</span>",
            escape(&key)
        )
    }

    fn seconds(&mut self, key: String, s: f64) -> String {
        format!("{} s", self.number(key, s, 3))
    }

    fn push(&mut self, s: &str) {
        self.text.push_str(s);
    }

    fn html(&mut self, run: &DemoRun) {
        self.push("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>naivphys demo</title><style>\
            body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222;background:#fff}\
            h2{border-bottom:2px solid #888;margin-top:2em}table{border-collapse:collapse;margin:.5em 0}\
            td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}\
            img{border:1px solid #999;margin:2px;image-rendering:pixelated}figure{display:inline-block;margin:4px}\
            figcaption{font-size:12px;color:#555}.narrative{font-style:italic;background:#f3f3f3;padding:.4em}\
            svg.graph{border:1px solid #ddd;margin:4px;background:#fcfcfa}.glance img{width:216px}.glance figure{width:220px;vertical-align:top}</style></head><body>");
        self.push("<h1>naivphys: cognitive emulation, the demo</h1>");
        self.glance(run);
        let total = self.seconds("total_s".into(), run.seconds);
        let c = &run.config;
        self.push(&format!(
            "<p>Two scenarios run through the emulator's inference tasks on {} ({} particles, {} x {} pixels, {} samples per pixel, seed {}); {total} in all. \
             Observations are synthetic: the camera's view of one more world imagined from the step's graphs with a seed of its own (whose truth the run knows), \
             through the RGB-D sensor model.</p><ul>",
            escape(&run.adapter), c.particles, c.width, c.height, c.spp, c.seed
        ));
        for sec in SECTIONS {
            self.push(&format!("<li><a href=\"#{}\">{sec}</a></li>", anchor(sec)));
        }
        self.push("</ul>");
        for (i, sec) in SECTIONS.iter().enumerate() {
            self.push(&format!("<section id=\"{}\"><h2>{sec}</h2>", anchor(sec)));
            for sc in &run.scenarios {
                self.push(&format!("<h3>{}</h3>", escape(&sc.title)));
                let before = self.text.len();
                match i {
                    0 => self.understanding(sc),
                    1 => self.imagination(sc),
                    2 => self.anticipation(sc),
                    3 => self.observation(sc),
                    4 => self.state(sc),
                    _ => self.learning(sc),
                }
                if self.text.len() == before {
                    self.push("<p>Not part of this scenario.</p>");
                }
            }
            self.push("</section>");
        }
        // The headless check reads this from the DOM: every image decoded.
        self.push("<script>window.addEventListener('load',function(){var im=Array.prototype.slice.call(document.images);\
            var ok=im.filter(function(i){return i.complete&&i.naturalWidth>0;}).length;\
            document.body.setAttribute('data-images-loaded',ok+'/'+im.length);});</script></body></html>");
    }

    /// The headline first: each scenario's observations with the fitted poses, and
    /// what its belief anticipates.
    fn glance(&mut self, run: &DemoRun) {
        self.push("<div class=\"glance\">");
        for sc in &run.scenarios {
            for o in &sc.observation {
                self.push(&format!(
                    "<figure><img src=\"{}\" alt=\"fitted\"><figcaption>{}, t = {}: fitted poses</figcaption></figure>",
                    escape(&o.images[2]),
                    escape(&sc.name),
                    o.t
                ));
            }
            for st in &sc.state {
                self.push(&format!(
                    "<figure><img src=\"{}\" alt=\"after\"><figcaption>{}: seen again after the world ran <code>{}</code></figcaption></figure>",
                    escape(&st.after.images[2]),
                    escape(&sc.name),
                    escape(&st.happened)
                ));
            }
            for a in &sc.anticipation {
                self.push(&format!(
                    "<figure><img src=\"{}\" alt=\"anticipated\"><figcaption>{}: belief after <code>{}</code></figcaption></figure>",
                    escape(&a.views.belief_rgb),
                    escape(&sc.name),
                    escape(&a.program)
                ));
            }
        }
        self.push("</div>");
    }

    fn step_header(&mut self, key: &str, r: &UnderstandingRecord) {
        let seconds = self.seconds(format!("{key}.seconds"), r.seconds);
        let leaves = self.number(format!("{key}.leaves"), r.leaves as f64, 0);
        self.push(&format!(
            "<p class=\"narrative\">t = {}: {}</p><p>Verdict: <b data-key=\"{key}.verdict\">{}</b>{}; {leaves} leaves in the sampling tree; {seconds}.</p>",
            r.t,
            escape(&r.narrative),
            r.plausibility.verdict.name(),
            reasons(&r.plausibility.reasons)
        ));
    }

    fn understanding(&mut self, sc: &ScenarioRun) {
        for (i, r) in sc.understanding.iter().enumerate() {
            let key = format!("{}.understanding.{i}", sc.name);
            self.step_header(&key, r);
            for (j, g) in r.graphs.iter().enumerate() {
                let w = self.number(format!("{key}.graph.{j}.weight"), g.weight, 3);
                self.push(&format!(
                    "<figure>{}<figcaption>graph {} of the sample, weight {w}</figcaption></figure>",
                    graph_svg(g),
                    j + 1
                ));
            }
            if let Some(g) = r.graphs.first() {
                self.push(
                    "<details><summary>Why (the most probable graph's explanation)</summary><ul>",
                );
                for line in g.explanation.iter() {
                    self.push(&format!("<li>{}</li>", escape(line)));
                }
                self.push("</ul></details>");
            }
        }
        if !sc.checks.is_empty() {
            self.push("<p>Narratives K does not accept:</p><table><tr><th>narrative</th><th>verdict</th><th>why</th><th>time</th></tr>");
            for (i, r) in sc.checks.iter().enumerate() {
                let key = format!("{}.check.{i}", sc.name);
                let s = self.seconds(format!("{key}.seconds"), r.seconds);
                self.push(&format!(
                    "<tr><td>{}</td><td data-key=\"{key}.verdict\">{}</td><td>{}</td><td>{s}</td></tr>",
                    escape(&r.narrative),
                    r.plausibility.verdict.name(),
                    escape(&r.plausibility.reasons.join("; "))
                ));
            }
            self.push("</table>");
        }
    }

    fn views(&mut self, v: &ViewsRecord) {
        for (i, p) in v.views.iter().enumerate() {
            self.push(&format!(
                "<figure><img src=\"{}\" alt=\"particle {i}\"><figcaption>particle {i}</figcaption></figure>",
                escape(p)
            ));
        }
        self.push(&format!(
            "<figure><img src=\"{}\" alt=\"belief view\"><figcaption>belief view: mean colour</figcaption></figure>\
             <figure><img src=\"{}\" alt=\"belief probability\"><figcaption>belief view: P(a movable object), dark = likely</figcaption></figure>",
            escape(&v.belief_rgb),
            escape(&v.belief)
        ));
    }

    fn imagination(&mut self, sc: &ScenarioRun) {
        for (i, r) in sc.imagination.iter().enumerate() {
            let key = format!("{}.imagination.{i}", sc.name);
            let n = self.number(format!("{key}.particles"), r.particles as f64, 0);
            let settle = self.number(format!("{key}.mean_settle_s"), r.mean_settle_s as f64, 2);
            let s = self.seconds(format!("{key}.seconds"), r.seconds);
            self.push(&format!(
                "<p>t = {}: {n} particle worlds imagined and settled (mean {settle} s simulated to come to rest) in {s}.</p>",
                r.t
            ));
            self.views(&r.views);
        }
    }

    fn anticipation(&mut self, sc: &ScenarioRun) {
        for (i, r) in sc.anticipation.iter().enumerate() {
            let key = format!("{}.anticipation.{i}", sc.name);
            let s = self.seconds(format!("{key}.seconds"), r.seconds);
            self.push(&format!(
                "<p>Program <code>{}</code> run for {} s in every particle ({s}). Events the particles agree on:</p>\
                 <table><tr><th>event</th><th>P</th><th>mean time</th></tr>",
                escape(&r.program),
                r.horizon_s
            ));
            for (j, a) in r.anticipations.iter().enumerate() {
                let p = self.number(format!("{key}.event.{j}.p"), a.probability, 2);
                self.push(&format!(
                    "<tr><td>{} {}{}</td><td>{p}</td><td>{:.2} s</td></tr>",
                    escape(&a.subject),
                    a.kind.name().replace('_', " "),
                    a.object
                        .as_ref()
                        .map(|o| format!(" ({})", escape(o)))
                        .unwrap_or_default(),
                    a.mean_time
                ));
            }
            self.push("</table><p>The particles after the run:</p>");
            self.views(&r.views);
        }
    }

    fn observation(&mut self, sc: &ScenarioRun) {
        for (i, r) in sc.observation.iter().enumerate() {
            self.observation_record(&format!("{}.observation.{i}", sc.name), r);
        }
    }

    fn observation_record(&mut self, key: &str, r: &ObservationRecord) {
        {
            let s = self.seconds(format!("{key}.seconds"), r.seconds);
            let hyp = self.number(format!("{key}.hypotheses"), r.hypotheses as f64, 0);
            let truth: Vec<String> = r
                .truth
                .iter()
                .map(|(id, c, glass)| {
                    format!(
                        "{} ({}{})",
                        escape(id),
                        escape(c),
                        if *glass { ", glass" } else { "" }
                    )
                })
                .collect();
            let glass = self.number(format!("{key}.glass_pixels"), r.glass_pixels.0 as f64, 0);
            let with = self.number(
                format!("{key}.glass_pixels_with_depth"),
                r.glass_pixels.1 as f64,
                0,
            );
            self.push(&format!(
                "<p>t = {}. The real world: {}. Of {glass} pixels showing glass, {with} have a depth return. \
                 {hyp} hypotheses rendered and scored in {s}.</p>",
                r.t,
                truth.join(", ")
            ));
            for (p, caption) in r.images.iter().zip([
                "observed colour",
                "observed depth (black: no return)",
                "fitted poses overlaid",
            ]) {
                self.push(&format!(
                    "<figure><img src=\"{}\" alt=\"{caption}\"><figcaption>{caption}</figcaption></figure>",
                    escape(p)
                ));
            }
            self.push("<table><tr><th>entity</th><th>class found</th><th>true class</th><th>position error</th><th>LLR</th><th>pixels</th><th>spread</th><th>P(class | data)</th></tr>");
            for (j, f) in r.found.iter().enumerate() {
                let k = format!("{key}.found.{j}");
                let err = match f.position_error_cm {
                    Some(e) => {
                        format!("{} cm", self.number(format!("{k}.position_error_cm"), e, 1))
                    }
                    None => "(not in the real world)".into(),
                };
                let llr = self.number(format!("{k}.llr"), f.llr, 0);
                let posterior: Vec<String> = f
                    .class_posterior
                    .iter()
                    .map(|(c, p)| format!("{} {p:.2}", escape(c)))
                    .collect();
                self.push(&format!(
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td>{err}</td><td>{llr}</td><td>{}</td><td>{:.1} cm, {:.0}°</td><td>{}</td></tr>",
                    escape(&f.entity),
                    escape(&f.class),
                    f.truth_class.as_deref().map(escape).unwrap_or_else(|| "?".into()),
                    f.visible_pixels,
                    f.spread.0,
                    f.spread.1,
                    posterior.join(", ")
                ));
            }
            self.push("</table>");
            for n in &r.not_found {
                self.push(&format!(
                    "<p>Not found: {}: {}</p>",
                    escape(&n.entity),
                    escape(&n.reason)
                ));
            }
            self.emulations_table(key, r);
        }
    }

    /// The emulations the narrative leaves open, weighed by the data (none: nothing).
    fn emulations_table(&mut self, key: &str, r: &ObservationRecord) {
        if r.emulations.is_empty() {
            return;
        }
        self.push("<p>The emulations the narrative leaves open, weighed by the data:</p><table><tr><th>emulation</th><th>prior</th><th>LLR</th><th>effort</th><th>posterior</th><th>draws</th></tr>");
        for (j, em) in r.emulations.iter().enumerate() {
            let p = self.number(format!("{key}.emulation.{j}.posterior"), em.posterior, 2);
            self.push(&format!(
                "<tr><td>{}</td><td>{:.3}</td><td>{:.0}</td><td>{}</td><td>{p}</td><td>{}</td></tr>",
                escape(&em.summary),
                em.prior,
                em.llr,
                em.effort,
                em.draws
            ));
        }
        self.push("</table>");
    }

    fn state(&mut self, sc: &ScenarioRun) {
        for (i, r) in sc.state.iter().enumerate() {
            let key = format!("{}.state.{i}", sc.name);
            let s = self.seconds(format!("{key}.seconds"), r.seconds);
            self.push(&format!(
                "<p>Between the first observation and this one the real world ran <code>{}</code>; the emulator is not told, it sees the world again:</p>",
                escape(&r.happened)
            ));
            self.observation_record(&format!("{key}.after"), &r.after);
            let observed: Vec<String> = r
                .observed
                .iter()
                .map(|c| format!("{} {}", c.subject, c.kind.name().replace('_', " ")))
                .collect();
            let count = self.number(format!("{key}.changes"), r.observed.len() as f64, 0);
            let Some(ex) = &r.explanation else {
                self.push(&format!(
                    "<p>The two explanations show {count} changes: there is nothing to explain ({s}).</p>"
                ));
                continue;
            };
            self.push(&format!(
                "<p>The two explanations show {count} change(s): <b data-key=\"{key}.observed\">{}</b>. Each candidate run from the belief's worlds ({s}):</p>\
                 <table><tr><th>program</th><th>P(U | Z)</th><th>share of runs showing it</th><th>when</th></tr>",
                escape(&observed.join(", "))
            ));
            for (j, a) in ex.actions.iter().enumerate() {
                let p = self.number(format!("{key}.action.{j}.posterior"), a.posterior, 2);
                self.push(&format!(
                    "<tr><td><code>{}</code></td><td>{p}</td><td>{:.2}</td><td>{}</td></tr>",
                    escape(&a.program),
                    a.agreeing,
                    a.when.map(|t| format!("{t:.2} s")).unwrap_or("-".into())
                ));
            }
            self.push(&format!("</table><p><b>{}</b></p>", escape(&ex.text)));
        }
    }

    fn learning(&mut self, sc: &ScenarioRun) {
        for (i, r) in sc.learning.iter().enumerate() {
            let key = format!("{}.learning.{i}", sc.name);
            let s = self.seconds(format!("{key}.seconds"), r.seconds);
            self.push(&format!(
                "<p>Outcomes from {} ({s}).</p>",
                escape(&r.source)
            ));
            if !r.updates.is_empty() {
                self.push(
                    "<table><tr><th>axiom</th><th>before</th><th>after</th><th>why</th></tr>",
                );
                for (j, u) in r.updates.iter().enumerate() {
                    let b = self.number(format!("{key}.update.{j}.before"), u.before, 3);
                    let a = self.number(format!("{key}.update.{j}.after"), u.after, 3);
                    self.push(&format!(
                        "<tr><td>{}</td><td>{b}</td><td>{a}</td><td>{}</td></tr>",
                        escape(&u.axiom),
                        escape(&u.why)
                    ));
                }
                self.push("</table>");
            }
            for n in &r.notes {
                self.push(&format!("<p>{}</p>", escape(n)));
            }
            if let Some(p) = &r.saved {
                self.push(&format!(
                    "<p>The learnt K, which the next step understands with: <a href=\"{0}\">{0}</a> (OWL functional syntax).</p>",
                    escape(p)
                ));
            }
        }
    }
}

fn anchor(section: &str) -> String {
    section.to_lowercase().replace(' ', "-")
}

fn reasons(r: &[String]) -> String {
    if r.is_empty() {
        String::new()
    } else {
        format!(" ({})", escape(&r.join("; ")))
    }
}
