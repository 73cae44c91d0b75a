use super::*;
use crate::scene::{Mesh, ObjectTrack, Person, Pose};
use glam::Vec3;

/// The scipy reference signal `sin(0.3 i) + 0.1 i + 0.05 (i mod 3)`, `i = 0 … 39`.
fn reference_signal() -> Vec<f64> {
    (0..40)
        .map(|i| {
            let i = i as f64;
            (0.3 * i).sin() + 0.1 * i + 0.05 * (i % 3.0)
        })
        .collect()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn savgol_textbook_coefficients() {
    let c = savgol_coeffs(5, 2).unwrap();
    let want = [-3.0, 12.0, 17.0, 12.0, -3.0].map(|v| v / 35.0);
    for (c, w) in c.iter().zip(want) {
        assert!(close(*c, w, 1e-14), "{c} vs {w}");
    }
    // scipy.signal.savgol_coeffs(9, 3).
    let c = savgol_coeffs(9, 3).unwrap();
    let want = [
        -0.09090909,
        0.06060606,
        0.16883117,
        0.23376623,
        0.25541126,
        0.23376623,
        0.16883117,
        0.06060606,
        -0.09090909,
    ];
    for (c, w) in c.iter().zip(want) {
        assert!(close(*c, w, 1e-8), "{c} vs {w}");
    }
}

#[test]
fn savgol_preserves_polynomials_up_to_polyorder() {
    for (window, order) in [(9, 3), (5, 2), (7, 4), (11, 1)] {
        for degree in 0..=order {
            let x: Vec<f64> = (0..30)
                .map(|t| {
                    let s = t as f64 * 0.37 - 4.0;
                    (0..=degree)
                        .map(|k| (k as f64 + 1.0) * s.powi(k as i32))
                        .sum()
                })
                .collect();
            let y = savgol_filter(&x, window, order).unwrap();
            for (t, (a, b)) in x.iter().zip(&y).enumerate() {
                assert!(
                    close(*a, *b, 1e-9 * (1.0 + a.abs())),
                    "w{window} o{order} degree {degree} t {t}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn savgol_matches_scipy_interp_mode() {
    let x = reference_signal();
    let y = savgol_filter(&x, 9, 3).unwrap();
    let want = [
        (0, -0.002270506395442879),
        (2, 0.8340847470415917),
        (20, 1.7765666575240284),
        (39, 3.167593091522087),
    ];
    for (t, w) in want {
        assert!(close(y[t], w, 1e-12), "t {t}: {} vs {w}", y[t]);
    }
    let y = savgol_filter(&x, 7, 2).unwrap();
    let want = [
        (0, -0.0064775818959362),
        (1, 0.45363239436960384),
        (20, 1.7572353392228126),
        (38, 2.928219849057489),
        (39, 3.1561143747383076),
    ];
    for (t, w) in want {
        assert!(close(y[t], w, 1e-12), "t {t}: {} vs {w}", y[t]);
    }
}

#[test]
fn savgol_short_and_invalid() {
    // Shorter than the window: one cubic through 4 points reproduces them.
    let x = [1.0, 4.0, -2.0, 3.0];
    let y = savgol_filter(&x, 9, 3).unwrap();
    for (a, b) in x.iter().zip(&y) {
        assert!(close(*a, *b, 1e-9));
    }
    // 3 samples, polyorder 3 → degree 2 through 3 points.
    assert!(close(savgol_filter(&x[..3], 9, 3).unwrap()[1], 4.0, 1e-9));
    assert_eq!(savgol_filter(&[], 9, 3).unwrap(), Vec::<f64>::new());
    assert_eq!(savgol_filter(&[2.5], 9, 3).unwrap(), vec![2.5]);
    assert!(savgol_filter(&x, 8, 3).is_err());
    assert!(savgol_filter(&x, 5, 5).is_err());
    assert!(savgol_coeffs(0, 0).is_err());
}

#[test]
fn butterworth_matches_scipy_coefficients() {
    // Cutoff 0.2 · Nyquist: 3 Hz at 30 fps. The rounded values of the brief to 1e-6, scipy's
    // `butter(2, 0.2)` to 1e-12.
    let (b, a) = sos_to_ba(&butterworth_sos(2, 3.0, 30.0).unwrap());
    let (wb, wa) = (
        [0.0674552, 0.1349104, 0.0674552],
        [1.0, -1.14298050, 0.41280160],
    );
    assert_eq!((b.len(), a.len()), (3, 3));
    for i in 0..3 {
        assert!(close(b[i], wb[i], 1e-6), "b {b:?}");
        assert!(close(a[i], wa[i], 1e-6), "a {a:?}");
    }
    let wb = [0.0674552738890719, 0.1349105477781438, 0.0674552738890719];
    let wa = [1.0, -1.1429805025399011, 0.41280159809618877];
    for i in 0..3 {
        assert!(close(b[i], wb[i], 1e-12), "b {b:?}");
        assert!(close(a[i], wa[i], 1e-12), "a {a:?}");
    }
    // scipy.signal.butter(4, 0.2).
    let (b, a) = sos_to_ba(&butterworth_sos(4, 3.0, 30.0).unwrap());
    let wb = [
        0.004824343357716228,
        0.019297373430864913,
        0.02894606014629737,
        0.019297373430864913,
        0.004824343357716228,
    ];
    let wa = [
        1.0,
        -2.369513007182038,
        2.313988414415881,
        -1.054665405878568,
        0.18737949236818502,
    ];
    for i in 0..5 {
        assert!(close(b[i], wb[i], 1e-12), "b {b:?}");
        assert!(close(a[i], wa[i], 1e-12), "a {a:?}");
    }
    // scipy.signal.butter(3, 0.3): an odd order.
    let (b, a) = sos_to_ba(&butterworth_sos(3, 4.5, 30.0).unwrap());
    let wb = [
        0.04953299635725319,
        0.14859898907175956,
        0.14859898907175956,
        0.04953299635725319,
    ];
    let wa = [
        1.0,
        -1.1619174836717323,
        0.6959427557896507,
        -0.13776130125989283,
    ];
    assert_eq!((b.len(), a.len()), (4, 4));
    for i in 0..4 {
        assert!(close(b[i], wb[i], 1e-12), "b {b:?}");
        assert!(close(a[i], wa[i], 1e-12), "a {a:?}");
    }
}

#[test]
fn filtfilt_matches_scipy() {
    let x = reference_signal();
    // scipy.signal.filtfilt(*butter(4, 0.4), x).
    let y = butterworth_filtfilt(&x, 4, 6.0, 30.0).unwrap();
    let want = [
        (0, 4.192738856308165e-05),
        (5, 1.5433557006137713),
        (20, 1.7706108061368713),
        (39, 3.1378735653364926),
    ];
    for (t, w) in want {
        assert!(close(y[t], w, 1e-10), "t {t}: {} vs {w}", y[t]);
    }
    // scipy.signal.filtfilt(*butter(3, 0.3), x).
    let y = butterworth_filtfilt(&x, 3, 4.5, 30.0).unwrap();
    let want = [
        (0, -8.401144050253218e-05),
        (5, 1.5479070339598184),
        (20, 1.7707984096006408),
        (39, 3.137226161808719),
    ];
    for (t, w) in want {
        assert!(close(y[t], w, 1e-10), "t {t}: {} vs {w}", y[t]);
    }
}

#[test]
fn butterworth_keeps_constants_and_removes_high_frequencies() {
    let fps = 30.0;
    let c = vec![1.234; 50];
    for order in [1, 2, 3, 4, 6] {
        let y = butterworth_filtfilt(&c, order, 6.0, fps).unwrap();
        assert!(y.iter().all(|v| close(*v, 1.234, 1e-12)), "order {order}");
    }
    // 12 Hz at 30 fps against a 6 Hz cutoff: one pass of order 4 gives |H| ≈ 0.11 at 12 Hz (the
    // pre-warped design), filtfilt |H|² ≈ 0.012.
    let x: Vec<f64> = (0..300)
        .map(|t| (2.0 * std::f64::consts::PI * 12.0 * t as f64 / fps).sin())
        .collect();
    let y = butterworth_filtfilt(&x, 4, 6.0, fps).unwrap();
    let amp = y[50..250].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(amp < 0.05, "{amp}");
}

#[test]
fn filtfilt_has_no_phase_lag() {
    // 0.5 Hz at 30 fps, cutoff 6 Hz: passband, zero phase → the output equals the input.
    let fps = 30.0;
    let x: Vec<f64> = (0..240)
        .map(|t| (2.0 * std::f64::consts::PI * 0.5 * t as f64 / fps).sin())
        .collect();
    for order in [2, 4] {
        let y = butterworth_filtfilt(&x, order, 6.0, fps).unwrap();
        let err = x
            .iter()
            .zip(&y)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-3, "order {order}: {err}");
        // The cross-correlation peaks at lag 0.
        let corr = |lag: i64| -> f64 {
            (30..210)
                .map(|t: i64| x[t as usize] * y[(t + lag) as usize])
                .sum()
        };
        assert!(corr(0) > corr(1) && corr(0) > corr(-1));
    }
    // A one-pass filter of the same signal lags behind (sanity check of the test itself).
    let sos = butterworth_sos(4, 6.0, fps).unwrap();
    let mut one = x.clone();
    sosfilt_steady(&sos, &mut one);
    let err = x[30..]
        .iter()
        .zip(&one[30..])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(err > 1e-2, "{err}");
}

#[test]
fn butterworth_short_and_invalid() {
    // Shorter than the default padding (15 samples): padding shrinks to T − 1.
    let x = [0.0, 1.0, 0.5, 2.0, 1.5];
    let y = butterworth_filtfilt(&x, 4, 6.0, 30.0).unwrap();
    assert_eq!(y.len(), 5);
    assert!(y.iter().all(|v| v.is_finite()));
    assert_eq!(
        butterworth_filtfilt(&[3.0], 4, 6.0, 30.0).unwrap(),
        vec![3.0]
    );
    assert!(butterworth_filtfilt(&[], 4, 6.0, 30.0).unwrap().is_empty());
    assert!(matches!(
        butterworth_sos(4, 15.0, 30.0),
        Err(SmoothError::AboveNyquist { .. })
    ));
    assert!(matches!(
        butterworth_sos(4, 6.0, 0.0),
        Err(SmoothError::Rate(_))
    ));
    assert!(butterworth_sos(0, 6.0, 30.0).is_err());
    assert!(butterworth_sos(4, f64::NAN, 30.0).is_err());
    assert_eq!(
        ButterworthParams {
            order: 13,
            ..Default::default()
        }
        .check()
        .unwrap_err()
        .to_string(),
        "`order`: 13 must be in 1..=12"
    );
}

#[test]
fn gaussian_matches_scipy() {
    let x = reference_signal();
    let y = gaussian_filter(&x, 2.0);
    for (t, w) in [
        (0, 0.46439123731999477),
        (20, 1.8166109569195998),
        (39, 2.9526255140223454),
    ] {
        assert!(close(y[t], w, 1e-12), "t {t}: {} vs {w}", y[t]);
    }
    // A kernel (radius 20) much longer than the signal: repeated reflection.
    let y = gaussian_filter(&[1.0, 3.0, 2.0, 5.0, 4.0], 5.0);
    let want = [
        2.989000340016643,
        2.9932196025090816,
        2.9999822783443215,
        3.0068102156646423,
        3.0109875634653136,
    ];
    for (a, b) in y.iter().zip(want) {
        assert!(close(*a, b, 1e-12), "{a} vs {b}");
    }
    assert_eq!(gaussian_filter(&x, 0.0), x);
}

fn scene(t: usize) -> Scene {
    let j = 22;
    Scene {
        fps: 30.0,
        persons: vec![Person {
            name: "p".into(),
            num_joints: j,
            joints: (0..t * j)
                .map(|i| {
                    let (f, k) = ((i / j) as f32, (i % j) as f32);
                    Vec3::new(
                        0.01 * f + k,
                        0.001 * f * f,
                        if (i / j) % 2 == 0 { 0.0 } else { 0.01 },
                    )
                })
                .collect(),
            rotations: None,
        }],
        object: ObjectTrack {
            poses: (0..t)
                .map(|f| Pose {
                    translation: Vec3::new(0.0, if f % 2 == 0 { 0.0 } else { 0.02 }, 0.0),
                    ..Pose::IDENTITY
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

#[test]
fn scene_smoothing() {
    let s = scene(40);
    let out = savgol_scene(&s, &SavGolParams::default()).unwrap();
    // x and y are quadratic in t → preserved; the alternating z is smoothed towards 0.005.
    let p = &out.persons[0];
    for f in 0..40 {
        for k in 0..22 {
            let (a, b) = (s.persons[0].joint(f, k), p.joint(f, k));
            assert!((a.x - b.x).abs() < 1e-5 && (a.y - b.y).abs() < 1e-5);
        }
    }
    assert!((p.joint(20, 3).z - 0.005).abs() < 0.002);
    assert_eq!(out.object, s.object);
    let with_object = savgol_scene(
        &s,
        &SavGolParams {
            object: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!((with_object.object.poses[20].translation.y - 0.01).abs() < 0.004);
    let out = butterworth_scene(&s, &ButterworthParams::default()).unwrap();
    assert!((out.persons[0].joint(20, 3).z - 0.005).abs() < 0.002);
    assert_eq!(out.object, s.object);
    let bad = Scene {
        fps: 10.0,
        ..s.clone()
    };
    assert!(butterworth_scene(&bad, &ButterworthParams::default()).is_err());
    assert!(
        savgol_scene(
            &s,
            &SavGolParams {
                window: 4,
                ..Default::default()
            }
        )
        .is_err()
    );
}

#[test]
fn params_serde() {
    let p: SavGolParams = toml::from_str("window = 11\npolyorder = 2").unwrap();
    assert_eq!((p.window, p.polyorder, p.object), (11, 2, false));
    let p: ButterworthParams = toml::from_str("cutoff-hz = 4.0\nobject = true").unwrap();
    assert_eq!((p.order, p.cutoff_hz, p.object), (4, 4.0, true));
    assert!(toml::from_str::<ButterworthParams>("cutoff = 4.0").is_err());
}
