//! `compose`: a ground-truth multi-person scene from real clips (see [`crate::motion::compose`]).
//!
//! - Inputs: `clip-a` (file, `.npy` `(T,22,3)`), `clip-b` (optional file, the second clip of a
//!   handover), `mesh` (optional file; without it `shape` builds a procedural object).
//! - Output: [`GroundTruth`] (the scene and its exact per-hand contact labels).
//! - Params: [`ComposeStepParams`]: the layout parameters, `clip-fps`, `shape`, `mesh-scale`.
//! - Key parts: the clips' and mesh's digests, params, derived seed (grasp jitter), `VERSION`.
//! - Export: the scene (`scene.toml` + arrays + mesh) and `contact.json`.
//!
//! Versions: 1 — first version; 2 — wrists 5 mm outside vertical faces too (the offset follows
//! the closest face's normal for a grasp point on the surface; it was +y, which left the wrist
//! on the face of boxes and tables).

use crate::geom::shapes::Shape;
use crate::graph::step::{ParamError, check_positive, check_range};
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::motion::compose::{ComposeParams, GroundTruth, Layout, compose};
use crate::scene::Person;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `compose` step.
pub struct Compose;

/// Parameters of [`Compose`]: the layout's ([`ComposeParams`], same keys and defaults) and
/// the inputs' (`clip-fps`, `shape`, `mesh-scale`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct ComposeStepParams {
    /// [`ComposeParams::layout`].
    pub layout: Layout,
    /// [`ComposeParams::persons`].
    #[serde(default = "four")]
    pub persons: usize,
    /// [`ComposeParams::gap`].
    #[serde(default = "gap")]
    pub gap: f32,
    /// [`ComposeParams::grasp_jitter`].
    #[serde(default = "jitter")]
    pub grasp_jitter: f32,
    /// [`ComposeParams::max_frames`].
    #[serde(default)]
    pub max_frames: Option<usize>,
    /// Frame rate of the clip files (the scene keeps it).
    #[serde(default = "default_fps")]
    pub clip_fps: f64,
    /// The procedural object used when no `mesh` file is connected.
    #[serde(default)]
    pub shape: Option<Shape>,
    /// Scale applied to the `mesh` file.
    #[serde(default = "one")]
    pub mesh_scale: f32,
}

impl ComposeStepParams {
    /// The params of `layout` with every other key at its default (as a pipeline that names
    /// only `layout`).
    pub fn new(layout: Layout) -> Self {
        ComposeStepParams {
            layout,
            persons: four(),
            gap: gap(),
            grasp_jitter: jitter(),
            max_frames: None,
            clip_fps: default_fps(),
            shape: None,
            mesh_scale: one(),
        }
    }

    fn layout_params(&self) -> ComposeParams {
        let ComposeStepParams {
            layout,
            persons,
            gap,
            grasp_jitter,
            max_frames,
            ..
        } = self;
        ComposeParams {
            layout: *layout,
            persons: *persons,
            gap: *gap,
            grasp_jitter: *grasp_jitter,
            max_frames: *max_frames,
        }
    }
}

fn four() -> usize {
    ComposeParams::default().persons
}
fn gap() -> f32 {
    ComposeParams::default().gap
}
fn jitter() -> f32 {
    ComposeParams::default().grasp_jitter
}
fn default_fps() -> f64 {
    30.0
}
fn one() -> f32 {
    1.0
}

/// Read a `(T,22,3)` clip.
pub fn read_clip(path: &Path, name: &str) -> Result<Person, crate::io::DataError> {
    let (shape, data) = crate::io::npy::read_npy_f32(path)?;
    let p = crate::io::validate::person_from_array(path, "joints", name, &shape, &data)?;
    crate::io::validate::validate_person(path, "joints", &p)?;
    Ok(p)
}

/// The step's work on plain files (also `mochi compose`): read and check the clips, take the
/// object from the `mesh` file (scaled by `mesh-scale`, checked, brought into the canonical
/// frame) or else from `shape`, and compose with `seed`. Every failure is bad input.
pub fn compose_files(
    clip_a: &Path,
    clip_b: Option<&Path>,
    mesh: Option<&Path>,
    p: &ComposeStepParams,
    seed: u64,
) -> Result<GroundTruth, StepError> {
    let mut clips = vec![read_clip(clip_a, "a").map_err(StepError::bad_input)?];
    if let Some(f) = clip_b {
        clips.push(read_clip(f, "b").map_err(StepError::bad_input)?);
    }
    let mesh = match (mesh, &p.shape) {
        (Some(f), _) => {
            let m = crate::io::mesh::read_mesh(f, p.mesh_scale).map_err(StepError::bad_input)?;
            crate::io::mesh::validate_mesh(f, &m).map_err(StepError::bad_input)?;
            crate::geom::shapes::canonicalize(m, false)
        }
        (None, Some(shape)) => shape.mesh(),
        (None, None) => {
            return Err(StepError::bad_input(
                "`compose` needs a `mesh` input or a `shape` param",
            ));
        }
    };
    compose(&clips, p.clip_fps, &mesh, &p.layout_params(), seed).map_err(StepError::bad_input)
}

impl Step for Compose {
    const NAME: &'static str = "compose";
    const VERSION: u32 = 2;
    const USES_SEED: bool = true;
    type Params = ComposeStepParams;
    type Output = GroundTruth;

    fn slots() -> Vec<Slot> {
        vec![
            Slot::file("clip-a"),
            Slot::file("clip-b").optional(),
            Slot::file("mesh").optional(),
        ]
    }

    fn validate(p: &ComposeStepParams) -> Result<(), ParamError> {
        check_range("clip-fps", p.clip_fps, 1.0..)?;
        if let Some(s) = &p.shape {
            s.check().map_err(|m| ParamError::new("shape", m))?;
        }
        check_positive("mesh-scale", p.mesh_scale)
    }

    fn run(ctx: &Ctx, p: &ComposeStepParams, inputs: &Inputs) -> Result<GroundTruth, StepError> {
        compose_files(
            &inputs.file("clip-a")?.path,
            inputs.optional_file("clip-b").map(|f| f.path.as_path()),
            inputs.optional_file("mesh").map(|f| f.path.as_path()),
            p,
            ctx.seed,
        )
    }

    fn export(gt: &GroundTruth, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let mut files = crate::io::export_scene(&gt.scene, dir).map_err(StepError::internal)?;
        let json = serde_json::to_string(&serde_json::json!({
            "persons": gt.scene.persons.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
            "contact": gt.contact.iter().map(|hands| {
                hands.iter().map(|h| ranges(h)).collect::<Vec<_>>()
            }).collect::<Vec<_>>(),
        }))
        .map_err(StepError::internal)?;
        let path = dir.join("contact.json");
        crate::io::fsutil::write_atomic(&path, format!("{json}\n").as_bytes())
            .map_err(StepError::internal)?;
        files.push(path);
        Ok(files)
    }
}

/// `[start, end)` runs of `true`.
pub fn ranges(v: &[bool]) -> Vec<[usize; 2]> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, b) in v.iter().chain(std::iter::once(&false)).enumerate() {
        match (start, *b) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                out.push([s, i]);
                start = None;
            }
            _ => {}
        }
    }
    out
}
