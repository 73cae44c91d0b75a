//! Exact point queries against an object mesh (SPEC §5): unsigned and signed distance to the
//! surface, closest surface point and outward normal, built on parry3d's [`TriMesh`].
//!
//! All points are in the mesh's own (object) frame, metres.
//!
//! Construction ([`MeshQuery::new`]):
//! 1. The mesh is validated: at least one vertex and one face, finite vertices, indices in range
//!    ([`MeshQueryError`] otherwise).
//! 2. Vertices with bit-identical coordinates are merged; faces that repeat a vertex or whose area
//!    is below `1e-12 × diag²` (`diag` = bounding-box diagonal) are dropped. No face left →
//!    [`MeshQueryError::Degenerate`].
//! 3. **Watertight** means: every directed edge `(a, b)` occurs exactly once and its reverse
//!    `(b, a)` exactly once (closed, edge-manifold, consistently oriented). A watertight mesh
//!    whose signed volume is negative (inside-out) has its faces flipped.
//! 4. The parry3d mesh is built with `TriMeshFlags::ORIENTED | MERGE_DUPLICATE_VERTICES`.
//!
//! Sign of [`MeshQuery::signed_distance`] (negative inside):
//! - watertight mesh: parry3d's pseudo-normal test (`distance_to_local_point(p, false)`), exact;
//! - otherwise (open, non-manifold, inconsistently oriented or with near-duplicate vertices): the
//!   **generalised winding number** `w(p) = Σ Ω_f(p) / 4π` (Jacobson et al. 2013, solid angle `Ω_f`
//!   of each face seen from `p`), inside iff `|w| ≥ 0.5`. It degrades gracefully with holes and
//!   ignores the global orientation. It is evaluated hierarchically ([`WindingTree`], Barill et
//!   al. 2018: far clusters of faces by their dipole term, near faces exactly), `O(log faces)`
//!   per query instead of `O(faces)`; points outside the bounding box are outside without a
//!   query. [`MeshQuery::winding_number`] is the exact per-face sum, for checks.

use std::collections::HashMap;

use glam::Vec3;
use parry3d::query::{PointQuery, PointQueryWithLocation};
use parry3d::shape::{TriMesh, TriMeshFlags, TrianglePointLocation};
use thiserror::Error;

use super::winding::{WindingTree, solid_angle};
use crate::scene::Mesh;

/// Why a [`MeshQuery`] could not be built.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum MeshQueryError {
    /// The mesh has no vertices.
    #[error("the mesh has no vertices")]
    NoVertices,
    /// The mesh has no faces.
    #[error("the mesh has no faces")]
    NoFaces,
    /// A vertex has a NaN or infinite coordinate.
    #[error("vertex {0} has a non-finite coordinate")]
    NonFiniteVertex(usize),
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but the mesh has {vertices} vertices")]
    IndexOutOfRange {
        /// Face index.
        face: usize,
        /// The offending vertex index.
        index: u32,
        /// Number of vertices.
        vertices: usize,
    },
    /// Every face has (near) zero area.
    #[error("every face of the mesh is degenerate (zero area)")]
    Degenerate,
    /// parry3d refused the mesh.
    #[error("parry3d rejected the mesh: {0}")]
    Build(String),
}

/// The closest surface point of a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Closest point on the surface, object frame.
    pub point: Vec3,
    /// Signed distance of the query point (negative inside), metres.
    pub signed_distance: f32,
    /// Unit outward direction: `±(p − point)/|p − point|` (sign making it point outwards), or the
    /// normal of the closest face when `p` lies on the surface.
    pub normal: Vec3,
}

/// Point queries against one mesh; cheap to share (`Send + Sync`), build once per mesh.
#[derive(Clone, Debug)]
pub struct MeshQuery {
    trimesh: TriMesh,
    watertight: bool,
    /// The winding-number hierarchy of a mesh that is not watertight.
    winding: Option<WindingTree>,
    /// Every edge is crossed as often in each direction (see [`MeshQuery::is_closed_cycle`]).
    closed_cycle: bool,
}

impl MeshQuery {
    /// Validate, clean and index `mesh` (see the module documentation).
    pub fn new(mesh: &Mesh) -> Result<Self, MeshQueryError> {
        if mesh.vertices.is_empty() {
            return Err(MeshQueryError::NoVertices);
        }
        if mesh.faces.is_empty() {
            return Err(MeshQueryError::NoFaces);
        }
        if let Some(i) = mesh.vertices.iter().position(|v| !v.is_finite()) {
            return Err(MeshQueryError::NonFiniteVertex(i));
        }
        let n = mesh.vertices.len();
        for (face, f) in mesh.faces.iter().enumerate() {
            if let Some(&index) = f.iter().find(|&&i| i as usize >= n) {
                return Err(MeshQueryError::IndexOutOfRange {
                    face,
                    index,
                    vertices: n,
                });
            }
        }

        // Merge bit-identical vertices (−0.0 and 0.0 count as equal).
        let mut remap = Vec::with_capacity(n);
        let mut vertices: Vec<Vec3> = Vec::new();
        let mut seen: HashMap<[u32; 3], u32> = HashMap::new();
        for v in &mesh.vertices {
            let key = (*v + Vec3::ZERO).to_array().map(f32::to_bits);
            let id = *seen.entry(key).or_insert_with(|| {
                vertices.push(*v);
                (vertices.len() - 1) as u32
            });
            remap.push(id);
        }

        let (lo, hi) = mesh.bounds().ok_or(MeshQueryError::NoVertices)?;
        let diag2 = f64::from((hi - lo).length_squared());
        let min_area2 = (1e-12 * diag2).powi(2);
        let mut faces: Vec<[u32; 3]> = mesh
            .faces
            .iter()
            .map(|f| f.map(|i| remap[i as usize]))
            .filter(|f| {
                if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                    return false;
                }
                let [a, b, c] = f.map(|i| vertices[i as usize].as_dvec3());
                (b - a).cross(c - a).length_squared() > min_area2
            })
            .collect();
        if faces.is_empty() {
            return Err(MeshQueryError::Degenerate);
        }

        let watertight = is_closed_and_oriented(&faces);
        let closed_cycle = watertight || is_closed_cycle(&faces);
        if watertight && signed_volume(&vertices, &faces) < 0.0 {
            for f in &mut faces {
                f.swap(1, 2);
            }
        }
        let winding = (!watertight).then(|| {
            WindingTree::new(
                faces
                    .iter()
                    .map(|f| f.map(|i| vertices[i as usize].as_dvec3()))
                    .collect(),
            )
        });
        let trimesh = TriMesh::with_flags(
            vertices,
            faces,
            TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES,
        )
        .map_err(|e| MeshQueryError::Build(e.to_string()))?;
        Ok(Self {
            trimesh,
            watertight,
            winding,
            closed_cycle,
        })
    }

    /// Whether the cleaned mesh is closed and consistently oriented (exact inside test).
    pub fn is_watertight(&self) -> bool {
        self.watertight
    }

    /// Whether every undirected edge is used as often from `a` to `b` as from `b` to `a` (the
    /// faces form a cycle: several closed parts, touching or overlapping, non-manifold edges).
    /// Then the winding number is an integer off the surface and constant between surface
    /// crossings; an open mesh (holes) or one with flipped faces is not a cycle, and its
    /// winding number varies continuously through free space.
    pub fn is_closed_cycle(&self) -> bool {
        self.closed_cycle
    }

    /// Axis-aligned bounds `(min, max)` of the cleaned mesh, object frame.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let aabb = self.trimesh.local_aabb();
        (aabb.mins, aabb.maxs)
    }

    /// The underlying parry3d mesh (cleaned, oriented outwards when watertight).
    pub fn trimesh(&self) -> &TriMesh {
        &self.trimesh
    }

    /// Unsigned distance from `p` to the surface, metres (NaN for a non-finite `p`).
    pub fn distance(&self, p: Vec3) -> f32 {
        if !p.is_finite() {
            return f32::NAN;
        }
        self.trimesh.distance_to_local_point(p, false).abs()
    }

    /// Signed distance from `p` to the surface, metres, negative inside (NaN for a non-finite `p`).
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        if !p.is_finite() {
            return f32::NAN;
        }
        if self.watertight {
            self.trimesh.distance_to_local_point(p, false)
        } else {
            let d = self.trimesh.distance_to_local_point(p, false).abs();
            if self.winding_inside(p) { -d } else { d }
        }
    }

    /// Whether `p` is inside the object (see the module documentation for the rule).
    pub fn contains(&self, p: Vec3) -> bool {
        p.is_finite() && self.signed_distance(p) < 0.0
    }

    /// Closest point on the surface to `p` (`p` itself when non-finite).
    pub fn closest_point(&self, p: Vec3) -> Vec3 {
        if !p.is_finite() {
            return p;
        }
        self.trimesh.project_local_point(p, false).point
    }

    /// Closest surface point, signed distance and outward normal of `p` (`None` when `p` is not
    /// finite).
    pub fn project(&self, p: Vec3) -> Option<SurfacePoint> {
        if !p.is_finite() {
            return None;
        }
        let (proj, (tri, _loc)): (_, (u32, TrianglePointLocation)) =
            self.trimesh.project_local_point_and_get_location(p, false);
        let offset = p - proj.point;
        let dist = offset.length();
        let inside = if self.watertight {
            proj.is_inside
        } else {
            self.winding_inside(p)
        };
        let face_normal = self.trimesh.triangle(tri).normal().unwrap_or(Vec3::Y);
        let normal = if dist > 1e-7 {
            let n = offset / dist;
            if inside { -n } else { n }
        } else {
            face_normal
        };
        let signed_distance = if inside && dist > 0.0 { -dist } else { dist };
        Some(SurfacePoint {
            point: proj.point,
            signed_distance,
            normal,
        })
    }

    /// The hierarchical winding number at `p` ([`WindingTree`]; the exact sum for a watertight
    /// mesh, which keeps no tree).
    pub fn fast_winding_number(&self, p: Vec3) -> f64 {
        match &self.winding {
            Some(tree) => tree.winding_number(p.as_dvec3()),
            None => self.winding_number(p),
        }
    }

    /// Generalised winding number of the mesh at `p` (≈ ±1 inside a closed mesh, 0 outside):
    /// the exact sum over every face.
    pub fn winding_number(&self, p: Vec3) -> f64 {
        let p = p.as_dvec3();
        let v = self.trimesh.vertices();
        let total: f64 = self
            .trimesh
            .indices()
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| v[i as usize].as_dvec3() - p);
                solid_angle(a, b, c)
            })
            .sum();
        total / (4.0 * std::f64::consts::PI)
    }

    /// Fallback inside test; a point outside the bounding box is outside (a separating plane
    /// keeps the total solid angle below 2π), which skips the query.
    fn winding_inside(&self, p: Vec3) -> bool {
        let aabb = self.trimesh.local_aabb();
        if p.cmplt(aabb.mins).any() || p.cmpgt(aabb.maxs).any() {
            return false;
        }
        self.fast_winding_number(p).abs() >= 0.5
    }
}

/// Every directed edge once and its reverse once.
fn is_closed_and_oriented(faces: &[[u32; 3]]) -> bool {
    let mut directed: HashMap<(u32, u32), u32> = HashMap::with_capacity(faces.len() * 3);
    for f in faces {
        for k in 0..3 {
            *directed.entry((f[k], f[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    directed
        .iter()
        .all(|(&(a, b), &count)| count == 1 && directed.get(&(b, a)) == Some(&1))
}

/// Every undirected edge as often in each direction.
fn is_closed_cycle(faces: &[[u32; 3]]) -> bool {
    let mut balance: HashMap<(u32, u32), i64> = HashMap::with_capacity(faces.len() * 3);
    for f in faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *balance.entry((a.min(b), a.max(b))).or_insert(0) += if a < b { 1 } else { -1 };
        }
    }
    balance.values().all(|&c| c == 0)
}

/// Signed volume enclosed by the faces (positive for an outward-oriented closed mesh).
fn signed_volume(vertices: &[Vec3], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| vertices[i as usize].as_dvec3());
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

#[cfg(test)]
#[path = "mesh_query_tests.rs"]
mod tests;
