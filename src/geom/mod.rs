//! Geometry: interpolation, meshes.
