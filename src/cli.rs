//! The command-line interface.
//!
//! Exit codes: 0 success; 1 internal failure; 2 bad input (usage, configuration or data).

use crate::config::ConfigError;
use crate::graph::{self, RunOptions, Status};
use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// mochi: clean multi-person object-handling motion with synthesized hands.
#[derive(Parser, Debug)]
#[command(name = "mochi", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a pipeline, re-using cached results.
    Run(RunArgs),
    /// Inspect or clean the cache.
    Cache {
        #[command(subcommand)]
        command: crate::cli_cache::CacheCommand,
        /// The cache folder.
        #[arg(long, global = true, default_value = "cache", env = "MOCHI_CACHE")]
        cache: PathBuf,
    },
    /// Run a benchmark and print medians.
    Bench(crate::bench::BenchArgs),
    /// Build the bundled assets from the open data (see assets/README.md).
    Assets {
        #[command(subcommand)]
        command: AssetsCommand,
    },
    /// Train or evaluate the motion prior.
    Prior {
        #[command(subcommand)]
        command: crate::cli_prior::PriorCommand,
    },
    /// List the registered steps.
    Steps,
    /// Render a contact sheet (PNG): one row per scene, frames × front and top views.
    Plot {
        /// Scene manifests, one row each.
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
        /// The PNG to write.
        #[arg(long, default_value = "sheet.png")]
        out: PathBuf,
        /// Frames per view.
        #[arg(long, default_value_t = 6)]
        frames: usize,
        /// Row titles, comma-separated (default: the scenes' folder names).
        #[arg(long, value_delimiter = ',')]
        titles: Vec<String>,
    },
    /// Render optimised grasps (PNG): one row per grasp, the object and the posed hand from
    /// three directions.
    PlotGrasps {
        /// `grasps.json` files written by the `grasp` step.
        #[arg(required = true)]
        grasps: Vec<PathBuf>,
        /// The object of each file (one for all, or one per file): a mesh file, or a scene
        /// manifest (`.toml`) whose object mesh is used as is (a composed scene may have turned
        /// the file's mesh).
        #[arg(long, required = true)]
        mesh: Vec<PathBuf>,
        /// Scale applied to the meshes.
        #[arg(long, default_value_t = 1.0)]
        mesh_scale: f32,
        /// A label per file, comma-separated (default: the file's folder name).
        #[arg(long, value_delimiter = ',')]
        labels: Vec<String>,
        /// Grasps drawn per file (the first ones).
        #[arg(long, default_value_t = 2)]
        per_file: usize,
        /// Pixels per view.
        #[arg(long, default_value_t = 260)]
        cell: u32,
        /// The PNG to write.
        #[arg(long, default_value = "grasps.png")]
        out: PathBuf,
    },
    /// Compose a ground-truth scene from clips (the `compose` step, outside a pipeline).
    Compose {
        /// The first clip, `.npy` `(T,22,3)`.
        #[arg(long)]
        clip_a: PathBuf,
        /// The second clip (handover).
        #[arg(long)]
        clip_b: Option<PathBuf>,
        /// The object mesh (OBJ, PLY, STL, glTF/GLB).
        #[arg(long)]
        mesh: PathBuf,
        /// `side-by-side`, `front-back`, `handover` or `group`.
        #[arg(long, default_value = "side-by-side")]
        layout: String,
        /// Persons of a group (3 or 4).
        #[arg(long, default_value_t = 4)]
        persons: usize,
        /// Frame rate of the clips.
        #[arg(long, default_value_t = 30.0)]
        fps: f64,
        /// Seed of the grasp jitter.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder (scene manifest, arrays, mesh, `contact.json`).
        #[arg(long, default_value = "out/composed")]
        out: PathBuf,
    },
    /// Export a scene as an animated glTF binary (`.glb`): skeletons, object, motion.
    Glb {
        /// The scene manifest.
        scene: PathBuf,
        /// The `.glb` to write.
        #[arg(long, default_value = "scene.glb")]
        out: PathBuf,
    },
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// The pipeline file.
    pipeline: PathBuf,
    /// The cache folder.
    #[arg(long, default_value = "cache", env = "MOCHI_CACHE")]
    cache: PathBuf,
    /// The output folder (default `out/<pipeline name>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print, for every node, whether it ran and which key part changed.
    #[arg(long)]
    explain: bool,
    /// Plan and look up only: run and write nothing.
    #[arg(long)]
    dry_run: bool,
    /// Worker threads (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Re-run the nodes of this step id or kind even if cached (repeatable).
    #[arg(long, value_name = "STEP")]
    force: Vec<String>,
    /// Write the execution log as JSON to this file.
    #[arg(long)]
    log: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
enum AssetsCommand {
    /// Build the demo scene (two persons carrying a box) from a CMU BVH clip.
    Demo {
        /// The CMU BVH clip (metre-scaled).
        #[arg(long, default_value = "../shared/data/cmu/bvh/scaled_131_01.bvh")]
        bvh: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "assets/demo")]
        out: PathBuf,
    },
    /// Convert every CMU expmap clip into the prior's training clips (`(T,22,3)` at 20 fps).
    PriorData {
        /// The CMU expmap archive (`skeleton_cmu38.json` beside it).
        #[arg(long, default_value = "../shared/data/cmu/cmu_mocap_expmap.tar.gz")]
        from: PathBuf,
        /// The folder of the CMU BVH trials added to it (box pick-ups, a sit-down); `none` for
        /// the archive alone.
        #[arg(long, default_value = "../shared/data/cmu/bvh_more")]
        bvh: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "assets/prior-data")]
        out: PathBuf,
    },
    /// Convert CMU expmap clips (from the tar.gz) into `(T,22,3)` arrays at 30 fps.
    Cmu {
        /// The CMU expmap archive.
        #[arg(long, default_value = "../shared/data/cmu/cmu_mocap_expmap.tar.gz")]
        tar: PathBuf,
        /// The 38-joint skeleton.
        #[arg(long, default_value = "../shared/data/cmu/skeleton_cmu38.json")]
        skeleton: PathBuf,
        /// Clip names (e.g. `train/walking_extra/walking_18`); default: the benchmark's set.
        #[arg(long = "clip")]
        clips: Vec<String>,
        /// Output folder.
        #[arg(long, default_value = "assets/cmu")]
        out: PathBuf,
    },
    /// Convert the MakeHuman CC0 hand (mesh, skeleton, weights) into the hand asset.
    Hand {
        /// The MakeHuman folder.
        #[arg(long, default_value = "../shared/data/makehuman")]
        from: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "assets/hand")]
        out: PathBuf,
    },
    /// Convert the CMU BVH clips 131_01 and 131_02 into `(T,22,3)` arrays.
    Clips {
        /// The folder of the metre-scaled BVH clips.
        #[arg(long, default_value = "../shared/data/cmu/bvh")]
        from: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "assets/clips")]
        out: PathBuf,
    },
    /// Convert the open objects (Poly Haven stool and table, YCB boxes) into canonical meshes.
    Objects {
        /// The open-data objects folder.
        #[arg(long, default_value = "../shared/data/objects")]
        from: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "assets/objects")]
        out: PathBuf,
    },
}

/// An error at the CLI edge with its exit code.
struct Failure {
    bad_input: bool,
    error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        let error: anyhow::Error = e.into();
        let bad_input = error.chain().any(|c| {
            c.downcast_ref::<ConfigError>().is_some()
                || c.downcast_ref::<crate::io::DataError>().is_some()
                || c.downcast_ref::<graph::EngineError>()
                    .is_some_and(graph::EngineError::is_bad_input)
        });
        Failure { bad_input, error }
    }
}

/// `--jobs` above this many threads per core is capped (a typo such as `--jobs 100000` would
/// otherwise start that many threads).
const MAX_JOBS_PER_CORE: usize = 4;

/// An error and its causes on one line, `a: b: c`, leaving out a cause whose text the line
/// already holds (errors that print their source inside their own message would otherwise
/// repeat it: "step `x` failed: bad mesh: bad mesh: bad mesh").
pub fn error_text(error: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in error.chain() {
        let t = cause.to_string();
        if text.contains(&t) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&t);
    }
    text
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("MOCHI_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", error_text(&f.error));
            ExitCode::from(if f.bad_input { 2 } else { 1 })
        }
    }
}

fn dispatch(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Run(args) => run(args),
        Command::Cache { command, cache } => {
            crate::cli_cache::run(command, &cache).map_err(Failure::from)
        }
        Command::Bench(args) => crate::bench::run(&args).map_err(Failure::from),
        Command::Prior { command } => crate::cli_prior::run(command).map_err(Failure::from),
        Command::Assets { command } => match command {
            AssetsCommand::Demo { bvh, out } => {
                print_written(crate::assets::build_demo(&bvh, &out)?)
            }
            AssetsCommand::Cmu {
                tar,
                skeleton,
                clips,
                out,
            } => {
                let names: Vec<&str> = if clips.is_empty() {
                    crate::assets::CMU_CLIPS.to_vec()
                } else {
                    clips.iter().map(String::as_str).collect()
                };
                print_written(crate::io::cmu::convert_clips(
                    &tar, &skeleton, &names, &out, 30.0,
                )?)
            }
            AssetsCommand::Hand { from, out } => {
                print_written(crate::hand::convert::convert_makehuman(&from, &out)?)
            }
            AssetsCommand::Clips { from, out } => {
                print_written(crate::assets::convert_bvh_clips(&from, &out)?)
            }
            AssetsCommand::Objects { from, out } => {
                print_written(crate::assets::convert_objects(&from, &out)?)
            }
            AssetsCommand::PriorData { from, bvh, out } => {
                let bvh = (bvh.as_os_str() != "none").then_some(bvh.as_path());
                print_written(crate::assets_prior::convert_prior_data(&from, bvh, &out)?)
            }
        },
        Command::Plot {
            scenes,
            out,
            frames,
            titles,
        } => {
            let loaded: Vec<crate::scene::Scene> = scenes
                .iter()
                .map(|p| crate::io::read_scene(p))
                .collect::<Result<_, _>>()?;
            let names: Vec<String> = scenes
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    titles.get(i).cloned().unwrap_or_else(|| {
                        p.parent()
                            .and_then(|d| d.file_name())
                            .map(|n| n.to_string_lossy().into_owned())
                            .unwrap_or_else(|| format!("scene {i}"))
                    })
                })
                .collect();
            let rows: Vec<crate::plot::SheetRow> = names
                .iter()
                .zip(&loaded)
                .map(|(n, s)| (n.as_str(), s, None))
                .collect();
            let opts = crate::plot::SheetOptions {
                frames,
                ..Default::default()
            };
            let image = crate::plot::render_contact_sheet(&rows, &opts);
            crate::plot::write_png(&out, &image)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::PlotGrasps {
            grasps,
            mesh,
            mesh_scale,
            labels,
            per_file,
            cell,
            out,
        } => Ok(crate::cli_plot::plot_grasps(&crate::cli_plot::GraspPlot {
            grasps: &grasps,
            meshes: &mesh,
            mesh_scale,
            labels: &labels,
            per_file,
            cell,
            out: &out,
        })?),
        Command::Compose {
            clip_a,
            clip_b,
            mesh,
            layout,
            persons,
            fps,
            seed,
            out,
        } => compose_cmd(&ComposeCmd {
            clip_a: &clip_a,
            clip_b: clip_b.as_deref(),
            mesh: &mesh,
            layout: &layout,
            persons,
            fps,
            seed,
            out: &out,
        }),
        Command::Glb { scene, out } => {
            let s = crate::io::read_scene(&scene)?;
            crate::io::glb_scene::write_scene_glb(&out, &s, &Default::default())?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Steps => {
            let reg = crate::steps::registry();
            for name in reg.names() {
                if let Some(s) = reg.get(name) {
                    let slots: Vec<&str> = s.slots().iter().map(|s| s.name).collect();
                    println!(
                        "{name:<12} v{:<3} inputs: {}",
                        s.version(),
                        slots.join(", ")
                    );
                }
            }
            Ok(())
        }
    }
}

/// The arguments of `mochi compose`.
struct ComposeCmd<'a> {
    clip_a: &'a Path,
    clip_b: Option<&'a Path>,
    mesh: &'a Path,
    layout: &'a str,
    persons: usize,
    fps: f64,
    seed: u64,
    out: &'a Path,
}

/// `mochi compose`: the `compose` step's own code on plain files, then its export.
fn compose_cmd(c: &ComposeCmd<'_>) -> Result<(), Failure> {
    let layout: crate::motion::compose::Layout =
        serde_json::from_value(serde_json::Value::String(c.layout.to_string())).map_err(|_| {
            Failure {
                bad_input: true,
                error: anyhow::anyhow!(
                    "unknown layout `{}`: use side-by-side, front-back, handover or group",
                    c.layout
                ),
            }
        })?;
    let params = crate::steps::compose::ComposeStepParams {
        persons: c.persons,
        clip_fps: c.fps,
        ..crate::steps::compose::ComposeStepParams::new(layout)
    };
    let gt =
        crate::steps::compose::compose_files(c.clip_a, c.clip_b, Some(c.mesh), &params, c.seed)
            .map_err(|e| Failure {
                bad_input: e.kind == graph::FailureKind::BadInput,
                error: anyhow::Error::from_boxed(e.source),
            })?;
    std::fs::create_dir_all(c.out)?;
    use crate::graph::Step;
    let files = crate::steps::compose::Compose::export(&gt, c.out)?;
    print_written(files)
}

fn print_written(files: Vec<PathBuf>) -> Result<(), Failure> {
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn run(args: RunArgs) -> Result<(), Failure> {
    let plan = crate::steps::load_plan(&args.pipeline)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&plan.config.name));
    let mut opts = RunOptions::new(&args.cache, &out);
    opts.jobs = args.jobs.map(|j| {
        let cap = MAX_JOBS_PER_CORE * std::thread::available_parallelism().map_or(1, |n| n.get());
        if j > cap {
            tracing::warn!("--jobs {j} is more than {MAX_JOBS_PER_CORE} per core; using {cap}");
        }
        j.clamp(1, cap)
    });
    for f in &args.force {
        if !plan
            .nodes
            .iter()
            .any(|n| &n.step_id == f || n.step.name() == f.as_str())
        {
            return Err(Failure {
                bad_input: true,
                error: anyhow::anyhow!(
                    "--force `{f}`: no step id or step kind of that name in `{}`",
                    args.pipeline.display()
                ),
            });
        }
    }
    opts.force = args.force.clone();
    opts.dry_run = args.dry_run;
    opts.progress = true;
    let report = match graph::run(&plan, &opts) {
        Ok(r) => r,
        Err(e) => {
            if let graph::EngineError::Step { log, .. } = &e
                && args.explain
            {
                print_log(log, true);
            }
            return Err(e.into());
        }
    };
    if let Some(path) = &args.log {
        let json = serde_json::to_vec_pretty(&report.log)?;
        std::fs::write(path, json).with_context(|| format!("writing `{}`", path.display()))?;
    }
    print_log(&report.log, args.explain);
    let count = |s: Status| report.log.events.iter().filter(|e| e.status == s).count();
    if args.dry_run {
        println!(
            "{}: {} nodes, {} would run, {} cached",
            plan.config.name,
            report.log.events.len(),
            count(Status::WouldRun),
            count(Status::WouldHit)
        );
    } else {
        println!(
            "{}: {} nodes, {} ran, {} cached, {:.2} s; {} files in `{}`",
            plan.config.name,
            report.log.events.len(),
            count(Status::Ran),
            count(Status::Hit),
            report.seconds,
            report.exported.len(),
            out.display()
        );
    }
    Ok(())
}

fn print_log(log: &graph::ExecLog, explain: bool) {
    if !explain {
        return;
    }
    for e in &log.events {
        let status = match e.status {
            Status::Hit => "cached",
            Status::Ran => "ran",
            Status::WouldHit => "would hit",
            Status::WouldRun => "would run",
            Status::Skipped => "skipped",
            Status::Failed => "failed",
        };
        let why: Vec<String> = e.reasons.iter().map(ToString::to_string).collect();
        if why.is_empty() {
            println!("{status:>9}  {}", e.node);
        } else {
            println!("{status:>9}  {}: {}", e.node, why.join("; "));
        }
    }
}
