//! Evaluation metrics (SPEC §7) and the metrics table writer.

pub mod collision;
pub mod contact;
pub mod hand;
pub mod motion;
pub mod pose;
pub mod table;
