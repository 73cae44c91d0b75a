//! `butterworth`: the Butterworth smoothing baseline (SPEC §9) — every joint of every person (and optionally
//! the object translation) filtered along time.
//!
//! - Inputs: `scene` — a [`Scene`].
//! - Output: the smoothed [`Scene`].
//! - Params: [`ButterworthParams`] (order 4, 6 Hz, zero-phase).
//! - Key parts: upstream digest, params, `VERSION`.
//! - Export: the smoothed scene.
//!
//! Versions: 1 — first version.

use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::motion::smooth::{ButterworthParams, butterworth_scene};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// The `butterworth` step.
pub struct Butterworth;

impl Step for Butterworth {
    const NAME: &'static str = "butterworth";
    const VERSION: u32 = 1;
    type Params = ButterworthParams;
    type Output = Scene;

    fn slots() -> Vec<Slot> {
        vec![Slot::value::<Scene>("scene")]
    }

    fn validate(p: &ButterworthParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(_: &Ctx, p: &ButterworthParams, inputs: &Inputs) -> Result<Scene, StepError> {
        butterworth_scene(inputs.value::<Scene>("scene")?, p).map_err(StepError::bad_input)
    }

    fn export(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        crate::io::export_scene(scene, dir).map_err(StepError::internal)
    }
}
