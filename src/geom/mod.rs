//! Geometry: interpolation, meshes.

pub mod interp;
