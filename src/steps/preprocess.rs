//! `preprocess`: Stage 0 — clean the object trajectory (SPEC §4).
//!
//! Frames whose acceleration change is an outlier (robust z-score on |Δa|, median/MAD) or where
//! the object stops and jumps are marked invalid and refilled (cubic translation, slerp
//! rotation); see [`crate::motion::object_clean`].
//!
//! - Inputs: `scene` — a [`Scene`].
//! - Output: the [`Scene`] with a cleaned object trajectory and `repaired_frames` listing the
//!   repaired frames.
//! - Params: [`CleanParams`] (`threshold` = 6, `min-jerk-scale`, `max-repairs-fraction`).
//! - Key parts: upstream scene digest, params, `VERSION`.
//! - Export: the cleaned scene (`scene.toml` + arrays) and `repaired.json`.
//!
//! Versions: 1 — first version.

use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::io::fsutil;
use crate::motion::object_clean::{CleanParams, clean_object_track};
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// The `preprocess` step.
pub struct Preprocess;

impl Step for Preprocess {
    const NAME: &'static str = "preprocess";
    const VERSION: u32 = 1;
    type Params = CleanParams;
    type Output = Scene;

    fn slots() -> Vec<Slot> {
        vec![Slot::value::<Scene>("scene")]
    }

    fn validate(p: &CleanParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(_: &Ctx, p: &CleanParams, inputs: &Inputs) -> Result<Scene, StepError> {
        let scene = inputs.value::<Scene>("scene")?;
        let cleaned = clean_object_track(&scene.object.poses, scene.fps, p);
        let mut out = scene.clone();
        out.object.poses = cleaned.poses;
        let mut repaired = out.repaired_frames.clone();
        repaired.extend(cleaned.repaired);
        repaired.sort_unstable();
        repaired.dedup();
        out.repaired_frames = repaired;
        if !out.repaired_frames.is_empty() {
            tracing::info!(frames = ?out.repaired_frames, "object frames repaired");
        }
        Ok(out)
    }

    fn export(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let mut files = crate::io::export_scene(scene, dir).map_err(StepError::internal)?;
        let json = serde_json::to_string(&serde_json::json!({
            "fps": scene.fps,
            "frames": scene.frames(),
            "repaired-frames": scene.repaired_frames,
        }))
        .map_err(StepError::internal)?;
        let path = dir.join("repaired.json");
        fsutil::write_atomic(&path, format!("{json}\n").as_bytes()).map_err(StepError::internal)?;
        files.push(path);
        Ok(files)
    }
}
