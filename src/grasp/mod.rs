//! Stage 1 grasp synthesis (SPEC §5, paper §3.2): batched, cylinder-bounded optimisation of a
//! MANO-compatible hand against the object's SDF.
//!
//! - [`types`]: the result ([`Grasps`], [`PhaseGrasp`], [`EnergyTerms`]).

pub mod types;

pub use types::{EnergyTerms, GraspInit, Grasps, PhaseGrasp};
