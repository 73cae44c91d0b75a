//! `hand-model`: the hand model of Stage 1 — the built-in MakeHuman hand, or a user-supplied
//! model file behind the same [`HandSource`] trait (SPEC §3; see [`crate::hand::model_file`]).
//!
//! - Inputs: `model` (optional file): a mochi hand asset `.json`, a MANO `.npz` or an SMPL-X
//!   `.npz`; without it, the built-in hand.
//! - Output: [`HandModels`] (`[left, right]`, left = mirrored right), taken by the `hand` input
//!   of `grasp`, `hands` and `hand-metrics` (connect the same node to all three).
//! - Params: [`HandModelParams`]: `format` = `mochi` | `mano` | `smplx` (default `mochi`),
//!   `side` = `right` | `left` — the hand a MANO file models (default `right`).
//! - Key parts: the model file's digest, the built-in hand (embedded), params, `VERSION`.
//! - Export: `right_hand.json` (the derived right-hand asset, for inspection; it derives from
//!   the user's model file, so its licence applies).
//!
//! Versions: 1 — first version; 2 — four heel keypoints in the derived asset.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::hand::{Builtin, HandModels, HandSource, ModelFile, ModelFormat};
use crate::scene::Hand;

/// The `hand-model` step.
pub struct HandModelStep;

/// Parameters of [`HandModelStep`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct HandModelParams {
    /// Format of the `model` file.
    #[serde(default)]
    pub format: ModelFormat,
    /// The hand a MANO file models.
    #[serde(default = "right")]
    pub side: Hand,
}

fn right() -> Hand {
    Hand::Right
}

impl Default for HandModelParams {
    fn default() -> Self {
        Self {
            format: ModelFormat::Mochi,
            side: Hand::Right,
        }
    }
}

impl Step for HandModelStep {
    const NAME: &'static str = "hand-model";
    const VERSION: u32 = 2;
    type Params = HandModelParams;
    type Output = HandModels;

    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        super::shared::builtin_hand_data()
    }

    fn slots() -> Vec<Slot> {
        vec![Slot::file("model").optional()]
    }

    fn run(_: &Ctx, p: &HandModelParams, inputs: &Inputs) -> Result<HandModels, StepError> {
        let source: Box<dyn HandSource> = match inputs.optional_file("model") {
            Some(f) => Box::new(ModelFile {
                path: f.path.clone(),
                format: p.format,
                side: p.side,
            }),
            None if p.format == ModelFormat::Mochi => Box::new(Builtin),
            None => {
                return Err(StepError::bad_input(format!(
                    "`format = \"{}\"` needs a `model` file input",
                    match p.format {
                        ModelFormat::Mano => "mano",
                        _ => "smplx",
                    }
                )));
            }
        };
        HandModels::from_source(source.as_ref()).map_err(StepError::bad_input)
    }

    fn export(hands: &HandModels, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let path = dir.join("right_hand.json");
        hands.hands[1].save(&path).map_err(StepError::internal)?;
        Ok(vec![path])
    }
}
