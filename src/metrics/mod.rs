//! Evaluation metrics (SPEC §7) and the metrics table writer.

pub mod motion;
pub mod table;
