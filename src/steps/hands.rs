//! `hands`: Stage 1 transitions (SPEC §5 "Transitions", paper §3.2): per-frame hand poses of
//! every person — body-attached and relaxed when free, closing in the pre-contact second, the
//! optimised grasp during contact, opening in the post-contact second.
//!
//! - Inputs: `scene` — a [`Scene`]; `contacts` — [`ContactPhases`]; `grasps` — [`Grasps`] (from
//!   the `grasp` step); `sdf` — the object's [`SdfGrid`]; `hand` (optional) — the
//!   `hand-model` step's hands (default: the built-in hand; use the grasp step's).
//! - Output: [`SceneHands`] (per person `T × 2 × 51` object-frame hand poses, `T × 52 × 3` world
//!   joints, closing weights, states, push-out flags).
//! - Params: [`TransitionParams`] (`max-distance` 0.15 m, `rest` = `prior-mean` | `flat`,
//!   `clearance` 1 mm, `open-steps` 10, `rotation-lead` 0.7).
//! - Key parts: upstream digests, the built-in hand (embedded), params, `VERSION`.
//! - Export: `hands.json` (per person and frame the state and closing weight of each hand) and
//!   `joints52.npy` per person (`T × 52 × 3`, f32).
//!
//! Versions: 1 — first version.

use crate::geom::sdf::SdfGrid;
use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::grasp::Grasps;
use crate::grasp::transition::{SceneHands, TransitionParams, scene_hands};
use crate::scene::phases::ContactPhases;
use crate::scene::{NUM_HAND_LAYOUT_JOINTS, Scene};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The `hands` step.
pub struct Hands;

impl Step for Hands {
    const NAME: &'static str = "hands";
    const VERSION: u32 = 1;
    type Params = TransitionParams;
    type Output = SceneHands;

    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        super::shared::builtin_hand_data()
    }

    fn slots() -> Vec<Slot> {
        vec![
            Slot::value::<Scene>("scene"),
            Slot::value::<ContactPhases>("contacts"),
            Slot::value::<Grasps>("grasps"),
            Slot::value::<SdfGrid>("sdf"),
            Slot::value::<crate::hand::HandModels>("hand").optional(),
        ]
    }

    fn validate(p: &TransitionParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(_: &Ctx, p: &TransitionParams, inputs: &Inputs) -> Result<SceneHands, StepError> {
        let scene = inputs.value::<Scene>("scene")?;
        let phases = inputs.value::<ContactPhases>("contacts")?;
        let grasps = inputs.value::<Grasps>("grasps")?;
        let sdf = inputs.value::<SdfGrid>("sdf")?;
        let hand = super::shared::hands_or_builtin(inputs)?;
        scene_hands(scene, phases, grasps, sdf, &hand, p).map_err(StepError::bad_input)
    }

    fn export(hands: &SceneHands, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        #[derive(Serialize)]
        struct Summary<'a> {
            name: &'a str,
            frames: usize,
            states: &'a [[crate::grasp::transition::HandState; 2]],
            closing: &'a [[f32; 2]],
            pushed_frames: usize,
        }
        let summary: Vec<Summary> = hands
            .persons
            .iter()
            .map(|p| Summary {
                name: &p.name,
                frames: p.frames,
                states: &p.states,
                closing: &p.closing,
                pushed_frames: p.pushed.iter().filter(|f| f[0] || f[1]).count(),
            })
            .collect();
        let json = serde_json::to_string(&summary).map_err(StepError::internal)?;
        let mut out = vec![dir.join("hands.json")];
        crate::io::fsutil::write_atomic(&out[0], format!("{json}\n").as_bytes())
            .map_err(StepError::internal)?;
        for (i, p) in hands.persons.iter().enumerate() {
            let path = dir.join(format!("joints52_{i}.npy"));
            let shape = [p.frames, NUM_HAND_LAYOUT_JOINTS, 3];
            crate::io::npy::write_npy_f32(&path, &shape, &p.joints52)
                .map_err(StepError::internal)?;
            out.push(path);
        }
        Ok(out)
    }
}
