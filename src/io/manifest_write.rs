//! Writing a [`Scene`] as a manifest plus its arrays and mesh (the inverse of
//! [`super::manifest::read_scene`]).
//!
//! Files, all in `dir`: `<stem>.toml`, `<stem>_<person>_joints.npy` (`(T, J, 3)` `f32`),
//! `<stem>_object_poses.npy` (`(T, 4, 4)` `f32`) and `<stem>_mesh.ply` (ascii PLY, which keeps
//! the vertex order). The manifest is written last, so it only exists once its parts do.
//! Person names are reduced to `[A-Za-z0-9_-]` in file names (with a numeric suffix where two
//! collide). Joint positions, translations, the mesh and `fps` read back bit for bit; rotations
//! go through a 4×4 matrix and read back within ~1e-7 (with `w ≥ 0`). Per-person local
//! rotations ([`crate::scene::LocalRotations`]) are not written.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::DataError;
use super::fsutil::write_atomic;
use super::manifest::{RawManifest, RawObject, RawPerson};
use super::mesh_write::write_ply;
use super::npy::write_npy_f32;
use super::validate::poses_to_matrices;
use crate::scene::Scene;

fn file_safe(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "person".to_string()
    } else {
        s
    }
}

/// Write `scene` as `scene.toml` + arrays + mesh under `dir`; returns the files written, as
/// [`scene_files`](super::manifest::scene_files) lists them.
pub fn export_scene(scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>, DataError> {
    let manifest_path = write_scene(scene, dir, "scene")?;
    super::manifest::scene_files(&manifest_path)
}

/// Write `scene` into `dir` (created if missing) under `stem`; returns the manifest path.
pub fn write_scene(scene: &Scene, dir: &Path, stem: &str) -> Result<PathBuf, DataError> {
    let manifest_path = dir.join(format!("{stem}.toml"));
    if stem.is_empty() || stem.contains(['/', '\\']) || stem == "." || stem == ".." {
        return Err(DataError::invalid(
            &manifest_path,
            "stem",
            None,
            format!("`{stem}` is not a file name stem"),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| DataError::io(dir, e))?;
    let mut used = HashSet::new();
    let mut persons = Vec::with_capacity(scene.persons.len());
    for p in &scene.persons {
        let base = file_safe(&p.name);
        let mut file = format!("{stem}_{base}_joints.npy");
        let mut k = 1;
        while !used.insert(file.clone()) {
            k += 1;
            file = format!("{stem}_{base}-{k}_joints.npy");
        }
        let data: Vec<f32> = p.joints.iter().flat_map(|v| v.to_array()).collect();
        write_npy_f32(&dir.join(&file), &[p.frames(), p.num_joints, 3], &data)?;
        persons.push(RawPerson {
            name: p.name.clone(),
            joints: Some(PathBuf::from(file)),
            npz_key: None,
            bvh: None,
            bvh_scale: None,
            bvh_map: None,
        });
    }
    let poses_file = format!("{stem}_object_poses.npy");
    let matrices = poses_to_matrices(&scene.object.poses);
    write_npy_f32(
        &dir.join(&poses_file),
        &[scene.object.poses.len(), 4, 4],
        &matrices,
    )?;
    let mesh_file = format!("{stem}_mesh.ply");
    write_ply(&dir.join(&mesh_file), &scene.mesh)?;
    let raw = RawManifest {
        fps: scene.fps,
        person: persons,
        object: RawObject {
            poses: PathBuf::from(poses_file),
            npz_key: None,
            mesh: PathBuf::from(mesh_file),
            mesh_scale: Some(1.0),
            repaired_frames: (!scene.repaired_frames.is_empty())
                .then(|| scene.repaired_frames.clone()),
        },
    };
    let text = toml::to_string(&raw).map_err(|e| {
        DataError::invalid(
            &manifest_path,
            "manifest",
            None,
            format!("cannot serialise: {e}"),
        )
    })?;
    write_atomic(&manifest_path, text.as_bytes())?;
    Ok(manifest_path)
}
