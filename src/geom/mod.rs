//! Geometry: interpolation, meshes and their queries, the baked SDF, surface sampling, procedural
//! shapes.

pub mod interp;
pub mod mesh_query;
pub mod sdf;
pub mod sdf_sign;
pub mod shapes;
pub mod surface;
pub mod winding;
