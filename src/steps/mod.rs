//! Pipeline steps: one file per step, each registered in [`registry`].

pub mod compose;
pub mod load;
pub mod metrics;
pub mod preprocess;

use crate::graph::Registry;

/// Every step a pipeline may name.
pub fn registry() -> Registry {
    Registry::new()
        .with::<load::Load>()
        .with::<compose::Compose>()
        .with::<preprocess::Preprocess>()
        .with::<metrics::Metrics>()
}
