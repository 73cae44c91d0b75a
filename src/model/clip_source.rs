//! Where the training clips of the motion prior come from, and reading them as `(T, 22, 3)`
//! joints at the prior's 20 fps.
//!
//! A source is one file:
//!
//! - a **CMU archive** `*.tar.gz` (`cmu_mocap_expmap.tar.gz`, SPEC §3): every clip in it, read
//!   with the 38-joint skeleton `skeleton_cmu38.json` found next to the archive, converted by
//!   [`crate::io::cmu::clip_to_person_grounded`] at [`CMU_CSV_FPS`];
//! - a **clip list** `*.toml`: `[[clip]]` tables with `file` (relative to the list) and
//!   optional `name`, `fps` and `scale`. The index written by `mochi assets cmu`
//!   (`assets/cmu/clips.toml`) is such a list; its other keys are ignored. A top-level `fps`
//!   is the default of the entries, a top-level `skeleton` names the CMU skeleton for CSV
//!   entries. By extension a file is `.npy` joints `(T, 22, 3)` (needs an `fps`), `.bvh` (a CMU
//!   BVH, [`JointMap::cmu`], metres × `scale`, fps from the file) or `.txt`/`.csv` (a CMU
//!   expmap clip, 120 fps).
//!
//! Every clip is then checked (finite, plausible size — [`validate_person`] — and bone lengths
//! that stay put, [`check_skeleton`]) and resampled to [`PRIOR_FPS`] (cubic per joint).

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::Deserialize;

use crate::io::DataError;
use crate::io::bvh::read_bvh;
use crate::io::bvh_map::JointMap;
use crate::io::cmu::{
    CMU_CSV_FPS, CmuSkeleton, clip_to_person_grounded, list_clips, read_clip_csv,
    read_clips_from_tar,
};
use crate::io::validate::validate_person;
use crate::motion::resample::resample_person;
use crate::scene::{KINEMATIC_CHAINS, NUM_BODY_JOINTS, Person};

/// The frame rate of the prior (SPEC §1, HumanML3D).
pub const PRIOR_FPS: f64 = 20.0;
/// The skeleton file looked for next to a CMU archive.
pub const CMU_SKELETON_FILE: &str = "skeleton_cmu38.json";
/// A bone whose length varies by more than this fraction of its median (max − min) is broken.
pub const MAX_BONE_VARIATION: f32 = 0.5;

/// One clip to read.
#[derive(Clone, Debug, PartialEq)]
pub enum ClipFile {
    /// `(T, 22, 3)` joints in metres at `fps`.
    Npy {
        /// The file.
        path: PathBuf,
        /// Its frame rate.
        fps: f64,
    },
    /// A CMU BVH, metres × `scale`.
    Bvh {
        /// The file.
        path: PathBuf,
        /// Unit scale.
        scale: f32,
    },
    /// A CMU expmap CSV clip (120 fps) with its skeleton JSON.
    CmuCsv {
        /// The clip.
        path: PathBuf,
        /// The 38-joint skeleton.
        skeleton: PathBuf,
    },
    /// A clip inside a CMU archive.
    CmuArchive {
        /// The archive.
        archive: PathBuf,
        /// The skeleton JSON.
        skeleton: PathBuf,
    },
}

/// A named clip of a source.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipRef {
    /// The clip's name (unique in the source; decides the held-out split).
    pub name: String,
    /// Where it is.
    pub file: ClipFile,
    /// What a clip list says about it beyond the file.
    pub meta: ClipMeta,
}

/// A clip list entry's optional keys: `split = "train" | "held-out"` (overrides the split by
/// name hash), `group` (the action group the evaluation reports per, e.g. `pick-up`) and
/// `repeat` (a training clip's windows are drawn as if listed this many times: rare motions
/// weigh more than their length).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ClipMeta {
    /// `Some(true)` held out, `Some(false)` trained on, `None` by the name hash.
    pub held_out: Option<bool>,
    /// The action group, if the list names one.
    pub group: Option<String>,
    /// Sampling weight of the clip's training windows (≥ 1).
    pub repeat: usize,
}

impl Default for ClipMeta {
    fn default() -> Self {
        Self {
            held_out: None,
            group: None,
            repeat: 1,
        }
    }
}

#[derive(Deserialize)]
struct ListFile {
    #[serde(default)]
    fps: Option<f64>,
    #[serde(default)]
    skeleton: Option<PathBuf>,
    #[serde(default)]
    clip: Vec<ListEntry>,
}

#[derive(Deserialize)]
struct ListEntry {
    file: PathBuf,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    fps: Option<f64>,
    #[serde(default)]
    scale: Option<f32>,
    #[serde(default)]
    split: Option<String>,
    #[serde(default)]
    group: Option<String>,
    #[serde(default)]
    repeat: Option<usize>,
}

/// The clips of a source file (see the module docs), in a deterministic order. Reading an
/// archive lists its members; the clips themselves are read by [`read_clips`].
pub fn list_source(source: &Path) -> Result<Vec<ClipRef>, DataError> {
    let name = source.to_string_lossy();
    if name.ends_with(".tar.gz") || name.ends_with(".tgz") {
        let skeleton = source
            .parent()
            .unwrap_or(Path::new("."))
            .join(CMU_SKELETON_FILE);
        return Ok(list_clips(source)?
            .into_iter()
            .map(|name| ClipRef {
                name,
                file: ClipFile::CmuArchive {
                    archive: source.to_path_buf(),
                    skeleton: skeleton.clone(),
                },
                meta: ClipMeta::default(),
            })
            .collect());
    }
    let text = crate::io::fsutil::read_text(source)?;
    let list: ListFile =
        toml::from_str(&text).map_err(|e| DataError::parse(source, "TOML", e.message()))?;
    let dir = source.parent().unwrap_or(Path::new("."));
    let mut refs = Vec::with_capacity(list.clip.len());
    for (i, e) in list.clip.into_iter().enumerate() {
        let path = dir.join(&e.file);
        let field = format!("clip[{i}]");
        let ext = e
            .file
            .extension()
            .map(|x| x.to_string_lossy().to_ascii_lowercase());
        let file = match ext.as_deref() {
            Some("npy") => {
                let fps = e.fps.or(list.fps).ok_or_else(|| {
                    DataError::invalid(source, &field, None, "an .npy clip needs an `fps`")
                })?;
                if !(fps.is_finite() && fps > 0.0) {
                    return Err(DataError::invalid(
                        source,
                        format!("{field}.fps"),
                        None,
                        format!("{fps} is not a positive frame rate"),
                    ));
                }
                ClipFile::Npy { path, fps }
            }
            Some("bvh") => ClipFile::Bvh {
                path,
                scale: e.scale.unwrap_or(1.0),
            },
            Some("txt") | Some("csv") => ClipFile::CmuCsv {
                path,
                skeleton: dir.join(list.skeleton.clone().ok_or_else(|| {
                    DataError::invalid(
                        source,
                        "skeleton",
                        None,
                        "CMU CSV clips need a top-level `skeleton` (the 38-joint JSON)",
                    )
                })?),
            },
            _ => {
                return Err(DataError::invalid(
                    source,
                    format!("{field}.file"),
                    None,
                    format!(
                        "`{}`: unknown clip format (expected .npy, .bvh, .txt or .csv)",
                        e.file.display()
                    ),
                ));
            }
        };
        let name = e
            .name
            .unwrap_or_else(|| e.file.with_extension("").to_string_lossy().into_owned());
        let held_out = match e.split.as_deref() {
            None => None,
            Some("train") => Some(false),
            Some("held-out") => Some(true),
            Some(other) => {
                return Err(DataError::invalid(
                    source,
                    format!("{field}.split"),
                    None,
                    format!("`{other}`: expected `train` or `held-out`"),
                ));
            }
        };
        let repeat = e.repeat.unwrap_or(1);
        if !(1..=1000).contains(&repeat) {
            return Err(DataError::invalid(
                source,
                format!("{field}.repeat"),
                None,
                format!("{repeat}: expected 1 to 1000"),
            ));
        }
        let meta = ClipMeta {
            held_out,
            group: e.group,
            repeat,
        };
        refs.push(ClipRef { name, file, meta });
    }
    Ok(refs)
}

/// The files a source reads besides itself (their content enters the dataset key).
pub fn source_files(refs: &[ClipRef]) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = Vec::new();
    for r in refs {
        let (a, b) = match &r.file {
            ClipFile::Npy { path, .. } | ClipFile::Bvh { path, .. } => (path.clone(), None),
            ClipFile::CmuCsv { path, skeleton } => (path.clone(), Some(skeleton.clone())),
            ClipFile::CmuArchive { skeleton, .. } => (skeleton.clone(), None),
        };
        for f in std::iter::once(a).chain(b) {
            if !files.contains(&f) {
                files.push(f);
            }
        }
    }
    files
}

/// A clip read at its source rate.
pub struct RawClip {
    /// The clip's name.
    pub name: String,
    /// Where it came from, for provenance.
    pub source: String,
    /// The joints at `fps`.
    pub person: Person,
    /// The source frame rate.
    pub fps: f64,
}

/// The rows of an archive's clips: (archive, skeleton, clips or the read error).
type ArchiveRows = (
    PathBuf,
    PathBuf,
    Result<Vec<(String, Vec<Vec<f32>>)>, String>,
);

/// Read every clip (archives in one pass each): per clip the person at its source rate, or
/// the reason it could not be read. Order follows `refs`.
pub fn read_clips(refs: &[ClipRef]) -> Vec<(String, Result<RawClip, DataError>)> {
    let mut out: Vec<(String, Result<RawClip, DataError>)> = Vec::with_capacity(refs.len());
    // Archive members, grouped per (archive, skeleton) in one streaming read.
    let mut archive_rows: Vec<ArchiveRows> = Vec::new();
    for r in refs {
        if let ClipFile::CmuArchive { archive, skeleton } = &r.file
            && !archive_rows
                .iter()
                .any(|(a, s, _)| a == archive && s == skeleton)
        {
            let names: Vec<&str> = refs
                .iter()
                .filter(
                    |o| matches!(&o.file, ClipFile::CmuArchive { archive: a, .. } if a == archive),
                )
                .map(|o| o.name.as_str())
                .collect();
            let rows = read_clips_from_tar(archive, &names).map_err(|e| e.to_string());
            archive_rows.push((archive.clone(), skeleton.clone(), rows));
        }
    }
    for r in refs {
        let result =
            match &r.file {
                ClipFile::Npy { path, fps } => read_npy_clip(path, &r.name).map(|person| RawClip {
                    name: r.name.clone(),
                    source: path.display().to_string(),
                    person,
                    fps: *fps,
                }),
                ClipFile::Bvh { path, scale } => read_bvh(path).and_then(|bvh| {
                    let joints = bvh.to_body_joints(&JointMap::cmu(), *scale)?;
                    Ok(RawClip {
                        name: r.name.clone(),
                        source: path.display().to_string(),
                        person: person(&r.name, joints),
                        fps: bvh.fps(),
                    })
                }),
                ClipFile::CmuCsv { path, skeleton } => CmuSkeleton::from_json(skeleton)
                    .and_then(|sk| {
                        let rows = read_clip_csv(path)?;
                        clip_to_person_grounded(&path.display().to_string(), &rows, &sk)
                    })
                    .map(|(person, _)| RawClip {
                        name: r.name.clone(),
                        source: path.display().to_string(),
                        person,
                        fps: CMU_CSV_FPS,
                    }),
                ClipFile::CmuArchive { archive, skeleton } => {
                    let source = format!(
                        "{}:{}",
                        archive.file_name().unwrap_or_default().to_string_lossy(),
                        r.name
                    );
                    let group = archive_rows
                        .iter()
                        .find(|(a, s, _)| a == archive && s == skeleton);
                    match group.map(|g| &g.2) {
                        Some(Ok(rows)) => {
                            let found = rows.iter().find(|(n, _)| n == &r.name);
                            CmuSkeleton::from_json(skeleton).and_then(|sk| match found {
                                Some((_, rows)) => clip_to_person_grounded(&source, rows, &sk).map(
                                    |(person, _)| RawClip {
                                        name: r.name.clone(),
                                        source: source.clone(),
                                        person,
                                        fps: CMU_CSV_FPS,
                                    },
                                ),
                                None => Err(DataError::invalid(
                                    archive,
                                    "clips",
                                    None,
                                    format!("`{}` is not in the archive", r.name),
                                )),
                            })
                        }
                        Some(Err(e)) => Err(DataError::invalid(archive, "clips", None, e.clone())),
                        None => Err(DataError::invalid(archive, "clips", None, "not read")),
                    }
                }
            };
        out.push((r.name.clone(), result));
    }
    out
}

fn person(name: &str, joints: Vec<Vec3>) -> Person {
    Person {
        name: name.to_string(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    }
}

fn read_npy_clip(path: &Path, name: &str) -> Result<Person, DataError> {
    let (shape, data) = crate::io::read_npy_f32(path)?;
    if shape.len() != 3 || shape[1] != NUM_BODY_JOINTS || shape[2] != 3 {
        return Err(DataError::invalid(
            path,
            "joints",
            None,
            format!("shape {shape:?}, expected (T, {NUM_BODY_JOINTS}, 3)"),
        ));
    }
    let joints = data
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    Ok(person(name, joints))
}

/// Check a clip and bring it to [`PRIOR_FPS`]: finite and plausibly sized
/// ([`validate_person`], the error names the frame and joint), bones that keep their length
/// ([`check_skeleton`]), then cubic resampling.
pub fn to_prior_rate(clip: &RawClip) -> Result<Person, DataError> {
    let origin = Path::new(&clip.source);
    validate_person(origin, "joints", &clip.person)?;
    check_skeleton(origin, &clip.person)?;
    Ok(resample_person(&clip.person, clip.fps, PRIOR_FPS))
}

/// A skeleton is broken when a bone of the kinematic chains has (almost) no length or its
/// length varies over the clip by more than [`MAX_BONE_VARIATION`] × its median — joints
/// that are swapped, mislabelled or jump. The error names the bone and the worst frame.
pub fn check_skeleton(origin: &Path, person: &Person) -> Result<(), DataError> {
    let frames = person.frames();
    if person.num_joints != NUM_BODY_JOINTS || frames == 0 {
        return Ok(());
    }
    for chain in KINEMATIC_CHAINS {
        for pair in chain.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let lengths: Vec<f32> = (0..frames)
                .map(|t| person.joint(t, a).distance(person.joint(t, b)))
                .collect();
            let mut sorted = lengths.clone();
            sorted.sort_by(f32::total_cmp);
            let median = sorted[frames / 2];
            let bone = format!(
                "bone {}–{}",
                crate::scene::JOINT_NAMES[a],
                crate::scene::JOINT_NAMES[b]
            );
            if median < 1e-3 {
                return Err(DataError::invalid(
                    origin,
                    "joints",
                    None,
                    format!("broken skeleton: {bone} has a median length of {median:.4} m"),
                ));
            }
            let (lo, hi) = (sorted[0], sorted[frames - 1]);
            if hi - lo > MAX_BONE_VARIATION * median {
                let worst = lengths
                    .iter()
                    .enumerate()
                    .max_by(|x, y| (x.1 - median).abs().total_cmp(&(y.1 - median).abs()))
                    .map_or(0, |(t, _)| t);
                return Err(DataError::invalid(
                    origin,
                    "joints",
                    Some(worst),
                    format!(
                        "broken skeleton: {bone} is {:.3} m here, its median is {median:.3} m \
                         (lengths vary {lo:.3}–{hi:.3} m, more than {}% of the median)",
                        lengths[worst],
                        (MAX_BONE_VARIATION * 100.0).round()
                    ),
                ));
            }
        }
    }
    Ok(())
}
