//! Training the motion prior: MDM's x₀-prediction objective with uniform timesteps, AdamW
//! (`burn::optim`), an EMA of the weights, a loss log, checkpoints and bit-identical resume.
//!
//! One step (step index `s`, 0-based):
//!
//! 1. A ChaCha8 stream of (`seed`, stream `s`) draws the batch: a window length group with
//!    probability ∝ its number of training windows, then `batch` windows of it uniformly (with
//!    replacement), one timestep t ~ U{0..T−1} and Gaussian noise ε per window.
//! 2. x_t = √ᾱ_t x₀ + √(1−ᾱ_t) ε on the host; loss = mean((f(x_t, t) − x₀)²) (MDM's `l2` with
//!    no geometric terms, as its unconditional default).
//! 3. AdamW step with the warm-up + cosine learning rate of [`TrainParams::lr_at`], on one of
//!    two engines ([`super::train_engine`], `train.backend`): `fast` (the plain-f32 network
//!    with weight gradients on the gemm path, CPU, the default of the shipped configs) or burn
//!    (`flex` on the CPU, `wgpu` on a GPU).
//! 4. EMA (f32, on the host): e ← d e + (1 − d) θ with d = min(decay, (1 + s)/(10 + s)).
//!
//! Because every step's randomness derives from (seed, step) alone, the "RNG state" of a
//! checkpoint is its step count; with the f32 weights, the EMA and the optimizer state
//! (moments and counts, keyed by parameter index — see [`super::weights`]) a resumed run
//! computes the same numbers as an uninterrupted one. Dropout stays 0 (it would draw from the
//! backend's global RNG).
//!
//! Files under the output folder: `loss.csv` (`step,loss,lr,seconds`), `checkpoint/`
//! (`model.mpw`, `ema.mpw`, the optimizer state — burn's `optim.bpk` or the fast engine's
//! `adam_m.mpw`/`adam_v.mpw` — and `state.json`, written last), and at the end
//! `prior.mpw` (EMA weights, f16), `stats.json` (the [`Normalizer`](crate::features::Normalizer))
//! and `train.json` ([`TrainSummary`]).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::dataset::{Dataset, Split, Window};
use super::prior::FEATURE_DIM;
use super::schedule::CosineSchedule;
use super::train_config::{TrainConfig, TrainParams};
use super::train_engine::Engine;
use super::train_error::TrainError;
use super::train_error::io_err;
use super::weights::{self, Dtype, NamedParam};

/// Version of the checkpoint layout.
pub const CHECKPOINT_VERSION: u32 = 1;

/// How to run [`train`].
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// The output folder.
    pub out: PathBuf,
    /// Continue from `out/checkpoint` if there is one.
    pub resume: bool,
    /// Stop after this many steps in total (default: `train.steps`); the learning-rate
    /// schedule still follows `train.steps`.
    pub stop_at: Option<usize>,
    /// Draw a progress bar on stderr (only when it is a terminal).
    pub progress: bool,
}

/// The checkpoint's `state.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct CheckpointState {
    version: u32,
    step: usize,
    seed: u64,
    data_hash: String,
    config: TrainConfig,
    seconds: f64,
}

/// What a run did (`train.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainSummary {
    /// Steps done in total (including resumed ones).
    pub steps: usize,
    /// Mean loss of the last 50 steps of this run (or fewer).
    pub final_loss: f64,
    /// Wall time of all runs, seconds.
    pub seconds: f64,
    /// Median seconds per step of this run.
    pub median_s_per_step: f64,
    /// The data hash.
    pub data_hash: String,
    /// Parameters of the model.
    pub num_params: usize,
    /// The backend that ran.
    pub backend: String,
    /// The configuration.
    pub config: TrainConfig,
}

/// The training windows grouped by length (ascending); a window of a clip with `repeat = N`
/// is listed N times.
fn length_groups(data: &Dataset) -> Vec<Vec<Window>> {
    let mut groups: BTreeMap<usize, Vec<Window>> = BTreeMap::new();
    for w in data.split_windows(Split::Train) {
        let group = groups.entry(w.len).or_default();
        for _ in 0..data.clips[w.clip].repeat.max(1) {
            group.push(w);
        }
    }
    groups.into_values().collect()
}

/// One step's batch: `(x₀, x_t, t, frames)`, the tensors `[B, L, 263]` row-major.
pub fn draw_batch(
    data: &Dataset,
    groups: &[Vec<Window>],
    schedule: &CosineSchedule,
    batch: usize,
    seed: u64,
    step: usize,
) -> (Vec<f32>, Vec<f32>, Vec<usize>, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(step as u64);
    let total: usize = groups.iter().map(Vec::len).sum();
    let mut pick = rng.random_range(0..total);
    let group = groups
        .iter()
        .find(|g| {
            if pick < g.len() {
                true
            } else {
                pick -= g.len();
                false
            }
        })
        .unwrap_or(&groups[0]);
    let len = group[0].len;
    let mut x0 = Vec::with_capacity(batch * len * FEATURE_DIM);
    let mut xt = Vec::with_capacity(batch * len * FEATURE_DIM);
    let mut ts = Vec::with_capacity(batch);
    for _ in 0..batch {
        let w = &group[rng.random_range(0..group.len())];
        let t = rng.random_range(0..schedule.num_timesteps());
        let a = schedule.alpha_bar(Some(t));
        let (ca, cb) = (a.sqrt() as f32, (1.0 - a).sqrt() as f32);
        for &v in data.window_features(w) {
            x0.push(v);
            xt.push(ca * v + cb * super::schedule::standard_normal(&mut rng));
        }
        ts.push(t);
    }
    (x0, xt, ts, len)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    crate::io::fsutil::write_atomic(path, bytes).map_err(|e| io_err(path, e))
}

/// Train (or resume) the prior of `config` on `data`; see the module docs for the files.
pub fn train(
    config: &TrainConfig,
    data: &Dataset,
    opts: &TrainOptions,
) -> Result<TrainSummary, TrainError> {
    let p: &TrainParams = &config.train;
    let groups = length_groups(data);
    if groups.is_empty() {
        return Err(TrainError::NoData);
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| io_err(&opts.out, e))?;
    let ckpt = opts.out.join("checkpoint");
    let schedule = CosineSchedule::default();

    // Model, EMA, optimizer, step: fresh or from the checkpoint.
    let state_path = ckpt.join("state.json");
    let (mut engine, mut ema, start, mut seconds) = if opts.resume && state_path.exists() {
        let text = std::fs::read_to_string(&state_path).map_err(|e| io_err(&state_path, e))?;
        let state: CheckpointState =
            serde_json::from_str(&text).map_err(|e| io_err(&state_path, e))?;
        let resume_err = |message: String| TrainError::Resume {
            path: state_path.clone(),
            message,
        };
        if state.version != CHECKPOINT_VERSION {
            return Err(resume_err(format!("checkpoint version {}", state.version)));
        }
        if state.data_hash != data.data_hash {
            return Err(resume_err(format!(
                "it was trained on data {}, this data is {}",
                &state.data_hash[..16.min(state.data_hash.len())],
                &data.data_hash[..16]
            )));
        }
        if state.config.model != config.model || state.seed != p.seed {
            return Err(resume_err("the model config or seed differs".into()));
        }
        if state.config.train.backend != p.backend {
            return Err(resume_err(format!(
                "it was trained with backend `{}`, this run asks for `{}`",
                state.config.train.backend, p.backend
            )));
        }
        let engine = Engine::load(&ckpt, p, state.step)?;
        let ema_bytes =
            std::fs::read(ckpt.join("ema.mpw")).map_err(|e| io_err(&ckpt.join("ema.mpw"), e))?;
        let (_, _, ema) = weights::decode(&ema_bytes, &ckpt.join("ema.mpw"))?;
        tracing::info!("resuming at step {}", state.step);
        (engine, ema, state.step, state.seconds)
    } else {
        let engine = Engine::fresh(&config.model, p);
        let ema = engine.params().into_owned();
        (engine, ema, 0, 0.0)
    };
    let backend = engine.label();
    let num_params: usize = ema.iter().map(|e| e.values.len()).sum();
    let stop = opts.stop_at.unwrap_or(p.steps);

    // The loss log: keep the rows before `start`.
    let log_path = opts.out.join("loss.csv");
    let mut rows: Vec<String> = std::fs::read_to_string(&log_path)
        .ok()
        .filter(|_| start > 0)
        .map(|t| {
            t.lines()
                .skip(1)
                .filter(|l| {
                    l.split(',')
                        .next()
                        .and_then(|s| s.parse::<usize>().ok())
                        .is_some_and(|s| s <= start)
                })
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_default();
    let mut log = std::fs::File::create(&log_path).map_err(|e| io_err(&log_path, e))?;
    writeln!(log, "step,loss,lr,seconds").map_err(|e| io_err(&log_path, e))?;
    for r in &rows {
        writeln!(log, "{r}").map_err(|e| io_err(&log_path, e))?;
    }

    let bar = progress_bar(opts.progress, (stop.max(start) - start) as u64);
    let mut step_times = Vec::new();
    let mut recent = Vec::new();
    let t_run = Instant::now();
    let seconds_before = seconds;
    for step in start..stop {
        let t0 = Instant::now();
        let (x0, xt, ts, len) = draw_batch(data, &groups, &schedule, p.batch, p.seed, step);
        let lr = p.lr_at(step);
        let loss_value = engine.step(x0, xt, &ts, len, lr, p)?;
        if !loss_value.is_finite() {
            return Err(TrainError::Diverged {
                step,
                loss: loss_value,
            });
        }
        update_ema(&mut ema, &engine.params(), p.ema_decay, step);
        let dt = t0.elapsed().as_secs_f64();
        step_times.push(dt);
        recent.push(loss_value as f64);
        seconds = seconds_before + t_run.elapsed().as_secs_f64();
        let row = format!("{},{loss_value},{lr:e},{seconds:.2}", step + 1);
        writeln!(log, "{row}").map_err(|e| io_err(&log_path, e))?;
        rows.push(row);
        bar.set_message(format!("loss {loss_value:.4} lr {lr:.1e} {dt:.2} s/step"));
        bar.inc(1);
        if (step + 1) % p.checkpoint_every == 0 || step + 1 == stop {
            log.flush().map_err(|e| io_err(&log_path, e))?;
            save_checkpoint(&ckpt, &engine, &ema, config, data, step + 1, seconds)?;
            tracing::info!(
                "step {}: loss {loss_value:.4}, checkpoint written",
                step + 1
            );
        }
    }
    bar.finish_and_clear();
    log.flush().map_err(|e| io_err(&log_path, e))?;
    let steps = stop.max(start);
    weights::save_params(&config.model, &ema, &opts.out.join("prior.mpw"), Dtype::F16)?;
    let stats = serde_json::to_string_pretty(&data.stats).map_err(|e| io_err(&opts.out, e))?;
    write_file(&opts.out.join("stats.json"), stats.as_bytes())?;
    let tail = &recent[recent.len().saturating_sub(50)..];
    let summary = TrainSummary {
        steps,
        final_loss: if tail.is_empty() {
            f64::NAN
        } else {
            tail.iter().sum::<f64>() / tail.len() as f64
        },
        seconds,
        median_s_per_step: crate::stats::median(&step_times).unwrap_or(f64::NAN),
        data_hash: data.data_hash.clone(),
        num_params,
        backend: backend.to_string(),
        config: config.clone(),
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| io_err(&opts.out, e))?;
    write_file(&opts.out.join("train.json"), json.as_bytes())?;
    Ok(summary)
}

/// e ← d e + (1 − d) θ, d = min(decay, (1 + step)/(10 + step)).
fn update_ema(ema: &mut [NamedParam], params: &[NamedParam], decay: f64, step: usize) {
    let d = decay.min((1 + step) as f64 / (10 + step) as f64) as f32;
    for (e, p) in ema.iter_mut().zip(params) {
        for (a, b) in e.values.iter_mut().zip(&p.values) {
            *a = d * *a + (1.0 - d) * b;
        }
    }
}

fn save_checkpoint(
    dir: &Path,
    engine: &Engine,
    ema: &[NamedParam],
    config: &TrainConfig,
    data: &Dataset,
    step: usize,
    seconds: f64,
) -> Result<(), TrainError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    // The state file goes last and names the step: a crash before it leaves the old state.
    let _ = std::fs::remove_file(dir.join("state.json"));
    engine.save(dir, &config.model)?;
    weights::save_params(&config.model, ema, &dir.join("ema.mpw"), Dtype::F32)?;
    let state = CheckpointState {
        version: CHECKPOINT_VERSION,
        step,
        seed: config.train.seed,
        data_hash: data.data_hash.clone(),
        config: config.clone(),
        seconds,
    };
    let json = serde_json::to_string_pretty(&state).map_err(|e| io_err(dir, e))?;
    write_file(&dir.join("state.json"), json.as_bytes())
}

fn progress_bar(enabled: bool, len: u64) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if enabled && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {elapsed_precise} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    }
}

#[cfg(test)]
#[path = "train_tests.rs"]
mod tests;
