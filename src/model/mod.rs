//! The MDM-style motion prior (SPEC §6): an unconditional transformer denoiser over HumanML3D
//! 263-d features that predicts x₀, its cosine noise schedule, DDIM sampling and inversion, and
//! the differentiable DDIM chain that DNO optimises its noise through.
//!
//! - [`prior`]: [`PriorConfig`] and the [`Prior`] module (`forward(x_t, t) -> x̂₀`).
//! - [`schedule`]: [`CosineSchedule`], [`ddim_step`], [`ddim_sample`], [`ddim_chain`],
//!   [`ddim_invert`].
//! - [`weights`]: the compact weights file and the committed default prior.
//! - [`clip_source`], [`dataset`]: training clips → windows of normalised features.
//! - [`train_config`], [`train`], `train_engine`: `mochi prior train` (burn or the fast engine).
//! - [`fast`], [`fast_chain`]: [`FastPrior`], a frozen-weight plain-f32 copy of the prior with
//!   its input VJP, and [`FastChain`], the K-step DDIM chain and dL/dz on it (the DNO hot path).
//! - [`bench`]: [`bench_prior`], the medians of one forward and one DNO step on flex.
//!
//! All tensors are `[batch, frames, features]`; the device is always passed in explicitly.

pub mod bench;
pub mod clip_source;
pub mod dataset;
pub mod eval;
pub mod fast;
pub mod fast_chain;
mod fast_ops;
#[cfg(test)]
mod fast_tests;
pub mod loss_plot;
pub mod prior;
pub mod schedule;
pub mod train;
pub mod train_config;
mod train_engine;
pub mod train_error;
pub mod weights;

pub use bench::{BenchFigures, TrainBench, bench_prior, bench_train};
pub use fast::FastPrior;
pub use fast_chain::FastChain;
pub use prior::{Denoiser, Prior, PriorConfig};
pub use schedule::{CosineSchedule, ddim_chain, ddim_invert, ddim_sample, ddim_step};
