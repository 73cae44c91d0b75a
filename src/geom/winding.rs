//! Fast generalised winding numbers (Barill et al. 2018, "Fast winding numbers for soups and
//! clouds"): a bounding-volume hierarchy over the faces in which every node keeps its
//! area-weighted centre `c`, its summed area vector `N = Σ ½ (b − a) × (c − a)` and the radius
//! `r` of the ball around `c` holding its vertices. Seen from a point `p` with
//! `|p − c| > β r`, the node's solid angle is its dipole term `(c − p) · N / |c − p|³`
//! (the first-order far field of the exact per-face sum); nearer nodes are opened, and the faces
//! of a leaf are summed exactly (Van Oosterom & Strackee). A query costs `O(log faces)` far from
//! the surface and a few hundred faces next to it, instead of every face.
//!
//! The tree depends only on the faces (median splits along the longest axis of the face centres,
//! ties broken by face index), and a query visits nodes in a fixed order, so results are the
//! same bits whatever thread runs them.

use glam::DVec3;

/// Opening criterion: a node is approximated when `|p − c| > BETA · r`.
pub const BETA: f64 = 2.5;
/// Faces per leaf.
const LEAF: usize = 8;

#[derive(Clone, Debug)]
struct Node {
    centre: DVec3,
    area: DVec3,
    radius: f64,
    /// Leaf: faces `start..start + count` of [`WindingTree::faces`]; inner: `count == 0` and
    /// children `start`, `start + 1`... stored as `left`/`right`.
    start: u32,
    count: u32,
    left: u32,
    right: u32,
}

/// The hierarchy (see the module docs).
#[derive(Clone, Debug)]
pub struct WindingTree {
    nodes: Vec<Node>,
    /// Triangles in leaf order.
    faces: Vec<[DVec3; 3]>,
}

/// Signed solid angle of the triangle `(a, b, c)` (vectors from the viewpoint), Van Oosterom &
/// Strackee; a closed outward-oriented mesh sums to 4π at interior points.
pub fn solid_angle(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let num = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * num.atan2(den)
}

impl WindingTree {
    /// The tree of the triangles `faces` (vertex positions).
    pub fn new(faces: Vec<[DVec3; 3]>) -> Self {
        let mut order: Vec<u32> = (0..faces.len() as u32).collect();
        let centres: Vec<DVec3> = faces.iter().map(|f| (f[0] + f[1] + f[2]) / 3.0).collect();
        let mut nodes = Vec::with_capacity(2 * faces.len() / LEAF + 1);
        if !faces.is_empty() {
            build(&mut nodes, &mut order, 0, &centres, &faces);
        }
        let faces = order.iter().map(|&i| faces[i as usize]).collect();
        Self { nodes, faces }
    }

    /// The winding number at `p` (≈ ±1 inside a closed mesh, 0 outside; fractional near holes).
    pub fn winding_number(&self, p: DVec3) -> f64 {
        if self.nodes.is_empty() {
            return 0.0;
        }
        let mut total = 0.0;
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i as usize];
            let d = n.centre - p;
            let dist2 = d.length_squared();
            if dist2 > (BETA * n.radius).powi(2) {
                total += d.dot(n.area) / (dist2 * dist2.sqrt());
            } else if n.count > 0 {
                let range = n.start as usize..(n.start + n.count) as usize;
                for f in &self.faces[range] {
                    total += solid_angle(f[0] - p, f[1] - p, f[2] - p);
                }
            } else {
                stack.push(n.right);
                stack.push(n.left);
            }
        }
        total / (4.0 * std::f64::consts::PI)
    }
}

/// Build the subtree of `order[start..]` (in place); returns its node index.
fn build(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    offset: usize,
    centres: &[DVec3],
    faces: &[[DVec3; 3]],
) -> u32 {
    let mut area = DVec3::ZERO;
    let mut weighted = DVec3::ZERO;
    let mut total = 0.0;
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &f in order.iter() {
        let [a, b, c] = faces[f as usize];
        let v = 0.5 * (b - a).cross(c - a);
        let w = v.length();
        area += v;
        weighted += w * centres[f as usize];
        total += w;
        lo = lo.min(centres[f as usize]);
        hi = hi.max(centres[f as usize]);
    }
    let centre = if total > 0.0 {
        weighted / total
    } else {
        order.iter().map(|&f| centres[f as usize]).sum::<DVec3>() / order.len() as f64
    };
    let radius = order
        .iter()
        .flat_map(|&f| faces[f as usize])
        .map(|v| v.distance(centre))
        .fold(0.0f64, f64::max);
    let index = nodes.len() as u32;
    nodes.push(Node {
        centre,
        area,
        radius,
        start: offset as u32,
        count: order.len() as u32,
        left: 0,
        right: 0,
    });
    if order.len() <= LEAF {
        return index;
    }
    let ext = hi - lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    order.sort_by(|&a, &b| {
        centres[a as usize][axis]
            .total_cmp(&centres[b as usize][axis])
            .then(a.cmp(&b))
    });
    let mid = order.len() / 2;
    let (l, r) = order.split_at_mut(mid);
    let left = build(nodes, l, offset, centres, faces);
    let right = build(nodes, r, offset + mid, centres, faces);
    let n = &mut nodes[index as usize];
    n.count = 0;
    n.left = left;
    n.right = right;
    index
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube's 12 outward triangles.
    fn cube() -> Vec<[DVec3; 3]> {
        let v = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        let corners = [
            v(0., 0., 0.),
            v(1., 0., 0.),
            v(1., 1., 0.),
            v(0., 1., 0.),
            v(0., 0., 1.),
            v(1., 0., 1.),
            v(1., 1., 1.),
            v(0., 1., 1.),
        ];
        let quads = [
            [0, 3, 2, 1],
            [4, 5, 6, 7],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [1, 2, 6, 5],
            [0, 4, 7, 3],
        ];
        quads
            .iter()
            .flat_map(|q| {
                [
                    [corners[q[0]], corners[q[1]], corners[q[2]]],
                    [corners[q[0]], corners[q[2]], corners[q[3]]],
                ]
            })
            .collect()
    }

    /// The cube's faces cut into `n × n` quads each (many leaves, deep tree).
    fn fine_cube(n: usize) -> Vec<[DVec3; 3]> {
        let mut out = Vec::new();
        for [a, b, c] in cube() {
            // Subdivide each triangle into n² triangles (barycentric grid).
            let at = |i: usize, j: usize| {
                a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64)
            };
            for i in 0..n {
                for j in 0..n - i {
                    out.push([at(i, j), at(i + 1, j), at(i, j + 1)]);
                    if i + j + 1 < n {
                        out.push([at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
                    }
                }
            }
        }
        out
    }

    fn brute(faces: &[[DVec3; 3]], p: DVec3) -> f64 {
        faces
            .iter()
            .map(|f| solid_angle(f[0] - p, f[1] - p, f[2] - p))
            .sum::<f64>()
            / (4.0 * std::f64::consts::PI)
    }

    #[test]
    fn a_closed_cube_winds_once_inside_and_not_outside() {
        let tree = WindingTree::new(fine_cube(12));
        for p in [DVec3::splat(0.5), DVec3::new(0.1, 0.9, 0.2)] {
            assert!((tree.winding_number(p).abs() - 1.0).abs() < 0.02, "{p}");
        }
        for p in [
            DVec3::splat(1.5),
            DVec3::new(-0.1, 0.5, 0.5),
            DVec3::new(3.0, -2.0, 9.0),
        ] {
            assert!(tree.winding_number(p).abs() < 0.02, "{p}");
        }
    }

    #[test]
    fn matches_the_exact_sum_on_an_open_mesh() {
        // The cube without its top: fractional winding numbers near the hole.
        let faces: Vec<_> = fine_cube(10)
            .into_iter()
            .filter(|f| f.iter().any(|v| v.z < 0.999))
            .collect();
        let tree = WindingTree::new(faces.clone());
        let mut worst = 0.0f64;
        for i in 0..400 {
            let t = i as f64;
            let p = DVec3::new(
                (t * 0.618).fract() * 1.6 - 0.3,
                (t * 0.414).fract() * 1.6 - 0.3,
                (t * 0.732).fract() * 1.6 - 0.3,
            );
            worst = worst.max((tree.winding_number(p) - brute(&faces, p)).abs());
        }
        assert!(worst < 0.02, "largest error {worst}");
    }

    #[test]
    fn an_empty_tree_has_no_winding() {
        assert_eq!(
            WindingTree::new(Vec::new()).winding_number(DVec3::ZERO),
            0.0
        );
    }
}
