//! Stage 1 grasp synthesis (SPEC §5, paper §3.2): batched, cylinder-bounded optimisation of a
//! MANO-compatible hand against the object's SDF.
//!
//! - [`types`]: the result ([`Grasps`], [`PhaseGrasp`], [`EnergyTerms`]).
//! - [`volume`]: the hand volume (keypoint spheres + finger capsules) and the surface-sample grid.
//! - [`energy`]: the energy terms and their gradient w.r.t. `h`.
//! - [`optimize`]: the DexGraspNet annealing of one candidate.
//! - [`batch`]: one phase's batch (frames × wrist perturbations), init and result choice.
//! - [`bench`]: synthetic problems for `mochi bench grasp` and the quality figures.
//! - [`refine`]: contact refinement of the settled grasp (coverage pull, vertices kept out).
//! - [`settle`]: bringing the chosen grasp into contact (palm approach, finger closing).
//! - [`setup`]: a phase's cylinders, the bad-input checks and fallbacks, the whole scene.
//! - [`transition`]: the per-frame hand poses of every person between and around the grasps
//!   (free hand, closing, grasp, opening).

pub mod batch;
pub mod bench;
pub mod energy;
pub mod optimize;
pub mod refine;
pub mod settle;
pub mod setup;
pub mod transition;
pub mod types;
pub mod volume;

pub use types::{EnergyTerms, GraspInit, GraspNote, Grasps, NoteKind, PhaseGrasp};

#[cfg(test)]
mod energy_tests;
#[cfg(test)]
mod tests;
