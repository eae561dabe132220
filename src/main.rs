//! The `naivphys` command line.

use clap::{Parser, Subcommand};
use glam::Vec3;
use naivphys::imagination::demo_scenes;
use naivphys::perception::likelihood::PixelModel;
use naivphys::render::{GpuContext, RenderSettings, Shading};
use naivphys::scene::gltf_load::load_gltf;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

// The understanding of a long narrative allocates and frees millions of small strings
// and vectors; glibc's allocator spent a quarter to a third of that time.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `println!` that ends the program quietly when standard output is closed early (a
/// pager or `head` that has read enough) instead of panicking, and with a clear error
/// when it cannot be written for another reason.
macro_rules! say {
    () => { write_out(format_args!("\n")) };
    ($($t:tt)*) => { write_out(format_args!("{}\n", format_args!($($t)*))) };
}

/// `print!` with the same handling as [`say!`].
macro_rules! say_part {
    ($($t:tt)*) => { write_out(format_args!($($t)*)) };
}

fn write_out(text: std::fmt::Arguments) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(text).and_then(|()| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: cannot write to standard output: {e}");
        std::process::exit(1);
    }
}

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
    /// The RGB-D sensor model.
    Sensor {
        #[command(subcommand)]
        command: SensorCommand,
    },
    /// The object models of K's classes in BOP form.
    Models {
        #[command(subcommand)]
        command: ModelsCommand,
    },
    /// Parse an ACDL narrative into statement triples (or located errors); lines holding
    /// only `---` separate time steps, as in `understand`.
    Parse(ParseArgs),
    /// Understand a narrative: weighted scene graphs with explanations (Algorithm 1).
    Understand(UnderstandArgs),
    /// Imagine physical scenes for a narrative: settled particles (glTF), their camera views, the belief view.
    Imagine(ParticleArgs),
    /// Anticipate what happens: events with probabilities over particles and the predicted views.
    Anticipate(AnticipateArgs),
    /// Perceive one RGB(-D) image: fit the narrative's entities into it (estimates.csv in
    /// the BOP results format, explanation.json, explanation.md, overlay.png).
    Perceive(PerceiveArgs),
    /// Perceive every image of a BOP-format dataset and score the estimates (results.csv,
    /// metrics.json with AR, AR_VSD, AR_MSSD, AR_MSPD and recognition accuracy overall and
    /// per condition, report.html with the overlays).
    Eval(EvalArgs),
    /// Measure a stage of the system on your data.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// The two scenarios a newcomer runs first (breakfast; the sterility-testing lab)
    /// through every inference task, written to --out with report.html (what `make
    /// demo` runs).
    Demo(DemoArgs),
}

#[derive(clap::Args)]
struct DemoArgs {
    /// Output folder: report.html, summary.json, learnt.ofn and images/.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Write into the output although it holds files this run did not write: files of the
    /// same name are replaced, nothing else is touched (without it, a folder that is not
    /// empty, or an existing file, is refused).
    #[arg(long)]
    force: bool,
    /// Particles of each belief (1 to 256).
    #[arg(long, default_value_t = 16, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=256))]
    particles: usize,
    /// Width of the views and observations (64 to 1280).
    #[arg(long, default_value_t = 320, value_parser = clap::value_parser!(u32).range(64..=1280))]
    width: u32,
    /// Height of the views and observations (48 to 960).
    #[arg(long, default_value_t = 240, value_parser = clap::value_parser!(u32).range(48..=960))]
    height: u32,
    /// Samples per pixel of the views (a square, up to 64).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=64))]
    spp: u32,
    /// Fit settings and the ontology K.
    #[command(flatten)]
    fit: FitArgs,
}

#[derive(clap::Args)]
struct FitArgs {
    /// Seed of the fit's random moves (and of understanding the narrative).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hypotheses per refinement step (8 to 4096).
    #[arg(long, default_value_t = 32, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(8..=4096))]
    refine_hypotheses: usize,
    /// Refinement steps, each halving the move radius (0 to 12).
    #[arg(long, default_value_t = 3, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=12))]
    refine_steps: usize,
    /// The score: full (the sensor's depth mixture and colour figure-ground) or
    /// depth-only (depth agreement alone, the ablation).
    #[arg(long, value_enum, default_value_t = ScoringArg::Full)]
    scoring: ScoringArg,
    /// Weigh every pixel's evidence alike (the ablation of the sensor model's attention:
    /// full on the narrative's attended entities and where two entities' places overlap,
    /// half elsewhere).
    #[arg(long)]
    no_attention: bool,
    /// Leave the objects' own colours out of the score (the ablation of appearance: a
    /// model with vertex colours is otherwise weighed by how its colours match the
    /// image's where it is seen).
    #[arg(long)]
    no_appearance: bool,
    /// Where the ways each model rests on the support come from: from-mesh (imagined
    /// drops of its mesh, in whatever frame it comes; cached per model) or model-up (its
    /// frame's +Y is up, as the project writes its models: the ablation).
    #[arg(long, value_enum, default_value_t = RestsArg::FromMesh)]
    rests: RestsArg,
    /// The world ontology K.
    #[arg(long, long_help = ONTOLOGY_HELP)]
    ontology: Option<PathBuf>,
    /// The most triangles a model of --models or of the dataset may have (perceive, eval;
    /// 1 to 100000000): a larger one is refused before any work, as fitting a million
    /// triangles takes minutes per image.
    #[arg(long, default_value_t = naivphys::perception::dataset::MAX_MODEL_TRIANGLES, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000_000))]
    max_model_triangles: usize,
    /// The most seconds the fit of one image may be estimated to take: before the fit
    /// starts, its first scorer is timed on this device and the planned hypotheses
    /// counted; an estimate past this bound is refused, saying how it was reached.
    #[arg(long, default_value_t = 600.0, value_parser = parse_max_seconds)]
    max_seconds: f64,
    /// The most memory (MiB) the fit of one image may be estimated to take (default:
    /// half the available memory on a CPU adapter, 8 GiB on a GPU).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    max_memory_mib: Option<u64>,
}

fn parse_max_seconds(s: &str) -> Result<f64, String> {
    let t: f64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a number of seconds"))?;
    if t > 0.0 && !t.is_nan() {
        Ok(t)
    } else {
        Err(format!(
            "{s} is not a positive number of seconds (inf: no bound)"
        ))
    }
}

impl FitArgs {
    fn params(&self, gpu: &GpuContext) -> naivphys::perception::fit::FitParams {
        use naivphys::perception::fit::FitParams;
        FitParams {
            seed: self.seed,
            refine_hypotheses: self.refine_hypotheses,
            refine_steps: self.refine_steps,
            scoring: self.scoring.into(),
            attention: !self.no_attention,
            pixel_model: PixelModel {
                appearance_clamp: if self.no_appearance {
                    0.0
                } else {
                    PixelModel::default().appearance_clamp
                },
                ..Default::default()
            },
            rests: self.rests.into(),
            bounds: naivphys::budget::Bounds {
                max_seconds: self.max_seconds,
                max_bytes: self
                    .max_memory_mib
                    .map_or_else(|| gpu.memory_budget(), naivphys::budget::mib_to_bytes),
            },
        }
    }
}

#[derive(clap::Args)]
struct PerceiveArgs {
    /// The narrative the robot is given (ACDL).
    #[arg(long)]
    narrative: PathBuf,
    /// The RGB image (PNG).
    #[arg(long)]
    rgb: PathBuf,
    /// The depth image (16-bit PNG, BOP: value x depth_scale = mm); without it, RGB only.
    #[arg(long)]
    depth: Option<PathBuf>,
    /// The image's camera: one scene_camera.json entry (cam_K, depth_scale, cam_R_w2c,
    /// cam_t_w2c in a z-up world), or a whole scene_camera.json with --image-id.
    #[arg(long)]
    camera: PathBuf,
    /// Which image of a whole scene_camera.json given as --camera this is (its key).
    #[arg(long)]
    image_id: Option<u32>,
    /// A BOP models folder with models_classes.json (default: the project's own models).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Write into the output although it holds files this run did not write: files of the
    /// same name are replaced, nothing else is touched (without it, a folder that is not
    /// empty, or an existing file, is refused).
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    fit: FitArgs,
}

#[derive(clap::Args)]
struct EvalArgs {
    /// The BOP-format dataset: test/<scene>/{rgb,depth}/, scene_camera.json,
    /// scene_gt.json, narrative.acdl; models/; optionally conditions.json.
    dataset: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Write into the output although it holds files this run did not write: files of the
    /// same name are replaced, nothing else is touched (without it, a folder that is not
    /// empty, or an existing file, is refused).
    #[arg(long)]
    force: bool,
    /// A BOP models folder with models_classes.json (default: the dataset's models/ when
    /// it has one, else the project's own models).
    #[arg(long)]
    models: Option<PathBuf>,
    /// What to find where a scene has no narrative.acdl, in BOP's test_targets_bop19.json
    /// form (scene_id, im_id, obj_id, inst_count per entry), instead of the dataset's own
    /// test_targets_bop19.json.
    #[arg(long, value_name = "FILE")]
    targets: Option<PathBuf>,
    /// Only the first N images of each scene (1 to 100000).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100000))]
    images_per_scene: Option<usize>,
    #[command(flatten)]
    fit: FitArgs,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Render and score K pose hypotheses of one node against the geometry-only
    /// observation of the scene through its first camera; hypothesis 0 is the true pose,
    /// the others within --max-translation and --max-rotation of it.
    Hypotheses(HypothesesArgs),
}

#[derive(clap::Args)]
struct HypothesesArgs {
    /// The glTF 2.0 file (.gltf or .glb); its first camera observes.
    scene: PathBuf,
    /// Name of the node whose pose the hypotheses perturb, with every node below it (a
    /// group node moves its meshes rigidly).
    #[arg(long)]
    node: String,
    /// K, hypotheses rendered and scored in one submission (1 to 16777216, and no more
    /// than fit in --max-memory-mib).
    #[arg(long, default_value_t = 256, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=naivphys::render::hypothesis_bench::MAX_BENCH_K as u64))]
    k: usize,
    /// The most memory the bench may plan to use, MiB (default: half the host memory
    /// available for a CPU adapter such as lavapipe, 8 GiB for a GPU).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1 << 30))]
    max_memory_mib: Option<u64>,
    /// Image width in pixels (1 to 16384).
    #[arg(long, default_value_t = 160, value_parser = clap::value_parser!(u32).range(1..=16384))]
    width: u32,
    /// Image height in pixels (1 to 16384).
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u32).range(1..=16384))]
    height: u32,
    /// Render only the region of interest: the projected bounds of the moved node in
    /// every hypothesis, plus a margin.
    #[arg(long)]
    roi: bool,
    /// Seed of the perturbations: the same seed gives the same hypotheses.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Largest translation of a hypothesis, metres.
    #[arg(long, default_value_t = 0.02)]
    max_translation: f32,
    /// Largest rotation of a hypothesis, degrees.
    #[arg(long, default_value_t = 10.0)]
    max_rotation: f32,
    /// Timed repetitions; the median is reported (1 to 1000).
    #[arg(long, default_value_t = 5, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=naivphys::render::hypothesis_bench::MAX_BENCH_REPEATS as u64))]
    repeats: usize,
    /// How hypotheses are rendered: raster (the device's rasteriser, into an atlas),
    /// walk (each pixel walks the node's BVH) or splat (each triangle runs the rays of
    /// the pixels it covers); all give the ray tracer's first hits.
    #[arg(long, value_enum, default_value_t = MethodArg::Raster)]
    method: MethodArg,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn bench_hypotheses_command(a: HypothesesArgs) -> Result<(), Failure> {
    use naivphys::render::hypothesis_bench::{HypothesisBenchParams, run_hypothesis_bench};
    let finite_positive = |v: f32, what: &str| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(Failure::from(format!(
                "{what} must be a finite number >= 0, got {v}"
            )))
        }
    };
    finite_positive(a.max_translation, "--max-translation")?;
    finite_positive(a.max_rotation, "--max-rotation")?;
    if a.width == 0 || a.height == 0 {
        return Err("--width and --height must be at least 1".into());
    }
    let scene = load_gltf(&a.scene)?;
    let subtree = naivphys::scene::nodes_under(&a.scene, &a.node)?;
    let gpu = GpuContext::new()?;
    let report = run_hypothesis_bench(
        &gpu,
        &scene,
        &HypothesisBenchParams {
            node: a.node,
            subtree,
            k: a.k,
            width: a.width,
            height: a.height,
            roi: a.roi,
            seed: a.seed,
            max_translation: a.max_translation,
            max_rotation_deg: a.max_rotation,
            repeats: a.repeats,
            method: a.method.into(),
            max_memory_bytes: a.max_memory_mib.map(|m| m << 20),
        },
    )
    .map_err(|e| format!("{}: {e}", a.scene.display()))?;
    if a.json {
        say!("{}", report.to_json());
    } else {
        say_part!("{}", report.to_text());
    }
    Ok(())
}

#[derive(Subcommand)]
enum SensorCommand {
    /// What a Kinect-class depth camera reports for a rendered view: reads an EXR with
    /// channels Z (camera depth of the first surface, m, 0 = nothing), B (depth of the
    /// first opaque surface), T (1 where the first surface is transparent) and C (|cos|
    /// of the incidence angle); writes a BOP depth PNG (16 bit, mm / depth scale, 0 = no
    /// return) with range-dependent noise, holes at grazing angles and depth edges, and
    /// glass either missing or showing what is behind it.
    Depth {
        /// The view's geometry (EXR).
        #[arg(long)]
        input: PathBuf,
        /// The depth image to write (PNG).
        #[arg(long)]
        out: PathBuf,
        /// Write into the output although it holds files this run did not write: files of the
        /// same name are replaced, nothing else is touched (without it, a folder that is not
        /// empty, or an existing file, is refused).
        #[arg(long)]
        force: bool,
        /// Seed of the noise: the same seed gives the same image.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Millimetres per unit of the PNG (BOP's depth_scale).
        #[arg(long, default_value_t = 1.0)]
        depth_scale: f64,
    },
}

#[derive(Subcommand)]
enum ModelsCommand {
    /// Write one model per movable class of K with a shape family and a size range (the
    /// middle of the range): obj_NNNNNN.ply in millimetres (+Y up, resting on y = 0),
    /// models_info.json (diameter, box, symmetries found on the mesh) and
    /// models_classes.json (obj_id to class, IRI, material, colour).
    Export {
        /// Output folder (a BOP models folder).
        dir: PathBuf,
        /// Write into the output although it holds files this run did not write: files of the
        /// same name are replaced, nothing else is touched (without it, a folder that is not
        /// empty, or an existing file, is refused).
        #[arg(long)]
        force: bool,
        /// The world ontology K.
        #[arg(long, long_help = ONTOLOGY_HELP)]
        ontology: Option<PathBuf>,
    },
    /// Re-express a BOP dataset with its models in another frame: every model turned by
    /// --turn (vertices, box, symmetries) and every ground-truth pose with it, so the
    /// images stay true; images, cameras and narratives are copied.
    Reframe {
        /// The BOP dataset's folder (models/, test/).
        dataset: PathBuf,
        /// Output folder (the reframed dataset).
        #[arg(long)]
        out: PathBuf,
        /// The turn from the old model frame to the new, an axis and degrees: x90 turns
        /// +Y up into BOP's usual +Z up.
        #[arg(long, default_value = "x90")]
        turn: String,
        /// Drop every "iri" of models_classes.json: classes by their labels only.
        #[arg(long)]
        labels_only: bool,
        /// Write into the output although it holds files this run did not write: files of the
        /// same name are replaced, nothing else is touched.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Subcommand)]
enum ScenesCommand {
    /// Write the embedded scenes as glTF files, generated from the shape library.
    Generate {
        /// Output folder.
        #[arg(long, default_value = "scenes")]
        out: PathBuf,
        /// Write into the output although it holds files this run did not write: files of the
        /// same name are replaced, nothing else is touched (without it, a folder that is not
        /// empty, or an existing file, is refused).
        #[arg(long)]
        force: bool,
    },
}

#[derive(clap::Args)]
struct NarrativeInput {
    /// A narrative file (time steps separated by lines `---`); `-` reads standard input.
    file: Option<PathBuf>,
    /// The narrative as text instead of a file.
    #[arg(long, conflicts_with = "file")]
    text: Option<String>,
    /// The world ontology K (its labels are the vocabulary).
    #[arg(long, long_help = ONTOLOGY_HELP)]
    ontology: Option<PathBuf>,
}

impl NarrativeInput {
    /// (name for messages, text).
    fn read(&self) -> Result<(String, String), Failure> {
        read_narrative(&self.text, &self.file)
    }
}

#[derive(clap::Args)]
struct ParseArgs {
    #[command(flatten)]
    input: NarrativeInput,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct UnderstandArgs {
    #[command(flatten)]
    input: NarrativeInput,
    /// M, scene graphs sampled per step (1 to 1000).
    #[arg(long, default_value_t = 4, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1000))]
    samples: usize,
    /// p, samples per uncertain continuous element (sizes, masses, degrees; 1 to 16).
    #[arg(long, default_value_t = 2, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=16))]
    p: usize,
    /// MaxIter, bound on the repetitions of the passes (1 to 10000).
    #[arg(long, default_value_t = 20, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=10000))]
    max_iter: usize,
    /// Leaves of a step's sampling tree beyond which the passes draw one branch instead
    /// of expanding all (1 to 4096).
    #[arg(long, default_value_t = 256, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=4096))]
    max_graphs: usize,
    /// Statements a step's graphs hold (its own and every earlier step's) up to which it
    /// may expand --max-graphs leaves; beyond, proportionally fewer (max-graphs x this /
    /// the statements held, at least one), so that a step's work stays bounded (1 to
    /// 100000000).
    #[arg(long, default_value_t = naivphys::context::FULL_TREE_STATEMENTS, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000_000))]
    full_tree_statements: usize,
    /// Graphs carried from one step to the next, drawn from the step's leaves by
    /// systematic resampling (1 to 4096; no more than the step's leaf cap): a long
    /// narrative keeps a belief of this size.
    #[arg(long, default_value_t = 32, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=4096))]
    carried: usize,
    /// Seed of every random draw: the same seed gives the same output.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Drop implausible, absurd and contradictory statements and say so.
    #[arg(long)]
    autocorrect: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Give every step's graphs their whole explanation. Without it only the last step
    /// does, and earlier steps show the lines they added (a long narrative's output
    /// then grows with its steps, not with their square).
    #[arg(long)]
    full_history: bool,
}

#[derive(clap::Args)]
struct ParticleArgs {
    /// The narrative (its last time step is imagined) and K.
    #[command(flatten)]
    input: NarrativeInput,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Write into the output although it holds files this run did not write: files of the
    /// same name are replaced, nothing else is touched (without it, a folder that is not
    /// empty, or an existing file, is refused).
    #[arg(long)]
    force: bool,
    /// K, particles (one scene graph sampled per particle; 1 to 4096).
    #[arg(long, default_value_t = 8, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=4096))]
    particles: usize,
    /// Seed of every draw (graphs, poses, physical parameters).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    size: ViewSize,
    /// Samples per pixel (a square) (a square, up to 1024).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    spp: u32,
    /// Skip rendering (no GPU or Vulkan driver needed).
    #[arg(long)]
    no_render: bool,
}

#[derive(clap::Args)]
struct AnticipateArgs {
    #[command(flatten)]
    particles: ParticleArgs,
    /// Seconds to simulate after the scene has settled (more than 0, at most 600).
    #[arg(long, default_value_t = 2.0, value_parser = parse_horizon)]
    horizon: f32,
    /// The robot's program, e.g. "tilt bowl_1 70 for 1 s; wait 1"; default: what the
    /// narrative's events imply (an observation is a look-at).
    #[arg(long)]
    action: Option<String>,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// The glTF 2.0 file (.gltf or .glb).
    scene: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Write into the output although it holds files this run did not write: files of the
    /// same name are replaced, nothing else is touched (without it, a folder that is not
    /// empty, or an existing file, is refused).
    #[arg(long)]
    force: bool,
    /// Camera name; default: the scene's first camera.
    #[arg(long)]
    camera: Option<String>,
    #[command(flatten)]
    size: ViewSize,
    /// Samples per pixel: n x n stratum centres (1 = pixel centre) (a square, up to 1024).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    spp: u32,
    /// Shading of opaque surfaces.
    #[arg(long, value_enum, default_value = "unlit")]
    shading: ShadingArg,
    /// Background radiance as R,G,B (linear).
    #[arg(long, default_value = "0,0,0", value_parser = parse_rgb)]
    background: Vec3,
    /// Longest chain of specular bounces.
    #[arg(long, default_value_t = 32)]
    max_bounces: u32,
}

fn parse_horizon(s: &str) -> Result<f32, String> {
    let h: f32 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a number of seconds"))?;
    if h.is_finite() && h > 0.0 && h <= 600.0 {
        Ok(h)
    } else {
        Err(format!("{s} s is not in (0, 600] seconds"))
    }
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
        if !v[i].is_finite() || v[i] < 0.0 {
            return Err(format!(
                "'{p}' is not a radiance: expected a finite number >= 0 (in '{s}')"
            ));
        }
    }
    Ok(Vec3::from(v))
}

fn read_narrative(
    text: &Option<String>,
    file: &Option<PathBuf>,
) -> Result<(String, String), Failure> {
    Ok(match (text, file) {
        (Some(t), _) => ("--text".to_string(), t.clone()),
        (None, Some(f)) if f.as_os_str() == "-" => {
            let mut bytes = Vec::new();
            std::io::Read::read_to_end(&mut std::io::stdin(), &mut bytes)
                .map_err(|e| format!("cannot read standard input: {e}"))?;
            (
                "<stdin>".to_string(),
                naivphys::io::utf8_text("<stdin>", bytes)?,
            )
        }
        (None, Some(f)) => {
            let bytes =
                std::fs::read(f).map_err(|e| format!("cannot read {}: {e}", f.display()))?;
            let name = f.display().to_string();
            (name.clone(), naivphys::io::utf8_text(&name, bytes)?)
        }
        (None, None) => {
            return Err("give a narrative file, `-` for standard input, or --text \"...\"".into());
        }
    })
}

fn understand_command(a: UnderstandArgs) -> Result<(), Failure> {
    use naivphys::context::output::{OutputOptions, write_understanding};
    use naivphys::context::{UnderstandingParams, understand_context};
    let (name, text) = a.input.read()?;
    if a.samples == 0 || a.p == 0 || a.max_iter == 0 {
        return Err("--samples, --p and --max-iter must be at least 1".into());
    }
    let k = load_ontology(a.input.ontology.as_deref())?;
    let params = UnderstandingParams {
        samples: a.samples,
        p: a.p,
        max_iter: a.max_iter,
        seed: a.seed,
        autocorrect: a.autocorrect,
        max_graphs: a.max_graphs,
        full_tree_statements: a.full_tree_statements,
        carried: a.carried,
    };
    let cu = match understand_context(&text, &k, params) {
        Ok(cu) => cu,
        Err(diagnostics) => {
            for d in &diagnostics {
                eprintln!("{name}: {d}");
            }
            return Err(Failure::from(format!(
                "{} error(s) in the narrative",
                diagnostics.len()
            )));
        }
    };
    let options = OutputOptions {
        json: a.json,
        full_history: a.full_history,
    };
    write_understanding(&cu, options, |piece| {
        say_part!("{piece}");
        Ok::<(), Failure>(())
    })
}

fn imagine_command(
    a: &ParticleArgs,
    anticipate: Option<(f32, Option<&str>)>,
) -> Result<(), Failure> {
    use naivphys::emulator::imagine::{
        AnticipationRequest, imagine_particles_for, write_imagination,
    };
    let (name, text) = a.input.read()?;
    let settings = RenderSettings {
        width: a.size.width,
        height: a.size.height,
        spp: a.spp,
        shading: Shading::Lambert,
        background: Vec3::new(0.3, 0.4, 0.5),
        ..Default::default()
    };
    settings.spp_side()?;
    let request = anticipate.map(|(horizon_s, program)| AnticipationRequest {
        horizon_s,
        program: program.map(str::to_string),
    });
    if let Some(p) = request.as_ref().and_then(|r| r.program.as_deref()) {
        // A bad program is refused before K is read and anything is imagined.
        naivphys::imagination::actions::parse_program(p)?;
    }
    let k = load_ontology(a.input.ontology.as_deref())?;
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let report = imagine_particles_for(
        &name,
        &text,
        &k,
        a.particles,
        a.seed,
        request.as_ref(),
        &|m| bar.set_message(m),
    );
    bar.finish_and_clear();
    let report = report?;
    for x in &report.anticipations {
        say!("{}", x.sentence());
    }
    let file = if anticipate.is_some() {
        "events.json"
    } else {
        "particles.json"
    };
    let mut policy = naivphys::io::OutputPolicy::out(a.force);
    if let Some(o) = &a.input.ontology {
        policy = policy.input("--ontology", o);
    }
    if let Some(f) = a.input.file.as_deref().filter(|f| f.as_os_str() != "-") {
        policy = policy.input("FILE", f);
    }
    write_imagination(
        &report,
        &a.out,
        &policy,
        file,
        (!a.no_render).then_some(&settings),
    )?;
    say!(
        "{} particles: {}",
        report.particles.len(),
        a.out.join("particles").display()
    );
    if !a.no_render {
        say!("views and belief view: {}", a.out.display());
    }
    Ok(())
}

fn parse_command(a: ParseArgs) -> Result<(), Failure> {
    let (name, text) = a.input.read()?;
    let k = load_ontology(a.input.ontology.as_deref())?;
    let vocabulary = naivphys::narrative::Vocabulary::from_ontology(&k);
    let parsed = naivphys::narrative::parse_steps(&text, &vocabulary);
    let (statements, diagnostics) = (&parsed.statements, &parsed.diagnostics);
    if a.json {
        say!("{}", serde_json::to_string_pretty(&parsed.to_json())?);
    } else {
        for (t, s) in statements {
            say!(
                "{}{}",
                if *t > 0 {
                    format!("[t = {t}] ")
                } else {
                    String::new()
                },
                s.text
            );
            for (a, b, c) in s.triples() {
                say!("  ({a}, {b}, {c})");
            }
        }
        for d in diagnostics {
            eprintln!("{name}: {d}");
        }
    }
    if diagnostics.is_empty() {
        Ok(())
    } else {
        Err(Failure::from(format!(
            "{} error(s) in the narrative",
            diagnostics.len()
        )))
    }
}

fn models_command(command: ModelsCommand) -> Result<(), Failure> {
    match command {
        ModelsCommand::Export {
            dir,
            force,
            ontology,
        } => models_export_command(&dir, force, ontology.as_deref()),
        ModelsCommand::Reframe {
            dataset,
            out,
            turn,
            labels_only,
            force,
        } => {
            use naivphys::perception::reframe::{Reframing, parse_turn, reframe_dataset};
            let how = Reframing {
                turn: parse_turn(&turn)?,
                labels_only,
            };
            let policy = naivphys::io::OutputPolicy::out(force)
                .named("--out")
                .input("DATASET", &dataset);
            naivphys::io::write_folder::<_, Failure>(&out, &policy, |staged| {
                Ok(reframe_dataset(&dataset, staged, &how)?)
            })?;
            println!("wrote {} (models turned by {turn})", out.display());
            Ok(())
        }
    }
}

fn models_export_command(dir: &Path, force: bool, ontology: Option<&Path>) -> Result<(), Failure> {
    let k = naivphys::ontology::WorldOntology::load_or_default(ontology)?;
    let models =
        naivphys::perception::models::project_models(&naivphys::context::Knowledge::new(&k));
    let mut policy = naivphys::io::OutputPolicy::out(force).named("DIR");
    if let Some(o) = ontology {
        policy = policy.input("--ontology", o);
    }
    let written = naivphys::io::write_folder::<_, Failure>(dir, &policy, |staged| {
        Ok(naivphys::perception::models::export_models(
            &models, staged,
        )?)
    })?;
    for m in &models {
        say!(
            "obj {:>2}: {} ({} vertices, diameter {:.1} mm{})",
            m.obj_id,
            m.label,
            m.mesh.positions.len(),
            m.info.diameter,
            if m.info.symmetries.continuous.is_empty() {
                ""
            } else {
                ", symmetric about its axis"
            }
        );
    }
    say!("wrote {} files to {}", written.len(), dir.display());
    Ok(())
}

fn perceive_command(a: PerceiveArgs) -> Result<(), Failure> {
    use naivphys::perception::commands::{PerceiveInput, perceive_command};
    let bytes = std::fs::read(&a.narrative)
        .map_err(|e| format!("cannot read {}: {e}", a.narrative.display()))?;
    let text = naivphys::io::utf8_text(&a.narrative.display().to_string(), bytes)?;
    let k = load_ontology(a.fit.ontology.as_deref())?;
    let gpu = GpuContext::new()?;
    let name = a.narrative.display().to_string();
    let bar = indicatif::ProgressBar::new_spinner().with_message("perceiving");
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let md = gpu.catching_errors::<_, Failure>("perceive the image", || {
        Ok(perceive_command(
            &gpu,
            &k,
            &PerceiveInput {
                narrative: (&name, &text),
                rgb: &a.rgb,
                depth: a.depth.as_deref(),
                camera: &a.camera,
                image_id: a.image_id,
                models: a.models.as_deref(),
                out: &a.out,
                force: a.force,
                max_model_triangles: a.fit.max_model_triangles,
            },
            &a.fit.params(&gpu),
        )?)
    });
    bar.finish_and_clear();
    let md = md?;
    say_part!("{md}");
    Ok(())
}

fn eval_command(a: EvalArgs) -> Result<(), Failure> {
    let k = load_ontology(a.fit.ontology.as_deref())?;
    let gpu = GpuContext::new()?;
    let s = gpu.catching_errors::<_, Failure>("perceive the dataset's images", || {
        Ok(naivphys::perception::commands::eval_command(
            &gpu,
            &k,
            &naivphys::perception::commands::EvalInput {
                dataset: &a.dataset,
                models: a.models.as_deref(),
                targets: a.targets.as_deref(),
                out: &a.out,
                images_per_scene: a.images_per_scene,
                force: a.force,
                max_model_triangles: a.fit.max_model_triangles,
            },
            &a.fit.params(&gpu),
        )?)
    })?;
    say!(
        "{} images, {:.2} s per image\ncondition        AR     VSD    MSSD   MSPD   recognition",
        s.images,
        s.seconds_per_image
    );
    for (c, r) in
        std::iter::once(("overall".to_string(), s.overall.clone())).chain(s.by_condition.clone())
    {
        say!(
            "{c:<16} {:.3}  {:.3}  {:.3}  {:.3}  {:.3}",
            r.ar,
            r.ar_vsd,
            r.ar_mssd,
            r.ar_mspd,
            r.recognition
        );
    }
    say!("metrics, results and report: {}", a.out.display());
    Ok(())
}

fn render_command(a: RenderArgs) -> Result<(), Failure> {
    let settings = RenderSettings {
        width: a.size.width,
        height: a.size.height,
        spp: a.spp,
        max_bounces: a.max_bounces,
        shading: a.shading.into(),
        background: a.background,
        ..Default::default()
    };
    settings.spp_side()?;
    let gpu = GpuContext::new()?;
    let policy = naivphys::io::OutputPolicy::out(a.force).input("SCENE", &a.scene);
    naivphys::io::write_folder::<_, Failure>(&a.out, &policy, |out| {
        gpu.catching_errors("render the scene", || {
            Ok(naivphys::render::render_gltf_file(
                &gpu,
                &a.scene,
                out,
                a.camera.as_deref(),
                &settings,
            )?)
        })
    })?;
    say!("wrote {} (adapter: {})", a.out.display(), gpu.describe());
    Ok(())
}

fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Parse(a) => parse_command(a),
        Command::Understand(a) => understand_command(a),
        Command::Imagine(a) => imagine_command(&a, None),
        Command::Anticipate(a) => {
            imagine_command(&a.particles, Some((a.horizon, a.action.as_deref())))
        }
        Command::Render(a) => render_command(a),
        Command::Bench {
            command: BenchCommand::Hypotheses(a),
        } => bench_hypotheses_command(a),
        Command::Perceive(a) => perceive_command(a),
        Command::Eval(a) => eval_command(a),
        Command::Sensor {
            command:
                SensorCommand::Depth {
                    input,
                    out,
                    force,
                    seed,
                    depth_scale,
                },
        } => Ok(naivphys::perception::sensor::observe_exr(
            &Default::default(),
            &input,
            (
                &out,
                &naivphys::io::OutputPolicy::out(force).input("--input", &input),
            ),
            seed,
            depth_scale,
        )?),
        Command::Models { command } => models_command(command),
        Command::Scenes {
            command: ScenesCommand::Generate { out, force },
        } => {
            let written = naivphys::io::write_folder::<_, Failure>(
                &out,
                &naivphys::io::OutputPolicy::out(force),
                |staged| Ok(demo_scenes::generate(staged)?),
            )?;
            for p in written {
                say!(
                    "wrote {}",
                    out.join(p.file_name().unwrap_or_default()).display()
                );
            }
            Ok(())
        }
        Command::Demo(a) => demo_command(a),
    }
}

fn demo_command(a: DemoArgs) -> Result<(), Failure> {
    use naivphys::emulator::{demo, report};
    let k = load_ontology(a.fit.ontology.as_deref())?;
    naivphys::render::RenderSettings {
        spp: a.spp,
        ..Default::default()
    }
    .spp_side()?;
    let gpu = GpuContext::new()?;
    let config = demo::DemoConfig {
        particles: a.particles,
        width: a.width,
        height: a.height,
        spp: a.spp,
        seed: a.fit.seed,
        fit: a.fit.params(&gpu),
    };
    let bar = indicatif::ProgressBar::new_spinner();
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let mut policy = naivphys::io::OutputPolicy::out(a.force);
    if let Some(o) = &a.fit.ontology {
        policy = policy.input("--ontology", o);
    }
    let run = naivphys::io::write_folder::<_, Failure>(&a.out, &policy, |staged| {
        gpu.catching_errors("run the demo", || {
            let run = demo::run_demo(&gpu, &k, &config, staged, &|what| {
                bar.set_message(what.to_string())
            })?;
            report::write_report(&run, staged)?;
            Ok(run)
        })
    })?;
    bar.finish_and_clear();
    say_part!("{}", report::summary_text(&run));
    say!("report: {}", a.out.join("report.html").display());
    Ok(())
}

/// Mesa prints "XDG_RUNTIME_DIR is invalid or not set" on every GPU command of a machine
/// without a login session, which a user reads as a failure: give it a private folder.
fn ensure_runtime_dir() {
    let valid = std::env::var_os("XDG_RUNTIME_DIR")
        .map(std::path::PathBuf::from)
        .is_some_and(|d| d.is_dir());
    if valid {
        return;
    }
    use std::os::unix::fs::MetadataExt;
    let user = std::fs::metadata("/proc/self")
        .map(|m| m.uid())
        .unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("naivphys-runtime-{user}"));
    let made = std::fs::create_dir_all(&dir).is_ok() && {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
    };
    if made {
        // SAFETY: called first thing in main, before any other thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}

/// The command line's names for [`Shading`] (the library stays free of clap).
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ShadingArg {
    /// An opaque surface emits its base colour (matches Mitsuba area emitters).
    Unlit,
    /// One directional light with hard shadows, plus ambient.
    Lambert,
}

impl From<ShadingArg> for Shading {
    fn from(s: ShadingArg) -> Shading {
        match s {
            ShadingArg::Unlit => Shading::Unlit,
            ShadingArg::Lambert => Shading::Lambert,
        }
    }
}

/// `--ontology`'s help: where K is read from when it is not given.
/// The size of the images a command renders.
#[derive(clap::Args)]
struct ViewSize {
    /// Image width in pixels (1 to 16384).
    #[arg(long, default_value_t = 320, value_parser = clap::value_parser!(u32).range(1..=16384))]
    width: u32,
    /// Image height in pixels (1 to 16384).
    #[arg(long, default_value_t = 240, value_parser = clap::value_parser!(u32).range(1..=16384))]
    height: u32,
}

/// K from `--ontology`, else the project's.
fn load_ontology(path: Option<&Path>) -> Result<naivphys::ontology::WorldOntology, Failure> {
    Ok(naivphys::ontology::WorldOntology::load_or_default(path)?)
}

/// `--rests`: where the models' ways of resting come from.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum RestsArg {
    FromMesh,
    ModelUp,
}

impl From<RestsArg> for naivphys::perception::fit::Rests {
    fn from(r: RestsArg) -> Self {
        match r {
            RestsArg::FromMesh => naivphys::perception::fit::Rests::FromMesh,
            RestsArg::ModelUp => naivphys::perception::fit::Rests::ModelUp,
        }
    }
}

/// `--scoring`: which evidence the fit scores.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum ScoringArg {
    /// The sensor's depth mixture and colour figure-ground.
    Full,
    /// Depth agreement alone (the ablation).
    DepthOnly,
}

impl From<ScoringArg> for naivphys::perception::fit::Scoring {
    fn from(s: ScoringArg) -> Self {
        match s {
            ScoringArg::Full => Self::Full,
            ScoringArg::DepthOnly => Self::DepthOnly,
        }
    }
}

/// `--method`: how the hypothesis stage renders.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum MethodArg {
    /// The device's rasteriser, into an atlas.
    Raster,
    /// Each pixel walks the node's BVH.
    Walk,
    /// Each triangle runs the rays of the pixels it covers.
    Splat,
}

impl From<MethodArg> for naivphys::render::hypotheses::HypothesisRender {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Raster => Self::Raster,
            MethodArg::Walk => Self::Walk,
            MethodArg::Splat => Self::Splat,
        }
    }
}

const ONTOLOGY_HELP: &str = "The world ontology K (OWL 2 functional syntax or RDF/XML; its imports are found through a catalog-v001.xml beside it). Default: ontology/naivphys.ofn under the working directory when it exists, else the project's K built into the binary";

/// What a command reports when it fails: any of the library's errors, or a message.
type Failure = Box<dyn std::error::Error>;

fn main() -> ExitCode {
    ensure_runtime_dir();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
