//! mochi: clean, physically plausible multi-person object-handling motion with synthesized hands.
//!
//! Layers (imports point downwards only):
//! - [`graph`], [`cache`], [`config`]: the engine — a content-hashed dataflow graph with an on-disk
//!   cache. It knows nothing about bodies, hands or objects.
//! - [`steps`]: one file per pipeline step, registered with the engine.
//! - [`metrics`], [`motion`]: motion algorithms and the evaluation metrics.
//! - [`geom`]: geometry (interpolation, meshes).
//! - [`io`]: readers and writers of the scene formats.
//! - [`scene`]: the data model.

pub mod assets;
pub mod assets_prior;
pub mod backend;
pub mod bench;
pub mod cache;
pub mod cli;
pub mod cli_plot;
pub mod cli_prior;
pub mod config;
pub mod display;
pub mod dno;
pub mod features;
pub mod geom;
pub mod graph;
pub mod grasp;
pub mod hand;
pub mod io;
pub mod metrics;
pub mod model;
pub mod motion;
pub mod plot;
pub mod scene;
pub mod steps;
