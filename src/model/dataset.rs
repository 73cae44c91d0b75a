//! The training data of the motion prior: clips → 20 fps joints → left–right mirrored copies →
//! HumanML3D features → normalisation stats → windows, with a held-out split by clip.
//!
//! # Recipe
//!
//! 1. Every clip of the source ([`super::clip_source`]) is read, checked and resampled to
//!    20 fps. A clip that fails (unreadable, non-finite joints, implausible size, broken
//!    skeleton, features that cannot be formed) is **skipped** with its reason logged and kept
//!    in [`Dataset::skipped`].
//! 2. Split by clip, independent of the seed: a clip is held out when the first 8 bytes of
//!    blake3(name), read as a fraction of 2⁶⁴, are below `held-out` (default 0.1), unless its
//!    clip list entry says `split = "train"` or `"held-out"`. An entry's `repeat = N` makes
//!    the trainer draw a training clip's windows N times as often (rare motions such as the
//!    box pick-ups weigh more than their few seconds); `group` names its action group.
//! 3. Training clips get a mirrored copy (`mirror`, default on): x ↦ −x and every left joint
//!    swapped with its right partner ([`mirror_joints`]). Held-out clips are not mirrored.
//! 4. Features of whole clips ([`to_features`], T − 1 frames each, canonicalised at the clip's
//!    first frame as HumanML3D does). The features are heading-invariant (velocities and joints
//!    in the root's facing frame), so a window is a crop of the clip's feature rows, as in MDM.
//! 5. [`Normalizer`] (HumanML3D block grouping) fitted on the training features only; every
//!    clip's features are stored normalised.
//! 6. Windows: a clip of `n` feature frames gives windows of length
//!    `L = min(window, ⌊n / length-step⌋ · length-step)` frames at starts `0, stride, 2·stride,
//!    …` plus one ending at the clip's end. Clips with `L < min-window` are skipped (a motion
//!    shorter than the window is **not padded**: padding would teach the prior frozen or
//!    reversed motion). The defaults — window 120 (6 s), stride 10 (0.5 s), length step 20,
//!    min window 40 — keep the many 3–5 s CMU walks (60–100-frame windows) in the data; the
//!    trainer batches windows of equal length.
//!
//! The [`Dataset::data_hash`] is blake3 over the canonical encoding of everything else.

use std::path::Path;

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::clip_source::{ClipMeta, PRIOR_FPS, list_source, read_clips, to_prior_rate};
use crate::features::{FEATURE_DIM, Normalizer, NormalizerConfig, to_features};
use crate::graph::step::{ParamError, check_count, check_range};
use crate::io::DataError;
use crate::scene::{MIRROR_PAIRS, NUM_BODY_JOINTS, Person};

/// Parameters of the data set (the `dataset` step's params).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct DatasetParams {
    /// Window length in feature frames at 20 fps (the prior's sequence length).
    #[serde(default = "default_window")]
    pub window: usize,
    /// Frames between window starts.
    #[serde(default = "default_stride")]
    pub stride: usize,
    /// Window lengths of shorter clips are multiples of this.
    #[serde(default = "default_length_step")]
    pub length_step: usize,
    /// Clips whose window would be shorter than this are skipped.
    #[serde(default = "default_min_window")]
    pub min_window: usize,
    /// Add left–right mirrored copies of the training clips.
    #[serde(default = "yes")]
    pub mirror: bool,
    /// Fraction of clips held out (by blake3 of the clip name).
    #[serde(default = "default_held_out")]
    pub held_out: f64,
}

fn default_window() -> usize {
    120
}
fn default_stride() -> usize {
    10
}
fn default_length_step() -> usize {
    20
}
fn default_min_window() -> usize {
    40
}
fn yes() -> bool {
    true
}
fn default_held_out() -> f64 {
    0.1
}

impl Default for DatasetParams {
    fn default() -> Self {
        DatasetParams {
            window: default_window(),
            stride: default_stride(),
            length_step: default_length_step(),
            min_window: default_min_window(),
            mirror: true,
            held_out: default_held_out(),
        }
    }
}

impl DatasetParams {
    /// Check the parameters, naming the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_count("window", self.window, 2..=usize::MAX)?;
        check_count("stride", self.stride, 1..=usize::MAX)?;
        check_count("length-step", self.length_step, 1..=self.window)?;
        check_count("min-window", self.min_window, 1..=self.window)?;
        check_range("held-out", self.held_out, 0.0..1.0)
    }
}

/// Which part of the data a clip belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Split {
    /// Used for training (and the stats).
    Train,
    /// Held out for evaluation.
    HeldOut,
}

/// Provenance of one clip (or its mirrored copy) in the data set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClipInfo {
    /// The clip's name in its source.
    pub name: String,
    /// Where it was read from.
    pub source: String,
    /// Its source frame rate.
    pub source_fps: f64,
    /// Frames at the source rate.
    pub source_frames: usize,
    /// Feature frames at 20 fps.
    pub frames: usize,
    /// Whether this is the mirrored copy.
    pub mirrored: bool,
    /// Train or held out.
    pub split: Split,
    /// The action group the clip list names (the evaluation reports per group).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<String>,
    /// A training clip's windows are drawn as if it were listed this many times.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub repeat: usize,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

/// A window: `len` feature frames of clip `clip` from `start`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Window {
    /// Index into [`Dataset::clips`].
    pub clip: usize,
    /// First feature frame.
    pub start: usize,
    /// Frames.
    pub len: usize,
}

/// A clip that was left out, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// The clip's name.
    pub name: String,
    /// The reason.
    pub reason: String,
}

/// The prepared training data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// The parameters it was built with.
    pub params: DatasetParams,
    /// Frame rate of the features (20).
    pub fps: f64,
    /// Normalisation statistics of the training features.
    pub stats: Normalizer,
    /// One entry per stored sequence (clips and mirrored copies).
    pub clips: Vec<ClipInfo>,
    /// Per clip, its **normalised** features `(frames, 263)` row-major.
    pub features: Vec<Vec<f32>>,
    /// Every window (both splits; a window's split is its clip's).
    pub windows: Vec<Window>,
    /// Clips left out.
    pub skipped: Vec<Skipped>,
    /// blake3 (hex) of everything above.
    pub data_hash: String,
}

/// Errors building a data set.
#[derive(Debug, Error)]
pub enum DatasetError {
    /// The source could not be listed.
    #[error(transparent)]
    Data(#[from] DataError),
    /// Bad parameters.
    #[error("dataset parameter {0}")]
    Params(ParamError),
    /// Nothing usable remained.
    #[error("no training windows: {0}")]
    Empty(String),
}

/// `(T, 22, 3)` joints mirrored left–right: x ↦ −x and [`MIRROR_PAIRS`] swapped.
pub fn mirror_joints(joints: &[Vec3]) -> Vec<Vec3> {
    let mut out: Vec<Vec3> = joints.iter().map(|p| Vec3::new(-p.x, p.y, p.z)).collect();
    for frame in out.chunks_exact_mut(NUM_BODY_JOINTS) {
        for (l, r) in MIRROR_PAIRS {
            frame.swap(l, r);
        }
    }
    out
}

/// Whether a clip is held out: blake3(name)'s first 8 bytes / 2⁶⁴ < `fraction`.
pub fn is_held_out(name: &str, fraction: f64) -> bool {
    let h = blake3::hash(name.as_bytes());
    let mut b = [0u8; 8];
    b.copy_from_slice(&h.as_bytes()[..8]);
    (u64::from_le_bytes(b) as f64 / 2f64.powi(64)) < fraction
}

/// The windows of a clip of `n` feature frames (see the module docs); empty when too short.
pub fn clip_windows(clip: usize, n: usize, p: &DatasetParams) -> Vec<Window> {
    let len = p.window.min(n / p.length_step * p.length_step);
    if len < p.min_window || len == 0 {
        return Vec::new();
    }
    let mut starts: Vec<usize> = (0..=n - len).step_by(p.stride).collect();
    if starts.last() != Some(&(n - len)) {
        starts.push(n - len);
    }
    starts
        .into_iter()
        .map(|start| Window { clip, start, len })
        .collect()
}

/// Build the data set of the clips in `source` (see the module docs).
pub fn build_dataset(source: &Path, params: &DatasetParams) -> Result<Dataset, DatasetError> {
    params.validate().map_err(DatasetError::Params)?;
    let refs = list_source(source)?;
    let converted = read_clips(&refs)
        .into_par_iter()
        .zip(refs.par_iter())
        .map(|((name, clip), r)| {
            let result = clip.map_err(|e| e.to_string()).and_then(|clip| {
                let person = to_prior_rate(&clip).map_err(|e| e.to_string())?;
                let origin = Origin {
                    source: clip.source.clone(),
                    fps: clip.fps,
                    frames: clip.person.frames(),
                };
                convert(&name, &origin, &person, params, &r.meta)
            });
            (name, result)
        })
        .collect();
    assemble(converted, params)
}

/// Build from clips already at 20 fps (tests and callers with joints in memory): each
/// `(name, person)`, checked like a read clip; a clip that fails is skipped with its reason.
pub fn build_from_persons(
    persons: &[(String, Person)],
    params: &DatasetParams,
) -> Result<Dataset, DatasetError> {
    params.validate().map_err(DatasetError::Params)?;
    let converted = persons
        .iter()
        .map(|(name, person)| {
            let path = Path::new(name.as_str());
            let result = crate::io::validate::validate_person(path, "joints", person)
                .and_then(|_| super::clip_source::check_skeleton(path, person))
                .map_err(|e| e.to_string())
                .and_then(|_| {
                    let origin = Origin {
                        source: name.clone(),
                        fps: PRIOR_FPS,
                        frames: person.frames(),
                    };
                    convert(name, &origin, person, params, &ClipMeta::default())
                });
            (name.clone(), result)
        })
        .collect();
    assemble(converted, params)
}

/// Where a clip came from (for [`ClipInfo`]).
struct Origin {
    source: String,
    fps: f64,
    frames: usize,
}

type Converted = Result<Vec<(ClipInfo, Vec<f32>)>, String>;

/// A 20 fps clip → its features and, for a training clip, those of its mirror.
fn convert(
    name: &str,
    origin: &Origin,
    person: &Person,
    params: &DatasetParams,
    meta: &ClipMeta,
) -> Converted {
    let held_out = meta
        .held_out
        .unwrap_or_else(|| is_held_out(name, params.held_out));
    let split = if held_out {
        Split::HeldOut
    } else {
        Split::Train
    };
    let mut variants = vec![(false, person.joints.clone())];
    if params.mirror && split == Split::Train {
        variants.push((true, mirror_joints(&person.joints)));
    }
    variants
        .into_iter()
        .map(|(mirrored, joints)| {
            let f = to_features(&joints, PRIOR_FPS as f32)
                .map_err(|e| format!("{}: features: {e}", origin.source))?;
            Ok((
                ClipInfo {
                    name: name.to_string(),
                    source: origin.source.clone(),
                    source_fps: origin.fps,
                    source_frames: origin.frames,
                    frames: f.frames,
                    mirrored,
                    split,
                    group: meta.group.clone(),
                    repeat: if split == Split::Train {
                        meta.repeat
                    } else {
                        1
                    },
                },
                f.data,
            ))
        })
        .collect()
}

fn assemble(
    converted: Vec<(String, Converted)>,
    params: &DatasetParams,
) -> Result<Dataset, DatasetError> {
    let mut clips = Vec::new();
    let mut features = Vec::new();
    let mut skipped = Vec::new();
    for (name, result) in converted {
        match result {
            Ok(variants) => {
                let n = variants[0].0.frames;
                if clip_windows(0, n, params).is_empty() {
                    let reason = format!(
                        "{n} frames at 20 fps: shorter than the minimum window of {} frames \
                         (not padded)",
                        params.min_window
                    );
                    tracing::warn!("dataset: skipping clip `{name}`: {reason}");
                    skipped.push(Skipped { name, reason });
                    continue;
                }
                for (info, f) in variants {
                    clips.push(info);
                    features.push(f);
                }
            }
            Err(reason) => {
                tracing::warn!("dataset: skipping clip `{name}`: {reason}");
                skipped.push(Skipped { name, reason });
            }
        }
    }
    let train: Vec<&[f32]> = clips
        .iter()
        .zip(&features)
        .filter(|(c, _)| c.split == Split::Train)
        .map(|(_, f)| f.as_slice())
        .collect();
    if train.is_empty() {
        return Err(DatasetError::Empty(format!(
            "{} clips usable, none in the training split; {} skipped{}",
            clips.len(),
            skipped.len(),
            skipped
                .first()
                .map(|s| format!(" (first: `{}`: {})", s.name, s.reason))
                .unwrap_or_default()
        )));
    }
    let stats = Normalizer::fit(&train, FEATURE_DIM, &NormalizerConfig::default())
        .map_err(|e| DatasetError::Empty(e.to_string()))?;
    for f in &mut features {
        stats
            .normalise(f)
            .map_err(|e| DatasetError::Empty(e.to_string()))?;
    }
    let windows: Vec<Window> = clips
        .iter()
        .enumerate()
        .flat_map(|(i, c)| clip_windows(i, c.frames, params))
        .collect();
    if !skipped.is_empty() {
        tracing::info!(
            "dataset: {} clips skipped, {} sequences kept",
            skipped.len(),
            clips.len()
        );
    }
    let mut ds = Dataset {
        params: params.clone(),
        fps: PRIOR_FPS,
        stats,
        clips,
        features,
        windows,
        skipped,
        data_hash: String::new(),
    };
    ds.data_hash = ds.content_hash();
    Ok(ds)
}

impl Dataset {
    /// blake3 (hex) over the canonical encoding of the data set without its hash.
    pub fn content_hash(&self) -> String {
        let mut copy_hash = blake3::Hasher::new();
        let parts = (
            &self.params,
            self.fps,
            &self.stats,
            &self.clips,
            &self.windows,
            &self.skipped,
        );
        copy_hash.update(&serde_json::to_vec(&parts).unwrap_or_default());
        for f in &self.features {
            for v in f {
                copy_hash.update(&v.to_le_bytes());
            }
        }
        copy_hash.finalize().to_hex().to_string()
    }

    /// The windows of one split.
    pub fn split_windows(&self, split: Split) -> Vec<Window> {
        self.windows
            .iter()
            .filter(|w| self.clips[w.clip].split == split)
            .copied()
            .collect()
    }

    /// The normalised features of a window, `(len, 263)` row-major.
    pub fn window_features(&self, w: &Window) -> &[f32] {
        &self.features[w.clip][w.start * FEATURE_DIM..(w.start + w.len) * FEATURE_DIM]
    }

    /// A one-line summary for logs.
    pub fn summary(&self) -> String {
        let count = |s| {
            self.clips
                .iter()
                .filter(|c| c.split == s && !c.mirrored)
                .count()
        };
        format!(
            "{} train clips (+{} mirrored), {} held out, {} skipped; {} train windows, {} \
             held-out windows; data {}",
            count(Split::Train),
            self.clips.iter().filter(|c| c.mirrored).count(),
            count(Split::HeldOut),
            self.skipped.len(),
            self.split_windows(Split::Train).len(),
            self.split_windows(Split::HeldOut).len(),
            &self.data_hash[..16]
        )
    }
}

#[cfg(test)]
#[path = "dataset_tests.rs"]
mod tests;
