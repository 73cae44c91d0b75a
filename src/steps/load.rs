//! `load`: read a scene manifest and every part it names, validate, and resample.
//!
//! - Inputs: `scene` — a file, the scene manifest (SPEC §2).
//! - Output: [`Scene`].
//! - Params: `fps` — resample every part to this rate (optional; default: keep the file's).
//! - Key parts: the manifest's digest (slot `scene`) and the digest of every file it names
//!   (labelled by their path relative to the manifest), the params, `VERSION`.
//! - Export: the scene re-written as a manifest + `.npy` arrays + mesh (`scene.toml`).
//!
//! Versions: 1 — first version.

use crate::graph::step::{ParamError, check_range};
use crate::graph::{Ctx, FileInput, Inputs, Slot, Step, StepError};
use crate::io::manifest;
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The `load` step.
pub struct Load;

/// Parameters of [`Load`].
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct LoadParams {
    /// Resample the scene to this frame rate.
    #[serde(default)]
    pub fps: Option<f64>,
}

impl Step for Load {
    const NAME: &'static str = "load";
    const VERSION: u32 = 1;
    type Params = LoadParams;
    type Output = Scene;

    fn slots() -> Vec<Slot> {
        vec![Slot::file("scene")]
    }

    fn validate(p: &LoadParams) -> Result<(), ParamError> {
        p.fps
            .map_or(Ok(()), |f| check_range("fps", f, 1.0..=1000.0))
    }

    fn extra_files(
        _: &LoadParams,
        files: &BTreeMap<String, FileInput>,
    ) -> Result<Vec<(String, PathBuf)>, StepError> {
        let manifest_path = &files
            .get("scene")
            .ok_or_else(|| StepError::internal("no `scene` input"))?
            .path;
        let base = manifest_path.parent().unwrap_or(Path::new("."));
        let parts = manifest::scene_files(manifest_path).map_err(StepError::bad_input)?;
        Ok(parts
            .into_iter()
            .filter(|p| p != manifest_path)
            .map(|p| {
                let rel = p.strip_prefix(base).unwrap_or(&p);
                let label = match p.file_name() {
                    Some(_) if rel.is_relative() => rel.to_string_lossy().into_owned(),
                    _ => p
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default(),
                };
                (format!("scene/{label}"), p)
            })
            .collect())
    }

    fn run(_: &Ctx, p: &LoadParams, inputs: &Inputs) -> Result<Scene, StepError> {
        let path = &inputs.file("scene")?.path;
        let scene = manifest::read_scene(path).map_err(StepError::bad_input)?;
        Ok(match p.fps {
            Some(fps) if (fps - scene.fps).abs() > 1e-9 => {
                crate::motion::resample::resample_scene(&scene, fps)
            }
            _ => scene,
        })
    }

    fn export(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        crate::io::export_scene(scene, dir).map_err(StepError::internal)
    }
}
