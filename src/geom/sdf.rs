//! Baked signed distance field of an object mesh (SPEC §5 "Object SDF"). Surface point sampling
//! is in [`super::surface`].
//!
//! # Design: coarse grid + fine narrow-band bricks
//!
//! Exact queries ([`MeshQuery`], parry3d) cost ≈ 1 µs per point, too slow for thousands of points
//! per grasp candidate per optimisation step, so the field is baked once per mesh:
//!
//! - a **coarse dense grid** of signed distances at the nodes `origin + i·voxel`
//!   (`i ∈ [0, dims)`), covering the mesh bounds plus `padding`, trilinearly interpolated;
//! - **fine bricks** in the narrow band: every coarse cell that may contain a point with
//!   `|d| < band` (test: the smallest `|d|` of its 8 corners is below `band + half the cell
//!   diagonal` — every point of a cell is that close to a corner and `d` is 1-Lipschitz) is subdivided into `refine³` fine cells whose `(refine + 1)³` nodes
//!   are stored as one brick. Neighbouring bricks share bit-identical boundary nodes (positions
//!   are computed from the global fine index), so inside the band the field is the continuous
//!   trilinear interpolant of the fine lattice (`voxel / refine`). The field jumps (by the coarse
//!   interpolation error, ≪ 1 mm for the default parameters) only where a bricked cell meets an
//!   unbricked one, i.e. at least `band` away from the surface.
//!
//! Node values are exact distances (parry3d), negative inside. A watertight mesh's sign is
//! parry3d's pseudo-normal test at every node ([`MeshQuery::signed_distance`]); any other mesh
//! gets the generalised winding number's sign, evaluated hierarchically
//! ([`super::winding::WindingTree`], so the bake of a 16k-triangle open scan takes about a
//! second instead of minutes). Where the winding number is constant between surface crossings
//! (the faces form a closed cycle: several closed parts, overlapping or non-manifold,
//! [`MeshQuery::is_closed_cycle`]) it is queried only once per component of nodes that provably
//! lie on one side ([`super::sdf_sign`]); an open mesh (holes) is queried at every node, since
//! its winding number varies through free space (a box without its lid is inside at the centre,
//! w = 5/6, though the centre sees the outside through the hole).
//!
//! The bake is parallel (rayon over z-slices of the coarse grid, then over bricks); every value
//! is computed independently at a position that does not depend on the schedule, so the result
//! is byte-identical for any thread count.
//!
//! Brick values are stored as 16-bit integers in units of [`BRICK_STEP`] (4 µm, saturating at
//! ±131 mm — far outside the band), half the memory of `f32`, so twice the bricks fit the cap.
//!
//! **Size cap.** When the coarse grid alone would exceed `max_cells` nodes, or coarse nodes plus
//! half the brick nodes would, `voxel` is multiplied by 1.25 and the bake starts again (the fine voxel
//! `voxel / refine` grows with it); the voxel actually used is [`SdfGrid::voxel`]. The node
//! count is known before any brick is baked and, for a mesh that is not watertight, before any
//! sign is decided (the brick test needs unsigned distances only), so a retry costs one pass of
//! unsigned coarse distances.
//!
//! **Outside the grid box** the field is `sample(c) + |p − c|`, `c` the point clamped to the box
//! (a lower bound-like continuation that stays continuous across the box); its gradient is the
//! exact gradient of that expression: `(p − c)/|p − c|` along the clamped axes, the interpolant's
//! derivative along the others.

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geom::mesh_query::{MeshQuery, MeshQueryError};
use crate::geom::sdf_sign::{Coarse, sign_brick, sign_coarse};
use crate::scene::Mesh;

/// Marker of a coarse cell without a fine brick.
const NO_BRICK: u32 = u32::MAX;

/// Quantum of the 16-bit brick values, metres (4 µm: ±131 mm, rounding error ≤ 2 µm).
pub const BRICK_STEP: f32 = 4e-6;

fn encode_brick(d: f32) -> i16 {
    (d / BRICK_STEP)
        .round()
        .clamp(i16::MIN as f32, i16::MAX as f32) as i16
}

/// Parameters of [`SdfGrid::bake`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct SdfParams {
    /// Coarse grid spacing, metres (default 8 mm).
    pub voxel: f32,
    /// Margin around the mesh bounds covered by the grid, metres (default 5 cm).
    pub padding: f32,
    /// Fine subdivisions per coarse cell in the narrow band (default 4 → 2 mm); 1 disables the
    /// bricks.
    pub refine: u32,
    /// Half-width of the narrow band covered by fine bricks, metres (default 1 cm); 0 disables
    /// the bricks.
    pub band: f32,
    /// Cap on stored values (coarse nodes + half the 16-bit brick nodes), default 4 M (16 MB
    /// plus the cell map); exceeding it
    /// coarsens `voxel` by 1.25× until it fits (see the module documentation).
    pub max_cells: usize,
}

impl Default for SdfParams {
    fn default() -> Self {
        Self {
            voxel: 0.008,
            padding: 0.05,
            refine: 4,
            band: 0.01,
            max_cells: 4_000_000,
        }
    }
}

/// Why an SDF could not be baked or loaded.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SdfError {
    /// The mesh is empty, degenerate or invalid.
    #[error("cannot bake an SDF: {0}")]
    Mesh(#[from] MeshQueryError),
    /// A parameter is out of range.
    #[error("invalid SDF parameter `{name}`: {reason}")]
    Params {
        /// The parameter (kebab-case).
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Even coarsened, the grid does not fit in `max-cells`.
    #[error("the SDF grid does not fit in max-cells = {max_cells} values")]
    TooLarge {
        /// The cap.
        max_cells: usize,
    },
    /// A (deserialised) grid is inconsistent.
    #[error("invalid SDF grid: {0}")]
    Invalid(String),
}

/// Serialised form of [`SdfGrid`], validated on load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
struct SdfGridRaw {
    origin: Vec3,
    voxel: f32,
    dims: [u32; 3],
    values: Vec<f32>,
    refine: u32,
    brick_of_cell: Vec<u32>,
    bricks: Vec<i16>,
}

/// A baked signed distance field (see the module documentation); a cacheable step output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SdfGridRaw", into = "SdfGridRaw")]
pub struct SdfGrid {
    origin: Vec3,
    voxel: f32,
    dims: [u32; 3],
    /// Coarse node values, x fastest: `values[x + nx·(y + ny·z)]`.
    values: Vec<f32>,
    refine: u32,
    /// Per coarse cell (x fastest, `(nx−1)·(ny−1)·(nz−1)`), its brick slot or [`NO_BRICK`];
    /// empty when there are no bricks.
    brick_of_cell: Vec<u32>,
    /// Brick node values in units of [`BRICK_STEP`] (saturating), `(refine+1)³` per brick, x
    /// fastest within a brick.
    bricks: Vec<i16>,
}

impl From<SdfGrid> for SdfGridRaw {
    fn from(g: SdfGrid) -> Self {
        Self {
            origin: g.origin,
            voxel: g.voxel,
            dims: g.dims,
            values: g.values,
            refine: g.refine,
            brick_of_cell: g.brick_of_cell,
            bricks: g.bricks,
        }
    }
}

impl TryFrom<SdfGridRaw> for SdfGrid {
    type Error = SdfError;

    fn try_from(r: SdfGridRaw) -> Result<Self, SdfError> {
        let bad = |s: &str| Err(SdfError::Invalid(s.to_string()));
        if !r.origin.is_finite() || !r.voxel.is_finite() || r.voxel <= 0.0 {
            return bad("origin and voxel must be finite, voxel > 0");
        }
        if r.dims.iter().any(|&d| d < 2) {
            return bad("every dimension needs at least 2 nodes");
        }
        let nodes = r
            .dims
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d as usize));
        if nodes != Some(r.values.len()) {
            return bad("values.len() does not match dims");
        }
        if r.refine == 0 || r.refine > 64 {
            return bad("refine must be in 1..=64");
        }
        let per = ((r.refine + 1) as usize).pow(3);
        if r.brick_of_cell.is_empty() {
            if !r.bricks.is_empty() {
                return bad("bricks without a cell map");
            }
        } else {
            let cells: usize = r.dims.iter().map(|&d| d as usize - 1).product();
            if r.brick_of_cell.len() != cells || !r.bricks.len().is_multiple_of(per) {
                return bad("brick map or brick storage has the wrong size");
            }
            let n = r.bricks.len() / per;
            if r.brick_of_cell
                .iter()
                .any(|&b| b != NO_BRICK && b as usize >= n)
            {
                return bad("brick index out of range");
            }
        }
        Ok(Self {
            origin: r.origin,
            voxel: r.voxel,
            dims: r.dims,
            values: r.values,
            refine: r.refine,
            brick_of_cell: r.brick_of_cell,
            bricks: r.bricks,
        })
    }
}

impl SdfGrid {
    /// Bake the SDF of `mesh` (object frame) with `params` (see the module documentation).
    pub fn bake(mesh: &Mesh, params: &SdfParams) -> Result<Self, SdfError> {
        let p = *params;
        let positive = |name, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SdfError::Params {
                    name,
                    reason: format!("must be a positive number, got {v}"),
                })
            }
        };
        positive("voxel", p.voxel)?;
        if !(p.padding.is_finite() && p.padding >= 0.0) {
            return Err(SdfError::Params {
                name: "padding",
                reason: format!("must be ≥ 0, got {}", p.padding),
            });
        }
        if !(p.band.is_finite() && p.band >= 0.0) {
            return Err(SdfError::Params {
                name: "band",
                reason: format!("must be ≥ 0, got {}", p.band),
            });
        }
        if p.refine == 0 || p.refine > 64 {
            return Err(SdfError::Params {
                name: "refine",
                reason: format!("must be in 1..=64, got {}", p.refine),
            });
        }
        if p.max_cells < 8 {
            return Err(SdfError::Params {
                name: "max-cells",
                reason: format!("must be ≥ 8, got {}", p.max_cells),
            });
        }
        let query = MeshQuery::new(mesh)?;
        let (lo, hi) = query.bounds();
        let lo = lo - Vec3::splat(p.padding);
        let hi = hi + Vec3::splat(p.padding);
        let mut voxel = p.voxel;
        for _ in 0..200 {
            let ext = (hi - lo) / voxel;
            let dims = ext
                .to_array()
                .map(|e| (e.ceil().max(1.0) as u64).saturating_add(1));
            let nodes = dims.iter().fold(1u64, |a, &d| a.saturating_mul(d));
            if nodes > p.max_cells as u64 || dims.iter().any(|&d| d > u32::MAX as u64 / 2) {
                voxel *= 1.25;
                continue;
            }
            let dims = dims.map(|d| d as u32);
            // Centre the grid on the padded bounds.
            let span = Vec3::new(
                (dims[0] - 1) as f32,
                (dims[1] - 1) as f32,
                (dims[2] - 1) as f32,
            ) * voxel;
            let origin = (lo + hi) * 0.5 - span * 0.5;
            if let Some(grid) = Self::bake_at(&query, origin, voxel, dims, &p) {
                return Ok(grid);
            }
            voxel *= 1.25;
        }
        Err(SdfError::TooLarge {
            max_cells: p.max_cells,
        })
    }

    /// One bake attempt; `None` when the bricks push the total over `max_cells`.
    fn bake_at(
        query: &MeshQuery,
        origin: Vec3,
        voxel: f32,
        dims: [u32; 3],
        p: &SdfParams,
    ) -> Option<Self> {
        let [nx, ny, nz] = dims.map(|d| d as usize);
        // Per node: parry3d's exact sign (watertight) or the winding number (open or flipped
        // faces); by components ([`sign_coarse`], [`sign_brick`]) where the winding number is
        // constant between surface crossings (closed cycles: several parts, non-manifold).
        let per_node = query.is_watertight() || !query.is_closed_cycle();
        let mut values = vec![0.0f32; nx * ny * nz];
        values
            .par_chunks_mut(nx * ny)
            .enumerate()
            .for_each(|(z, slice)| {
                for y in 0..ny {
                    for x in 0..nx {
                        let q = origin + Vec3::new(x as f32, y as f32, z as f32) * voxel;
                        slice[x + nx * y] = if per_node {
                            query.signed_distance(q)
                        } else {
                            query.distance(q)
                        };
                    }
                }
            });

        let refine = p.refine;
        if refine == 1 || p.band <= 0.0 {
            if !per_node {
                sign_coarse(query, origin, voxel, [nx, ny, nz], &mut values);
            }
            return Some(Self {
                origin,
                voxel,
                dims,
                values,
                refine: 1,
                brick_of_cell: Vec::new(),
                bricks: Vec::new(),
            });
        }
        let (cx, cy, cz) = (nx - 1, ny - 1, nz - 1);
        // Every point of a cell lies within half its diagonal of a corner, and `d` is
        // 1-Lipschitz: a cell holds a point with |d| < band only if a corner has
        // |d| < band + diagonal / 2.
        let reach = p.band + 0.5 * voxel * 3f32.sqrt();
        let mut brick_of_cell = vec![NO_BRICK; cx * cy * cz];
        let mut cells: Vec<[usize; 3]> = Vec::new();
        for z in 0..cz {
            for y in 0..cy {
                for x in 0..cx {
                    let mut m = f32::INFINITY;
                    for k in 0..8 {
                        let (i, j, l) = (x + (k & 1), y + ((k >> 1) & 1), z + (k >> 2));
                        m = m.min(values[i + nx * (j + ny * l)].abs());
                    }
                    if m < reach {
                        brick_of_cell[x + cx * (y + cy * z)] = cells.len() as u32;
                        cells.push([x, y, z]);
                    }
                }
            }
        }
        let n1 = refine as usize + 1;
        let per = n1 * n1 * n1;
        // Brick nodes are 16-bit: two count as one stored value.
        if (cells.len().saturating_mul(per) / 2).saturating_add(values.len()) > p.max_cells {
            return None;
        }
        // Signs only once the grid fits (the brick test above needs distances alone).
        if !per_node {
            sign_coarse(query, origin, voxel, [nx, ny, nz], &mut values);
        }
        let fine = voxel / refine as f32;
        let mut bricks = vec![0i16; cells.len() * per];
        bricks
            .par_chunks_mut(per)
            .zip(cells.par_iter())
            .for_each(|(brick, &[x, y, z])| {
                let r = refine as usize;
                let mut positions = Vec::with_capacity(per);
                for l in 0..n1 {
                    for j in 0..n1 {
                        for i in 0..n1 {
                            let g = Vec3::new(
                                (x * r + i) as f32,
                                (y * r + j) as f32,
                                (z * r + l) as f32,
                            );
                            positions.push(origin + g * fine);
                        }
                    }
                }
                let mut d: Vec<f32> = positions
                    .iter()
                    .map(|&q| {
                        if per_node {
                            query.signed_distance(q)
                        } else {
                            query.distance(q)
                        }
                    })
                    .collect();
                if !per_node {
                    let coarse = Coarse {
                        values: &values,
                        dims: [nx, ny, nz],
                        origin,
                        voxel,
                    };
                    sign_brick(query, &coarse, [x, y, z], r, &positions, &mut d);
                }
                for (b, v) in brick.iter_mut().zip(&d) {
                    *b = encode_brick(*v);
                }
            });
        Some(Self {
            origin,
            voxel,
            dims,
            values,
            refine,
            brick_of_cell,
            bricks,
        })
    }

    /// Position of node `(0, 0, 0)`, object frame.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Coarse spacing actually used (after any coarsening), metres.
    pub fn voxel(&self) -> f32 {
        self.voxel
    }

    /// Spacing of the fine bricks, metres (`voxel` when there are none).
    pub fn fine_voxel(&self) -> f32 {
        self.voxel / self.refine as f32
    }

    /// Coarse node counts per axis.
    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }

    /// Coarse node values, x fastest.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// Number of fine bricks.
    pub fn brick_count(&self) -> usize {
        let n1 = self.refine as usize + 1;
        self.bricks.len() / (n1 * n1 * n1)
    }

    /// Approximate heap size of the grid, bytes.
    pub fn memory_bytes(&self) -> usize {
        4 * (self.values.len() + self.brick_of_cell.len()) + 2 * self.bricks.len()
    }

    /// Far corner of the grid box.
    fn upper(&self) -> Vec3 {
        self.origin
            + Vec3::new(
                (self.dims[0] - 1) as f32,
                (self.dims[1] - 1) as f32,
                (self.dims[2] - 1) as f32,
            ) * self.voxel
    }

    /// Interpolated signed distance at `p` (metres, negative inside; NaN for a non-finite `p`).
    pub fn sample(&self, p: Vec3) -> f32 {
        self.sample_with_gradient(p).0
    }

    /// Gradient of [`Self::sample`] at `p` (NaN for a non-finite `p`).
    pub fn gradient(&self, p: Vec3) -> Vec3 {
        self.sample_with_gradient(p).1
    }

    /// Value and analytic gradient of the interpolant at `p` (outside the grid box: see the
    /// module documentation).
    pub fn sample_with_gradient(&self, p: Vec3) -> (f32, Vec3) {
        if !p.is_finite() {
            return (f32::NAN, Vec3::NAN);
        }
        let c = p.clamp(self.origin, self.upper());
        let (v, g) = self.inside_box(c);
        let o = p - c;
        let len = o.length();
        if len <= 0.0 {
            return (v, g);
        }
        let dir = o / len;
        let pick = |k: usize| if o[k] != 0.0 { dir[k] } else { g[k] };
        (v + len, Vec3::new(pick(0), pick(1), pick(2)))
    }

    /// Interpolant and gradient at a point of the grid box.
    fn inside_box(&self, p: Vec3) -> (f32, Vec3) {
        let u = (p - self.origin) / self.voxel;
        let [nx, ny, nz] = self.dims.map(|d| d as usize);
        let cell = |t: f32, n: usize| (t.floor().max(0.0) as usize).min(n - 2);
        let (x, y, z) = (cell(u.x, nx), cell(u.y, ny), cell(u.z, nz));
        let f = u - Vec3::new(x as f32, y as f32, z as f32);
        if !self.brick_of_cell.is_empty() {
            let b = self.brick_of_cell[x + (nx - 1) * (y + (ny - 1) * z)];
            if b != NO_BRICK {
                let r = self.refine as usize;
                let n1 = r + 1;
                let per = n1 * n1 * n1;
                let brick = &self.bricks[b as usize * per..(b as usize + 1) * per];
                let fu = f * r as f32;
                let sub = |t: f32| (t.floor().max(0.0) as usize).min(r - 1);
                let (i, j, l) = (sub(fu.x), sub(fu.y), sub(fu.z));
                let ff = fu - Vec3::new(i as f32, j as f32, l as f32);
                let corners = cell_corners(
                    |a, b, c| f32::from(brick[a + n1 * (b + n1 * c)]) * BRICK_STEP,
                    i,
                    j,
                    l,
                );
                let (v, g) = trilinear(&corners, ff);
                return (v, g * (r as f32 / self.voxel));
            }
        }
        let corners = cell_corners(|a, b, c| self.values[a + nx * (b + ny * c)], x, y, z);
        let (v, g) = trilinear(&corners, f);
        (v, g / self.voxel)
    }
}

/// Trilinear value and gradient (w.r.t. the unit-cell coordinates `f ∈ [0, 1]³`) of corner values
/// ordered `(x, y, z)` bits `0..8`, x fastest.
/// The 8 node values of the cell with lowest corner `(i, j, l)`, in the order [`trilinear`]
/// expects (x fastest, then y, then z).
fn cell_corners(at: impl Fn(usize, usize, usize) -> f32, i: usize, j: usize, l: usize) -> [f32; 8] {
    [
        at(i, j, l),
        at(i + 1, j, l),
        at(i, j + 1, l),
        at(i + 1, j + 1, l),
        at(i, j, l + 1),
        at(i + 1, j, l + 1),
        at(i, j + 1, l + 1),
        at(i + 1, j + 1, l + 1),
    ]
}

fn trilinear(c: &[f32; 8], f: Vec3) -> (f32, Vec3) {
    let (fx, fy, fz) = (f.x, f.y, f.z);
    // Along x.
    let c00 = c[0] + (c[1] - c[0]) * fx;
    let c10 = c[2] + (c[3] - c[2]) * fx;
    let c01 = c[4] + (c[5] - c[4]) * fx;
    let c11 = c[6] + (c[7] - c[6]) * fx;
    // Along y.
    let c0 = c00 + (c10 - c00) * fy;
    let c1 = c01 + (c11 - c01) * fy;
    let v = c0 + (c1 - c0) * fz;
    let dz = c1 - c0;
    let dy = (c10 - c00) * (1.0 - fz) + (c11 - c01) * fz;
    let dx0 = (c[1] - c[0]) * (1.0 - fy) + (c[3] - c[2]) * fy;
    let dx1 = (c[5] - c[4]) * (1.0 - fy) + (c[7] - c[6]) * fy;
    let dx = dx0 * (1.0 - fz) + dx1 * fz;
    (v, Vec3::new(dx, dy, dz))
}

#[cfg(test)]
#[path = "sdf_tests.rs"]
mod tests;
