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
    /// `flex` (CPU) or `wgpu` (with the `wgpu` feature and a GPU; else flex with a warning).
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

    fn validate(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, m: &str| Err((format!("train.{k}"), m.to_string()));
        if self.batch == 0 {
            return bad("batch", "must be at least 1");
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", "must be finite and positive");
        }
        if !(0.0..=1.0).contains(&self.lr_final) {
            return bad("lr-final", "must be in [0, 1]");
        }
        if self.steps == 0 {
            return bad("steps", "must be at least 1");
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad("weight-decay", "must be finite and ≥ 0");
        }
        if self.grad_clip.is_some_and(|c| !(c.is_finite() && c > 0.0)) {
            return bad("grad-clip", "must be finite and positive");
        }
        if !(0.0..1.0).contains(&self.ema_decay) {
            return bad("ema-decay", "must be in [0, 1)");
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoint-every", "must be at least 1");
        }
        if !matches!(self.backend.as_str(), "flex" | "wgpu") {
            return bad("backend", "must be `flex` or `wgpu`");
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
        let invalid = |(k, m): (String, String)| ConfigError::invalid(path, k, m);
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
        validate_model(&model).map_err(invalid)?;
        raw.dataset
            .validate()
            .map_err(|(k, m)| invalid((format!("dataset.{k}"), m)))?;
        if raw.dataset.window > model.max_frames {
            return Err(invalid((
                "dataset.window".into(),
                format!(
                    "{} frames is longer than the model's max-frames {}",
                    raw.dataset.window, model.max_frames
                ),
            )));
        }
        raw.train.validate().map_err(invalid)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Ok(TrainConfig {
            model,
            source: dir.join(&raw.data.source),
            dataset: raw.dataset,
            train: raw.train,
        })
    }
}

fn validate_model(m: &PriorConfig) -> Result<(), (String, String)> {
    let bad = |k: &str, msg: String| Err((format!("model.{k}"), msg));
    if m.layers == 0 {
        return bad("layers", "must be at least 1".into());
    }
    if m.d_model == 0 || !m.d_model.is_multiple_of(2) {
        return bad(
            "d-model",
            format!("{} must be even and positive", m.d_model),
        );
    }
    if m.heads == 0 || !m.d_model.is_multiple_of(m.heads) {
        return bad(
            "heads",
            format!("{} heads must divide d-model {}", m.heads, m.d_model),
        );
    }
    if m.ff == 0 {
        return bad("ff", "must be at least 1".into());
    }
    if m.max_frames < 2 {
        return bad("max-frames", "must be at least 2".into());
    }
    Ok(())
}
