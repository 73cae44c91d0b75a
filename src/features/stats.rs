//! Mean/std normalisation of feature frames over a data set (HumanML3D `Mean.npy`/`Std.npy`).
//!
//! `normalise(x) = (x − mean) / std`, `denormalise(z) = z · std + mean`, per feature column.
//! Statistics are accumulated in f64 over every frame of every sequence. HumanML3D replaces the
//! std of each block (root rot vel, root lin vel, root y, ric, rot6d, local vel, foot contact) by
//! the block's mean std ([`StdGrouping::Blocks`], the default for 263-d data), so that the
//! relative scale inside a block survives; [`StdGrouping::PerFeature`] keeps one std per column.
//! Every std is then floored at [`NormalizerConfig::std_floor`] (constant columns, e.g. a
//! contact that never fires, would otherwise divide by zero).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{BLOCKS, FEATURE_DIM};

/// Errors of the normaliser.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StatsError {
    /// No frames to fit on.
    #[error("no feature frames to fit normalisation statistics on")]
    Empty,
    /// A sequence's length is not a multiple of the feature width.
    #[error("sequence {sequence}: {len} values is not a whole number of {dim}-d frames")]
    Ragged {
        /// Index of the sequence.
        sequence: usize,
        /// Its length.
        len: usize,
        /// Feature width.
        dim: usize,
    },
    /// A value is not finite.
    #[error("sequence {sequence}, frame {frame}, feature {feature}: non-finite value")]
    NonFinite {
        /// Index of the sequence.
        sequence: usize,
        /// Frame in the sequence.
        frame: usize,
        /// Feature column.
        feature: usize,
    },
    /// Data of a width the normaliser was not made for.
    #[error("width mismatch: normaliser has {expected} features, data has {found}")]
    Width {
        /// Normaliser width.
        expected: usize,
        /// Data width.
        found: usize,
    },
    /// A loaded normaliser is inconsistent.
    #[error("invalid normaliser: {0}")]
    Invalid(String),
}

/// How the std is shared between columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StdGrouping {
    /// One std per column.
    PerFeature,
    /// HumanML3D: each 263-d block gets the mean std of its columns (needs `dim == 263`).
    Blocks,
}

/// Fit parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NormalizerConfig {
    /// Std sharing.
    pub grouping: StdGrouping,
    /// Lower bound on every std.
    pub std_floor: f32,
}

impl Default for NormalizerConfig {
    fn default() -> Self {
        NormalizerConfig {
            grouping: StdGrouping::Blocks,
            std_floor: 1e-2,
        }
    }
}

/// Per-column mean and std.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Mean per feature column.
    pub mean: Vec<f32>,
    /// Std per feature column (already grouped and floored, all > 0).
    pub std: Vec<f32>,
}

impl Normalizer {
    /// Fit on `sequences`, each `(T_i, dim)` row-major. Errors name the sequence and frame.
    pub fn fit(
        sequences: &[&[f32]],
        dim: usize,
        config: &NormalizerConfig,
    ) -> Result<Normalizer, StatsError> {
        if dim == 0 {
            return Err(StatsError::Invalid("feature width 0".into()));
        }
        if config.grouping == StdGrouping::Blocks && dim != FEATURE_DIM {
            return Err(StatsError::Width {
                expected: FEATURE_DIM,
                found: dim,
            });
        }
        if !(config.std_floor.is_finite() && config.std_floor > 0.0) {
            return Err(StatsError::Invalid(format!(
                "std_floor must be finite and > 0, got {}",
                config.std_floor
            )));
        }
        let mut count = 0usize;
        let mut sum = vec![0.0f64; dim];
        for (s, seq) in sequences.iter().enumerate() {
            if !seq.len().is_multiple_of(dim) {
                return Err(StatsError::Ragged {
                    sequence: s,
                    len: seq.len(),
                    dim,
                });
            }
            for (f, row) in seq.chunks_exact(dim).enumerate() {
                for (c, &v) in row.iter().enumerate() {
                    if !v.is_finite() {
                        return Err(StatsError::NonFinite {
                            sequence: s,
                            frame: f,
                            feature: c,
                        });
                    }
                    sum[c] += v as f64;
                }
                count += 1;
            }
        }
        if count == 0 {
            return Err(StatsError::Empty);
        }
        let mean: Vec<f64> = sum.iter().map(|s| s / count as f64).collect();
        // Second pass for a numerically stable (population) variance, like numpy's std.
        let mut sq = vec![0.0f64; dim];
        for seq in sequences {
            for row in seq.chunks_exact(dim) {
                for (c, &v) in row.iter().enumerate() {
                    let d = v as f64 - mean[c];
                    sq[c] += d * d;
                }
            }
        }
        let mut std: Vec<f64> = sq.iter().map(|s| (s / count as f64).sqrt()).collect();
        if config.grouping == StdGrouping::Blocks {
            for (_, r) in BLOCKS {
                let m = std[r.clone()].iter().sum::<f64>() / r.len() as f64;
                std[r].iter_mut().for_each(|v| *v = m);
            }
        }
        let floor = config.std_floor as f64;
        Ok(Normalizer {
            mean: mean.iter().map(|&v| v as f32).collect(),
            std: std.iter().map(|&v| v.max(floor) as f32).collect(),
        })
    }

    /// Feature width.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Check a normaliser (e.g. one just deserialised): equal, non-zero widths, finite values,
    /// every std > 0.
    pub fn check(&self) -> Result<(), StatsError> {
        if self.mean.is_empty() || self.mean.len() != self.std.len() {
            return Err(StatsError::Invalid(format!(
                "mean has {} values, std {}",
                self.mean.len(),
                self.std.len()
            )));
        }
        if let Some(i) = self.mean.iter().position(|v| !v.is_finite()) {
            return Err(StatsError::Invalid(format!("mean[{i}] is not finite")));
        }
        if let Some(i) = self.std.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(StatsError::Invalid(format!(
                "std[{i}] = {} is not finite and > 0",
                self.std[i]
            )));
        }
        Ok(())
    }

    fn check_width(&self, data: &[f32]) -> Result<(), StatsError> {
        self.check()?;
        if !data.len().is_multiple_of(self.dim()) {
            return Err(StatsError::Ragged {
                sequence: 0,
                len: data.len(),
                dim: self.dim(),
            });
        }
        Ok(())
    }

    /// `(x − mean) / std` in place over `(T, dim)` row-major data.
    pub fn normalise(&self, data: &mut [f32]) -> Result<(), StatsError> {
        self.check_width(data)?;
        for row in data.chunks_exact_mut(self.dim()) {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
                *v = (*v - m) / s;
            }
        }
        Ok(())
    }

    /// `z · std + mean` in place over `(T, dim)` row-major data.
    pub fn denormalise(&self, data: &mut [f32]) -> Result<(), StatsError> {
        self.check_width(data)?;
        for row in data.chunks_exact_mut(self.dim()) {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
                *v = *v * s + m;
            }
        }
        Ok(())
    }
}
