//! `mochi prior …`: train and evaluate the motion prior (see [`crate::model::train`]).

use std::path::PathBuf;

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
            for s in &ds.skipped {
                eprintln!("  skipped `{}`: {}", s.name, s.reason);
            }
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
    }
}
