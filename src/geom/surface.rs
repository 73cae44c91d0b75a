//! Area-weighted point sampling of a mesh surface (the grasp's surface grid, the hand metrics'
//! penetration samples).

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scene::Mesh;

/// `n` points on the surface of `mesh`, area-weighted, with the unit normals of their faces
/// (counter-clockwise = outward); deterministic per `seed`. Faces with invalid indices, non-finite
/// vertices or zero area are skipped; an empty result means there is no usable face (or `n = 0`).
pub fn sample_surface(mesh: &Mesh, n: usize, seed: u64) -> Vec<(Vec3, Vec3)> {
    let nv = mesh.vertices.len();
    let mut tris: Vec<[Vec3; 3]> = Vec::new();
    let mut cumulative: Vec<f64> = Vec::new();
    let mut total = 0.0f64;
    for f in &mesh.faces {
        if f.iter().any(|&i| i as usize >= nv) {
            continue;
        }
        let t = f.map(|i| mesh.vertices[i as usize]);
        if t.iter().any(|v| !v.is_finite()) {
            continue;
        }
        let area = 0.5
            * (t[1].as_dvec3() - t[0].as_dvec3())
                .cross(t[2].as_dvec3() - t[0].as_dvec3())
                .length();
        if !(area > 0.0 && area.is_finite()) {
            continue;
        }
        total += area;
        tris.push(t);
        cumulative.push(total);
    }
    if tris.is_empty() || n == 0 {
        return Vec::new();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let target = rng.random::<f64>() * total;
            let k = cumulative
                .partition_point(|&c| c <= target)
                .min(tris.len() - 1);
            let [a, b, c] = tris[k];
            let (r1, r2) = (rng.random::<f32>(), rng.random::<f32>());
            let s = r1.sqrt();
            let point = a * (1.0 - s) + b * (s * (1.0 - r2)) + c * (s * r2);
            let normal = (b - a).cross(c - a).normalize_or(Vec3::Y);
            (point, normal)
        })
        .collect()
}
