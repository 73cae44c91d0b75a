//! Behaviour of Stage 2 on small problems.

use super::adam::{decorrelation, learning_rate};
use super::optimise::PriorParts;
use super::params::{DnoParams, Init, Mode};
use super::person::{DnoError, PersonJob, refine_person};
use crate::features::Normalizer;
use crate::model::{FastPrior, PriorConfig};
use crate::scene::{ObjectTrack, Person, Pose, Scene};
use glam::{Quat, Vec3};

/// A tiny random prior (speed, not quality: the tests check the machinery).
fn tiny_prior() -> PriorParts {
    let config = PriorConfig {
        layers: 1,
        d_model: 32,
        heads: 2,
        ff: 64,
        dropout: 0.0,
        feature_dim: 263,
        max_frames: 40,
    };
    let prior = config.init(&burn::tensor::Device::flex(), 3);
    PriorParts {
        fast: FastPrior::from_prior(&prior),
        stats: Normalizer {
            mean: vec![0.0; 263],
            std: vec![0.1; 263],
        },
    }
}

/// Small, fast params: 16-frame windows, 3 DDIM steps, 12 steps.
fn params(person: usize) -> DnoParams {
    DnoParams {
        person,
        window: 16,
        overlap: 4,
        ddim_steps: 3,
        steps: 12,
        warmup: 2,
        ..DnoParams::default()
    }
}

/// A person walking along +z at 1 m/s, `frames` frames at 30 fps, `x` to the side.
fn walker(name: &str, frames: usize, x: f32) -> Person {
    super::bench::synthetic_walk(name, frames, 30.0, x)
}

fn scene(persons: Vec<Person>) -> Scene {
    let frames = persons[0].frames();
    Scene {
        fps: 30.0,
        persons,
        object: ObjectTrack {
            poses: vec![
                Pose {
                    rotation: Quat::IDENTITY,
                    translation: Vec3::new(0.0, 0.8, 0.5),
                };
                frames
            ],
        },
        mesh: crate::geom::shapes::centered_box(Vec3::splat(0.2)),
        repaired_frames: Vec::new(),
    }
}

fn job<'a>(scene: &'a Scene, prior: &'a PriorParts) -> PersonJob<'a> {
    PersonJob {
        scene,
        phases: None,
        grasps: None,
        previous: &[],
        sdf: None,
        prior: Some(prior),
    }
}

fn total(r: &super::RefinedPerson, step: usize) -> f64 {
    r.windows.iter().map(|w| w.steps[step].terms.total).sum()
}

#[test]
fn decorrelation_gradient_matches_finite_differences() {
    let (frames, features) = (20, 3);
    let z: Vec<f32> = (0..frames * features)
        .map(|i| ((i as f32) * 0.37).sin() + 0.3)
        .collect();
    let mut g = vec![0.0f32; z.len()];
    let r = decorrelation(&z, frames, features, 1.0, &mut g);
    assert!(r > 0.0);
    for i in [0, 7, 31, 59] {
        let eps = 1e-3f32;
        let at = |s: f32| {
            let mut zs = z.clone();
            zs[i] += s;
            let mut scratch = vec![0.0f32; z.len()];
            decorrelation(&zs, frames, features, 1.0, &mut scratch)
        };
        let fd = (at(eps) - at(-eps)) / (2.0 * f64::from(eps));
        assert!(
            (fd - f64::from(g[i])).abs() <= 1e-3 * fd.abs().max(1e-3),
            "z[{i}]: finite difference {fd}, analytic {}",
            g[i]
        );
    }
}

#[test]
fn learning_rate_warms_up_then_decays_to_zero() {
    assert!((learning_rate(0.05, 0, 500, 50) - 0.001).abs() < 1e-7);
    assert!((learning_rate(0.05, 49, 500, 50) - 0.05).abs() < 1e-7);
    assert!((learning_rate(0.05, 50, 500, 50) - 0.05).abs() < 1e-7);
    assert!((learning_rate(0.05, 275, 500, 50) - 0.025).abs() < 1e-6);
    assert!(learning_rate(0.05, 499, 500, 50) < 1e-5);
}

#[test]
fn the_optimisation_lowers_the_objective_in_both_modes() {
    let prior = tiny_prior();
    let s = scene(vec![walker("a", 45, 0.0)]);
    for mode in [Mode::Prior, Mode::Direct] {
        for init in [Init::Inversion, Init::Random] {
            let p = DnoParams {
                mode,
                init,
                steps: 30,
                direct_lr: 5e-3,
                ..params(0)
            };
            let r = refine_person(&job(&s, &prior), &p, 1, &|| {}).expect("refine");
            let (first, last) = (total(&r, 0), total(&r, p.steps));
            assert!(last < first, "{mode:?} {init:?}: {first} → {last}");
            assert_eq!(r.joints.len(), 45 * 22);
            assert!(r.joints.iter().all(|q| q.is_finite()));
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_bytes_on_one_or_two_threads() {
    let prior = tiny_prior();
    let s = scene(vec![walker("a", 50, 0.0), walker("b", 50, 0.8)]);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| refine_person(&job(&s, &prior), &params(1), 9, &|| {}).expect("refine"))
    };
    let (a, b) = (run(1), run(2));
    let bytes = |r: &super::RefinedPerson| crate::graph::step::encode(r).expect("encode");
    assert_eq!(bytes(&a), bytes(&b));
    let other = refine_person(&job(&s, &prior), &params(1), 10, &|| {}).expect("refine");
    assert_ne!(
        bytes(&a),
        bytes(&other),
        "another seed should give another result"
    );
}

#[test]
fn a_person_shorter_than_one_window_is_padded() {
    let prior = tiny_prior();
    // 12 frames at 30 fps = 8 frames at 20 fps, half a 16-frame window.
    let s = scene(vec![walker("short", 12, 0.0)]);
    let r = refine_person(&job(&s, &prior), &params(0), 1, &|| {}).expect("refine");
    assert_eq!(r.frames, 12);
    assert_eq!(r.joints.len(), 12 * 22);
    assert_eq!(r.windows.len(), 1);
    assert!(
        r.notes.iter().any(|n| n.contains("padded")),
        "{:?}",
        r.notes
    );
}

#[test]
fn long_persons_get_overlapping_windows() {
    let prior = tiny_prior();
    // 90 frames at 30 fps = 60 at 20 fps (61 padded): windows of 16 every 12 frames.
    let s = scene(vec![walker("long", 90, 0.0)]);
    let r = refine_person(&job(&s, &prior), &params(0), 1, &|| {}).expect("refine");
    let starts: Vec<usize> = r.windows.iter().map(|w| w.start).collect();
    assert_eq!(starts, vec![0, 12, 24, 36, 44]);
}

#[test]
fn one_person_and_no_contact_switch_terms_off_with_notes() {
    let prior = tiny_prior();
    let s = scene(vec![walker("solo", 30, 0.0)]);
    let r = refine_person(&job(&s, &prior), &params(0), 1, &|| {}).expect("refine");
    assert!(
        r.notes.iter().any(|n| n.contains("L_contact is inactive")),
        "{:?}",
        r.notes
    );
    assert!(
        r.notes.iter().any(|n| n.contains("one person")),
        "{:?}",
        r.notes
    );
    let last = r.windows[0].steps.last().expect("log").terms;
    assert_eq!((last.contact, last.ig_dir, last.col), (0.0, 0.0, 0.0));
}

#[test]
fn the_second_person_sees_the_first_and_collides_with_it() {
    let prior = tiny_prior();
    // b walks 10 cm from a: their shoulder spheres overlap.
    let s = scene(vec![walker("a", 30, 0.0), walker("b", 30, 0.1)]);
    let first = refine_person(&job(&s, &prior), &params(0), 1, &|| {}).expect("a");
    let previous = [&first];
    let j = PersonJob {
        previous: &previous,
        ..job(&s, &prior)
    };
    let second = refine_person(
        &j,
        &DnoParams {
            late_start: 0.0,
            ..params(1)
        },
        1,
        &|| {},
    )
    .expect("b");
    let terms = second.windows[0].steps[0].terms;
    assert!(terms.col > 0.0 && terms.ig_dir > 0.0, "{terms:?}");
    assert!(
        first.notes.iter().any(|n| n.contains("first person")),
        "{:?}",
        first.notes
    );
}

#[test]
fn nan_joints_are_an_error_naming_person_and_frame() {
    let prior = tiny_prior();
    let mut bad = walker("b", 30, 0.5);
    bad.joints[7 * 22 + 3] = Vec3::new(f32::NAN, 0.0, 0.0);
    let s = scene(vec![walker("a", 30, 0.0), bad]);
    let err = refine_person(&job(&s, &prior), &params(1), 1, &|| {}).expect_err("NaN");
    assert!(
        matches!(
            err,
            DnoError::NonFinite {
                person: 1,
                frame: 7,
                joint: 3,
                ..
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(msg.contains("person b") && msg.contains("frame 7"), "{msg}");
}

#[test]
fn an_unknown_person_is_an_error() {
    let prior = tiny_prior();
    let s = scene(vec![walker("a", 30, 0.0)]);
    let err = refine_person(&job(&s, &prior), &params(2), 1, &|| {}).expect_err("no person");
    assert!(
        err.to_string().contains("person 2 is not in the scene"),
        "{err}"
    );
}
