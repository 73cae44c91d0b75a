use super::*;
use crate::scene::{LocalRotations, Mesh, ObjectTrack, Pose};
use glam::{DVec3, Quat};

const J: usize = 22;

fn person(name: &str, t: usize, phase: f32) -> Person {
    Person {
        name: name.into(),
        num_joints: J,
        joints: (0..t * J)
            .map(|i| {
                let (f, k) = ((i / J) as f32, (i % J) as f32);
                Vec3::new((0.05 * f + phase).sin(), 0.05 * k, 0.01 * f)
            })
            .collect(),
        rotations: None,
    }
}

fn scene(t: usize, fps: f64) -> Scene {
    Scene {
        fps,
        persons: vec![person("a", t, 0.0), person("b", t, 1.0)],
        object: ObjectTrack {
            poses: (0..t)
                .map(|f| Pose {
                    rotation: Quat::from_rotation_y(0.01 * f as f32),
                    translation: Vec3::new(0.02 * f as f32, 0.5, 0.0),
                })
                .collect(),
        },
        mesh: Mesh {
            vertices: vec![Vec3::ZERO],
            faces: vec![],
        },
        repaired_frames: vec![],
    }
}

/// Applied offsets of person `i`, noisy − clean, `T × J` row-major.
fn offsets(clean: &Scene, noisy: &Scene, i: usize) -> Vec<DVec3> {
    let (a, b) = (&clean.persons[i], &noisy.persons[i]);
    a.joints
        .iter()
        .zip(&b.joints)
        .map(|(x, y)| (*y - *x).as_dvec3())
        .collect()
}

/// Std about the mean of each axis, pooled over the axes: `sqrt(mean over axes of var)`.
fn std3(v: &[DVec3]) -> f64 {
    let n = v.len() as f64;
    let mean = v.iter().copied().sum::<DVec3>() / n;
    let var = v.iter().map(|x| (*x - mean).length_squared()).sum::<f64>() / n;
    (var / 3.0).sqrt()
}

#[test]
fn offsets_have_the_target_std() {
    let clean = scene(900, 30.0);
    // Root noise only: every joint of a frame moves by the same smooth offset.
    let root_only = NoiseParams {
        joint_std: 0.0,
        ..NoiseParams::default()
    };
    let (noisy, report) = add_noise(&clean, &root_only, 7);
    for i in 0..2 {
        let d = offsets(&clean, &noisy, i);
        let root: Vec<DVec3> = d.iter().step_by(J).copied().collect();
        for f in 0..900 {
            for k in 0..J {
                assert!((d[f * J + k] - root[f]).length() < 1e-5);
            }
        }
        let s = std3(&root);
        assert!((s - 0.15).abs() < 0.05 * 0.15, "root std {s}");
        assert!((report.persons[i].root_rms - 0.15).abs() < 1e-6);
        assert_eq!(report.persons[i].joint_rms, 0.0);
    }
    // Joint noise only: 2 cm per joint per axis.
    let joint_only = NoiseParams {
        root_std: 0.0,
        ..NoiseParams::default()
    };
    let (noisy, report) = add_noise(&clean, &joint_only, 7);
    for i in 0..2 {
        let d = offsets(&clean, &noisy, i);
        for k in [0, 7, 21] {
            let track: Vec<DVec3> = d.iter().skip(k).step_by(J).copied().collect();
            let s = std3(&track);
            assert!((s - 0.02).abs() < 0.05 * 0.02, "joint {k} std {s}");
        }
        assert!((report.persons[i].joint_rms - 0.02).abs() < 1e-6);
    }
}

#[test]
fn noise_is_smooth_in_time() {
    // σ = 5 frames: consecutive offsets differ by far less than the std of white noise would.
    let clean = scene(600, 30.0);
    let (noisy, _) = add_noise(&clean, &NoiseParams::default(), 3);
    let d = offsets(&clean, &noisy, 0);
    let root: Vec<DVec3> = d.iter().step_by(J).copied().collect();
    let step = root.windows(2).map(|w| (w[1] - w[0]).length()).sum::<f64>() / 599.0;
    assert!(step < 0.05, "{step}");
    // At 60 fps the filter is twice as wide in frames.
    let (_, r60) = add_noise(&scene(10, 60.0), &NoiseParams::default(), 3);
    assert_eq!(r60.sigma_frames, 10.0);
}

#[test]
fn deterministic_per_seed() {
    let clean = scene(120, 30.0);
    let params = NoiseParams {
        object_jitter_std: 0.01,
        object_stalls: 2,
        object_spikes: 2,
        ..NoiseParams::default()
    };
    let (a, ra) = add_noise(&clean, &params, 42);
    let (b, rb) = add_noise(&clean, &params, 42);
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    let (c, _) = add_noise(&clean, &params, 43);
    assert_ne!(a.persons[0].joints, c.persons[0].joints);
    assert_ne!(a.persons[1].joints, c.persons[1].joints);
    assert_ne!(a.object, c.object);
    // Persons get different streams.
    let d0 = offsets(&clean, &a, 0);
    let d1 = offsets(&clean, &a, 1);
    assert!(d0.iter().zip(&d1).any(|(x, y)| (*x - *y).length() > 1e-3));
    // A person's noise does not depend on the other persons or the object options.
    let mut single = clean.clone();
    single.persons.truncate(1);
    let (s, _) = add_noise(&single, &NoiseParams::default(), 42);
    assert_eq!(s.persons[0], a.persons[0]);
}

#[test]
fn zero_params_are_the_identity() {
    let mut clean = scene(50, 30.0);
    clean.persons[0].rotations = Some(LocalRotations {
        root_translation: vec![Vec3::ONE; 50],
        local: vec![Quat::IDENTITY; 50 * J],
    });
    let (out, report) = add_noise(&clean, &NoiseParams::zero(), 1);
    assert_eq!(out, clean);
    assert!(report.object_frames.is_empty());
    assert_eq!(report.persons[0].root_rms, 0.0);
    // Root-only noise keeps the rotations and moves their root translation with the joints.
    let root_only = NoiseParams {
        joint_std: 0.0,
        ..NoiseParams::default()
    };
    let (out, _) = add_noise(&clean, &root_only, 1);
    let r = out.persons[0].rotations.as_ref().unwrap();
    let moved = out.persons[0].joint(10, 0) - clean.persons[0].joint(10, 0);
    assert!((r.root_translation[10] - Vec3::ONE - moved).length() < 1e-5);
    // Joint noise drops them.
    let (out, _) = add_noise(&clean, &NoiseParams::default(), 1);
    assert!(out.persons[0].rotations.is_none());
    // Invalid values count as 0.
    let bad = NoiseParams {
        root_std: f64::NAN,
        joint_std: -1.0,
        ..NoiseParams::zero()
    };
    assert!(bad.check().is_err());
    assert_eq!(add_noise(&clean, &bad, 1).0, clean);
}

#[test]
fn object_glitches_are_reported() {
    let clean = scene(200, 30.0);
    let params = NoiseParams {
        object_stalls: 2,
        object_spikes: 3,
        ..NoiseParams::zero()
    };
    let (out, report) = add_noise(&clean, &params, 9);
    assert_eq!(out.persons, clean.persons);
    assert_eq!(report.stall_frames.len(), 2 * 5);
    assert_eq!(report.spike_frames.len(), 3);
    assert_eq!(report.object_frames.len(), 13);
    let changed: Vec<u32> = (0..200)
        .filter(|&f| out.object.poses[f] != clean.object.poses[f])
        .map(|f| f as u32)
        .collect();
    assert_eq!(changed, report.object_frames);
    for &f in &report.spike_frames {
        let d =
            out.object.poses[f as usize].translation - clean.object.poses[f as usize].translation;
        assert!((d.length() - 0.10).abs() < 1e-5);
    }
    for &f in &report.stall_frames {
        // Every frozen frame holds the pose of a genuine earlier frame.
        let held = out.object.poses[f as usize];
        assert!(clean.object.poses[..f as usize].contains(&held));
    }
    // No room: a 6-frame sequence cannot hold a 7-frame stall footprint plus margins.
    let (short, r) = add_noise(&scene(6, 30.0), &params, 9);
    assert!(r.stall_frames.is_empty());
    assert!(short.object.poses.len() == 6);
    // Jitter moves every frame but is not listed.
    let jitter = NoiseParams {
        object_jitter_std: 0.01,
        ..NoiseParams::zero()
    };
    let (out, r) = add_noise(&clean, &jitter, 9);
    assert!(r.object_frames.is_empty());
    let d: Vec<DVec3> = out
        .object
        .poses
        .iter()
        .zip(&clean.object.poses)
        .map(|(a, b)| (a.translation - b.translation).as_dvec3())
        .collect();
    let s = std3(&d);
    assert!((s - 0.01).abs() < 0.1 * 0.01, "{s}");
}

#[test]
fn empty_and_tiny_scenes() {
    for t in [0, 1, 2] {
        let clean = scene(t, 30.0);
        let (out, report) = add_noise(&clean, &NoiseParams::default(), 5);
        assert_eq!(out.persons[0].joints.len(), t * J);
        assert!(out.persons[0].joints.iter().all(|v| v.is_finite()));
        if t == 1 {
            assert!((report.persons[0].root_rms - 0.15).abs() < 1e-6);
        }
    }
}

#[test]
fn params_serde() {
    let p: NoiseParams = toml::from_str("root-std = 0.1\nobject-stalls = 3").unwrap();
    assert_eq!(p.root_std, 0.1);
    assert_eq!(p.object_stalls, 3);
    assert_eq!(p.joint_std, 0.02);
    assert!(toml::from_str::<NoiseParams>("root_std = 0.1").is_err());
    assert!(NoiseParams::default().check().is_ok());
}
