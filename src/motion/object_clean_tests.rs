use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

const FPS: f64 = 30.0;

/// Quintic smootherstep on `[0, 1]` (zero velocity and acceleration at both ends).
fn smootherstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (u * (6.0 * u - 15.0) + 10.0)
}

/// Rest for 1 s, lift 0.6 m (and turn 60°) over 1 s, then carry sideways on a sinusoid.
fn carry(t: usize) -> Vec<Pose> {
    (0..t)
        .map(|f| {
            let s = f as f64 / FPS;
            let lift = smootherstep(s - 1.0);
            let carry = if s > 2.0 { s - 2.0 } else { 0.0 };
            // Smooth start: the sinusoids are faded in by a smootherstep.
            let fade = smootherstep(carry);
            let x = 0.3 * (std::f64::consts::PI * carry).sin() * fade;
            let z = 0.4 * smootherstep(carry / 2.0);
            Pose {
                rotation: Quat::from_rotation_y((lift * 1.047 + 0.3 * carry.sin() * fade) as f32),
                translation: Vec3::new(x as f32, (0.2 + 0.6 * lift) as f32, z as f32),
            }
        })
        .collect()
}

fn max_translation_error(a: &[Pose], b: &[Pose]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x.translation - y.translation).length())
        .fold(0.0, f32::max)
}

fn max_rotation_error(a: &[Pose], b: &[Pose]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| quat_angle(x.rotation.as_dquat(), y.rotation.as_dquat()))
        .fold(0.0, f64::max)
}

fn clean(poses: &[Pose]) -> CleanResult {
    clean_object_track(poses, FPS, &CleanParams::default())
}

#[test]
fn smooth_carry_is_untouched() {
    let truth = carry(150);
    let r = clean(&truth);
    assert!(r.repaired.is_empty(), "{:?}", r.repaired);
    assert_eq!(r.poses, truth);
}

#[test]
fn translation_spike_is_repaired() {
    let truth = carry(150);
    let mut noisy = truth.clone();
    noisy[70].translation += Vec3::new(0.05, -0.03, 0.02);
    let r = clean(&noisy);
    assert_eq!(r.repaired, vec![70]);
    assert!(max_translation_error(&r.poses, &truth) < 1e-3);
    assert!(max_rotation_error(&r.poses, &truth) < 1e-3);
}

#[test]
fn rotation_spike_is_repaired() {
    let truth = carry(150);
    let mut noisy = truth.clone();
    noisy[100].rotation = Quat::from_rotation_x(0.26) * noisy[100].rotation;
    let r = clean(&noisy);
    assert_eq!(r.repaired, vec![100]);
    assert!(max_rotation_error(&r.poses, &truth) < 1e-3);
    assert!(max_translation_error(&r.poses, &truth) < 1e-4);
}

#[test]
fn spike_at_the_first_and_last_frame() {
    let truth = carry(150);
    let mut noisy = truth.clone();
    noisy[0].translation += Vec3::new(0.0, 0.05, 0.0);
    noisy[149].translation += Vec3::new(0.04, 0.0, 0.0);
    let r = clean(&noisy);
    assert_eq!(r.repaired, vec![0, 149]);
    assert!(max_translation_error(&r.poses, &truth) < 2e-3);
}

/// Constant velocity `v` m/s along a diagonal; frames `s..s+5` frozen at frame `s − 1`.
fn stall_then_jump(v: f64, s: usize) -> (Vec<Pose>, Vec<Pose>) {
    let dir = Vec3::new(0.8, 0.0, 0.6);
    let truth: Vec<Pose> = (0..120)
        .map(|f| Pose {
            rotation: Quat::from_rotation_y((0.5 * f as f64 / FPS) as f32),
            translation: Vec3::new(0.0, 0.9, 0.0) + dir * (v * f as f64 / FPS) as f32,
        })
        .collect();
    let mut noisy = truth.clone();
    for pose in &mut noisy[s..s + 5] {
        *pose = truth[s - 1];
    }
    (truth, noisy)
}

#[test]
fn stall_then_jump_is_repaired() {
    for v in [1.0, 0.2] {
        let (truth, noisy) = stall_then_jump(v, 50);
        let r = clean(&noisy);
        for f in 50..55 {
            assert!(
                r.repaired.contains(&f),
                "v {v}: frame {f} not in {:?}",
                r.repaired
            );
        }
        assert!(r.repaired.len() <= 8, "v {v}: {:?}", r.repaired);
        let err = max_translation_error(&r.poses, &truth);
        assert!(err < 0.01, "v {v}: error {err}");
        assert!(max_rotation_error(&r.poses, &truth) < 1e-3);
    }
}

#[test]
fn resting_object_with_sensor_noise_is_untouched() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut gauss = move || {
        let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-12), rng.random());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    let poses: Vec<Pose> = (0..300)
        .map(|_| {
            let n = Vec3::new(gauss() as f32, gauss() as f32, gauss() as f32) * 1e-3;
            let r = Vec3::new(gauss() as f32, gauss() as f32, gauss() as f32) * 1e-3;
            Pose {
                rotation: Quat::from_scaled_axis(r),
                translation: Vec3::new(0.5, 0.75, -0.2) + n,
            }
        })
        .collect();
    let r = clean(&poses);
    assert!(r.repaired.is_empty(), "{:?}", r.repaired);
}

#[test]
fn degenerate_inputs() {
    let rest = vec![Pose::IDENTITY; 40];
    assert!(clean(&rest).repaired.is_empty());
    let short = carry(3);
    assert_eq!(clean(&short).poses, short);
    assert!(clean(&[]).poses.is_empty());
    let r = clean_object_track(&carry(40), f64::NAN, &CleanParams::default());
    assert!(r.repaired.is_empty());
}

#[test]
fn non_finite_frames_are_filled() {
    let truth = carry(150);
    let mut noisy = truth.clone();
    noisy[60].translation = Vec3::NAN;
    noisy[61].rotation = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    let r = clean(&noisy);
    assert_eq!(r.repaired, vec![60, 61]);
    assert!(max_translation_error(&r.poses, &truth) < 1e-3);
    assert!(max_rotation_error(&r.poses, &truth) < 1e-3);
}

#[test]
fn budget_bounds_the_repairs() {
    let truth = carry(100);
    let mut noisy = truth.clone();
    for f in (10..90).step_by(7) {
        noisy[f].translation.y += 0.1;
    }
    let p = CleanParams {
        max_repairs_fraction: 0.05,
        ..CleanParams::default()
    };
    let r = clean_object_track(&noisy, FPS, &p);
    assert_eq!(r.repaired.len(), 5);
    let params: CleanParams = serde_json::from_str(r#"{"threshold": 4.0}"#).expect("parse");
    assert_eq!(params.min_jerk_scale, 20.0);
}

#[test]
fn noisy_stall_is_repaired_by_the_jerk_test() {
    // With 1 mm noise the stalled frames are not exactly frozen: the greedy jerk test must find them.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for v in [1.0, 0.5] {
        let (truth, mut noisy) = stall_then_jump(v, 50);
        for p in noisy.iter_mut() {
            let n = Vec3::new(rng.random(), rng.random(), rng.random()) - Vec3::splat(0.5);
            p.translation += n * 1e-3;
        }
        let r = clean(&noisy);
        for f in 50..55 {
            assert!(
                r.repaired.contains(&f),
                "v {v}: frame {f} not in {:?}",
                r.repaired
            );
        }
        assert!(r.repaired.len() <= 8, "v {v}: {:?}", r.repaired);
        assert!(max_translation_error(&r.poses, &truth) < 0.01);
    }
}

/// Smootherstep from x = 0 to 0.5 m over 1 s, exact rest for `rest` frames, then leave along z
/// (smoothly, or abruptly at constant velocity 0.5 m/s).
fn place_rest_leave(rest: usize, abrupt: bool) -> Vec<Pose> {
    (0..30 + rest + 40)
        .map(|f| {
            let x = 0.5 * smootherstep(f as f64 / 30.0);
            let after = f.saturating_sub(29 + rest) as f64 / FPS;
            let z = if abrupt {
                0.5 * after
            } else {
                0.5 * smootherstep(after)
            };
            Pose {
                rotation: Quat::IDENTITY,
                translation: Vec3::new(x as f32, 0.7, z as f32),
            }
        })
        .collect()
}

#[test]
fn rest_in_the_middle_is_not_a_stall() {
    let smooth = place_rest_leave(20, false);
    assert!(clean(&smooth).repaired.is_empty());
    // An abrupt departure is a genuine velocity step: at most its corner is smoothed, the rest
    // (frames 30..50) is not repaired as a whole.
    let abrupt = place_rest_leave(20, true);
    let r = clean(&abrupt);
    assert!(r.repaired.iter().all(|&f| f >= 44), "{:?}", r.repaired);
}
