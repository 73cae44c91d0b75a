//! Every objective's gradient against central finite differences (f64 reference on f32 code:
//! a relative tolerance on the directional derivative along random directions).

use super::objectives::{FEET, J, Other, Shape, Targets, Weights, evaluate};
use crate::geom::sdf::{SdfGrid, SdfParams};
use crate::geom::shapes::centered_box;
use crate::scene::Pose;
use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FRAMES: usize = 6;

fn shape() -> Shape {
    Shape {
        fps: 20.0,
        foot_height: 0.05,
        fs_speed: 0.2,
    }
}

fn random_vec(rng: &mut ChaCha8Rng) -> Vec3 {
    Vec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
}

/// The rest pose (bones 0.2 m along the raw offsets) with the pelvis 0.38 m up: the feet 2 cm
/// under the floor.
fn rest() -> Vec<Vec3> {
    let mut rest = vec![Vec3::ZERO; J];
    rest[0] = Vec3::new(0.0, 0.38, 0.0);
    for chain in crate::scene::KINEMATIC_CHAINS {
        for w in chain.windows(2) {
            rest[w[1]] = rest[w[0]] + 0.2 * Vec3::from_array(crate::features::RAW_OFFSETS[w[1]]);
        }
    }
    rest
}

/// `FRAMES` frames of the rest pose moved by `offset`, each joint jittered by `amp` (the feet by
/// a twentieth of it, so that they are slow enough for the foot-skate term).
fn body(rng: &mut ChaCha8Rng, offset: Vec3, amp: f32) -> Vec<Vec3> {
    let rest = rest();
    let mut out = Vec::with_capacity(FRAMES * J);
    for _ in 0..FRAMES {
        for (j, p) in rest.iter().enumerate() {
            let a = if FEET.contains(&j) { amp / 20.0 } else { amp };
            out.push(*p + offset + a * random_vec(rng));
        }
    }
    out
}

fn targets<'a>(rng: &mut ChaCha8Rng, sdf: Option<&'a SdfGrid>) -> Targets<'a> {
    let input = body(rng, Vec3::ZERO, 0.03);
    let other = body(rng, Vec3::new(0.08, 0.0, 0.02), 0.03);
    let other_input = body(rng, Vec3::new(0.3, 0.0, 0.0), 0.03);
    Targets {
        frames: FRAMES,
        input,
        root_relative: (0..FRAMES).map(|f| f % 2 == 1).collect(),
        contact: (0..FRAMES)
            .map(|f| {
                if f >= 2 {
                    [Some(Vec3::new(0.3, 1.0, 0.3)), None]
                } else {
                    [None, Some(Vec3::new(-0.3, 0.9, 0.3))]
                }
            })
            .collect(),
        others: vec![Other {
            joints: other,
            input: other_input,
            collide: true,
        }],
        object: sdf.map(|g| {
            (
                g,
                (0..FRAMES)
                    .map(|f| Pose {
                        rotation: Quat::from_rotation_y(0.2 * f as f32),
                        translation: Vec3::new(0.0, 1.4, 0.05),
                    })
                    .collect(),
            )
        }),
    }
}

/// Check d/dε L(q + ε d) against ⟨∇L, d⟩ along a few random directions.
fn check(name: &str, w: Weights, sdf: Option<&SdfGrid>) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let t = targets(&mut rng, sdf);
    let q = body(&mut rng, Vec3::new(0.02, 0.01, -0.01), 0.05);
    let sigma: Vec<Vec3> = (0..FRAMES * J)
        .map(|i| Vec3::splat(0.001 * (i % 5) as f32))
        .collect();
    let mut grad = vec![Vec3::ZERO; q.len()];
    let base = evaluate(&q, &t, &w, &shape(), &sigma, &mut grad);
    assert!(
        base.total > 0.0,
        "{name}: the term is inactive in the test setup"
    );
    for k in 0..4 {
        let d: Vec<Vec3> = (0..q.len()).map(|_| random_vec(&mut rng)).collect();
        let eps = 1e-4f32;
        let at = |s: f32| {
            let qs: Vec<Vec3> = q.iter().zip(&d).map(|(a, b)| *a + s * *b).collect();
            let mut g = vec![Vec3::ZERO; q.len()];
            evaluate(&qs, &t, &w, &shape(), &sigma, &mut g).total
        };
        let fd = (at(eps) - at(-eps)) / (2.0 * f64::from(eps));
        let an: f64 = grad.iter().zip(&d).map(|(g, v)| f64::from(g.dot(*v))).sum();
        let tol = 2e-2 * an.abs().max(fd.abs()) + 1e-4;
        assert!(
            (fd - an).abs() <= tol,
            "{name} direction {k}: finite difference {fd}, analytic {an}"
        );
    }
}

fn only(f: impl FnOnce(&mut Weights)) -> Weights {
    let mut w = Weights::default();
    f(&mut w);
    w
}

#[test]
fn body_gradient_matches_finite_differences() {
    check("body", only(|w| w.body = 1.0), None);
}

#[test]
fn foot_gradient_matches_finite_differences() {
    check("foot", only(|w| w.foot = 1.0), None);
}

#[test]
fn foot_skate_gradient_matches_finite_differences() {
    check("fs", only(|w| w.fs = 1.0), None);
}

#[test]
fn contact_gradient_matches_finite_differences() {
    check("contact", only(|w| w.contact = 1.0), None);
}

#[test]
fn interaction_graph_gradients_match_finite_differences() {
    check("ig-dir", only(|w| w.ig_dir = 1.0), None);
    check("ig-vel", only(|w| w.ig_vel = 1.0), None);
}

#[test]
fn person_collision_gradient_matches_finite_differences() {
    check("col", only(|w| w.col = 1.0), None);
}

#[test]
fn object_collision_gradient_matches_finite_differences() {
    let sdf = SdfGrid::bake(
        &centered_box(Vec3::new(0.3, 0.4, 0.3)),
        &SdfParams {
            voxel: 0.01,
            ..SdfParams::default()
        },
    )
    .expect("bake");
    check("col-object", only(|w| w.col_object = 1.0), Some(&sdf));
}

#[test]
fn energy_gradient_matches_finite_differences() {
    check("em", only(|w| w.em = 1.0), None);
}

#[test]
fn all_terms_together_match_finite_differences() {
    let w = Weights {
        body: 1.0,
        foot: 0.5,
        fs: 0.2,
        contact: 2.0,
        ig_dir: 0.1,
        ig_vel: 1.0,
        col: 3.0,
        col_object: 0.0,
        em: 1e-4,
    };
    check("all", w, None);
}

#[test]
fn hand_computed_values() {
    // One frame, every joint 1 cm above its target: L_body = 22 · 1e-4.
    let input = vec![Vec3::new(0.0, 0.5, 0.0); J];
    let q: Vec<Vec3> = input
        .iter()
        .map(|p| *p + Vec3::new(0.0, 0.01, 0.0))
        .collect();
    let t = Targets {
        frames: 1,
        input,
        root_relative: vec![false],
        contact: vec![[None, Some(Vec3::new(0.0, 0.5, 0.1))]],
        ..Targets::default()
    };
    let mut g = vec![Vec3::ZERO; J];
    let w = Weights {
        body: 1.0,
        contact: 1.0,
        foot: 1.0,
        ..Weights::default()
    };
    let zero = vec![Vec3::ZERO; J];
    let terms = evaluate(&q, &t, &w, &shape(), &zero, &mut g);
    assert!((terms.body - 22.0 * 1e-4).abs() < 1e-7, "{}", terms.body);
    // Wrist at (0, 0.51, 0) vs (0, 0.5, 0.1): 0.01² + 0.1².
    assert!(
        (terms.contact - (1e-4 + 1e-2)).abs() < 1e-7,
        "{}",
        terms.contact
    );
    // Feet all at 0.51: the lowest is 0.46 above δ = 0.05.
    assert!((terms.foot - 0.46).abs() < 1e-6, "{}", terms.foot);
}
