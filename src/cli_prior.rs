//! `mochi prior …`: train and evaluate the motion prior (see [`crate::model::train`]).

use std::path::{Path, PathBuf};

use anyhow::Context;

use clap::Subcommand;

use crate::model::dataset::build_dataset;
use crate::model::train::{TrainOptions, train};
use crate::model::train_config::TrainConfig;

/// The `prior` subcommands.
#[derive(Subcommand, Debug)]
pub enum PriorCommand {
    /// Train the prior: data set, AdamW, EMA, loss log, checkpoints.
    Train {
        /// The training configuration.
        #[arg(long, default_value = "configs/prior-small.toml")]
        config: PathBuf,
        /// Output folder (checkpoint, loss log, final EMA weights).
        #[arg(long, default_value = "out/prior")]
        out: PathBuf,
        /// Continue from `OUT/checkpoint`.
        #[arg(long)]
        resume: bool,
        /// Stop after N steps in total (the learning-rate schedule follows the config).
        #[arg(long)]
        steps: Option<usize>,
        /// Override the config's data source.
        #[arg(long)]
        data: Option<PathBuf>,
    },
    /// Evaluate a prior: unconditional samples vs held-out CMU windows vs a random model.
    Eval {
        /// The weights (`.mpw`); `stats.json` is read from the same folder.
        #[arg(long, default_value = crate::model::weights::DEFAULT_PRIOR_PATH)]
        weights: PathBuf,
        /// The training configuration (data source and windows).
        #[arg(long, default_value = "configs/prior-small.toml")]
        config: PathBuf,
        /// Override the config's data source.
        #[arg(long)]
        data: Option<PathBuf>,
        /// Folder for `eval.md|csv|json` and `speed_histograms.md|csv`.
        #[arg(long, default_value = "out/prior-eval")]
        out: PathBuf,
        /// Contact sheet of the first samples (PNG).
        #[arg(long)]
        sheet: Option<PathBuf>,
        /// Unconditional samples per model.
        #[arg(long, default_value_t = 8)]
        samples: usize,
        /// DDIM steps.
        #[arg(long, default_value_t = 50)]
        ddim_steps: usize,
        /// Seed of the sample noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

/// Run a `prior` subcommand.
pub fn run(command: PriorCommand) -> anyhow::Result<()> {
    match command {
        PriorCommand::Train {
            config,
            out,
            resume,
            steps,
            data,
        } => {
            let mut cfg = TrainConfig::load(&config)?;
            if let Some(d) = data {
                cfg.source = d;
            }
            let t0 = std::time::Instant::now();
            let ds = build_dataset(&cfg.source, &cfg.dataset)?;
            eprintln!(
                "data: {} ({:.1} s); {} skipped",
                ds.summary(),
                t0.elapsed().as_secs_f64(),
                ds.skipped.len()
            );
            let opts = TrainOptions {
                out: out.clone(),
                resume,
                stop_at: steps,
                progress: true,
            };
            let summary = train(&cfg, &ds, &opts)?;
            crate::model::loss_plot::write_loss_plot(&out.join("loss.csv"), &out.join("loss.png"))?;
            println!(
                "trained {} steps ({} parameters) in {:.0} s, median {:.3} s/step, final loss {:.4}; \
                 weights {}",
                summary.steps,
                summary.num_params,
                summary.seconds,
                summary.median_s_per_step,
                summary.final_loss,
                out.join("prior.mpw").display()
            );
            Ok(())
        }
        PriorCommand::Eval {
            weights,
            config,
            data,
            out,
            sheet,
            samples,
            ddim_steps,
            seed,
        } => eval(
            &weights,
            &config,
            data,
            &out,
            sheet.as_deref(),
            samples,
            ddim_steps,
            seed,
        ),
    }
}

#[allow(clippy::too_many_arguments)]
fn eval(
    weights: &Path,
    config: &Path,
    data: Option<PathBuf>,
    out: &Path,
    sheet: Option<&Path>,
    samples: usize,
    ddim_steps: usize,
    seed: u64,
) -> anyhow::Result<()> {
    use crate::model::eval::{EvalOptions, as_scenes, evaluate, group_table};
    let mut cfg = TrainConfig::load(config)?;
    if let Some(d) = data {
        cfg.source = d;
    }
    let device = burn::tensor::Device::flex();
    let (model_cfg, prior) = crate::model::weights::load(weights, &device)?;
    let stats_path = weights.with_file_name("stats.json");
    let stats: crate::features::Normalizer = serde_json::from_str(
        &std::fs::read_to_string(&stats_path)
            .with_context(|| format!("reading `{}`", stats_path.display()))?,
    )
    .with_context(|| format!("parsing `{}`", stats_path.display()))?;
    stats.check()?;
    let ds = build_dataset(&cfg.source, &cfg.dataset)?;
    eprintln!("data: {}", ds.summary());
    let random = model_cfg.init(&device, seed + 1);
    let opts = EvalOptions {
        samples,
        ddim_steps,
        seed,
        frames: cfg.dataset.window.min(model_cfg.max_frames),
        ..EvalOptions::default()
    };
    let label = format!("prior `{}`", weights.display());
    let r = evaluate(&prior, &random, &label, &stats, &ds, &opts, &device);
    let groups = group_table(&prior, &label, &stats, &ds, ddim_steps, 8, &device);
    std::fs::create_dir_all(out)?;
    for (name, text) in [
        ("eval.md", r.table.to_markdown()),
        ("eval.csv", r.table.to_csv()),
        ("eval.json", r.table.to_json()),
        ("eval_groups.md", groups.to_markdown()),
        ("eval_groups.csv", groups.to_csv()),
        ("speed_histograms.md", r.histograms.to_markdown()),
        ("speed_histograms.csv", r.histograms.to_csv()),
    ] {
        crate::io::write_atomic(&out.join(name), text.as_bytes())?;
    }
    print!("{}\n{}", r.table.to_markdown(), groups.to_markdown());
    if let Some(sheet) = sheet {
        let mut motions: Vec<_> = r.samples.iter().take(4).cloned().collect();
        motions.extend(r.held_out.iter().max_by_key(|p| p.frames()).cloned());
        let scenes = as_scenes(&motions);
        let names: Vec<String> = (0..motions.len())
            .map(|i| {
                if i < motions.len() - 1 {
                    format!("prior sample {i} (seed {seed})")
                } else {
                    "held-out CMU window".to_string()
                }
            })
            .collect();
        let rows: Vec<crate::plot::SheetRow> = names
            .iter()
            .zip(&scenes)
            .map(|(n, s)| (n.as_str(), s, None))
            .collect();
        let opts = crate::plot::SheetOptions {
            frames: 6,
            ..Default::default()
        };
        crate::plot::write_png(sheet, &crate::plot::render_contact_sheet(&rows, &opts))?;
        println!("wrote {}", sheet.display());
    }
    Ok(())
}
