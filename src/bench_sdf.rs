//! `mochi bench sdf`: the SDF bake of objects as users have them — the 16k-triangle open YCB
//! gelatin box and the largest multi-part Poly Haven object in `assets/objects` — timed, and
//! checked against brute force: the sign of the baked field and of the hierarchical winding
//! number against the exact per-face winding number on 100 000 random points of the padded
//! bounding box, and the field's error near the surface (p99 of |baked − exact| where the exact
//! distance is inside the narrow band).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use crate::geom::mesh_query::MeshQuery;
use crate::geom::sdf::{SdfGrid, SdfParams};
use crate::seed::SplitMix;

/// Points of the sign check.
pub const SIGN_POINTS: usize = 100_000;

/// The objects: (label, file under `assets/objects`).
const OBJECTS: &[(&str, &str)] = &[("gelatin_box", "gelatin_box.ply"), ("stool", "stool.ply")];

/// Figures of one object.
struct Figures {
    faces: usize,
    bake_s: f64,
    sign_mismatch: f64,
    winding_mismatch: f64,
    near_p99_m: f64,
    /// The exact per-face winding number's seconds per point here, times the bake's node
    /// count: what the per-node exact sign of the previous bake costs (an estimate).
    exact_sign_bake_s: f64,
}

fn measure(path: &Path, runs: usize) -> anyhow::Result<Figures> {
    let mesh = crate::io::read_mesh(path, 1.0)?;
    let params = SdfParams::default();
    let mut grid = None;
    let mut times = Vec::new();
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        grid = Some(SdfGrid::bake(&mesh, &params)?);
        times.push(t.elapsed().as_secs_f64());
    }
    let grid = grid.ok_or_else(|| anyhow::anyhow!("no bake"))?;
    let query = MeshQuery::new(&mesh)?;
    let (lo, hi) = query.bounds();
    let (lo, hi) = (
        lo - Vec3::splat(params.padding),
        hi + Vec3::splat(params.padding),
    );
    let mut rng = SplitMix(0x5df);
    let points: Vec<Vec3> = (0..SIGN_POINTS)
        .map(|_| {
            let u = Vec3::new(rng.unit(), rng.unit(), rng.unit());
            lo + (hi - lo) * u
        })
        .collect();
    let t = Instant::now();
    let exact: Vec<bool> = points
        .par_iter()
        .map(|&p| query.winding_number(p).abs() >= 0.5)
        .collect();
    let per_point = t.elapsed().as_secs_f64() / SIGN_POINTS as f64;
    let nodes = grid.values().len() + grid.brick_count() * (params.refine as usize + 1).pow(3);
    // (baked sign wrong, fast winding sign wrong, near-surface error or None)
    let checks: Vec<(bool, bool, Option<f32>)> = points
        .par_iter()
        .zip(exact.par_iter())
        .map(|(&p, &exact_inside)| {
            let fast_inside = query.fast_winding_number(p).abs() >= 0.5;
            let exact = query.distance(p);
            let exact = if exact_inside { -exact } else { exact };
            let baked = grid.sample(p);
            let sign_wrong = exact.abs() > 1e-4 && (baked < 0.0) != exact_inside;
            let near = (exact.abs() < params.band).then(|| (baked - exact).abs());
            (sign_wrong, fast_inside != exact_inside, near)
        })
        .collect();
    let n = checks.len() as f64;
    let mut near: Vec<f32> = checks.iter().filter_map(|c| c.2).collect();
    near.sort_by(f32::total_cmp);
    let p99 = near
        .get(((near.len() as f64 * 0.99) as usize).min(near.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0.0);
    Ok(Figures {
        faces: mesh.faces.len(),
        bake_s: crate::stats::median(&times).unwrap_or(f64::NAN),
        sign_mismatch: checks.iter().filter(|c| c.0).count() as f64 / n,
        winding_mismatch: checks.iter().filter(|c| c.1).count() as f64 / n,
        near_p99_m: f64::from(p99),
        exact_sign_bake_s: per_point * nodes as f64,
    })
}

/// The figures of every object (see the module docs), keyed `<object>_<figure>`; `runs` bakes
/// each (the median is reported).
pub fn figures(runs: usize) -> anyhow::Result<BTreeMap<String, f64>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/objects");
    let mut extra = BTreeMap::new();
    for (label, file) in OBJECTS {
        let f = measure(&dir.join(file), runs)?;
        for (k, v) in [
            ("faces", f.faces as f64),
            ("bake_s", f.bake_s),
            ("sign_mismatch_fraction", f.sign_mismatch),
            ("winding_mismatch_fraction", f.winding_mismatch),
            ("near_surface_p99_m", f.near_p99_m),
            ("exact_sign_bake_estimate_s", f.exact_sign_bake_s),
        ] {
            extra.insert(format!("{label}_{k}"), v);
        }
    }
    Ok(extra)
}
