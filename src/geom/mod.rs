//! Geometry: interpolation, meshes.

pub mod interp;
pub mod shapes;
