//! What several steps share that is not itself a step: the built-in hand as embedded data, the
//! optional `hand` input with its built-in fallback, the scene label of a swept node, the
//! smoothing baselines' param errors, and the params of a step that has none.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use crate::graph::{Inputs, StepError};
use crate::hand::HandModels;

/// The built-in hand as embedded data of a step that may use it
/// ([`Step::embedded`](crate::graph::Step::embedded)): editing the committed asset re-runs the
/// steps that read it.
pub fn builtin_hand_data() -> Vec<(&'static str, &'static [u8])> {
    vec![(
        "hand/right_hand.json",
        crate::hand::asset::BUILTIN_RIGHT_JSON.as_bytes(),
    )]
}

/// The hands connected to a step's optional `hand` input, or the built-in ones.
pub fn hands_or_builtin<'a>(inputs: &'a Inputs) -> Result<Cow<'a, HandModels>, StepError> {
    match inputs.optional::<HandModels>("hand")? {
        Some(h) => Ok(Cow::Borrowed(h)),
        None => HandModels::builtin()
            .map(Cow::Owned)
            .map_err(StepError::internal),
    }
}

/// The scene label of a (possibly swept) node name: `evaluate[layout=x]` → `layout=x`, an
/// unswept node keeps its name.
pub fn scene_label(node: &str) -> String {
    node.split_once('[').map_or(node.to_string(), |(_, v)| {
        v.trim_end_matches(']').to_string()
    })
}

/// The parameters of a step that has none (`object-mesh`, `bodies`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}
