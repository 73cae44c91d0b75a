use super::*;

fn quadratic(t: f64) -> DVec3 {
    DVec3::new(1.0 + 2.0 * t, 0.5 - 3.0 * t * t, 4.0 * t * t - t)
}

fn max_err(a: &[DVec3], b: &[DVec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max)
}

#[test]
fn resampled_len_rounding() {
    assert_eq!(resampled_len(0, 30.0, 20.0), 0);
    assert_eq!(resampled_len(1, 30.0, 20.0), 1);
    assert_eq!(resampled_len(31, 30.0, 20.0), 21);
    assert_eq!(resampled_len(30, 30.0, 20.0), 20);
    assert_eq!(resampled_len(10, 20.0, 30.0), 14);
    assert_eq!(resampled_len(30, 30.0, 30.0), 30);
    assert_eq!(resampled_len(7, f64::NAN, 30.0), 7);
    assert_eq!(resampled_len(7, 30.0, 0.0), 7);
}

#[test]
fn quadratic_signal_reproduced_by_cubic_resampling() {
    let (fps_in, fps_out) = (30.0, 20.0);
    let input: Vec<DVec3> = (0..31).map(|i| quadratic(i as f64 / fps_in)).collect();
    let out = resample_dvec3(&input, fps_in, fps_out);
    let truth: Vec<DVec3> = (0..out.len())
        .map(|k| quadratic(k as f64 / fps_out))
        .collect();
    assert_eq!(out.len(), 21);
    assert!(max_err(&out, &truth) < 1e-12, "{}", max_err(&out, &truth));
    // Upsampling too.
    let up = resample_dvec3(&input, fps_in, 47.0);
    let truth: Vec<DVec3> = (0..up.len()).map(|k| quadratic(k as f64 / 47.0)).collect();
    assert!(max_err(&up, &truth) < 1e-12);
}

#[test]
fn linear_signal_with_two_frames() {
    let input = [DVec3::ZERO, DVec3::new(1.0, 2.0, 3.0)];
    let out = resample_dvec3(&input, 10.0, 40.0);
    assert_eq!(out.len(), 5);
    assert!((out[1] - DVec3::new(0.25, 0.5, 0.75)).length() < 1e-12);
}

#[test]
fn resampling_at_equal_rate_is_identity() {
    let input: Vec<Vec3> = (0..17)
        .map(|i| {
            Vec3::new(
                (i as f32 * 0.7).sin(),
                i as f32 * 0.1,
                (i * i) as f32 * 0.01,
            )
        })
        .collect();
    assert_eq!(resample_vec3(&input, 30.0, 30.0), input);
    let q: Vec<Quat> = (0..9)
        .map(|i| Quat::from_rotation_y(i as f32 * 0.3))
        .collect();
    let out = resample_quat(&q, 30.0, 30.0);
    assert_eq!(out.len(), q.len());
    for (a, b) in out.iter().zip(&q) {
        assert!(a.dot(*b).abs() > 1.0 - 1e-6);
    }
    assert!(resample_vec3(&[], 30.0, 20.0).is_empty());
}

#[test]
fn slerp_known_midpoint_and_shortest_arc() {
    let a = DQuat::IDENTITY;
    let b = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
    let m = slerp(a, b, 0.5);
    let want = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4);
    assert!(m.dot(want).abs() > 1.0 - 1e-12);
    assert!((m.length() - 1.0).abs() < 1e-12);
    // -b is the same rotation: the midpoint must not take the long way round.
    let m2 = slerp(a, -b, 0.5);
    assert!(m2.dot(want).abs() > 1.0 - 1e-12);
    // Resampling a constant angular velocity stays exact.
    let q: Vec<DQuat> = (0..31)
        .map(|i| DQuat::from_rotation_x(0.1 * i as f64))
        .collect();
    let out = resample_dquat(&q, 30.0, 20.0);
    for (k, o) in out.iter().enumerate() {
        let want = DQuat::from_rotation_x(0.1 * 1.5 * k as f64);
        assert!(quat_angle(*o, want) < 1e-9, "frame {k}");
    }
}

#[test]
fn log_exp_round_trip() {
    let v = DVec3::new(0.3, -1.2, 0.5);
    assert!((quat_log(quat_exp(v)) - v).length() < 1e-12);
    assert!(quat_log(DQuat::IDENTITY).length() < 1e-15);
    assert_eq!(
        unit_quat(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
        DQuat::IDENTITY
    );
    assert_eq!(
        unit_quat(DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0)),
        DQuat::IDENTITY
    );
}

#[test]
fn hermite_gap_fill_reproduces_quadratic() {
    let truth: Vec<DVec3> = (0..20).map(|i| quadratic(i as f64 * 0.1)).collect();
    let mut corrupted = truth.clone();
    let mut valid = vec![true; 20];
    for i in 6..11 {
        corrupted[i] = DVec3::splat(99.0);
        valid[i] = false;
    }
    let filled = fill_gaps_dvec3(&corrupted, &valid, GapEnds::Hold);
    assert!(max_err(&filled, &truth) < 1e-12);
}

#[test]
fn gap_fill_ends_hold_or_extrapolate() {
    let line: Vec<DVec3> = (0..10).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect();
    let mut valid = vec![true; 10];
    valid[0] = false;
    valid[1] = false;
    valid[9] = false;
    let held = fill_gaps_dvec3(&line, &valid, GapEnds::Hold);
    assert_eq!(held[0], line[2]);
    assert_eq!(held[1], line[2]);
    assert_eq!(held[9], line[8]);
    let ext = fill_gaps_dvec3(&line, &valid, GapEnds::Extrapolate);
    assert!(max_err(&ext, &line) < 1e-12);
    // No valid frame: unchanged.
    assert_eq!(fill_gaps_dvec3(&line, &[false; 10], GapEnds::Hold), line);
    // A short mask: missing entries are valid.
    assert_eq!(fill_gaps_dvec3(&line, &[true], GapEnds::Hold), line);
}

#[test]
fn slerp_gap_fill() {
    let truth: Vec<DQuat> = (0..12)
        .map(|i| DQuat::from_rotation_y(0.2 * i as f64))
        .collect();
    let mut q = truth.clone();
    let mut valid = vec![true; 12];
    for i in [0, 4, 5, 6, 11] {
        q[i] = DQuat::from_rotation_x(2.0);
        valid[i] = false;
    }
    let filled = fill_gaps_dquat(&q, &valid, GapEnds::Extrapolate);
    for (i, (f, t)) in filled.iter().zip(&truth).enumerate() {
        assert!(quat_angle(*f, *t) < 1e-9, "frame {i}");
    }
    let held = fill_gaps_dquat(&q, &valid, GapEnds::Hold);
    assert!(quat_angle(held[0], truth[1]) < 1e-12);
    assert!(quat_angle(held[11], truth[10]) < 1e-12);
    let f32s = fill_gaps_quat(
        &[Quat::IDENTITY, Quat::from_rotation_z(3.0), Quat::IDENTITY],
        &[true, false, true],
    );
    assert!(f32s[1].angle_between(Quat::IDENTITY) < 1e-6);
}

#[test]
fn invalid_runs_are_maximal() {
    let valid = [false, true, false, false, true, false];
    assert_eq!(invalid_runs(&valid, 6), vec![0..1, 2..4, 5..6]);
    assert!(invalid_runs(&[], 3).is_empty());
}
