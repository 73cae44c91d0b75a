//! Geometry: interpolation, meshes.

pub mod interp;
pub mod mesh_query;
pub mod sdf;
pub mod shapes;
