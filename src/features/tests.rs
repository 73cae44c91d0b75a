//! Tests of the HumanML3D features: layout, round trip on the committed CMU clips, contacts,
//! rot6d consistency, input errors and the normaliser.

use std::path::PathBuf;

use glam::{Mat3, Quat, Vec3};

use super::humanml::inverse_kinematics;
use super::*;
use crate::scene::KINEMATIC_CHAINS;

fn clips() -> Vec<(String, Vec<Vec3>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cmu");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("assets/cmu exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "npy"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no committed clips in {}", dir.display());
    paths
        .into_iter()
        .map(|p| {
            let (shape, data) = crate::io::npy::read_npy_f32(&p).expect("clip reads");
            assert_eq!(&shape[1..], &[22, 3], "{}", p.display());
            let joints = data
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2]))
                .collect();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                joints,
            )
        })
        .collect()
}

/// A rest pose facing +z built from the raw offsets (bone length 0.2 m), pelvis at 0.9 m.
fn rest_pose() -> Vec<Vec3> {
    let mut p = vec![Vec3::ZERO; NUM_JOINTS];
    p[0] = Vec3::new(0.0, 0.9, 0.0);
    for chain in KINEMATIC_CHAINS {
        for w in chain.windows(2) {
            p[w[1]] = p[w[0]] + 0.2 * Vec3::from_array(RAW_OFFSETS[w[1]]);
        }
    }
    p
}

/// Max distance between recovered joints and the canonicalised input (frames 0..T−1).
fn round_trip_errors(joints: &[Vec3], config: &FeatureConfig) -> (f32, f32) {
    let f = to_features_with(joints, config).expect("features");
    assert_eq!(f.data.len(), f.frames * FEATURE_DIM);
    assert!(f.data.iter().all(|v| v.is_finite()));
    let rec = recover_from_ric(&f.data, f.frames);
    assert_eq!(rec.len(), f.frames * NUM_JOINTS);
    let mut canon_err = 0.0f32;
    let mut world_err = 0.0f32;
    for (i, r) in rec.iter().enumerate() {
        let input = joints[i];
        canon_err = canon_err.max((*r - f.canonical.to_canonical(input)).length());
        world_err = world_err.max((f.canonical.to_world(*r) - input).length());
    }
    (canon_err, world_err)
}

#[test]
fn layout_is_contiguous_and_sums_to_263() {
    let mut next = 0;
    for (name, r) in BLOCKS {
        assert_eq!(r.start, next, "{name}");
        next = r.end;
    }
    assert_eq!(next, FEATURE_DIM);
    let sizes: usize = BLOCKS.iter().map(|(_, r)| r.len()).sum();
    assert_eq!(sizes, 263);
    assert_eq!(RIC.len(), 21 * 3);
    assert_eq!(ROT6D.len(), 21 * 6);
    assert_eq!(LOCAL_VEL.len(), 22 * 3);
    assert_eq!(FOOT_CONTACT.len(), 4);
}

#[test]
fn round_trip_on_committed_clips_is_below_1mm() {
    for (name, joints) in clips() {
        for config in [
            FeatureConfig::at_fps(30.0),
            FeatureConfig {
                forward_smooth_s: 0.0,
                ..FeatureConfig::at_fps(30.0)
            },
            FeatureConfig {
                humanml3d_hip_bug: true,
                ..FeatureConfig::at_fps(30.0)
            },
        ] {
            let (c, w) = round_trip_errors(&joints, &config);
            eprintln!(
                "{name}: T={} smooth={} hip_bug={} max error canonical {:.4} mm, world {:.4} mm",
                joints.len() / NUM_JOINTS,
                config.forward_smooth_s,
                config.humanml3d_hip_bug,
                c * 1e3,
                w * 1e3
            );
            assert!(c < 1e-3, "{name}: canonical round trip error {c} m");
            assert!(w < 1e-3, "{name}: world round trip error {w} m");
        }
    }
}

#[test]
fn canonical_frame_zero_faces_z_at_origin_on_floor() {
    for (name, joints) in clips() {
        let config = FeatureConfig {
            forward_smooth_s: 0.0,
            ..FeatureConfig::at_fps(30.0)
        };
        let f = to_features_with(&joints, &config).unwrap();
        let rec = recover_from_ric(&f.data, f.frames);
        let p = &rec[..NUM_JOINTS];
        assert!(p[0].x.abs() < 1e-5 && p[0].z.abs() < 1e-5, "{name}");
        let across = (p[2] - p[1]) + (p[17] - p[16]);
        let fwd = Vec3::Y.cross(across).normalize();
        assert!(
            fwd.z > 0.9999 && fwd.x.abs() < 1e-3,
            "{name}: forward {fwd}"
        );
        // The lowest foot over the clip is at y = 0 (the last frame is not in rec).
        let all_feet = (0..joints.len() / NUM_JOINTS)
            .flat_map(|t| CONTACT_JOINTS.map(|j| f.canonical.to_canonical(joints[t * 22 + j]).y))
            .fold(f32::INFINITY, f32::min);
        assert!(all_feet.abs() < 1e-6, "{name}: floor {all_feet}");
    }
}

#[test]
fn round_trip_of_fast_turning_walk() {
    // Walk on a circle while spinning (up to ~170° per frame), so the yaw wraps often.
    let rest = rest_pose();
    let mut joints = Vec::new();
    let t_len = 200;
    for t in 0..t_len {
        let yaw = 0.03 * (t * t) as f32;
        let q = Quat::from_rotation_y(yaw);
        let c = Vec3::new(
            (t as f32 * 0.05).cos() * 2.0,
            0.05 * (t as f32 * 0.3).sin(),
            3.0,
        );
        for p in &rest {
            joints.push(q * *p + c);
        }
    }
    let config = FeatureConfig {
        forward_smooth_s: 0.0,
        ..FeatureConfig::default()
    };
    let (c, w) = round_trip_errors(&joints, &config);
    assert!(c < 1e-3 && w < 1e-3, "errors {c} {w}");
    let (c, w) = round_trip_errors(&joints, &FeatureConfig::default());
    assert!(c < 1e-3 && w < 1e-3, "smoothed errors {c} {w}");
}

#[test]
fn static_foot_is_in_contact_moving_foot_is_not() {
    // 20 fps; left foot planted, right foot swings forward at 1 m/s (5 cm/frame > 4.47 cm).
    let rest = rest_pose();
    let mut joints = Vec::new();
    for t in 0..10 {
        let mut p = rest.clone();
        p[8].z += 0.05 * t as f32;
        p[11].z += 0.05 * t as f32;
        joints.extend(p);
    }
    let f = to_features(&joints, 20.0).unwrap();
    assert_eq!(f.frames, 9);
    for t in 0..f.frames {
        assert_eq!(f.contacts(t), Some([true, true, false, false]), "frame {t}");
    }
    // Slow drift (2 cm/frame at 20 fps = 0.4 m/s) is below the threshold: contact.
    let mut joints = Vec::new();
    for t in 0..5 {
        let mut p = rest.clone();
        p[8].z += 0.02 * t as f32;
        joints.extend(p);
    }
    let f = to_features(&joints, 20.0).unwrap();
    assert_eq!(f.contacts(0), Some([true, true, true, true]));
    // The threshold is a speed: the same 0.6 m/s is a contact at 20 fps and at 60 fps, while
    // 1.2 m/s is not, at either rate.
    for fps in [20.0f32, 60.0] {
        for (speed, expect) in [(0.6f32, true), (1.2, false)] {
            let mut joints = Vec::new();
            for t in 0..4 {
                let mut p = rest.clone();
                p[7].x += speed / fps * t as f32;
                joints.extend(p);
            }
            let f = to_features(&joints, fps).unwrap();
            assert_eq!(f.contacts(1).unwrap()[0], expect, "fps {fps} speed {speed}");
        }
    }
}

#[test]
fn rot6d_is_identity_at_rest_and_reproduces_bone_directions() {
    let rest = rest_pose();
    let mut joints = rest.clone();
    joints.extend(rest.iter().map(|p| *p + Vec3::new(0.0, 0.0, 0.01)));
    let f = to_features(&joints, 20.0).unwrap();
    let row = f.frame(0).unwrap();
    for j in 0..21 {
        let o = ROT6D.start + j * 6;
        let v = &row[o..o + 6];
        let id = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        for k in 0..6 {
            assert!((v[k] - id[k]).abs() < 1e-5, "joint {} rot6d {v:?}", j + 1);
        }
    }

    // On real data: forward kinematics of the 6-D rotations from the facing rotation gives the
    // bone directions in the facing frame (= ric differences).
    let (name, joints) = clips().remove(0);
    let f = to_features(&joints, 30.0).unwrap();
    let rec = recover_from_ric(&f.data, f.frames);
    let mut worst = 0.0f32;
    for t in (0..f.frames).step_by(7) {
        let row = f.frame(t).unwrap();
        // HumanML3D convention: every chain starts from the root rotation r_t (world → facing),
        // and the composed rotation maps the raw offset onto the canonical-frame bone.
        let root = super::recover::yaw_quat((0..t).map(|k| f.frame(k).unwrap()[0]).sum::<f32>());
        let p = &rec[t * NUM_JOINTS..(t + 1) * NUM_JOINTS];
        for chain in KINEMATIC_CHAINS {
            let mut global = Mat3::from_quat(root);
            for w in chain.windows(2) {
                let o = ROT6D.start + (w[1] - 1) * 6;
                let a = Vec3::new(row[o], row[o + 1], row[o + 2]);
                let b = Vec3::new(row[o + 3], row[o + 4], row[o + 5]);
                let local = Mat3::from_cols(a, b, a.cross(b));
                global *= local;
                let dir = global * Vec3::from_array(RAW_OFFSETS[w[1]]);
                let bone = (p[w[1]] - p[w[0]]).normalize();
                worst = worst.max((dir - bone).length());
            }
        }
        // And the IK on recovered joints gives the same local rotations as stored.
        let root = super::recover::yaw_quat((0..t).map(|k| f.frame(k).unwrap()[0]).sum::<f32>());
        let local = inverse_kinematics(&rec[t * 22..(t + 1) * 22], root);
        for (j, lq) in local.iter().enumerate().skip(1) {
            let m = Mat3::from_quat(*lq);
            let o = ROT6D.start + (j - 1) * 6;
            assert!((m.x_axis - Vec3::from_slice(&row[o..o + 3])).length() < 1e-3);
        }
    }
    assert!(worst < 1e-3, "{name}: FK of rot6d off by {worst}");
}

#[test]
fn bad_inputs_are_errors_naming_the_frame() {
    let rest = rest_pose();
    let e = to_features(&rest, 20.0).unwrap_err();
    assert_eq!(e, FeatureError::TooFewFrames { frames: 1 });
    assert!(to_features(&[], 20.0).is_err());

    let mut joints: Vec<Vec3> = (0..5).flat_map(|_| rest.clone()).collect();
    joints[3 * 22 + 5].y = f32::NAN;
    let e = to_features(&joints, 20.0).unwrap_err();
    assert!(
        matches!(
            e,
            FeatureError::NonFinite {
                frame: 3,
                joint: 5,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("frame 3"), "{e}");

    let joints: Vec<Vec3> = (0..3)
        .flat_map(|_| rest.clone())
        .chain([Vec3::ZERO; 5])
        .collect();
    let e = to_features(&joints, 20.0).unwrap_err();
    assert_eq!(
        e,
        FeatureError::IncompleteFrame {
            frame: 3,
            joints: 5
        }
    );
    assert!(e.to_string().contains("frame 3"), "{e}");

    // Collapsed hips and shoulders: no facing direction.
    let mut joints: Vec<Vec3> = (0..4).flat_map(|_| rest.clone()).collect();
    for j in FACE_JOINTS {
        joints[2 * 22 + j] = Vec3::ZERO;
    }
    let config = FeatureConfig {
        forward_smooth_s: 0.0,
        ..FeatureConfig::default()
    };
    let e = to_features_with(&joints, &config).unwrap_err();
    assert_eq!(e, FeatureError::NoFacing { frame: 2 });

    let joints: Vec<Vec3> = (0..4).flat_map(|_| rest.clone()).collect();
    assert!(matches!(
        to_features(&joints, 0.0),
        Err(FeatureError::BadConfig(_))
    ));
    assert!(matches!(
        to_features(&joints, f32::NAN),
        Err(FeatureError::BadConfig(_))
    ));
}

#[test]
fn recover_tolerates_short_or_empty_input() {
    assert!(recover_from_ric(&[], 5).is_empty());
    let v = vec![0.0f32; FEATURE_DIM * 2 + 10];
    assert_eq!(recover_from_ric(&v, 5).len(), 2 * NUM_JOINTS);
    assert_eq!(recover_from_ric(&v, 1).len(), NUM_JOINTS);
}

#[test]
fn normalizer_fits_round_trips_and_serialises() {
    let feats: Vec<Features> = clips()
        .iter()
        .map(|(_, j)| to_features(j, 30.0).unwrap())
        .collect();
    let seqs: Vec<&[f32]> = feats.iter().map(|f| f.data.as_slice()).collect();
    for grouping in [StdGrouping::Blocks, StdGrouping::PerFeature] {
        let config = NormalizerConfig {
            grouping,
            std_floor: 1e-3,
        };
        let n = Normalizer::fit(&seqs, FEATURE_DIM, &config).unwrap();
        n.check().unwrap();
        assert_eq!(n.dim(), FEATURE_DIM);
        assert!(n.std.iter().all(|&s| s >= 1e-3));
        if grouping == StdGrouping::Blocks {
            for (_, r) in BLOCKS {
                assert!(n.std[r.clone()].iter().all(|&s| s == n.std[r.start]));
            }
        }
        let mut x = feats[0].data.clone();
        n.normalise(&mut x).unwrap();
        n.denormalise(&mut x).unwrap();
        for (a, b) in x.iter().zip(&feats[0].data) {
            assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()));
        }
        let json = serde_json::to_string(&n).unwrap();
        let back: Normalizer = serde_json::from_str(&json).unwrap();
        assert_eq!(back, n);
    }
    // Per-feature mean/std of a small hand-made set, constant column floored.
    let data = [1.0f32, 5.0, 3.0, 5.0];
    let n = Normalizer::fit(
        &[&data],
        2,
        &NormalizerConfig {
            grouping: StdGrouping::PerFeature,
            std_floor: 0.01,
        },
    )
    .unwrap();
    assert_eq!(n.mean, vec![2.0, 5.0]);
    assert_eq!(n.std, vec![1.0, 0.01]);
    // Errors.
    let cfg = NormalizerConfig::default();
    assert!(matches!(
        Normalizer::fit(&[], FEATURE_DIM, &cfg),
        Err(StatsError::Empty)
    ));
    assert!(matches!(
        Normalizer::fit(
            &[&data[..3]],
            2,
            &NormalizerConfig {
                grouping: StdGrouping::PerFeature,
                ..cfg
            }
        ),
        Err(StatsError::Ragged { sequence: 0, .. })
    ));
    assert!(Normalizer::fit(&[&data], 2, &cfg).is_err()); // blocks need 263
    let bad = Normalizer {
        mean: vec![0.0; 3],
        std: vec![1.0, 0.0, 1.0],
    };
    assert!(bad.check().is_err());
    let mut x = vec![0.0f32; 3];
    assert!(bad.normalise(&mut x).is_err());
}

#[test]
fn features_are_invariant_to_a_rigid_yaw_and_translation_of_the_input() {
    let (name, joints) = clips().remove(1);
    let f0 = to_features(&joints, 30.0).unwrap();
    let q = Quat::from_rotation_y(2.1);
    let moved: Vec<Vec3> = joints
        .iter()
        .map(|p| q * *p + Vec3::new(-3.0, 0.4, 7.5))
        .collect();
    let f1 = to_features(&moved, 30.0).unwrap();
    assert_eq!(f0.frames, f1.frames);
    let worst = f0
        .data
        .iter()
        .zip(&f1.data)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "{name}: features differ by {worst}");
    // And the world-frame recovery lands on the moved input.
    let rec = f1.recover_world();
    let err = rec
        .iter()
        .zip(&moved)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(err < 1e-3, "{name}: world recovery error {err}");
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Random rigid motions of a random-limbed body with random joint noise round-trip.
        #[test]
        fn random_motion_round_trips(
            yaws in proptest::collection::vec(-3.1f32..3.1, 2..40),
            steps in proptest::collection::vec((-0.3f32..0.3, -0.05f32..0.05, -0.3f32..0.3), 40),
            noise in proptest::collection::vec(-0.05f32..0.05, 40 * 22 * 3),
            smooth in prop_oneof![Just(0.0f32), Just(1.0f32)],
            fps in prop_oneof![Just(20.0f32), Just(30.0f32)],
        ) {
            let rest = rest_pose();
            let mut joints = Vec::new();
            let mut c = Vec3::new(1.0, 0.0, -2.0);
            let mut yaw = 0.0f32;
            for (t, dy) in yaws.iter().enumerate() {
                yaw += dy;
                let s = steps[t];
                c += Vec3::new(s.0, s.1, s.2);
                let q = Quat::from_rotation_y(yaw);
                for (j, p) in rest.iter().enumerate() {
                    let k = (t * 22 + j) * 3;
                    let n = Vec3::new(noise[k], noise[k + 1], noise[k + 2]);
                    joints.push(q * (*p + n) + c);
                }
            }
            let config = FeatureConfig { forward_smooth_s: smooth, ..FeatureConfig::at_fps(fps) };
            let (ce, we) = round_trip_errors(&joints, &config);
            prop_assert!(ce < 1e-3 && we < 1e-3, "errors {} {}", ce, we);
        }
    }
}

#[test]
fn walking_clips_have_plausible_contacts() {
    for (name, joints) in clips() {
        let f = to_features(&joints, 30.0).unwrap();
        let mut frac = [0.0f32; 4];
        for t in 0..f.frames {
            for (k, c) in f.contacts(t).unwrap().iter().enumerate() {
                frac[k] += *c as u8 as f32 / f.frames as f32;
            }
        }
        eprintln!("{name}: contact fraction l_ankle/l_toe/r_ankle/r_toe {frac:?}");
        // Walking: every foot joint is planted part of the time and swings part of the time.
        assert!(
            frac.iter().all(|&x| x > 0.1 && x < 0.95),
            "{name}: {frac:?}"
        );
    }
}

/// The committed clips of `assets/clips` (30 fps), besides those of `assets/cmu`.
fn asset_clips() -> Vec<(String, Vec<Vec3>)> {
    ["131_01.npy", "131_02.npy"]
        .iter()
        .map(|name| {
            let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("assets/clips")
                .join(name);
            let (_, data) = crate::io::npy::read_npy_f32(&path).expect("clip reads");
            let joints = data.chunks_exact(3).map(Vec3::from_slice).collect();
            (name.to_string(), joints)
        })
        .collect()
}

#[test]
fn round_trip_on_all_committed_clips_keeps_positions_and_contacts() {
    for (name, joints) in clips().into_iter().chain(asset_clips()) {
        let config = FeatureConfig::at_fps(30.0);
        let (c, w) = round_trip_errors(&joints, &config);
        assert!(c < 1e-3 && w < 1e-3, "{name}: round trip errors {c} {w} m");
        // joints → 263 → joints → 263: the contacts of the re-extracted features match.
        let f = to_features_with(&joints, &config).unwrap();
        let rec = recover_from_ric(&f.data, f.frames);
        let again = to_features_with(&rec, &config).unwrap();
        assert_eq!(again.frames, f.frames - 1);
        let mut mismatches = 0;
        for t in 0..again.frames {
            mismatches += (again.contacts(t) != f.contacts(t)) as usize;
        }
        assert_eq!(mismatches, 0, "{name}: contact mismatches");
    }
}
