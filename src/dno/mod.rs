//! Stage 2 (SPEC §6, paper §3.3): per-person diffusion noise optimisation (DNO) of the bodies
//! through the single-person motion prior, with pose, foot, contact, interaction-graph,
//! collision and energy objectives. Persons are refined one after another; each sees the
//! refined motions of the earlier ones and the inputs of the later ones.
//!
//! - [`objectives`]: the loss terms on world joints and their exact gradients.
//! - [`adam`]: Adam, the learning-rate schedule, gradient normalisation, the decorrelation
//!   regulariser.
//! - [`windows`]: overlapping 6-s windows, seam blending, 20 fps in and out.
//! - [`targets`]: one person's targets (input, wrist targets, other persons) at 20 fps.
//! - [`optimise`]: one window through the prior's K-step DDIM chain (or directly on the joints,
//!   the "w/o prior" ablation).
//! - [`person`]: one person, end to end.
//! - [`params`]: every default as a param.
//! - [`bench`]: `mochi bench dno`.
//! - [`assemble`]: the refined bodies as a scene, and the Stage 1 hands put on them.

pub mod adam;
pub mod assemble;
pub mod bench;
pub mod objectives;
pub mod optimise;
pub mod params;
pub mod person;
pub mod targets;
pub mod windows;

#[cfg(test)]
mod grad_tests;
#[cfg(test)]
mod tests;

pub use optimise::PriorParts;
pub use params::{Ablation, DnoParams, Init, Mode};
pub use person::{DnoError, PersonJob, RefinedPerson, RefinedPersons, refine_person};

use crate::features::Normalizer;
use crate::model::FastPrior;
use std::path::Path;

/// The committed default prior's weights (embedded: their digest enters the `dno` key).
pub const DEFAULT_WEIGHTS: &[u8] = include_bytes!("../../assets/prior/prior.mpw");
/// The committed default prior's normalisation statistics.
pub const DEFAULT_STATS: &str = include_str!("../../assets/prior/stats.json");

/// Errors loading a prior.
#[derive(Debug, thiserror::Error)]
pub enum PriorLoadError {
    /// The weights are not a valid prior.
    #[error(transparent)]
    Weights(#[from] crate::model::weights::WeightsError),
    /// The statistics are not valid.
    #[error("{path}: {message}")]
    Stats {
        /// The source.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// A prior from weights bytes and statistics JSON (`weights_path` and `stats_path` name them in
/// errors).
pub fn load_prior(
    weights: &[u8],
    weights_path: &Path,
    stats: &str,
    stats_path: &Path,
) -> Result<PriorParts, PriorLoadError> {
    let device = burn::tensor::Device::flex();
    let (config, _, params) = crate::model::weights::decode(weights, weights_path)?;
    let prior = crate::model::weights::build(&config, &params, &device, weights_path)?;
    let bad = |message: String| PriorLoadError::Stats {
        path: stats_path.display().to_string(),
        message,
    };
    let stats: Normalizer = serde_json::from_str(stats).map_err(|e| bad(e.to_string()))?;
    stats.check().map_err(|e| bad(e.to_string()))?;
    if stats.dim() != config.feature_dim {
        return Err(bad(format!(
            "{} features, the prior has {}",
            stats.dim(),
            config.feature_dim
        )));
    }
    Ok(PriorParts {
        fast: FastPrior::from_prior(&prior),
        stats,
    })
}

/// The committed default prior.
pub fn default_prior() -> Result<PriorParts, PriorLoadError> {
    load_prior(
        DEFAULT_WEIGHTS,
        Path::new("assets/prior/prior.mpw"),
        DEFAULT_STATS,
        Path::new("assets/prior/stats.json"),
    )
}
