//! The scene manifest (SPEC §2): a TOML file naming the parts of a [`Scene`].
//!
//! ```toml
//! fps = 30.0                      # frame rate of every part
//!
//! [[person]]                      # one table per person, N ≥ 1, unique names
//! name = "a"
//! joints = "a_joints.npy"         # (T,22,3) or (T,52,3) .npy, or .npz with `npz-key`
//! # npz-key = "joints"            # default "joints"
//!
//! [[person]]
//! name = "b"
//! bvh = "b.bvh"                   # instead of `joints`; its frame rate must equal `fps`
//! bvh-scale = 1.0                 # file units → metres (0.01 for centimetres)
//! # [person.bvh-map]              # the 22 body joints; default: the CMU skeleton map
//!
//! [object]
//! poses = "object_poses.npy"      # (T,4,4) object-to-world; .npz with `npz-key` (default "poses")
//! mesh = "box.obj"                # .obj, .ply, .stl, .gltf, .glb in the object frame
//! mesh-scale = 1.0                # mesh units → metres
//! # repaired-frames = [3, 4]      # object frames repaired by Stage 0
//! ```
//!
//! Keys are kebab-case, unknown keys are errors naming their key path, and paths are relative to
//! the manifest's folder. [`read_scene`] reads and validates every part; every person and the
//! object must have the same number of frames.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::DataError;
use super::bvh::read_bvh;
use super::bvh_map::JointMap;
use super::fsutil::{extension, lower_first, read_bytes, read_text, resolve_relative};
use super::mesh::{read_mesh, validate_mesh};
use super::npy::{read_npy_f32, read_npz_f32};
use super::validate::{person_from_array, poses_from_matrices, validate_person, validate_poses};
use crate::scene::{ObjectTrack, Person, Scene};

/// Relative tolerance between a BVH's frame rate and the manifest's `fps`.
pub const FPS_TOLERANCE: f64 = 1e-3;

/// The manifest as written in TOML.
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(crate) struct RawManifest {
    pub fps: f64,
    #[serde(default)]
    pub person: Vec<RawPerson>,
    pub object: RawObject,
}

/// One `[[person]]` table.
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(crate) struct RawPerson {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub npz_key: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bvh: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bvh_scale: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bvh_map: Option<JointMap>,
}

/// The `[object]` table.
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub(crate) struct RawObject {
    pub poses: PathBuf,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub npz_key: Option<String>,
    pub mesh: PathBuf,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh_scale: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repaired_frames: Option<Vec<u32>>,
}

fn toml_error(path: &Path, text: &str, key_path: Option<String>, e: &toml::de::Error) -> DataError {
    let line = e
        .span()
        .and_then(|s| text.get(..s.start))
        .map(|before| before.matches('\n').count() + 1);
    let mut message = lower_first(e.message().trim());
    if let Some(line) = line {
        message = format!("line {line}: {message}");
    }
    match key_path {
        Some(p) if !p.is_empty() && p != "." => DataError::invalid(path, p, None, message),
        _ => DataError::parse(path, "manifest TOML", message),
    }
}

/// Parse the manifest at `path` (no file it names is read).
pub(crate) fn parse_manifest(path: &Path) -> Result<RawManifest, DataError> {
    let text = read_text(path)?;
    let de = toml::Deserializer::parse(&text).map_err(|e| toml_error(path, &text, None, &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key_path = e.path().to_string();
        toml_error(path, &text, Some(key_path), e.inner())
    })
}

/// The manifest followed by every file it references, resolved against its folder, in
/// manifest order (persons, object poses, mesh, then the external buffers of a `.gltf` mesh).
/// For cache keys: the files are not validated.
pub fn scene_files(path: &Path) -> Result<Vec<PathBuf>, DataError> {
    let m = parse_manifest(path)?;
    let mut files = vec![path.to_path_buf()];
    for p in &m.person {
        files.extend(p.joints.iter().map(|f| resolve_relative(path, f)));
        files.extend(p.bvh.iter().map(|f| resolve_relative(path, f)));
    }
    files.push(resolve_relative(path, &m.object.poses));
    let mesh = resolve_relative(path, &m.object.mesh);
    files.push(mesh.clone());
    if extension(&mesh) == "gltf" {
        let bytes = read_bytes(&mesh)?;
        let gltf = gltf::Gltf::from_slice(&bytes)
            .map_err(|e| DataError::parse(&mesh, "glTF", e.to_string()))?;
        for buffer in gltf.document.buffers() {
            if let gltf::buffer::Source::Uri(uri) = buffer.source()
                && !uri.starts_with("data:")
            {
                files.push(resolve_relative(&mesh, Path::new(uri)));
            }
        }
    }
    Ok(files)
}

/// Read a `.npy`, or the array `key` (default `default_key`) of a `.npz`.
fn read_array(
    manifest: &Path,
    field: &str,
    file: &Path,
    key: Option<&str>,
    default_key: &str,
) -> Result<(Vec<usize>, Vec<f32>), DataError> {
    match (extension(file).as_str(), key) {
        ("npy", None) => read_npy_f32(file),
        ("npz", key) => read_npz_f32(file, key.unwrap_or(default_key)),
        ("npy", Some(_)) => Err(DataError::invalid(
            manifest,
            field,
            None,
            format!(
                "`npz-key` is set but `{}` is not an `.npz` archive",
                file.display()
            ),
        )),
        (ext, _) => Err(DataError::invalid(
            manifest,
            field,
            None,
            format!(
                "`{}`: expected a `.npy` or `.npz` array, not `.{ext}`",
                file.display()
            ),
        )),
    }
}

fn read_person(manifest: &Path, i: usize, p: &RawPerson, fps: f64) -> Result<Person, DataError> {
    let key = |k: &str| format!("person[{i}].{k}");
    let only_bvh = |k: &str| {
        DataError::invalid(
            manifest,
            key(k),
            None,
            format!("`{k}` is only used with `bvh`"),
        )
    };
    match (&p.joints, &p.bvh) {
        (Some(joints), None) => {
            if p.bvh_scale.is_some() {
                return Err(only_bvh("bvh-scale"));
            }
            if p.bvh_map.is_some() {
                return Err(only_bvh("bvh-map"));
            }
            let file = resolve_relative(manifest, joints);
            let field = key("joints");
            let (shape, data) =
                read_array(manifest, &field, &file, p.npz_key.as_deref(), "joints")?;
            let person = person_from_array(&file, &field, &p.name, &shape, &data)?;
            validate_person(&file, &field, &person)?;
            Ok(person)
        }
        (None, Some(bvh)) => {
            if p.npz_key.is_some() {
                return Err(DataError::invalid(
                    manifest,
                    key("npz-key"),
                    None,
                    "`npz-key` is only used with an `.npz` `joints` file",
                ));
            }
            let file = resolve_relative(manifest, bvh);
            let motion = read_bvh(&file)?;
            if ((motion.fps() - fps) / fps).abs() > FPS_TOLERANCE {
                return Err(DataError::invalid(
                    manifest,
                    key("bvh"),
                    None,
                    format!(
                        "`{}` runs at {:.3} fps (`Frame Time: {}`) but the manifest's `fps` is {fps}; \
                         resample the BVH or set `fps` to match",
                        file.display(),
                        motion.fps(),
                        motion.frame_time
                    ),
                ));
            }
            let default_map;
            let map = match &p.bvh_map {
                Some(m) => m,
                None => {
                    default_map = JointMap::cmu();
                    &default_map
                }
            };
            let scale = p.bvh_scale.unwrap_or(1.0) as f32;
            let joints = motion.to_body_joints_reporting(map, scale, manifest, &key("bvh-map"))?;
            let person = Person {
                name: p.name.clone(),
                num_joints: crate::scene::NUM_BODY_JOINTS,
                joints,
                rotations: None,
            };
            validate_person(&file, &key("bvh"), &person)?;
            Ok(person)
        }
        (Some(_), Some(_)) => Err(DataError::invalid(
            manifest,
            format!("person[{i}]"),
            None,
            format!("person `{}` sets both `joints` and `bvh`; give one", p.name),
        )),
        (None, None) => Err(DataError::invalid(
            manifest,
            format!("person[{i}]"),
            None,
            format!("person `{}` needs `joints` (.npy/.npz) or `bvh`", p.name),
        )),
    }
}

/// Read the manifest at `path` and every part it names, validating each (finite values,
/// plausible body size, rigid poses, a non-empty sensibly scaled mesh), that person names are
/// unique, that there is at least one person, and that all parts have the same length.
pub fn read_scene(path: &Path) -> Result<Scene, DataError> {
    let m = parse_manifest(path)?;
    if !(m.fps.is_finite() && m.fps > 0.0) {
        return Err(DataError::invalid(
            path,
            "fps",
            None,
            format!("`fps` must be a positive number, got {}", m.fps),
        ));
    }
    if m.person.is_empty() {
        return Err(DataError::invalid(
            path,
            "person",
            None,
            "the manifest names no person; add a `[[person]]` table",
        ));
    }
    let mut seen = HashSet::new();
    for (i, p) in m.person.iter().enumerate() {
        if p.name.is_empty() {
            return Err(DataError::invalid(
                path,
                format!("person[{i}].name"),
                None,
                "the name is empty",
            ));
        }
        if !seen.insert(p.name.as_str()) {
            return Err(DataError::invalid(
                path,
                format!("person[{i}].name"),
                None,
                format!(
                    "person name `{}` is used twice; names must be unique",
                    p.name
                ),
            ));
        }
    }
    let persons = m
        .person
        .iter()
        .enumerate()
        .map(|(i, p)| read_person(path, i, p, m.fps))
        .collect::<Result<Vec<_>, _>>()?;

    let o = &m.object;
    let poses_file = resolve_relative(path, &o.poses);
    let (shape, data) = read_array(
        path,
        "object.poses",
        &poses_file,
        o.npz_key.as_deref(),
        "poses",
    )?;
    let poses = poses_from_matrices(&poses_file, "object.poses", &shape, &data)?;
    validate_poses(&poses_file, &poses)?;
    let mesh_file = resolve_relative(path, &o.mesh);
    let mesh = read_mesh(&mesh_file, o.mesh_scale.unwrap_or(1.0) as f32)?;
    validate_mesh(&mesh_file, &mesh)?;

    let frames = poses.len();
    for (i, (person, raw)) in persons.iter().zip(&m.person).enumerate() {
        if person.frames() != frames {
            let source = raw
                .joints
                .as_ref()
                .or(raw.bvh.as_ref())
                .map(|f| f.display().to_string());
            return Err(DataError::invalid(
                path,
                format!("person[{i}]"),
                None,
                format!(
                    "person `{}` has {} frames (`{}`) but the object trajectory has {frames} \
                     (`{}`); all parts must have the same length: resample or trim them",
                    person.name,
                    person.frames(),
                    source.unwrap_or_default(),
                    o.poses.display()
                ),
            ));
        }
    }
    let repaired_frames = o.repaired_frames.clone().unwrap_or_default();
    if let Some(w) = repaired_frames.windows(2).find(|w| w[0] >= w[1]) {
        return Err(DataError::invalid(
            path,
            "object.repaired-frames",
            None,
            format!("frames must be sorted and unique ({} then {})", w[0], w[1]),
        ));
    }
    if let Some(&f) = repaired_frames.iter().find(|&&f| f as usize >= frames) {
        return Err(DataError::invalid(
            path,
            "object.repaired-frames",
            Some(f as usize),
            format!("frame {f} is beyond the {frames} frames of the trajectory"),
        ));
    }
    Ok(Scene {
        fps: m.fps,
        persons,
        object: ObjectTrack { poses },
        mesh,
        repaired_frames,
    })
}
