//! mochi: clean, physically plausible multi-person object-handling motion with synthesized hands.
//!
//! Layers, top first. A module imports only modules of its own line or of lines below it, and
//! no two modules import each other (`tests/layers.rs` checks both, also between the files of
//! each module):
//! - [`cli`], [`cli_cache`], [`cli_plot`], [`cli_prior`], [`bench`], [`bench_sdf`]: the command line and `mochi bench`.
//! - [`assets`], [`assets_prior`]: the builders of the bundled assets (`mochi assets …`).
//! - [`steps`]: one file per pipeline step, registered with the engine.
//! - [`dno`]: Stage 2, per-person DNO of the bodies through the prior.
//! - [`model`]: the motion prior (clip sources, dataset, training, evaluation, fast sampling).
//! - [`metrics`]: the evaluation metrics (motion, pose, contact, collision, hands, tables).
//! - [`grasp`]: Stage 1 grasp synthesis and the hand transitions around the grasps.
//! - [`motion`]: motion algorithms (composition, noise, resampling, Stage 0 object cleanup,
//!   smoothing baselines, Stage 1 contact phases and arm cylinders).
//! - [`hand`]: the open hand model (asset, conversion, kinematics and its gradients).
//! - [`features`], [`plot`]: HumanML3D motion features; pictures of scenes and grasps (PNG).
//! - [`backend`]: the tensor backend (the burn device).
//! - [`io`]: readers and writers of the scene formats, meshes, BVH and the CMU clips.
//! - [`display`]: what the renderers draw alike (person palette, contact markers).
//! - [`geom`]: geometry (interpolation, mesh queries, the baked SDF, surface sampling, shapes).
//! - [`scene`], [`seed`], [`stats`]: the data model and the shared body vocabulary (the skeleton
//!   table, [`scene::Hand`], frame ranges and contact phases); sub-seeds of a step's seed; the
//!   median.
//! - [`graph`], [`cache`], [`config`]: the engine — a content-hashed dataflow graph with an
//!   on-disk cache. It knows nothing about bodies, hands or objects and imports only itself.

pub mod assets;
pub mod assets_prior;
pub mod backend;
pub mod bench;
pub mod bench_sdf;
pub mod cache;
pub mod cli;
pub mod cli_cache;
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
pub mod seed;
pub mod stats;
pub mod steps;
