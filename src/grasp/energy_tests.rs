//! Finite-difference checks of every energy term and of the total, plus the volume and
//! cylinder helpers.
//!
//! Gradients are checked against f64 central differences `(E(h+εe_i) − E(h−εe_i)) / Δ` of the
//! f32 energy (Δ the actual f64 difference of the rounded f32 inputs) on a box, whose SDF is
//! affine near the faces (so the frozen E_fc normals are exact there); ε = 2e-3 for the smooth
//! E_fc (O(10) with an O(1e-2) gradient), 1e-5 for the hinge sums and the total.
//! Tolerance per component:
//! `|fd − g| ≤ 2e-3 + 2e-2·max(|fd|, |g|) + 4 ulp(E)/Δ` (the last term: f32 rounding of `E`).

use glam::{Mat3, Vec3};

use super::energy::*;
use super::types::GraspInit;
use super::volume::{PenScratch, Primitive, SampleGrid, hand_primitives, penetration};
use crate::geom::sdf::{SdfGrid, SdfParams};
use crate::geom::shapes::centered_box;
use crate::hand::{HandAsset, POSE_DIM};
use crate::motion::cylinder::{Segment, distance_outside};
use crate::scene::Hand;

/// A thin slab (30 × 6 × 24 cm), its SDF and 2000 surface samples.
pub(super) struct Fixture {
    pub hand: HandModel,
    pub sdf: SdfGrid,
    pub samples: SampleGrid,
}

pub(super) fn fixture() -> Fixture {
    let mesh = centered_box(Vec3::new(0.15, 0.03, 0.12));
    let sdf = SdfGrid::bake(&mesh, &SdfParams::default()).unwrap();
    let samples = super::setup::surface_grid(&mesh, 2000, 7);
    let hand = HandModel::new(HandAsset::builtin(Hand::Right).unwrap());
    Fixture { hand, sdf, samples }
}

/// A palm-down right hand over the slab's top face, fingers flexed into it, some components
/// beyond their limits.
fn test_pose(f: &Fixture) -> [f32; POSE_DIM] {
    let mut h = [0.0f32; POSE_DIM];
    h[0] = 0.05;
    h[2] = -0.08;
    h[3..6].copy_from_slice(&[0.1, 0.042, 0.01]);
    for (i, (x, m)) in h[6..].iter_mut().zip(&f.hand.asset.prior.mean).enumerate() {
        *x = m + 0.25 * ((i as f32) * 1.7).sin();
    }
    // Squeeze the index towards the middle finger and the ring towards the pinky (E_spen > 0).
    h[7] += 0.5;
    h[34] -= 0.5;
    h
}

const CONTACTS: [u16; 4] = [3, 21, 40, 66];

fn cyl() -> RegCylinder {
    RegCylinder {
        segment: Segment {
            upper: Vec3::new(0.2, 0.08, 0.0),
            lower: Vec3::new(-0.05, 0.05, 0.0),
        },
        radius: 0.03,
    }
}

fn only(k: &str) -> (EnergyWeights, RegWeight) {
    let z = EnergyWeights {
        fc: 0.0,
        dis: 0.0,
        pen: 0.0,
        prior: 0.0,
        spen: 0.0,
        joints: 0.0,
    };
    match k {
        "fc" => (EnergyWeights { fc: 1.0, ..z }, RegWeight::OFF),
        "dis" => (EnergyWeights { dis: 1.0, ..z }, RegWeight::OFF),
        "pen" => (EnergyWeights { pen: 1.0, ..z }, RegWeight::OFF),
        "prior" => (EnergyWeights { prior: 1.0, ..z }, RegWeight::OFF),
        "spen" => (EnergyWeights { spen: 1.0, ..z }, RegWeight::OFF),
        "joints" => (EnergyWeights { joints: 1.0, ..z }, RegWeight::OFF),
        "reg" => (z, RegWeight::new(GraspInit::Cylinder, 1.0)),
        _ => (
            EnergyWeights::default(),
            RegWeight::new(GraspInit::Cylinder, 100.0),
        ),
    }
}

fn check_fd(f: &Fixture, k: &str, perturb: &Perturb) {
    let (w, lam) = only(k);
    let obj = ObjectModel {
        sdf: &f.sdf,
        samples: &f.samples,
    };
    let c = cyl();
    let h = test_pose(f);
    let mut s = Scratch::default();
    let mut e = |h: &[f32; POSE_DIM], grad: bool| {
        evaluate(
            &f.hand,
            &obj,
            h,
            &CONTACTS,
            perturb,
            lam.on(&c),
            &w,
            &mut s,
            grad,
        )
        .unwrap()
    };
    let base = e(&h, true);
    assert!(
        base.terms.total > 1e-4,
        "{k}: inactive term ({:?})",
        base.terms
    );
    // E_fc is smooth, O(10) (four parallel normals) with an O(1e-2) gradient: a large step keeps
    // the f32 rounding of E below the tolerance. The other terms are sums of many hinges
    // (samples entering the hand, vertices leaving the cylinder) a few 1e-4 apart: small steps.
    let eps = match k {
        "fc" => 2e-3f32,
        _ => 1e-5,
    };
    let noise = |d: f64| 4.0 * f32::EPSILON as f64 * base.terms.total as f64 / d;
    let mut worst = 0.0f64;
    for i in 0..POSE_DIM {
        let (mut hp, mut hm) = (h, h);
        hp[i] += eps;
        hm[i] -= eps;
        let fd = (e(&hp, false).terms.total as f64 - e(&hm, false).terms.total as f64)
            / (hp[i] as f64 - hm[i] as f64);
        let g = base.grad[i] as f64;
        let err = (fd - g).abs();
        let tol = 2e-3 + 2e-2 * fd.abs().max(g.abs()) + noise(hp[i] as f64 - hm[i] as f64);
        assert!(err <= tol, "{k}: component {i}: fd {fd} vs analytic {g}");
        worst = worst.max(err / tol);
    }
    assert!(worst.is_finite());
}

#[test]
fn every_term_and_the_total_match_finite_differences() {
    let f = fixture();
    for k in [
        "fc", "dis", "pen", "prior", "spen", "joints", "reg", "total",
    ] {
        check_fd(&f, k, &Perturb::IDENTITY);
    }
}

#[test]
fn perturbed_object_gradients_match_finite_differences() {
    let f = fixture();
    let p = Perturb {
        rot: Mat3::from_axis_angle(Vec3::new(0.3, 1.0, -0.2).normalize(), 0.1),
        trans: Vec3::new(0.01, -0.004, 0.02),
    };
    for k in ["fc", "dis", "pen", "total"] {
        check_fd(&f, k, &p);
    }
}

#[test]
fn penetration_matches_brute_force_over_all_samples() {
    let f = fixture();
    let asset = &f.hand.asset;
    let tape = crate::hand::grad::Tape::new(asset, &test_pose(&f)).unwrap();
    let centers: Vec<Vec3> = (0..asset.keypoints.len())
        .map(|k| tape.keypoint(asset, k).unwrap())
        .collect();
    let mut scratch = PenScratch::default();
    let (sum, max) = penetration(
        &f.samples,
        &f.hand.prims,
        &centers,
        &f.hand.radii,
        &mut scratch,
        1.0,
        None,
    );
    // Brute force: every sample against every primitive, no culling.
    let mut want = 0.0f32;
    let mut want_max = 0.0f32;
    for p in f.samples.points() {
        let best = volume_depth(&f.hand.prims, &centers, &f.hand.radii, *p).max(0.0);
        want += best;
        want_max = want_max.max(best);
    }
    assert!(want > 0.0, "the test pose must penetrate");
    assert!(
        (sum - want).abs() <= 1e-5 * want.max(1.0),
        "{sum} vs {want}"
    );
    assert_eq!(max, want_max);
    // A second call reuses the scratch and gives the same sum.
    let again = penetration(
        &f.samples,
        &f.hand.prims,
        &centers,
        &f.hand.radii,
        &mut scratch,
        1.0,
        None,
    );
    assert_eq!(again.0, sum);
}

/// Largest `r − dist(p, primitive)` over `prims` with keypoint `centers` and `radii` (brute
/// force; negative outside the volume).
fn volume_depth(prims: &[Primitive], centers: &[Vec3], radii: &[f32], p: Vec3) -> f32 {
    prims
        .iter()
        .map(|prim| match *prim {
            Primitive::Sphere(k) => radii[k] - p.distance(centers[k]),
            Primitive::Capsule(a, b, r) => {
                let ab = centers[b] - centers[a];
                let t = ((p - centers[a]).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                r - p.distance(centers[a] + t * ab)
            }
        })
        .fold(f32::NEG_INFINITY, f32::max)
}

#[test]
fn the_volume_covers_the_heel_of_the_palm() {
    // A stool edge once passed 1.5 cm deep through the wrist end of the hand mesh with no
    // primitive there (E_pen = 0); the heel keypoints close most of that gap. Of the rest
    // mesh's points at least 5 mm deep in the heel slab x ∈ [−3.1, −1.3] cm (3 mm grid), the
    // volume without them held none from x = −2.8 cm on; with them more than half.
    let asset = HandAsset::builtin(Hand::Right).unwrap();
    let prims = hand_primitives(&asset);
    let centers: Vec<Vec3> = asset
        .keypoints
        .iter()
        .map(|k| Vec3::from_array(k.position))
        .collect();
    let radii: Vec<f32> = asset.keypoints.iter().map(|k| k.radius).collect();
    let mesh = crate::scene::Mesh {
        vertices: asset
            .vertices
            .iter()
            .map(|v| Vec3::from_array(*v))
            .collect(),
        faces: asset.faces.clone(),
    };
    let query = crate::geom::mesh_query::MeshQuery::new(&mesh).unwrap();
    let (mut deep, mut covered) = (0, 0);
    for i in 0..=6 {
        for j in 0..=20 {
            for k in 0..=30 {
                let p = Vec3::new(
                    -0.031 + 0.003 * i as f32,
                    -0.03 + 0.003 * j as f32,
                    -0.045 + 0.003 * k as f32,
                );
                if query.signed_distance(p) < -0.005 {
                    deep += 1;
                    covered += usize::from(volume_depth(&prims, &centers, &radii, p) > 0.0);
                }
            }
        }
    }
    assert!(deep > 500, "the heel slab has {deep} deep points");
    let share = covered as f64 / deep as f64;
    assert!(
        share >= 0.5,
        "{covered} of {deep} deep heel points are in the volume"
    );
}

#[test]
fn the_volume_has_28_spheres_and_4_capsules_per_finger() {
    let asset = HandAsset::builtin(Hand::Right).unwrap();
    let prims = hand_primitives(&asset);
    let spheres = prims
        .iter()
        .filter(|p| matches!(p, Primitive::Sphere(_)))
        .count();
    assert_eq!(spheres, 28);
    assert_eq!(prims.len() - spheres, 20);
    for p in &prims {
        if let Primitive::Capsule(a, b, r) = *p {
            let kp = &asset.keypoints;
            assert_eq!(r, kp[a].radius.min(kp[b].radius));
            assert!(kp[b].finger >= 1 && (kp[a].finger == 0 || kp[a].finger == kp[b].finger));
        }
    }
}

#[test]
fn distance_outside_gradient_matches_value_and_finite_differences() {
    let seg = Segment {
        upper: Vec3::new(0.1, 0.3, -0.05),
        lower: Vec3::new(0.0, 0.0, 0.0),
    };
    let pts = [
        Vec3::new(0.2, 0.1, 0.0),    // radial
        Vec3::new(0.0, -0.1, 0.02),  // below the lower base
        Vec3::new(0.25, 0.45, -0.1), // beyond the upper base and radial
        Vec3::new(0.01, 0.1, -0.01), // inside
    ];
    for p in pts {
        let (d, g) = distance_outside_grad(&seg, 0.05, p);
        assert!((d - distance_outside(&seg, 0.05, p)).abs() < 1e-6);
        for k in 0..3 {
            let e = 1e-3;
            let mut a = p;
            let mut b = p;
            a[k] += e;
            b[k] -= e;
            let fd = (distance_outside(&seg, 0.05, a) as f64
                - distance_outside(&seg, 0.05, b) as f64)
                / (2.0 * e as f64);
            assert!(
                (fd - g[k] as f64).abs() < 1e-3,
                "{p} axis {k}: {fd} vs {}",
                g[k]
            );
        }
    }
}

#[test]
fn sample_grid_visits_exactly_the_samples_in_range() {
    let pts: Vec<Vec3> = (0..500)
        .map(|i| {
            let t = i as f32;
            Vec3::new((t * 0.37).sin(), (t * 0.11).cos(), (t * 0.53).sin()) * 0.3
        })
        .collect();
    let grid = SampleGrid::new(&pts, 0.02);
    assert_eq!(grid.len(), 500);
    let (lo, hi) = (Vec3::new(-0.1, -0.05, 0.0), Vec3::new(0.05, 0.2, 0.1));
    let mut seen = Vec::new();
    grid.for_each_in(lo, hi, |_, p| seen.push(p));
    let inside = pts
        .iter()
        .filter(|p| p.cmpge(lo).all() && p.cmple(hi).all())
        .count();
    let seen_inside = seen
        .iter()
        .filter(|p| p.cmpge(lo).all() && p.cmple(hi).all())
        .count();
    assert!(inside > 0);
    assert_eq!(
        seen_inside, inside,
        "culling must not drop a sample in the box"
    );
    assert!(seen.len() < pts.len());
}
