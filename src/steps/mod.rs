//! Pipeline steps: one file per step, each registered in [`registry`].

pub mod load;
pub mod metrics;
pub mod preprocess;

use crate::graph::Registry;

/// Every step a pipeline may name.
pub fn registry() -> Registry {
    Registry::new()
        .with::<load::Load>()
        .with::<preprocess::Preprocess>()
        .with::<metrics::Metrics>()
}
