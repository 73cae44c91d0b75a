//! `noise`: the noisy-capture recipe (SPEC §9) applied to a ground-truth scene.
//!
//! - Inputs: `truth` — a [`GroundTruth`] (from `compose`).
//! - Output: the noisy [`Scene`].
//! - Params: [`NoiseParams`] (15 cm root, 2 cm joints, Gaussian-filtered uniform noise;
//!   optional object jitter, stalls and spikes).
//! - Key parts: upstream digest, params, derived seed, `VERSION`.
//! - Export: the noisy scene (`scene.toml` + arrays + mesh).
//!
//! Versions: 1 — first version.

use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::motion::compose::GroundTruth;
use crate::motion::noise::{NoiseParams, add_noise};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// The `noise` step.
pub struct Noise;

impl Step for Noise {
    const NAME: &'static str = "noise";
    const VERSION: u32 = 1;
    const USES_SEED: bool = true;
    type Params = NoiseParams;
    type Output = Scene;

    fn slots() -> Vec<Slot> {
        vec![Slot::value::<GroundTruth>("truth")]
    }

    fn validate(p: &NoiseParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(ctx: &Ctx, p: &NoiseParams, inputs: &Inputs) -> Result<Scene, StepError> {
        let truth = inputs.value::<GroundTruth>("truth")?;
        let (scene, report) = add_noise(&truth.scene, p, ctx.seed);
        tracing::debug!(node = ctx.node, ?report, "noise added");
        Ok(scene)
    }

    fn export(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        crate::io::export_scene(scene, dir).map_err(StepError::internal)
    }
}
