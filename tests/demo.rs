//! `naivphys demo` at reduced size, end to end: both scenarios run, the report has a
//! section per inference task whose numbers are the run's (summary.json, the printed
//! summary, the saved ontology), the fits match the synthetic worlds' truth, and
//! headless Chromium loads every image of the page and renders it not blank.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const SECTIONS: [&str; 6] = [
    "Context understanding",
    "Imagination",
    "Anticipation",
    "Observation explanation",
    "State explanation",
    "Learning",
];

/// Runs the demo once for every test of this file.
fn demo() -> &'static (PathBuf, String) {
    static RUN: std::sync::OnceLock<(PathBuf, String)> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let out = std::env::temp_dir().join(format!("naivphys-demo-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let run = Command::new(env!("CARGO_BIN_EXE_naivphys"))
            .args([
                "demo",
                "--particles",
                "4",
                "--width",
                "160",
                "--height",
                "120",
            ])
            .args(["--spp", "1", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        (out, String::from_utf8(run.stdout).unwrap())
    })
}

/// Every `data-key="K">V<` of the page.
fn shown_numbers(html: &str) -> Vec<(String, String)> {
    html.split("data-key=\"")
        .skip(1)
        .map(|rest| {
            let key = rest.split('"').next().unwrap().to_string();
            let value = rest
                .split_once('>')
                .unwrap()
                .1
                .split('<')
                .next()
                .unwrap()
                .to_string();
            (key, value)
        })
        .collect()
}

#[test]
fn the_report_has_every_task_and_shows_the_runs_numbers() {
    let (out, stdout) = demo();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let summary = summary.as_object().unwrap();
    // One section per task, in the paper's order, each with numbers of the breakfast.
    let mut at = 0;
    for s in SECTIONS {
        let id = s.to_lowercase().replace(' ', "-");
        let start = html[at..]
            .find(&format!("<section id=\"{id}\"><h2>{s}</h2>"))
            .unwrap_or_else(|| panic!("no section '{s}' after byte {at}"))
            + at;
        let end = html[start..].find("</section>").unwrap() + start;
        assert!(
            html[start..end].contains("data-key=\"breakfast."),
            "section '{s}' shows no number of the breakfast"
        );
        at = end;
    }
    // Every number shown is the run's, to the digits shown, and every one is shown.
    let shown = shown_numbers(&html);
    let mut numbers = 0;
    for (key, text) in &shown {
        let Some(v) = summary.get(key) else {
            assert!(
                key.ends_with(".verdict") || key.ends_with(".observed"),
                "{key} is not in summary.json"
            );
            continue;
        };
        let decimals = text.split('.').nth(1).map_or(0, str::len);
        let shown: f64 = text.parse().unwrap();
        let v = v.as_f64().unwrap();
        assert!(
            (shown - v).abs() <= 0.5 * 10f64.powi(-(decimals as i32)) + 1e-12,
            "{key}: the page shows {text}, the run {v}"
        );
        numbers += 1;
    }
    assert_eq!(numbers, summary.len());
    let get = |k: &str| {
        summary
            .get(k)
            .and_then(Value::as_f64)
            .unwrap_or_else(|| panic!("{k} missing"))
    };
    // The verdicts: the narratives plausible, the fridge implausible, the bottle absurd.
    for (key, verdict) in [
        ("breakfast.understanding.0.verdict", "plausible"),
        ("breakfast.check.0.verdict", "implausible"),
        ("breakfast.check.1.verdict", "absurd"),
        ("laboratory.understanding.0.verdict", "plausible"),
    ] {
        assert!(
            html.contains(&format!("data-key=\"{key}\">{verdict}<")),
            "{key} is not {verdict}"
        );
    }
    // The timings are the run's: each task took time, together not more than the run.
    let tasks: f64 = summary
        .iter()
        .filter(|(k, _)| k.ends_with(".seconds"))
        .map(|(_, v)| v.as_f64().unwrap())
        .sum();
    assert!(
        tasks > 0.0 && tasks <= get("total_s"),
        "{tasks} of {}",
        get("total_s")
    );
    // The printed summary says the same.
    let p = get("breakfast.anticipation.0.event.0.p");
    assert!(
        stdout.contains(&format!("p = {p:.2} within")),
        "{stdout}\nhas not p = {p:.2}"
    );
    assert!(stdout.contains("is implausible") && stdout.contains("is absurd"));
    // State explanation from images: at this size the first image's spoon is fitted
    // out of the bowl, so the two explanations show no change, and the page says so.
    assert_eq!(get("breakfast.state.0.changes"), 0.0);
    assert!(stdout.contains("the data shows no change"), "{stdout}");
    // Anticipation: the spoon leaves the bowl in some of the tilted worlds.
    assert!(p > 0.0 && p <= 1.0, "{p}");
    // Observation explanation against the synthetic world's truth: the bowl within
    // 5 cm, the lab's glass bottle within 5 cm although no glass pixel has depth.
    assert!(get("breakfast.observation.0.found.0.position_error_cm") < 5.0);
    assert!(get("laboratory.observation.0.glass_pixels") > 100.0);
    assert_eq!(get("laboratory.observation.0.glass_pixels_with_depth"), 0.0);
    let lab = html.split("Sterility-testing lab").nth(4).unwrap();
    assert!(lab.contains("<td>large_rinse_fluid_bottle_1</td><td>large rinse fluid bottle</td><td>large rinse fluid bottle</td>"));
    let bottle = shown
        .iter()
        .find(|(k, _)| {
            k.starts_with("laboratory.observation.0.found.") && k.ends_with("position_error_cm")
        })
        .map(|(k, _)| get(k))
        .unwrap();
    assert!(bottle < 5.0, "{bottle}");
    // Learning: the probability written into the saved K is the one the page shows.
    let k = naivphys::ontology::WorldOntology::load(&out.join("learnt.ofn"), &[]).unwrap();
    let kb = naivphys::context::Knowledge::new(&k);
    let np = naivphys::context::knowledge::np;
    let alternatives = kb.probable_fillers(&np("Milk"), &np("isIn"));
    assert_eq!(alternatives.len(), 3);
    for j in 0..3 {
        let key = format!("breakfast.learning.0.update.{j}.before");
        let row = &html[..html.find(&format!("data-key=\"{key}\"")).unwrap()];
        let axiom = row
            .rsplit("<tr><td>")
            .next()
            .unwrap()
            .split("</td>")
            .next()
            .unwrap();
        let filler = axiom.rsplit('.').next().unwrap();
        let learnt = alternatives
            .iter()
            .find(|a| naivphys::context::knowledge::short(&a.class) == filler)
            .unwrap_or_else(|| panic!("{axiom}: {filler} is not in the saved K"));
        let after = get(&key.replace(".before", ".after"));
        assert!(
            (learnt.probability - after).abs() < 1e-4,
            "{axiom}: K {} page {after}",
            learnt.probability
        );
    }
    let moved: f64 = (0..3)
        .map(|j| {
            (get(&format!("breakfast.learning.0.update.{j}.after"))
                - get(&format!("breakfast.learning.0.update.{j}.before")))
            .abs()
        })
        .sum();
    assert!(moved > 0.01, "learning moved nothing");
}

fn chromium(args: &[&str], page: &Path, profile: &Path) -> std::process::Output {
    let url = format!("file://{}", page.display());
    Command::new("chromium")
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(["--virtual-time-budget=10000", "--window-size=1280,2000"])
        .args(args)
        .arg(url)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run chromium ({e}): install it with `apt-get install chromium` (make test does)")
        })
}

#[test]
fn headless_chromium_loads_every_image_and_the_page_is_not_blank() {
    let (out, _) = demo();
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    let images = html.matches("<img ").count();
    assert!(images >= 20, "{images} images");
    let profile = out.join("chromium-profile");
    let dom = chromium(&["--dump-dom"], &page, &profile);
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains(&format!("data-images-loaded=\"{images}/{images}\"")),
        "not every image loaded: {}",
        dom.split("<body")
            .nth(1)
            .unwrap_or("no body")
            .chars()
            .take(200)
            .collect::<String>()
    );
    let shot = out.join("screenshot.png");
    let run = chromium(
        &[&format!("--screenshot={}", shot.display())],
        &page,
        &profile,
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let img = image::open(&shot).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    assert_eq!((w, h), (1280, 2000));
    // Not blank: text, graphs and images cover part of the page, and the top of the
    // page (its title) differs from its bottom (images and graphs).
    let inked = img
        .pixels()
        .filter(|p| p.0.iter().any(|&c| c < 200))
        .count();
    let share = inked as f64 / (w * h) as f64;
    assert!(share > 0.02 && share < 0.9, "{share} of the page is inked");
    let colourful = img
        .pixels()
        .filter(|p| {
            let (mx, mn) = (*p.0.iter().max().unwrap(), *p.0.iter().min().unwrap());
            mx as i32 - mn as i32 > 40
        })
        .count();
    assert!(
        colourful > 1000,
        "{colourful} coloured pixels: no image drawn"
    );
    eprintln!("screenshot: {}", shot.display());
}
