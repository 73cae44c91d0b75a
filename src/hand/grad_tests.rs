//! Tests of [`super`]: finite differences against an f64 reference forward pass.

use super::*;
use crate::hand::kinematics::{forward, limit_violation};
use glam::DQuat;
use std::sync::OnceLock;

fn right() -> &'static HandAsset {
    static A: OnceLock<HandAsset> = OnceLock::new();
    A.get_or_init(|| HandAsset::load(HandAsset::default_path()).unwrap())
}

struct Rng(u64);

impl Rng {
    /// Uniform in [-1, 1).
    fn u(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn v(&mut self) -> DVec3 {
        DVec3::new(self.u(), self.u(), self.u())
    }
}

fn rot64(r: DVec3) -> DMat3 {
    DMat3::from_quat(DQuat::from_scaled_axis(r))
}

fn d3(p: [f32; 3]) -> DVec3 {
    Vec3::from_array(p).as_dvec3()
}

/// f64 reference forward: (vertices, joints, tips, keypoints).
type Outputs = (Vec<DVec3>, Vec<DVec3>, Vec<DVec3>, Vec<DVec3>);

fn forward64(a: &HandAsset, h: &[f64; POSE_DIM]) -> Outputs {
    let rest: Vec<DVec3> = a.joints.iter().map(|&p| d3(p)).collect();
    let mut ag = vec![DMat3::IDENTITY; NUM_JOINTS];
    let mut pos = vec![DVec3::ZERO; NUM_JOINTS];
    let r = |j: usize| {
        let o = pose_offset(j);
        rot64(DVec3::new(h[o], h[o + 1], h[o + 2]))
    };
    ag[0] = r(0);
    pos[0] = DVec3::new(h[3], h[4], h[5]);
    for j in 1..NUM_JOINTS {
        let p = a.parents[j].unwrap();
        ag[j] = ag[p] * r(j);
        pos[j] = pos[p] + ag[p] * (rest[j] - rest[p]);
    }
    let rigid = |j: usize, p: DVec3| pos[j] + ag[j] * (p - rest[j]);
    let verts = a
        .vertices
        .iter()
        .zip(&a.weights)
        .map(|(&v, w)| {
            w.iter()
                .map(|&(j, x)| x as f64 * rigid(j as usize, d3(v)))
                .sum()
        })
        .collect();
    let tips = a
        .tips
        .iter()
        .zip(TIP_JOINTS)
        .map(|(&t, j)| rigid(j, d3(t)))
        .collect();
    let kps = a
        .keypoints
        .iter()
        .map(|k| rigid(k.joint, d3(k.position)))
        .collect();
    (verts, pos, tips, kps)
}

/// Random linear loss weights for every output kind.
struct Loss {
    v: Vec<DVec3>,
    j: Vec<DVec3>,
    t: Vec<DVec3>,
    k: Vec<DVec3>,
}

impl Loss {
    fn random(a: &HandAsset, rng: &mut Rng) -> Loss {
        Loss {
            v: (0..a.vertices.len()).map(|_| rng.v()).collect(),
            j: (0..NUM_JOINTS).map(|_| rng.v()).collect(),
            t: (0..5).map(|_| rng.v()).collect(),
            k: (0..a.keypoints.len()).map(|_| rng.v()).collect(),
        }
    }
    fn eval(&self, a: &HandAsset, h: &[f64; POSE_DIM]) -> f64 {
        let (v, j, t, k) = forward64(a, h);
        let dot = |w: &[DVec3], x: &[DVec3]| w.iter().zip(x).map(|(a, b)| a.dot(*b)).sum::<f64>();
        dot(&self.v, &v) + dot(&self.j, &j) + dot(&self.t, &t) + dot(&self.k, &k)
    }
    fn f32s(w: &[DVec3]) -> Vec<Vec3> {
        w.iter().map(|x| x.as_vec3()).collect()
    }
}

fn fd_grad(f: impl Fn(&[f64; POSE_DIM]) -> f64, h: &[f32; POSE_DIM], eps: f64) -> [f64; POSE_DIM] {
    let h64: [f64; POSE_DIM] = h.map(|x| x as f64);
    std::array::from_fn(|i| {
        let mut p = h64;
        let mut m = h64;
        p[i] += eps;
        m[i] -= eps;
        (f(&p) - f(&m)) / (2.0 * eps)
    })
}

/// Max over components of `|g − fd| / ‖fd‖∞`.
fn rel_err(g: &[f32; POSE_DIM], fd: &[f64; POSE_DIM]) -> f64 {
    let scale = fd.iter().fold(1e-12f64, |m, x| m.max(x.abs()));
    g.iter()
        .zip(fd)
        .map(|(a, b)| (*a as f64 - b).abs() / scale)
        .fold(0.0, f64::max)
}

fn random_pose(rng: &mut Rng, rot: f64) -> [f32; POSE_DIM] {
    std::array::from_fn(|i| {
        let u = rng.u();
        (if (3..6).contains(&i) {
            0.1 * u
        } else {
            rot * u
        }) as f32
    })
}

/// Sets every rotation vector of `h` to a random direction of length `len(j)`.
fn with_lengths(rng: &mut Rng, len: impl Fn(usize) -> f64) -> [f32; POSE_DIM] {
    let mut h = random_pose(rng, 0.0);
    for j in 0..NUM_JOINTS {
        let o = pose_offset(j);
        let d = rng.v().normalize_or(DVec3::X) * len(j);
        h[o..o + 3].copy_from_slice(&d.as_vec3().to_array());
    }
    h
}

fn check_full_vjp(h: &[f32; POSE_DIM], seed: u64, tol: f64) -> f64 {
    let a = right();
    let mut rng = Rng(seed);
    let loss = Loss::random(a, &mut rng);
    let (_, tape) = forward_with_tape(a, h).unwrap();
    let (dv, dj, dt, dk) = (
        Loss::f32s(&loss.v),
        Loss::f32s(&loss.j),
        Loss::f32s(&loss.t),
        Loss::f32s(&loss.k),
    );
    let ct = Cotangents {
        vertices: &dv,
        joints: &dj,
        tips: &dt,
        keypoints: &dk,
        ..Cotangents::default()
    };
    let g = backward_all(a, &tape, &ct).unwrap();
    let fd = fd_grad(|x| loss.eval(a, x), h, 1e-6);
    let e = rel_err(&g, &fd);
    assert!(e < tol, "relative error {e:e}\n{g:?}\n{fd:?}");
    e
}

#[test]
fn vjp_matches_finite_differences_at_random_poses() {
    let mut rng = Rng(1);
    let mut worst = 0.0f64;
    for (seed, scale) in [(11, 0.4), (12, 1.0), (13, 1.5), (14, 2.5)] {
        let h = random_pose(&mut rng, scale);
        worst = worst.max(check_full_vjp(&h, seed, 1e-5));
    }
    eprintln!("random poses: max relative FD error {worst:e}");
}

#[test]
fn vjp_matches_finite_differences_near_zero_and_pi() {
    let mut rng = Rng(2);
    let mut worst = 0.0f64;
    type Lengths = Box<dyn Fn(usize) -> f64>;
    let cases: [(&str, Lengths); 5] = [
        ("zero", Box::new(|_| 0.0)),
        ("1e-7", Box::new(|_| 1e-7)),
        ("1e-3", Box::new(|_| 1e-3)),
        (
            "series edge",
            Box::new(|j| 0.0999 + 0.0002 * (j % 2) as f64),
        ),
        (
            "near pi",
            Box::new(|j| std::f64::consts::PI - 1e-3 * (j % 3) as f64),
        ),
    ];
    for (i, (name, len)) in cases.iter().enumerate() {
        let h = with_lengths(&mut rng, len);
        let e = check_full_vjp(&h, 20 + i as u64, 1e-5);
        eprintln!("{name}: relative FD error {e:e}");
        worst = worst.max(e);
    }
    // A mix: wrist near π, some fingers at zero, some beyond π.
    let h = with_lengths(&mut rng, |j| {
        [std::f64::consts::PI - 1.6e-3, 0.0, 1e-6, 3.3, 0.7][j % 5]
    });
    worst = worst.max(check_full_vjp(&h, 30, 1e-5));
    eprintln!("special poses: max relative FD error {worst:e}");
}

#[test]
fn rotation_vjp_matches_finite_differences() {
    let mut rng = Rng(3);
    let mut worst = 0.0f64;
    for &t in &[
        0.0,
        1e-8,
        1e-4,
        0.01,
        0.0999,
        0.1,
        0.1001,
        0.5,
        1.7,
        3.0,
        std::f64::consts::PI - 2.7e-6,
        std::f64::consts::PI,
        3.2,
        5.0,
    ] {
        for _ in 0..3 {
            let r = rng.v().normalize_or(DVec3::X) * t;
            let g = DMat3::from_cols(rng.v(), rng.v(), rng.v());
            let r32 = r.as_vec3().to_array();
            let got = rotation_vjp(r32, g.as_mat3());
            let r64 = r32.map(|x| x as f64);
            let eps = 1e-6;
            for k in 0..3 {
                let mut p = r64;
                let mut m = r64;
                p[k] += eps;
                m[k] -= eps;
                let f = |x: [f64; 3]| frob(g, rot64(DVec3::from_array(x)));
                let fd = (f(p) - f(m)) / (2.0 * eps);
                let e = (got[k] as f64 - fd).abs() / (1.0 + fd.abs());
                assert!(e < 1e-6, "t = {t}, k = {k}: {} vs {fd}", got[k]);
                worst = worst.max(e);
            }
        }
    }
    eprintln!("rotation_vjp: max FD error {worst:e}");
    // Series and closed form agree at the switch.
    let lo = rodrigues_coeffs(0.01 - 1e-12);
    let hi = rodrigues_coeffs(0.01);
    assert!((lo.0 - hi.0).abs() < 1e-12 && (lo.1 - hi.1).abs() < 1e-12);
    assert!((lo.2 - hi.2).abs() < 1e-10 && (lo.3 - hi.3).abs() < 1e-10);
    // Non-finite input: no panic.
    assert!(rotation_vjp([f32::NAN, 0.0, 0.0], Mat3::IDENTITY)[0].is_nan());
}

#[test]
fn tape_outputs_equal_forward() {
    let a = right();
    let mut rng = Rng(4);
    for scale in [0.0, 0.5, 2.0] {
        let h = random_pose(&mut rng, scale);
        let (posed, tape) = forward_with_tape(a, &h).unwrap();
        let reference = forward(a, &h).unwrap();
        assert_eq!(posed.vertices, reference.vertices);
        assert_eq!(posed.joints, reference.joints);
        assert_eq!(posed.rotations, reference.rotations);
        assert_eq!(posed.tips, reference.tips);
        assert_eq!(posed.keypoints, reference.keypoints);
        assert_eq!(tape.rotations().as_slice(), reference.rotations.as_slice());
        assert_eq!(tape.joints().as_slice(), reference.joints.as_slice());
        assert_eq!(tape.pose(), &h);
        for (i, v) in reference.vertices.iter().enumerate() {
            assert_eq!(tape.vertex(a, i), Some(*v));
        }
        for (k, p) in reference.keypoints.iter().enumerate() {
            assert_eq!(tape.keypoint(a, k), Some(*p));
        }
        for (t, p) in reference.tips.iter().enumerate() {
            assert_eq!(tape.tip(a, t), Some(*p));
        }
        assert_eq!(tape.vertex(a, a.vertices.len()), None);
        assert_eq!(tape.keypoint(a, a.keypoints.len()), None);
        assert_eq!(tape.tip(a, 5), None);
        assert_eq!(tape.rigid(NUM_JOINTS, Vec3::ZERO), None);
        // And the f32 forward agrees with the f64 reference.
        let (v64, j64, _, _) = forward64(a, &h.map(|x| x as f64));
        for (x, y) in reference.vertices.iter().zip(&v64) {
            assert!((x.as_dvec3() - *y).length() < 1e-5);
        }
        for (x, y) in reference.joints.iter().zip(&j64) {
            assert!((x.as_dvec3() - *y).length() < 1e-5);
        }
    }
}

#[test]
fn sparse_backward_equals_dense_backward() {
    let a = right();
    let mut rng = Rng(5);
    let h = random_pose(&mut rng, 1.0);
    let tape = Tape::new(a, &h).unwrap();
    let mut dense = vec![Vec3::ZERO; a.vertices.len()];
    let mut sparse = Vec::new();
    for &i in &a.contact_vertices {
        let g = rng.v().as_vec3();
        dense[i as usize] += g;
        sparse.push((i, g));
    }
    // A repeated index adds up.
    let extra = (a.contact_vertices[0], Vec3::new(0.5, -0.25, 1.0));
    dense[extra.0 as usize] += extra.1;
    sparse.push(extra);
    let dj: Vec<Vec3> = (0..NUM_JOINTS).map(|_| rng.v().as_vec3()).collect();
    let gd = backward(a, &tape, &dense, &dj).unwrap();
    let gs = backward_sparse(a, &tape, &sparse, &dj).unwrap();
    let scale = gd.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    for (x, y) in gd.iter().zip(&gs) {
        assert!((x - y).abs() <= 1e-5 * scale, "{x} vs {y}");
    }
    // Joints only, and nothing at all.
    let gj = backward(a, &tape, &[], &dj).unwrap();
    assert!(gj[6..].iter().any(|x| *x != 0.0));
    assert_eq!(backward(a, &tape, &[], &[]).unwrap(), [0.0; POSE_DIM]);
    // Joint cotangents never reach the last joint of each finger (it only rotates the tip).
    for j in [3usize, 6, 9, 12, 15] {
        let o = pose_offset(j);
        assert_eq!(&gj[o..o + 3], &[0.0; 3]);
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let a = right();
    let h = [0.0f32; POSE_DIM];
    let tape = Tape::new(a, &h).unwrap();
    assert!(backward(a, &tape, &[Vec3::ZERO; 3], &[]).is_err());
    assert!(backward(a, &tape, &[], &[Vec3::ZERO; 15]).is_err());
    let e = backward_sparse(a, &tape, &[(a.vertices.len() as u32, Vec3::X)], &[]).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    let ct = Cotangents {
        tips: &[Vec3::ZERO; 4],
        ..Cotangents::default()
    };
    assert!(backward_all(a, &tape, &ct).is_err());
    let ct = Cotangents {
        keypoints: &[Vec3::ZERO; 1],
        ..Cotangents::default()
    };
    assert!(backward_all(a, &tape, &ct).is_err());
    let mut bad = h;
    bad[9] = f32::INFINITY;
    assert!(Tape::new(a, &bad).is_err());
    assert!(forward_with_tape(a, &bad).is_err());
    // Inconsistent assets: the same refusals as `forward`.
    let mut broken = a.clone();
    broken.weights[0].push((16, 0.0));
    assert!(forward_with_tape(&broken, &h).is_err());
    assert!(broken_vertex_is_none(&broken, &tape));
    let mut broken = a.clone();
    broken.keypoints[0].joint = 16;
    assert!(forward_with_tape(&broken, &h).is_err());
    let mut broken = a.clone();
    broken.tips.pop();
    assert!(forward_with_tape(&broken, &h).is_err());
    let mut broken = a.clone();
    broken.parents[3] = Some(5);
    assert!(Tape::new(&broken, &h).is_err());
    let mut broken = a.clone();
    broken.joints.pop();
    assert!(Tape::new(&broken, &h).is_err());
    // A tape used with a different (smaller) asset: errors, no panic.
    let mut small = a.clone();
    small.vertices.truncate(10);
    small.weights.truncate(10);
    assert!(backward(&small, &tape, &vec![Vec3::X; a.vertices.len()], &[]).is_err());
    assert!(backward_sparse(&small, &tape, &[(20, Vec3::X)], &[]).is_err());
    let mut broken = a.clone();
    broken.prior.mean.truncate(3);
    broken.limits.truncate(2);
    let _ = prior_energy_grad(&broken, &h);
    let _ = limit_energy_grad(&broken, &h);
}

fn broken_vertex_is_none(a: &HandAsset, tape: &Tape) -> bool {
    tape.vertex(a, 0).is_none()
}

#[test]
fn prior_gradient_matches_finite_differences() {
    let a = right();
    let mut rng = Rng(6);
    let energy64 = |x: &[f64; POSE_DIM]| {
        x[6..]
            .iter()
            .zip(&a.prior.mean)
            .zip(&a.prior.std)
            .map(|((t, m), s)| ((t - *m as f64) / *s as f64).powi(2))
            .sum::<f64>()
    };
    for scale in [0.3, 1.0] {
        let h = random_pose(&mut rng, scale);
        let (e, g) = prior_energy_grad(a, &h);
        assert_eq!(e, a.prior.energy(&h[6..]));
        assert_eq!(&g[..6], &[0.0; 6]);
        let fd = fd_grad(energy64, &h, 1e-5);
        let err = rel_err(&g, &fd);
        assert!(err < 1e-5, "{err:e}");
    }
    let mut h = [0.0f32; POSE_DIM];
    h[6..].copy_from_slice(&a.prior.mean);
    assert_eq!(prior_energy_grad(a, &h), (0.0, [0.0; POSE_DIM]));
}

#[test]
fn limit_gradient_matches_finite_differences() {
    let a = right();
    let mut rng = Rng(7);
    let energy64 = |x: &[f64; POSE_DIM]| {
        let mut e = 0.0;
        for (j, l) in a.limits.iter().enumerate() {
            let o = 6 + 3 * j;
            for k in 0..3 {
                let p: f64 = (0..3).map(|c| l.axes[k][c] as f64 * x[o + c]).sum();
                e += (l.lower[k] as f64 - p).max(0.0) + (p - l.upper[k] as f64).max(0.0);
            }
        }
        e
    };
    let mut violated = 0;
    for scale in [0.5, 1.5, 3.0] {
        let h = random_pose(&mut rng, scale);
        let (e, g) = limit_energy_grad(a, &h);
        assert_eq!(e, limit_violation(a, &h));
        let eps = 1e-6;
        let fd = fd_grad(energy64, &h, eps);
        // Skip components whose FD stencil straddles a kink.
        for (j, l) in a.limits.iter().enumerate() {
            let o = 6 + 3 * j;
            let p = l.project([h[o], h[o + 1], h[o + 2]]);
            let near = (0..3)
                .any(|k| (p[k] - l.lower[k]).abs() < 1e-4 || (p[k] - l.upper[k]).abs() < 1e-4);
            violated += (0..3)
                .filter(|&k| p[k] < l.lower[k] || p[k] > l.upper[k])
                .count();
            if near {
                continue;
            }
            for c in 0..3 {
                assert!(
                    (g[o + c] as f64 - fd[o + c]).abs() < 1e-5,
                    "joint {j} comp {c}: {} vs {}",
                    g[o + c],
                    fd[o + c]
                );
            }
        }
        assert_eq!(&g[..6], &[0.0; 6]);
    }
    assert!(violated > 10, "{violated} violated components tested");
    // Inside the limits: zero energy and gradient.
    let mut h = [0.0f32; POSE_DIM];
    h[6..].copy_from_slice(&a.prior.mean);
    assert_eq!(limit_energy_grad(a, &h), (0.0, [0.0; POSE_DIM]));
}

#[test]
fn benchmarks_run() {
    let a = right();
    assert!(bench_vjp(a, 3).is_finite());
    assert!(bench_vjp_sparse(a, 3).is_finite());
    assert!(bench_vjp(a, 0).is_nan());
    let mut broken = a.clone();
    broken.weights.pop();
    assert!(bench_vjp(&broken, 2).is_nan());
}

/// Timings (not run by default; use a release build):
/// `cargo test --release --lib hand::grad::tests::bench_report -- --ignored --nocapture`.
#[test]
#[ignore]
fn bench_report() {
    let a = right();
    let full: Vec<f64> = (0..5).map(|_| bench_vjp(a, 2000)).collect();
    let sparse: Vec<f64> = (0..5).map(|_| bench_vjp_sparse(a, 20000)).collect();
    eprintln!(
        "forward+backward, all {} vertices + 16 joints: median {:.2} µs (runs {:?})",
        a.vertices.len(),
        median_of(full.clone()) * 1e6,
        full.iter()
            .map(|x| (x * 1e8).round() / 100.0)
            .collect::<Vec<_>>()
    );
    eprintln!(
        "sparse step, {} contact vertices + {} keypoints + 16 joints: median {:.2} µs (runs {:?})",
        a.contact_vertices.len(),
        a.keypoints.len(),
        median_of(sparse.clone()) * 1e6,
        sparse
            .iter()
            .map(|x| (x * 1e8).round() / 100.0)
            .collect::<Vec<_>>()
    );
    // Baseline for the choice of hand-written reverse mode: one burn autodiff (flex) step of a
    // 4-op graph on a 1×3 tensor (matmul, mul, add, sum) + backward + reading the gradient.
    use burn::tensor::Tensor;
    let device = burn::tensor::Device::flex();
    let m = Tensor::<2>::from_floats([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], &device)
        .autodiff();
    let mut times = Vec::new();
    for _ in 0..2000 {
        let t0 = std::time::Instant::now();
        let x = Tensor::<2>::from_floats([[0.1, 0.2, 0.3]], &device)
            .autodiff()
            .require_grad();
        let y = x
            .clone()
            .matmul(m.clone())
            .mul_scalar(2.0)
            .add_scalar(1.0)
            .sum();
        let g = y.backward();
        let gx = x.grad(&g).map(|t| t.into_data());
        std::hint::black_box(gx);
        times.push(t0.elapsed().as_secs_f64());
    }
    let burn_step = median_of(times);
    eprintln!(
        "burn autodiff (flex), 4-op graph + backward: median {:.2} µs = {:.2} µs per op",
        burn_step * 1e6,
        burn_step * 1e6 / 4.0
    );
}
