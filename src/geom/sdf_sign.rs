//! Signs for the SDF bake of a mesh whose faces form a closed cycle but that is not watertight
//! (several closed parts, overlapping or non-manifold: [`MeshQuery::is_closed_cycle`]), with as
//! few winding-number queries as the geometry allows ([`super::sdf`] uses it; a watertight mesh
//! keeps parry3d's exact pseudo-normal sign at every node, an open mesh the winding number at
//! every node). On a closed cycle the winding number is an integer off the surface and changes
//! only across it, which is what makes one query per component exact.
//!
//! Every node first gets its unsigned distance `d` (parry3d). Two nodes `a`, `b` at distance
//! `h` apart with `h < max(d_a, d_b)` lie on one side of the surface: one is inside the other's
//! empty ball, so the segment between them does not touch the surface. Nodes joined by such
//! links (grid neighbours) form components that share one sign, decided by the hierarchical
//! winding number ([`MeshQuery::fast_winding_number`]) at one member — the one farthest from
//! the surface, ties to the lowest index. Only nodes hugging the surface (`d < h` and every
//! neighbour too) need a query each.
//!
//! - **Coarse grid**: components over the whole grid (6-neighbours, `h = voxel`).
//! - **Bricks**: a node on a brick's boundary takes its sign from the coarse corners of the
//!   smallest cell face, edge or vertex holding it (the corners every brick sharing the node
//!   sees: linked by the same rule, `|node − corner| < max(d)`), else from a query; so shared
//!   boundary nodes are bit-identical between bricks. Interior nodes form components with the
//!   boundary nodes (`h = voxel / refine`); a component takes the sign of its lowest-index
//!   signed member, else a query.
//!
//! `mochi bench sdf` measures the sign against the exact per-node winding number on 100 000
//! random points.

use glam::Vec3;

use super::mesh_query::MeshQuery;

/// Union–find with path halving; the root of a set is its lowest index.
struct Sets(Vec<u32>);

impl Sets {
    fn new(n: usize) -> Self {
        Self((0..n as u32).collect())
    }
    fn find(&mut self, mut i: u32) -> u32 {
        while self.0[i as usize] != i {
            let p = self.0[i as usize];
            self.0[i as usize] = self.0[p as usize];
            i = p;
        }
        i
    }
    fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.0[hi as usize] = lo;
        }
    }
}

fn inside(query: &MeshQuery, p: Vec3) -> bool {
    query.fast_winding_number(p).abs() >= 0.5
}

/// Link 6-neighbours of an `n[0] × n[1] × n[2]` lattice of spacing `h` whose distances allow it.
fn link(sets: &mut Sets, d: &[f32], n: [usize; 3], h: f32) {
    let [nx, ny, nz] = n;
    let at = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let i = at(x, y, z);
                for (ok, j) in [
                    (x + 1 < nx, i + 1),
                    (y + 1 < ny, i + nx),
                    (z + 1 < nz, i + nx * ny),
                ] {
                    if ok && h < d[i].max(d[j]) {
                        sets.union(i as u32, j as u32);
                    }
                }
            }
        }
    }
}

/// The representative of each component: the member with the largest `d` (lowest index on
/// ties), as `rep[root]`.
fn representatives(sets: &mut Sets, d: &[f32]) -> Vec<u32> {
    let n = d.len();
    let mut rep: Vec<u32> = (0..n as u32).collect();
    for i in 0..n as u32 {
        let r = sets.find(i) as usize;
        let best = rep[r] as usize;
        if d[i as usize] > d[best] {
            rep[r] = i;
        }
    }
    rep
}

/// Signed coarse-grid values: `d` (unsigned, node order x fastest) signed per component.
pub fn sign_coarse(query: &MeshQuery, origin: Vec3, voxel: f32, dims: [usize; 3], d: &mut [f32]) {
    let mut sets = Sets::new(d.len());
    link(&mut sets, d, dims, voxel);
    let rep = representatives(&mut sets, d);
    let [nx, ny, _] = dims;
    let pos = |i: usize| {
        let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
        origin + Vec3::new(x as f32, y as f32, z as f32) * voxel
    };
    let mut root_sign: Vec<Option<bool>> = vec![None; d.len()];
    for (i, v) in d.iter_mut().enumerate() {
        let r = sets.find(i as u32) as usize;
        let is_in = *root_sign[r].get_or_insert_with(|| inside(query, pos(rep[r] as usize)));
        if is_in {
            *v = -*v;
        }
    }
}

/// The coarse grid a brick reads its corner signs from.
pub struct Coarse<'a> {
    /// Signed coarse values (x fastest).
    pub values: &'a [f32],
    /// Coarse dims.
    pub dims: [usize; 3],
    /// Grid origin.
    pub origin: Vec3,
    /// Coarse spacing.
    pub voxel: f32,
}

/// Signed values of the brick of coarse cell `cell`: `d` holds the unsigned distances of its
/// `(refine + 1)³` nodes (x fastest) at `positions`, `fine = voxel / refine`.
pub fn sign_brick(
    query: &MeshQuery,
    coarse: &Coarse<'_>,
    cell: [usize; 3],
    refine: usize,
    positions: &[Vec3],
    d: &mut [f32],
) {
    let n1 = refine + 1;
    let fine = coarse.voxel / refine as f32;
    let idx = |i: usize, j: usize, l: usize| i + n1 * (j + n1 * l);
    // Boundary nodes: from the corners of their cell face / edge / vertex, else a query.
    let mut sign: Vec<Option<bool>> = vec![None; d.len()];
    let [nx, ny, _] = coarse.dims;
    for l in 0..n1 {
        for j in 0..n1 {
            for i in 0..n1 {
                let on = [i, j, l].map(|a| a == 0 || a == refine);
                if !on.iter().any(|&b| b) {
                    continue;
                }
                let k = idx(i, j, l);
                // The corners: along an axis where the node is on the boundary, only that side;
                // elsewhere both.
                let sides = |a: usize, c: usize| -> Vec<usize> {
                    if a == 0 {
                        vec![c]
                    } else if a == refine {
                        vec![c + 1]
                    } else {
                        vec![c, c + 1]
                    }
                };
                let mut found = None;
                'corners: for cz in sides(l, cell[2]) {
                    for cy in sides(j, cell[1]) {
                        for cx in sides(i, cell[0]) {
                            let v = coarse.values[cx + nx * (cy + ny * cz)];
                            let c = coarse.origin
                                + Vec3::new(cx as f32, cy as f32, cz as f32) * coarse.voxel;
                            if positions[k].distance(c) < v.abs().max(d[k]) {
                                found = Some(v < 0.0);
                                break 'corners;
                            }
                        }
                    }
                }
                sign[k] = Some(found.unwrap_or_else(|| inside(query, positions[k])));
            }
        }
    }
    // Interior: components with the boundary.
    let mut sets = Sets::new(d.len());
    link(&mut sets, d, [n1, n1, n1], fine);
    let rep = representatives(&mut sets, d);
    let mut root_sign: Vec<Option<bool>> = vec![None; d.len()];
    for (k, s) in sign.iter().enumerate() {
        if let Some(s) = s {
            let r = sets.find(k as u32) as usize;
            root_sign[r].get_or_insert(*s);
        }
    }
    for k in 0..d.len() {
        let s = match sign[k] {
            Some(s) => s,
            None => {
                let r = sets.find(k as u32) as usize;
                *root_sign[r].get_or_insert_with(|| inside(query, positions[rep[r] as usize]))
            }
        };
        if s {
            d[k] = -d[k];
        }
    }
}
