//! The hand volume used by `E_pen` and the spatial index of the object surface samples.
//!
//! **Hand volume.** The hand is approximated by the union of the asset's 28 keypoint spheres
//! ([`crate::hand::Keypoint`], radius = distance to the nearest rest-mesh vertex, so the spheres
//! are inscribed) and capsules along each finger: for finger `f ∈ 1..=5` the chain is the palm
//! keypoint nearest (at rest) to the finger's first keypoint, then the finger's keypoints in
//! asset order, and consecutive chain points are joined by a capsule whose radius is the
//! *smaller* of its two end radii (so a capsule never bulges beyond the spheres at its ends).
//! That is 28 spheres + 20 capsules (the built-in hand). The depth of a point `p` is the largest `r − dist(p, prim)`
//! over the primitives (a point counts once however many primitives contain it).
//!
//! **Culling.** The object's surface samples are bucketed once in a uniform grid (cell ≥ 2 cm);
//! each primitive visits only the cells its bounding box overlaps.

use glam::Vec3;

use crate::hand::HandAsset;

/// One primitive of the hand volume, by keypoint indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    /// The sphere of keypoint `k`.
    Sphere(usize),
    /// The capsule from keypoint `a` to keypoint `b` with radius `r`.
    Capsule(usize, usize, f32),
}

/// The primitives of `asset`'s hand volume (see the module documentation).
pub fn hand_primitives(asset: &HandAsset) -> Vec<Primitive> {
    let kps = &asset.keypoints;
    let mut out: Vec<Primitive> = (0..kps.len()).map(Primitive::Sphere).collect();
    let palm: Vec<usize> = (0..kps.len()).filter(|&k| kps[k].finger == 0).collect();
    for finger in 1..=5 {
        let chain: Vec<usize> = (0..kps.len())
            .filter(|&k| kps[k].finger == finger)
            .collect();
        let Some(&first) = chain.first() else {
            continue;
        };
        let at = |k: usize| Vec3::from_array(kps[k].position);
        let root = palm
            .iter()
            .copied()
            .min_by(|&a, &b| {
                at(a)
                    .distance(at(first))
                    .total_cmp(&at(b).distance(at(first)))
            })
            .into_iter();
        let full: Vec<usize> = root.chain(chain.iter().copied()).collect();
        for w in full.windows(2) {
            let r = kps[w[0]].radius.min(kps[w[1]].radius);
            out.push(Primitive::Capsule(w[0], w[1], r));
        }
    }
    out
}

/// Object surface samples bucketed in a uniform grid.
#[derive(Clone, Debug)]
pub struct SampleGrid {
    origin: Vec3,
    cell: f32,
    dims: [usize; 3],
    /// `starts[c]..starts[c+1]` indexes `points` for cell `c` (x fastest).
    starts: Vec<u32>,
    /// The samples sorted by cell.
    points: Vec<Vec3>,
}

impl SampleGrid {
    /// Buckets `points` (non-finite ones are dropped) with cells of at least `min_cell` metres,
    /// coarser when the bounds would need more than 64 cells along an axis.
    pub fn new(points: &[Vec3], min_cell: f32) -> SampleGrid {
        let pts: Vec<Vec3> = points.iter().copied().filter(|p| p.is_finite()).collect();
        let (lo, hi) = pts.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        if pts.is_empty() {
            return SampleGrid {
                origin: Vec3::ZERO,
                cell: 1.0,
                dims: [1, 1, 1],
                starts: vec![0, 0],
                points: Vec::new(),
            };
        }
        let extent = (hi - lo).max_element();
        let cell = min_cell.max(extent / 64.0).max(1e-4);
        let dims = ((hi - lo) / cell).to_array().map(|d| d as usize + 1);
        let index = |p: Vec3| {
            let u = ((p - lo) / cell).to_array();
            let c: [usize; 3] = std::array::from_fn(|k| (u[k].max(0.0) as usize).min(dims[k] - 1));
            c[0] + dims[0] * (c[1] + dims[1] * c[2])
        };
        let ncell = dims[0] * dims[1] * dims[2];
        let mut counts = vec![0u32; ncell + 1];
        for p in &pts {
            counts[index(*p) + 1] += 1;
        }
        for c in 0..ncell {
            counts[c + 1] += counts[c];
        }
        let mut fill = counts.clone();
        let mut sorted = vec![Vec3::ZERO; pts.len()];
        for p in &pts {
            let c = index(*p);
            sorted[fill[c] as usize] = *p;
            fill[c] += 1;
        }
        SampleGrid {
            origin: lo,
            cell,
            dims,
            starts: counts,
            points: sorted,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The samples (sorted by cell).
    pub fn points(&self) -> &[Vec3] {
        &self.points
    }

    /// Calls `f(index, point)` for every sample in the cells overlapping the box `[lo, hi]`.
    pub fn for_each_in(&self, lo: Vec3, hi: Vec3, mut f: impl FnMut(usize, Vec3)) {
        if self.points.is_empty() || !(lo.is_finite() && hi.is_finite()) {
            return;
        }
        let a = ((lo - self.origin) / self.cell).floor().to_array();
        let b = ((hi - self.origin) / self.cell).floor().to_array();
        let mut range = [(0usize, 0usize); 3];
        for k in 0..3 {
            if b[k] < 0.0 || a[k] > (self.dims[k] - 1) as f32 {
                return;
            }
            range[k] = (
                a[k].max(0.0) as usize,
                (b[k] as usize).min(self.dims[k] - 1),
            );
        }
        for z in range[2].0..=range[2].1 {
            for y in range[1].0..=range[1].1 {
                let row = self.dims[0] * (y + self.dims[1] * z);
                let s = self.starts[row + range[0].0] as usize;
                let e = self.starts[row + range[0].1 + 1] as usize;
                for (i, p) in self.points[s..e].iter().enumerate() {
                    f(s + i, *p);
                }
            }
        }
    }
}

/// Scratch for [`penetration`]: the deepest primitive per sample.
#[derive(Clone, Debug, Default)]
pub struct PenScratch {
    best: Vec<(f32, u16, f32)>,
    touched: Vec<u32>,
}

/// `Σ_p max(0, depth(p))` over the samples of `grid` inside the hand volume given by the posed
/// keypoint centres `centers` (one per keypoint, same frame as the samples) and radii `radii`,
/// and its gradient added into `d_centers` (scaled by `scale`). Returns the sum and the largest
/// depth.
pub fn penetration(
    grid: &SampleGrid,
    prims: &[Primitive],
    centers: &[Vec3],
    radii: &[f32],
    scratch: &mut PenScratch,
    scale: f32,
    d_centers: Option<&mut [Vec3]>,
) -> (f32, f32) {
    if scratch.best.len() != grid.len() {
        scratch.best = vec![(0.0, u16::MAX, 0.0); grid.len()];
    }
    scratch.touched.clear();
    for (pi, prim) in prims.iter().enumerate() {
        let (lo, hi) = match *prim {
            Primitive::Sphere(k) => (centers[k] - radii[k], centers[k] + radii[k]),
            Primitive::Capsule(a, b, r) => (
                centers[a].min(centers[b]) - r,
                centers[a].max(centers[b]) + r,
            ),
        };
        grid.for_each_in(lo, hi, |i, p| {
            let (depth, t) = prim_depth(prim, centers, radii, p);
            if depth > 0.0 {
                let e = &mut scratch.best[i];
                if e.1 == u16::MAX {
                    scratch.touched.push(i as u32);
                    *e = (depth, pi as u16, t);
                } else if depth > e.0 {
                    *e = (depth, pi as u16, t);
                }
            }
        });
    }
    let mut sum = 0.0f32;
    let mut max = 0.0f32;
    let mut grads = d_centers;
    for &i in &scratch.touched {
        let (depth, pi, t) = scratch.best[i as usize];
        scratch.best[i as usize] = (0.0, u16::MAX, 0.0);
        sum += depth;
        max = max.max(depth);
        let Some(g) = grads.as_deref_mut() else {
            continue;
        };
        let p = grid.points[i as usize];
        match prims[pi as usize] {
            Primitive::Sphere(k) => {
                let d = p - centers[k];
                g[k] += scale * d.normalize_or_zero();
            }
            Primitive::Capsule(a, b, _) => {
                let q = centers[a] + t * (centers[b] - centers[a]);
                let u = (p - q).normalize_or_zero();
                g[a] += scale * (1.0 - t) * u;
                g[b] += scale * t * u;
            }
        }
    }
    (sum, max)
}

/// `(r − dist(p, prim), t)`: the depth of `p` in a primitive and, for capsules, the parameter of
/// the closest axis point.
fn prim_depth(prim: &Primitive, centers: &[Vec3], radii: &[f32], p: Vec3) -> (f32, f32) {
    match *prim {
        Primitive::Sphere(k) => (radii[k] - p.distance(centers[k]), 0.0),
        Primitive::Capsule(a, b, r) => {
            let (ca, ab) = (centers[a], centers[b] - centers[a]);
            let l2 = ab.length_squared();
            let t = if l2 > 1e-12 {
                ((p - ca).dot(ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (r - p.distance(ca + t * ab), t)
        }
    }
}
