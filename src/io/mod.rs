//! Readers and writers of the scene formats (SPEC §2).
//!
//! - [`npy`]: `.npy`/`.npz` float arrays.
//! - [`bvh`], [`bvh_map`]: BVH motion and its map to the 22 body joints.
//! - [`mesh`], [`mesh_write`]: OBJ, PLY, STL, glTF/GLB meshes and mesh validation.
//! - [`glb_scene`]: the animated scene export (`.glb`), on the GLB building blocks of `glb`.
//! - [`cmu`]: the CMU motion-capture clips (skeleton, floor, CSV, archive, conversion).
//! - [`validate`]: person and object-pose validation and array conversions.
//! - [`manifest`], [`manifest_write`]: the scene manifest (TOML) and [`export_scene`].
//! - [`fsutil`]: atomic writes and path helpers.

pub mod bvh;
pub mod bvh_map;
pub mod cmu;
pub mod error;
pub mod fsutil;
mod glb;
pub mod glb_scene;
pub mod manifest;
pub mod manifest_write;
pub mod mesh;
pub mod mesh_write;
pub mod npy;
mod npy_header;
pub mod validate;

#[cfg(test)]
mod validation_tests;

pub use bvh::{Bvh, BvhJoint, Channel, parse_bvh, read_bvh};
pub use bvh_map::{JointMap, JointSource};
pub use error::DataError;
pub use fsutil::write_atomic;
pub use manifest::{read_scene, scene_files};
pub use manifest_write::{export_scene, write_scene};
pub use mesh::{read_mesh, validate_mesh};
pub use mesh_write::{write_glb, write_obj, write_ply, write_stl};
pub use npy::{read_npy_f32, read_npz_f32, write_npy_f32};
pub use validate::{
    person_from_array, poses_from_matrices, poses_to_matrices, validate_person, validate_poses,
};
