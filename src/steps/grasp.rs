//! `grasp`: Stage 1 grasp optimisation (SPEC §5 "Grasp optimisation", paper §3.2): one batched,
//! cylinder-bounded hand optimisation per (person, hand, contact phase).
//!
//! - Inputs: `scene` — a [`Scene`]; `contacts` — [`ContactPhases`]; `sdf` — the object's
//!   [`SdfGrid`] (from the `sdf` step); `hand` (optional) — [`HandModels`] from the
//!   `hand-model` step (default: the built-in hand).
//! - Output: [`Grasps`] (per phase the hand pose `h` in the object frame, every energy term,
//!   contacts, mean wrist, drift, fraction inside the cylinder; skipped phases and fallbacks as
//!   notes).
//! - Params: [`GraspParams`] (`steps` 6000, `frames` 32, `perturbations` 8, `orientation-deg`
//!   15, `weights`, `lambda-reg` 100, `init` = `cylinder` | `random`, `init-at` = `upper` |
//!   `wrist`, `cylinder`, `perturbation`, `anneal`, `samples` 2000, `min-frames` 3,
//!   `reach-margin` 0.02, `inside-margin` 0.05, `hand-reach` 0.035, `settle`, `refine`,
//!   `polish` 4). Cylinders are pushed apart (`repel`) for ≥ 3 persons.
//! - Key parts: upstream digests, the built-in hand (embedded), params, derived seed (every
//!   candidate's RNG stream derives from it and (person, hand, phase, candidate)), `VERSION`.
//! - Export: `grasps.json` (pretty JSON of the output).
//!
//! Versions: 1 — first version; 2 — the chosen grasp is settled onto the surface (`settle`); 3 — settling pushes a hand out of the object first; 4 — contact refinement (`refine`) between two settlings; 5 — the `polish` lowest-energy candidates (default 4) are settled and refined, the lowest refined objective wins; a mean wrist deeper than `inside-margin` (0.05 m) in the object moves the cylinders out; 6 — a hand's axis part farther than `hand-reach` (0.035 m) from the object moves the cylinders onto it; heel keypoints in the hand volume.

use crate::geom::sdf::SdfGrid;
use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::grasp::Grasps;
use crate::grasp::setup::{GraspParams, grasp_scene};
use crate::hand::HandModels;
use crate::scene::Scene;
use crate::scene::phases::ContactPhases;
use std::path::{Path, PathBuf};

/// The `grasp` step.
pub struct Grasp;

impl Step for Grasp {
    const NAME: &'static str = "grasp";
    const VERSION: u32 = 6;
    const USES_SEED: bool = true;
    type Params = GraspParams;
    type Output = Grasps;

    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        super::shared::builtin_hand_data()
    }

    fn slots() -> Vec<Slot> {
        vec![
            Slot::value::<Scene>("scene"),
            Slot::value::<ContactPhases>("contacts"),
            Slot::value::<SdfGrid>("sdf"),
            Slot::value::<HandModels>("hand").optional(),
        ]
    }

    fn validate(p: &GraspParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(ctx: &Ctx, p: &GraspParams, inputs: &Inputs) -> Result<Grasps, StepError> {
        let scene = inputs.value::<Scene>("scene")?;
        let phases = inputs.value::<ContactPhases>("contacts")?;
        let sdf = inputs.value::<SdfGrid>("sdf")?;
        let hand = super::shared::hands_or_builtin(inputs)?;
        grasp_scene(scene, phases, sdf, p, &hand, ctx.seed, &|len, what| {
            ctx.progress(len, what)
        })
        .map_err(StepError::bad_input)
    }

    fn export(grasps: &Grasps, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let json = serde_json::to_string_pretty(grasps).map_err(StepError::internal)?;
        let path = dir.join("grasps.json");
        crate::io::fsutil::write_atomic(&path, format!("{json}\n").as_bytes())
            .map_err(StepError::internal)?;
        Ok(vec![path])
    }
}
