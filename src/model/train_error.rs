//! The errors of training the prior ([`super::train`] and its engines,
//! [`super::train_engine`]).

use std::path::{Path, PathBuf};

use thiserror::Error;

use super::weights::WeightsError;

/// Errors of training.
#[derive(Debug, Error)]
pub enum TrainError {
    /// Reading or writing a file failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// Weights could not be read or written.
    #[error(transparent)]
    Weights(#[from] WeightsError),
    /// A checkpoint does not belong to this run.
    #[error("cannot resume from {path}: {message}")]
    Resume {
        /// The checkpoint's state file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// No training windows.
    #[error("the data set has no training windows")]
    NoData,
    /// The fast engine could not build the network from its parameters.
    #[error("the fast trainer's parameters: {0}")]
    Model(String),
    /// The loss is not finite.
    #[error("step {step}: the loss is {loss} (diverged)")]
    Diverged {
        /// The step.
        step: usize,
        /// The loss.
        loss: f32,
    },
}

pub(crate) fn io_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}
