//! The `naivphys` command line.

use clap::{Parser, Subcommand};
use glam::Vec3;
use naivphys::imagination::demo_scenes;
use naivphys::render::{
    GpuContext, ParticleScene, RenderSettings, SceneRenderer, Shading, image_files,
};
use naivphys::scene::gltf_load::load_gltf;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "naivphys",
    version,
    about = "Robot perception by cognitive emulation (NaivPhys4RP)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Ray trace a glTF scene and write rgb.exr, rgb.png, depth.exr, depth.png, instance.png, normal.exr.
    Render(RenderArgs),
    /// Manage the embedded scenes.
    Scenes {
        #[command(subcommand)]
        command: ScenesCommand,
    },
    /// Parse an ACDL narrative into statement triples (or located errors).
    Parse(ParseArgs),
    /// Understand a narrative: weighted scene graphs with explanations (Algorithm 1).
    Understand(UnderstandArgs),
    /// Render every embedded scene (what `make demo` runs).
    Demo {
        /// Output folder; one sub-folder per scene.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Shading of opaque surfaces.
        #[arg(long, value_enum, default_value = "lambert")]
        shading: Shading,
        /// Samples per pixel (a square).
        #[arg(long, default_value_t = 4)]
        spp: u32,
        /// Folder of the embedded scenes; missing files are generated there first.
        #[arg(long, default_value = "scenes")]
        scenes: PathBuf,
    },
}

#[derive(Subcommand)]
enum ScenesCommand {
    /// Write the embedded scenes as glTF files, generated from the shape library.
    Generate {
        /// Output folder.
        #[arg(long, default_value = "scenes")]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
struct ParseArgs {
    /// A narrative file; `-` reads standard input.
    file: Option<PathBuf>,
    /// The narrative as text instead of a file.
    #[arg(long, conflicts_with = "file")]
    text: Option<String>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// The ontology whose labels are the vocabulary.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/ontology/naivphys.ofn"))]
    ontology: PathBuf,
}

#[derive(clap::Args)]
struct UnderstandArgs {
    /// A narrative file (time steps separated by lines `---`); `-` reads standard input.
    file: Option<PathBuf>,
    /// The narrative as text instead of a file.
    #[arg(long, conflicts_with = "file")]
    text: Option<String>,
    /// M, scene graphs sampled per step.
    #[arg(long, default_value_t = 4)]
    samples: usize,
    /// p, samples per uncertain continuous element (sizes, masses, degrees).
    #[arg(long, default_value_t = 2)]
    p: usize,
    /// MaxIter, bound on the repetitions of the passes.
    #[arg(long, default_value_t = 20)]
    max_iter: usize,
    /// Seed of every random draw: the same seed gives the same output.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Drop implausible, absurd and contradictory statements and say so.
    #[arg(long)]
    autocorrect: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// The world ontology K.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/ontology/naivphys.ofn"))]
    ontology: PathBuf,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// The glTF 2.0 file (.gltf or .glb).
    scene: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Camera name; default: the scene's first camera.
    #[arg(long)]
    camera: Option<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 240)]
    height: u32,
    /// Samples per pixel: n x n stratum centres (1 = pixel centre).
    #[arg(long, default_value_t = 1)]
    spp: u32,
    /// Shading of opaque surfaces.
    #[arg(long, value_enum, default_value = "unlit")]
    shading: Shading,
    /// Background radiance as R,G,B (linear).
    #[arg(long, default_value = "0,0,0", value_parser = parse_rgb)]
    background: Vec3,
    /// Longest chain of specular bounces.
    #[arg(long, default_value_t = 32)]
    max_bounces: u32,
}

fn parse_rgb(s: &str) -> Result<Vec3, String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected three numbers R,G,B such as 0.1,0.2,0.3, got '{s}'"
        ));
    }
    let mut v = [0.0f32; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p
            .trim()
            .parse()
            .map_err(|_| format!("'{p}' is not a number (in '{s}')"))?;
    }
    Ok(Vec3::from(v))
}

fn render_file(
    gpu: &GpuContext,
    path: &Path,
    out: &Path,
    camera: Option<&str>,
    settings: &RenderSettings,
) -> Result<(), String> {
    let scene = load_gltf(path).map_err(|e| e.to_string())?;
    let cam = scene
        .camera(camera)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let renderer = SceneRenderer::new(gpu, &scene);
    let particle = ParticleScene::from_scene(&scene, cam);
    let output = renderer.render_batch(gpu, std::slice::from_ref(&particle), settings)?;
    let images = output.read_all(gpu)?;
    image_files::write_scene_images(out, &images[0])
}

fn read_narrative(
    text: &Option<String>,
    file: &Option<PathBuf>,
) -> Result<(String, String), String> {
    Ok(match (text, file) {
        (Some(t), _) => ("--text".to_string(), t.clone()),
        (None, Some(f)) if f.as_os_str() == "-" => {
            let mut t = String::new();
            std::io::Read::read_to_string(&mut std::io::stdin(), &mut t)
                .map_err(|e| format!("cannot read standard input: {e}"))?;
            ("<stdin>".to_string(), t)
        }
        (None, Some(f)) => (
            f.display().to_string(),
            std::fs::read_to_string(f).map_err(|e| format!("cannot read {}: {e}", f.display()))?,
        ),
        (None, None) => {
            return Err("give a narrative file, `-` for standard input, or --text \"...\"".into());
        }
    })
}

fn understand_command(a: UnderstandArgs) -> Result<(), String> {
    use naivphys::context::{Knowledge, UnderstandingParams, understand_context};
    let (name, text) = read_narrative(&a.text, &a.file)?;
    if a.samples == 0 || a.p == 0 || a.max_iter == 0 {
        return Err("--samples, --p and --max-iter must be at least 1".into());
    }
    let k = naivphys::ontology::WorldOntology::load(&a.ontology, &[]).map_err(|e| e.to_string())?;
    let params = UnderstandingParams {
        samples: a.samples,
        p: a.p,
        max_iter: a.max_iter,
        seed: a.seed,
        autocorrect: a.autocorrect,
        ..Default::default()
    };
    let cu = match understand_context(&text, &k, params) {
        Ok(cu) => cu,
        Err(diagnostics) => {
            for d in &diagnostics {
                eprintln!("{name}: {d}");
            }
            return Err(format!("{} error(s) in the narrative", diagnostics.len()));
        }
    };
    let kb = Knowledge::new(cu.ontology());
    if a.json {
        let steps: Vec<_> = cu.steps.iter().map(|s| s.to_json(&kb)).collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"steps": steps}))
                .map_err(|e| e.to_string())?
        );
    } else {
        for s in &cu.steps {
            print!("{}", s.to_text(&kb));
        }
    }
    Ok(())
}

fn parse_command(a: ParseArgs) -> Result<(), String> {
    use naivphys::narrative::{Vocabulary, parse_narrative};
    let (name, text) = read_narrative(&a.text, &a.file)?;
    let k = naivphys::ontology::WorldOntology::load(&a.ontology, &[]).map_err(|e| e.to_string())?;
    let (statements, diagnostics) = parse_narrative(&text, &Vocabulary::from_ontology(&k));
    if a.json {
        let st: Vec<_> = statements
            .iter()
            .map(|s| {
                serde_json::json!({"text": s.text, "span": [s.span.start, s.span.end],
                    "subject": {"noun": s.subject.noun, "class": s.subject.class_iri},
                    "triples": s.triples().iter().map(|(a, b, c)| [a, b, c]).collect::<Vec<_>>()})
            })
            .collect();
        let errors: Vec<_> = diagnostics
            .iter()
            .map(|d| serde_json::json!({"line": d.line, "column": d.column, "message": d.message, "expected": d.expected, "suggestions": d.suggestions, "context": d.context}))
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"statements": st, "errors": errors}))
                .map_err(|e| e.to_string())?
        );
    } else {
        for s in &statements {
            println!("{}", s.text);
            for (a, b, c) in s.triples() {
                println!("  ({a}, {b}, {c})");
            }
        }
        for d in &diagnostics {
            eprintln!("{name}: {d}");
        }
    }
    if diagnostics.is_empty() {
        Ok(())
    } else {
        Err(format!("{} error(s) in the narrative", diagnostics.len()))
    }
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Parse(a) => parse_command(a),
        Command::Understand(a) => understand_command(a),
        Command::Render(a) => {
            let settings = RenderSettings {
                width: a.width,
                height: a.height,
                spp: a.spp,
                max_bounces: a.max_bounces,
                shading: a.shading,
                background: a.background,
                ..Default::default()
            };
            settings.spp_side()?;
            let gpu = GpuContext::new().map_err(|e| e.to_string())?;
            render_file(&gpu, &a.scene, &a.out, a.camera.as_deref(), &settings)?;
            println!("wrote {} (adapter: {})", a.out.display(), gpu.describe());
            Ok(())
        }
        Command::Scenes {
            command: ScenesCommand::Generate { out },
        } => {
            for p in demo_scenes::generate(&out)? {
                println!("wrote {}", p.display());
            }
            Ok(())
        }
        Command::Demo {
            out,
            shading,
            spp,
            scenes: dir,
        } => {
            let gpu = GpuContext::new().map_err(|e| e.to_string())?;
            let settings = RenderSettings {
                spp,
                shading,
                background: Vec3::new(0.55, 0.65, 0.8),
                ..Default::default()
            };
            settings.spp_side()?;
            let scenes = demo_scenes::demo_scenes();
            let bar = indicatif::ProgressBar::new(scenes.len() as u64);
            for (name, scene) in scenes {
                bar.set_message(name);
                let path = dir.join(name);
                if !path.exists() {
                    naivphys::scene::gltf_write::write_gltf(&scene, &path)?;
                }
                let stem = name.trim_end_matches(".gltf");
                render_file(&gpu, &path, &out.join(stem), None, &settings)?;
                bar.inc(1);
            }
            bar.finish_and_clear();
            println!(
                "wrote the embedded scenes' renders to {} (adapter: {})",
                out.display(),
                gpu.describe()
            );
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
