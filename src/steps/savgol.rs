//! `savgol`: the Savitzky–Golay smoothing baseline (SPEC §9) — every joint of every person (and optionally
//! the object translation) filtered along time.
//!
//! - Inputs: `scene` — a [`Scene`].
//! - Output: the smoothed [`Scene`].
//! - Params: [`SavGolParams`] (window 9, order 3).
//! - Key parts: upstream digest, params, `VERSION`.
//! - Export: the smoothed scene.
//!
//! Versions: 1 — first version.

use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::motion::smooth::{SavGolParams, savgol_scene};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// The `savgol` step.
pub struct SavGol;

impl Step for SavGol {
    const NAME: &'static str = "savgol";
    const VERSION: u32 = 1;
    type Params = SavGolParams;
    type Output = Scene;

    fn slots() -> Vec<Slot> {
        vec![Slot::value::<Scene>("scene")]
    }

    fn validate(p: &SavGolParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(_: &Ctx, p: &SavGolParams, inputs: &Inputs) -> Result<Scene, StepError> {
        savgol_scene(inputs.value::<Scene>("scene")?, p).map_err(StepError::bad_input)
    }

    fn export(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        crate::io::export_scene(scene, dir).map_err(StepError::internal)
    }
}
