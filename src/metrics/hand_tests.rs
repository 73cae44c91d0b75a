use super::*;
use crate::geom::shapes::{add_box, centered_box};
use crate::grasp::{EnergyTerms, GraspInit};
use crate::hand::HandModels;
use crate::scene::Hand;
use crate::scene::phases::FrameRange;

const HALF: Vec3 = Vec3::new(0.15, 0.1, 0.1);

fn right() -> HandAsset {
    HandAsset::builtin(Hand::Right).unwrap()
}

/// Rest local `z` of the box's `+z` top edge under the hand: the rest (zero-pose) MakeHuman
/// hand's thumb hangs 5 cm below the wrist, so the hand is placed with everything on the thumb
/// side of `z = 1 cm` beyond the edge and the palm and fingers on the face.
const EDGE_Z: f32 = 0.01;

/// Right hand (zero pose) palm down on the box's top face, fingers along −x, the thumb side
/// beyond the `+z` edge; the lowest vertex over the face is `gap` above it (negative: pushed in).
fn flat_on_top(asset: &HandAsset, gap: f32) -> Vec<f32> {
    let min_y = asset
        .vertices
        .iter()
        .filter(|v| v[2] < EDGE_Z)
        .map(|v| v[1])
        .fold(f32::INFINITY, f32::min);
    let mut h = vec![0.0; POSE_DIM];
    h[3] = 0.12;
    h[4] = HALF.y - min_y + gap;
    h[5] = HALF.z - EDGE_Z;
    h
}

fn grasp(h: Vec<f32>, frames: usize) -> PhaseGrasp {
    PhaseGrasp {
        person: 0,
        hand: Hand::Right,
        phase: 0,
        contact: FrameRange::new(10, 10 + frames),
        h,
        energy: EnergyTerms {
            fc: 0.25,
            ..EnergyTerms::default()
        },
        contacts: vec![],
        mean_wrist: Vec3::ZERO,
        drift: 0.0,
        inside_cylinder: 0.9,
        frame: 10,
        init: GraspInit::Cylinder,
    }
}

/// Exact unsigned distance to the box surface.
fn box_distance(p: Vec3) -> f32 {
    let q = p.abs() - HALF;
    let outside = q.max(Vec3::ZERO).length();
    if outside > 0.0 {
        outside
    } else {
        -q.max_element()
    }
}

#[test]
fn coverage_of_a_hand_flat_on_a_box() {
    let asset = right();
    let mesh = centered_box(HALF);
    let query = MeshQuery::new(&mesh).unwrap();
    for gap in [0.001f32, 0.003, 0.02] {
        let g = grasp(flat_on_top(&asset, gap), 30);
        let posed = forward(&asset, &g.h).unwrap();
        let near = posed
            .vertices
            .iter()
            .filter(|v| box_distance(**v) < 0.005)
            .count();
        let want = near as f64 / posed.vertices.len() as f64 * 100.0;
        let f = grasp_figures(&g, &asset, &query, &[]).unwrap();
        assert!((f.cc_pct - want).abs() < 0.5 / posed.vertices.len() as f64 * 100.0 + 1e-9);
        if gap < 0.005 {
            // The flat palm covers the face.
            assert!(f.cc_pct > 0.5, "{}", f.cc_pct);
        } else {
            assert_eq!(f.cc_pct, 0.0);
        }
        assert_eq!(f.inside_samples, 0);
    }
}

/// A 4 × 4 × 4 cm cube resting 1 cm deep in the box's top face; `open` drops its top two
/// triangles (open like the wrist of the hand).
fn cube(open: bool) -> Mesh {
    let mut m = Mesh {
        vertices: vec![],
        faces: vec![],
    };
    add_box(
        &mut m,
        Vec3::new(0.0, HALF.y + 0.01, 0.0),
        Vec3::splat(0.04),
    );
    if open {
        // Keep the faces not lying in the cube's top plane.
        let top = HALF.y + 0.03;
        m.faces.retain(|f| {
            !f.iter()
                .all(|&i| (m.vertices[i as usize].y - top).abs() < 1e-6)
        });
        assert_eq!(m.faces.len(), 10);
    }
    m
}

#[test]
fn penetration_of_a_cube_pushed_into_the_box() {
    // Samples on the top face inside the cube's 4 × 4 cm footprint have depth
    // min(1 cm, distance to the footprint's edge); uniform over the footprint its mean is
    // (1/16)∫₀¹(4 − 2u)² du = 7/12 cm ≈ 0.5833 cm, the maximum 1 cm.
    let object = centered_box(HALF);
    let samples: Vec<Vec3> = sample_surface(&object, 40_000, 7)
        .into_iter()
        .map(|(p, _)| p)
        .collect();
    for open in [false, true] {
        let d = penetration_depths(&cube(open), &samples).unwrap();
        // Expected count: 40 000 × 16 cm² / 3200 cm² = 200.
        assert!((150..250).contains(&d.len()), "{}", d.len());
        let mean = d.iter().sum::<f32>() / d.len() as f32 * 100.0;
        let max = d.iter().fold(0.0f32, |a, &b| a.max(b)) * 100.0;
        assert!(
            (mean - 7.0 / 12.0).abs() < 0.08,
            "open {open}: mean {mean} cm"
        );
        assert!(max <= 1.0 + 1e-4 && max > 0.9, "max {max}");
    }
}

#[test]
fn penetration_of_a_hand_pushed_into_the_box() {
    let asset = right();
    let mesh = centered_box(HALF);
    let query = MeshQuery::new(&mesh).unwrap();
    // Samples of the top face at least 2 cm from the thumb-side edge only (the thumb beyond the
    // edge hangs lower than the palm and also cuts the side face: the depth bound below holds
    // under the palm and fingers).
    let samples: Vec<Vec3> = sample_surface(&mesh, 20_000, 3)
        .into_iter()
        .map(|(p, _)| p)
        .filter(|p| (p.y - HALF.y).abs() < 1e-6 && p.z < HALF.z - 0.02)
        .collect();
    let figures = |gap: f32| {
        grasp_figures(
            &grasp(flat_on_top(&asset, gap), 5),
            &asset,
            &query,
            &samples,
        )
        .unwrap()
    };
    let clear = figures(0.001);
    assert_eq!((clear.inside_samples, clear.pen_mean_cm), (0, 0.0));
    let mut last = clear;
    for push in [0.005f32, 0.01, 0.02] {
        let f = figures(-push);
        // The face cuts the hand `push` above its lowest vertex over the face, so no sample is
        // deeper than `push` (the hand surface below it is at most that far; 1 mm of
        // slack), and pushing deeper puts more samples inside, deeper.
        assert!(
            f.pen_max_cm <= f64::from(push) * 100.0 + 0.1,
            "{push}: {f:?}"
        );
        assert!(
            f.pen_max_cm > f64::from(push) * 100.0 * 0.8,
            "{push}: {f:?}"
        );
        assert!(f.inside_samples > last.inside_samples, "{push}: {f:?}");
        assert!(f.pen_mean_cm > last.pen_mean_cm && f.pen_mean_cm < f.pen_max_cm);
        last = f;
    }
    // Every depth is the distance to the hand surface: at most the distance to the nearest hand
    // vertex, and at least that minus the longest hand edge.
    let hand = hand_mesh(&asset, &flat_on_top(&asset, -0.01)).unwrap();
    let longest = hand
        .faces
        .iter()
        .flat_map(|f| {
            let v = f.map(|i| hand.vertices[i as usize]);
            [
                v[0].distance(v[1]),
                v[1].distance(v[2]),
                v[2].distance(v[0]),
            ]
        })
        .fold(0.0f32, f32::max);
    let query = MeshQuery::new(&hand).unwrap();
    let mut checked = 0;
    for s in &samples {
        let sd = query.signed_distance(*s);
        if sd >= 0.0 {
            continue;
        }
        let nearest = hand
            .vertices
            .iter()
            .map(|v| v.distance(*s))
            .fold(f32::INFINITY, f32::min);
        assert!(
            -sd <= nearest + 1e-6 && -sd >= nearest - longest,
            "{sd} {nearest}"
        );
        checked += 1;
    }
    assert!(checked > 5);
}

#[test]
fn figures_and_pooling() {
    let asset = right();
    let mesh = centered_box(HALF);
    let mut a = grasp(flat_on_top(&asset, 0.001), 30);
    a.mean_wrist = Vec3::new(a.h[3], a.h[4] + 0.03, a.h[5] + 0.04);
    let mut b = grasp(flat_on_top(&asset, 0.02), 10);
    b.phase = 1;
    b.mean_wrist = Vec3::new(b.h[3], b.h[4], b.h[5]);
    b.energy.fc = 0.75;
    b.inside_cylinder = 0.5;
    let grasps = Grasps {
        grasps: vec![a, b],
        candidates: 1,
        steps: 1,
        notes: vec![],
    };
    let (figs, s) = grasps_summary(&grasps, &mesh, &HandModels::builtin().unwrap(), 500).unwrap();
    assert_eq!(figs.len(), 2);
    assert!(
        (figs[0].drift_cm - 5.0).abs() < 1e-4,
        "{}",
        figs[0].drift_cm
    );
    assert!(figs[1].drift_cm.abs() < 1e-6);
    assert_eq!((s.grasps, s.contact_frames), (2, 40));
    // CC pooled by contact frames: b covers nothing.
    assert!((s.cc_pct - figs[0].cc_pct * 30.0 / 40.0).abs() < 1e-9);
    assert_eq!(s.pen_cm, 0.0);
    assert!((s.e_fc - 0.5).abs() < 1e-7);
    assert!((s.in_cylinder_pct - 70.0).abs() < 1e-4);
    assert!((s.drift_cm - 2.5).abs() < 1e-4);
    let empty = summarize(&[]);
    assert!(empty.cc_pct.is_nan() && empty.pen_cm.is_nan() && empty.drift_cm.is_nan());
    // A corrupt pose is an error naming the grasp.
    let mut bad = grasps.clone();
    bad.grasps[1].h.truncate(3);
    let e = grasps_summary(&bad, &mesh, &HandModels::builtin().unwrap(), 10)
        .unwrap_err()
        .to_string();
    assert!(e.contains("phase 1"), "{e}");
}
