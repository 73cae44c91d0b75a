//! `assemble`: Stage 2's result with hands — the Stage 1 grasps and transitions put on the
//! refined bodies (see [`crate::dno::assemble`]): 52-joint persons with per-frame hand poses
//! (`h ∈ R^51` per hand, object frame) and the object.
//!
//! - Inputs: `bodies` — the refined [`Scene`] (the `bodies` step); `contacts` —
//!   [`ContactPhases`]; `grasps` — the Stage 1 [`Grasps`]; `sdf` — the object's [`SdfGrid`];
//!   `hand` (optional) — the `hand-model` step's hands (default: the built-in hand).
//! - Output: [`Assembled`] (the 52-joint scene, the hands, the grasps as placed on the refined
//!   wrists — what `hand-metrics` measures through its `assembled` input — and the per-frame
//!   miss table).
//! - Params: [`TransitionParams`] (as the `hands` step).
//! - Key parts: upstream digests, the built-in hand (embedded), params, `VERSION`.
//! - Export: `scene.toml` + `.npy` (52-joint persons), `hands_<i>.npy` (`T × 2 × 51`),
//!   `scene.glb` (animated skeletons and object), `misses.csv` (person, hand, frame, target and
//!   gap in cm) and `misses.md` (per hand mean and max).
//!
//! Versions: 1 — first version.

use crate::dno::assemble::{Assembled, assemble, miss_summary};
use crate::geom::sdf::SdfGrid;
use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::grasp::Grasps;
use crate::grasp::transition::TransitionParams;
use crate::scene::Scene;
use crate::scene::phases::ContactPhases;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The `assemble` step.
pub struct Assemble;

impl Step for Assemble {
    const NAME: &'static str = "assemble";
    const VERSION: u32 = 1;
    type Params = TransitionParams;
    type Output = Assembled;

    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        super::shared::builtin_hand_data()
    }

    fn slots() -> Vec<Slot> {
        vec![
            Slot::value::<Scene>("bodies"),
            Slot::value::<ContactPhases>("contacts"),
            Slot::value::<Grasps>("grasps"),
            Slot::value::<SdfGrid>("sdf"),
            Slot::value::<crate::hand::HandModels>("hand").optional(),
        ]
    }

    fn validate(p: &TransitionParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(_: &Ctx, p: &TransitionParams, inputs: &Inputs) -> Result<Assembled, StepError> {
        let bodies = inputs.value::<Scene>("bodies")?;
        let phases = inputs.value::<ContactPhases>("contacts")?;
        let grasps = inputs.value::<Grasps>("grasps")?;
        let sdf = inputs.value::<SdfGrid>("sdf")?;
        let hand = super::shared::hands_or_builtin(inputs)?;
        assemble(bodies, phases, grasps, sdf, &hand, p).map_err(StepError::bad_input)
    }

    fn export(a: &Assembled, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let mut out = crate::io::export_scene(&a.scene, dir).map_err(StepError::internal)?;
        for (i, h) in a.hands.persons.iter().enumerate() {
            let path = dir.join(format!("hands_{i}.npy"));
            crate::io::npy::write_npy_f32(&path, &[h.frames, 2, 51], &h.hands)
                .map_err(StepError::internal)?;
            out.push(path);
        }
        let glb = dir.join("scene.glb");
        crate::io::glb_scene::write_scene_glb(&glb, &a.scene, &Default::default())
            .map_err(StepError::internal)?;
        out.push(glb);
        let mut csv = String::from("person,hand,frame,target_cm,gap_cm\n");
        for m in &a.misses {
            let _ = writeln!(
                csv,
                "{},{:?},{},{:.3},{:.3}",
                m.person,
                m.hand,
                m.frame,
                100.0 * m.target,
                100.0 * m.gap
            );
        }
        for (name, text) in [
            ("misses.csv", csv),
            ("misses.md", miss_summary(&a.misses, &a.scene.persons)),
        ] {
            let path = dir.join(name);
            crate::io::fsutil::write_atomic(&path, text.as_bytes()).map_err(StepError::internal)?;
            out.push(path);
        }
        Ok(out)
    }
}
