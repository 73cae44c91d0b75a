//! The dataflow engine: steps, plans and execution. Nothing here knows about motion.
//!
//! A pipeline file ([`crate::config`]) is expanded by [`plan::plan`] into nodes (one per step and
//! sweep variant), each keyed by [`crate::cache::KeyParts`]; [`exec::run`] looks every key up in the
//! [`crate::cache::Store`], runs what is missing in parallel and exports the outputs.

pub mod ctx;
pub mod exec;
pub mod plan;
pub mod report;
pub mod step;

pub use ctx::Ctx;
pub use exec::run;
pub use plan::{Node, Plan, plan};
pub use report::{EngineError, ExecLog, NodeEvent, RunOptions, RunReport, Status};
pub use step::{FailureKind, FileInput, Inputs, Registry, Slot, Step, StepError};
