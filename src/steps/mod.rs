//! Pipeline steps: one file per step, each registered in [`registry`]; [`shared`] holds the
//! helpers several steps use (no step imports another).

pub mod assemble;
pub mod bodies;
pub mod butterworth;
pub mod compose;
pub mod contacts;
pub mod dataset;
pub mod dno;
pub mod evaluate;
pub mod grasp;
pub mod hand_metrics;
pub mod hand_model;
pub mod hands;
pub mod load;
pub mod metrics;
pub mod noise;
pub mod object_mesh;
pub mod preprocess;
pub mod savgol;
pub mod sdf;
pub mod shared;
pub mod table;

use crate::config::{ConfigError, PipelineConfig};
use crate::graph::{self, Registry};
use std::path::Path;

/// Load and plan a pipeline with the registered steps.
pub fn load_plan(path: &Path) -> Result<graph::Plan, ConfigError> {
    let cfg = PipelineConfig::load(path)?;
    graph::plan(cfg, &registry())
}

/// Every step a pipeline may name.
pub fn registry() -> Registry {
    Registry::new()
        .with::<load::Load>()
        .with::<compose::Compose>()
        .with::<preprocess::Preprocess>()
        .with::<metrics::Metrics>()
        .with::<noise::Noise>()
        .with::<contacts::Contacts>()
        .with::<sdf::Sdf>()
        .with::<object_mesh::ObjectMesh>()
        .with::<hand_model::HandModelStep>()
        .with::<grasp::Grasp>()
        .with::<hands::Hands>()
        .with::<hand_metrics::HandMetrics>()
        .with::<savgol::SavGol>()
        .with::<butterworth::Butterworth>()
        .with::<evaluate::Evaluate>()
        .with::<table::TableStep>()
        .with::<dataset::DatasetStep>()
        .with::<dno::Dno>()
        .with::<bodies::Bodies>()
        .with::<assemble::Assemble>()
}
