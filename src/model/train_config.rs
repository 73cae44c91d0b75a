//! The training configuration of the motion prior (`mochi prior train --config FILE`).
//!
//! ```toml
//! [model]                 # a preset, optionally with single fields overridden
//! preset = "small"        # "small" (4 layers, d 256) or "mdm" (8 layers, d 512)
//! # layers = 4, d-model = 256, heads = 4, ff = 1024, max-frames = 120
//!
//! [data]
//! source = "../assets/prior-data/clips.toml"   # relative to this file (`mochi assets prior-data`)
//!
//! [dataset]               # the `dataset` step's parameters (DatasetParams)
//! window = 120
//!
//! [train]
//! batch = 32
//! lr = 2e-4
//! steps = 2000            # length of the learning-rate schedule (and the default stop)
//! ```
//!
//! Raw serde types reject unknown keys; [`TrainConfig::load`] then validates the values and
//! reports `file`, key path and reason ([`ConfigError`]).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::dataset::DatasetParams;
use super::prior::PriorConfig;
use crate::config::{ConfigError, read_toml};
use crate::graph::step::{
    ParamError, check_count, check_non_negative, check_positive, check_range,
};

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawConfig {
    #[serde(default)]
    model: RawModel,
    data: RawData,
    #[serde(default)]
    dataset: DatasetParams,
    #[serde(default)]
    train: TrainParams,
}

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawModel {
    #[serde(default)]
    preset: Option<String>,
    layers: Option<usize>,
    d_model: Option<usize>,
    heads: Option<usize>,
    ff: Option<usize>,
    max_frames: Option<usize>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawData {
    source: PathBuf,
}

/// Optimisation parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct TrainParams {
    /// Windows per step (all of one length, see [`super::dataset`]).
    #[serde(default = "d_batch")]
    pub batch: usize,
    /// Peak learning rate of AdamW.
    #[serde(default = "d_lr")]
    pub lr: f64,
    /// Linear warm-up steps from 0 to `lr`.
    #[serde(default = "d_warmup")]
    pub warmup: usize,
    /// After the warm-up, cosine decay to `lr · lr-final` at `steps`, constant afterwards.
    #[serde(default = "d_lr_final")]
    pub lr_final: f64,
    /// Schedule length and default number of steps.
    #[serde(default = "d_steps")]
    pub steps: usize,
    /// AdamW decoupled weight decay.
    #[serde(default)]
    pub weight_decay: f32,
    /// Per-parameter gradient norm clipping (none by default, as MDM).
    #[serde(default)]
    pub grad_clip: Option<f32>,
    /// Decay of the exponential moving average of the weights (with the usual warm-up
    /// `min(decay, (1 + step)/(10 + step))`).
    #[serde(default = "d_ema")]
    pub ema_decay: f64,
    /// Write a checkpoint every this many steps (and always at the end).
    #[serde(default = "d_ckpt")]
    pub checkpoint_every: usize,
    /// Seed of the initial weights and of every step's batch, timesteps and noise.
    #[serde(default)]
    pub seed: u64,
    /// `fast` (the plain-f32 gemm engine, CPU), `flex` (burn on the CPU) or `wgpu` (burn with
    /// the `wgpu` feature and a GPU; else flex with a warning).
    #[serde(default = "d_backend")]
    pub backend: String,
}

fn d_batch() -> usize {
    32
}
fn d_lr() -> f64 {
    2e-4
}
fn d_warmup() -> usize {
    100
}
fn d_lr_final() -> f64 {
    0.1
}
fn d_steps() -> usize {
    2000
}
fn d_ema() -> f64 {
    0.995
}
fn d_ckpt() -> usize {
    100
}
fn d_backend() -> String {
    "flex".into()
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            batch: d_batch(),
            lr: d_lr(),
            warmup: d_warmup(),
            lr_final: d_lr_final(),
            steps: d_steps(),
            weight_decay: 0.0,
            grad_clip: None,
            ema_decay: d_ema(),
            checkpoint_every: d_ckpt(),
            seed: 0,
            backend: d_backend(),
        }
    }
}

impl TrainParams {
    /// The learning rate of step `step` (0-based).
    pub fn lr_at(&self, step: usize) -> f64 {
        if step < self.warmup {
            return self.lr * (step + 1) as f64 / self.warmup as f64;
        }
        let span = self.steps.saturating_sub(self.warmup).max(1);
        let u = ((step - self.warmup) as f64 / span as f64).min(1.0);
        let floor = self.lr * self.lr_final;
        floor + (self.lr - floor) * 0.5 * (1.0 + (std::f64::consts::PI * u).cos())
    }

    fn validate(&self) -> Result<(), ParamError> {
        check_count("batch", self.batch, 1..=usize::MAX)?;
        check_positive("lr", self.lr)?;
        check_range("lr-final", self.lr_final, 0.0..=1.0)?;
        check_count("steps", self.steps, 1..=usize::MAX)?;
        check_non_negative("weight-decay", self.weight_decay)?;
        if let Some(c) = self.grad_clip {
            check_positive("grad-clip", c)?;
        }
        check_range("ema-decay", self.ema_decay, 0.0..1.0)?;
        check_count("checkpoint-every", self.checkpoint_every, 1..=usize::MAX)?;
        if !matches!(self.backend.as_str(), "fast" | "flex" | "wgpu") {
            return Err(ParamError::new(
                "backend",
                "must be `fast`, `flex` or `wgpu`",
            ));
        }
        Ok(())
    }
}

/// A validated training configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The model.
    pub model: PriorConfig,
    /// The data source (resolved against the config file's folder).
    pub source: PathBuf,
    /// Data set parameters.
    pub dataset: DatasetParams,
    /// Optimisation parameters.
    pub train: TrainParams,
}

impl TrainConfig {
    /// Read and validate a config file; errors name the file and the key.
    pub fn load(path: &Path) -> Result<TrainConfig, ConfigError> {
        let raw: RawConfig = read_toml(path)?;
        let invalid = |e: ParamError| ConfigError::invalid(path, e.path, e.message);
        let mut model = match raw.model.preset.as_deref() {
            None | Some("small") => PriorConfig::small(),
            Some("mdm") => PriorConfig::mdm(),
            Some(other) => {
                return Err(ConfigError::invalid(
                    path,
                    "model.preset",
                    format!("unknown preset `{other}` (expected `small` or `mdm`)"),
                ));
            }
        };
        let m = &raw.model;
        model.layers = m.layers.unwrap_or(model.layers);
        model.d_model = m.d_model.unwrap_or(model.d_model);
        model.heads = m.heads.unwrap_or(model.heads);
        model.ff = m.ff.unwrap_or(model.ff);
        model.max_frames = m.max_frames.unwrap_or(model.max_frames);
        validate_model(&model).map_err(|e| invalid(e.under("model")))?;
        raw.dataset
            .validate()
            .map_err(|e| invalid(e.under("dataset")))?;
        if raw.dataset.window > model.max_frames {
            return Err(invalid(ParamError::new(
                "dataset.window",
                format!(
                    "{} frames is longer than the model's max-frames {}",
                    raw.dataset.window, model.max_frames
                ),
            )));
        }
        raw.train
            .validate()
            .map_err(|e| invalid(e.under("train")))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Ok(TrainConfig {
            model,
            source: dir.join(&raw.data.source),
            dataset: raw.dataset,
            train: raw.train,
        })
    }
}

fn validate_model(m: &PriorConfig) -> Result<(), ParamError> {
    check_count("layers", m.layers, 1..=usize::MAX)?;
    if m.d_model == 0 || !m.d_model.is_multiple_of(2) {
        return Err(ParamError::new(
            "d-model",
            format!("{} must be even and positive", m.d_model),
        ));
    }
    if m.heads == 0 || !m.d_model.is_multiple_of(m.heads) {
        return Err(ParamError::new(
            "heads",
            format!("{} heads must divide d-model {}", m.heads, m.d_model),
        ));
    }
    check_count("ff", m.ff, 1..=usize::MAX)?;
    check_count("max-frames", m.max_frames, 2..=usize::MAX)
}
