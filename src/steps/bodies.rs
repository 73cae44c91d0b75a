//! `bodies`: the Stage 2 result as a scene — the (Stage 0-cleaned) scene with every person's body
//! replaced by its `dno` node's refined motion. What the evaluation and the plots read.
//!
//! - Inputs: `scene` — the [`Scene`] the `dno` nodes refined; `refined` — gathers the
//!   [`RefinedPersons`] of the last `dno` node of the chain.
//! - Output: [`Scene`] (22-joint persons; a person without a refined motion keeps its input and a
//!   warning is logged).
//! - Params: none.
//! - Key parts: upstream digests, `VERSION`.
//! - Export: `scene.toml` + `.npy` arrays + mesh (the scene format).
//!
//! Versions: 1 — first version.

use super::shared::NoParams;
use crate::dno::RefinedPersons;
use crate::dno::assemble::refined_scene;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// The `bodies` step.
pub struct Bodies;

impl Step for Bodies {
    const NAME: &'static str = "bodies";
    const VERSION: u32 = 1;
    type Params = NoParams;
    type Output = Scene;

    fn slots() -> Vec<Slot> {
        vec![
            Slot::value::<Scene>("scene"),
            Slot::value::<RefinedPersons>("refined"),
        ]
    }

    fn run(ctx: &Ctx, _: &NoParams, inputs: &Inputs) -> Result<Scene, StepError> {
        let scene = inputs.value::<Scene>("scene")?;
        let refined = inputs.value::<RefinedPersons>("refined")?;
        let refined: Vec<_> = refined.persons.iter().collect();
        let (out, notes) = refined_scene(scene, &refined);
        for n in notes {
            tracing::warn!(node = ctx.node, "{n}");
        }
        Ok(out)
    }

    fn export(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        crate::io::export_scene(scene, dir).map_err(StepError::internal)
    }
}
