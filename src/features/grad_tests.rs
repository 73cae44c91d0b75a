//! Tests of the differentiable `recover_from_ric`: the burn version against the plain one on
//! real clips, its autodiff gradient against central finite differences, and the hand-written
//! VJP against the burn gradient.

use std::path::PathBuf;

use burn::tensor::{Device, Tensor, TensorData};
use glam::Vec3;

use super::recover_grad::{recover_from_ric_tensor, recover_from_ric_vjp};
use super::*;

/// Features of the first `frames` frames of two committed clips.
fn clip_features(frames: usize) -> Vec<Vec<f32>> {
    [
        "assets/cmu/train-walking-walking_3.npy",
        "assets/clips/131_01.npy",
    ]
    .iter()
    .map(|p| {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p);
        let (_, data) = crate::io::npy::read_npy_f32(&path).expect("clip reads");
        let joints: Vec<Vec3> = data.chunks_exact(3).map(Vec3::from_slice).collect();
        let f = to_features(&joints, 30.0).expect("features");
        assert!(f.frames >= frames, "{p}: {} frames", f.frames);
        f.data[..frames * FEATURE_DIM].to_vec()
    })
    .collect()
}

fn batch(features: &[Vec<f32>], frames: usize, device: &Device) -> Tensor<3> {
    let flat: Vec<f32> = features.concat();
    Tensor::from_data(
        TensorData::new(flat, [features.len(), frames, FEATURE_DIM]),
        device,
    )
}

/// A fixed joint-space weight `[frames, 22]` for L = Σ w · p.
fn weights(frames: usize, seed: f32) -> Vec<Vec3> {
    (0..frames * NUM_JOINTS)
        .map(|i| {
            let a = i as f32 * 0.37 + seed;
            Vec3::new(a.sin(), (1.3 * a).cos(), (0.7 * a + 1.0).sin())
        })
        .collect()
}

fn flat(w: &[Vec3]) -> Vec<f32> {
    w.iter().flat_map(|v| v.to_array()).collect()
}

#[test]
fn tensor_recover_matches_the_plain_version_on_clips() {
    let frames = 90;
    let feats = clip_features(frames);
    let joints = recover_from_ric_tensor(batch(&feats, frames, &Device::flex()));
    assert_eq!(joints.dims(), [2, frames, NUM_JOINTS, 3]);
    let got = joints.into_data().try_into_vec::<f32>().unwrap();
    let mut worst = 0.0f32;
    for (b, f) in feats.iter().enumerate() {
        let want = recover_from_ric(f, frames);
        let off = b * frames * NUM_JOINTS * 3;
        for (i, p) in want.iter().enumerate() {
            let q = Vec3::from_slice(&got[off + 3 * i..off + 3 * i + 3]);
            worst = worst.max((q - *p).length());
        }
    }
    // The clips walk several metres: f32 cumsum vs sequential sums and cos 2θ vs the quaternion
    // product differ only by rounding.
    assert!(worst < 1e-5, "max joint difference {worst} m");
}

#[test]
fn tensor_recover_gradient_matches_finite_differences() {
    let frames = 12;
    let feats = vec![clip_features(frames).remove(0)];
    let w = weights(frames, 0.5);
    let device = Device::flex().autodiff();
    let x = batch(&feats, frames, &device).require_grad();
    let wt = Tensor::<4>::from_data(
        TensorData::new(flat(&w), [1, frames, NUM_JOINTS, 3]),
        &device,
    );
    let loss = (recover_from_ric_tensor(x.clone()) * wt).sum();
    let grads = loss.backward();
    let grad = x
        .grad(&grads)
        .expect("dL/dfeatures")
        .into_data()
        .try_into_vec::<f32>()
        .unwrap();
    let loss_at = |f: &[f32]| -> f64 {
        recover_from_ric(f, frames)
            .iter()
            .zip(&w)
            .map(|(p, q)| p.as_dvec3().dot(q.as_dvec3()))
            .sum()
    };
    let h = 1e-3f32;
    let idx = |t: usize, c: usize| t * FEATURE_DIM + c;
    for i in [
        idx(0, 0),
        idx(3, 0),
        idx(10, 0),
        idx(2, 1),
        idx(7, 2),
        idx(5, 3),
        idx(4, RIC.start + 7),
        idx(9, RIC.start + 62),
        idx(11, RIC.start),
    ] {
        let (mut p, mut m) = (feats[0].clone(), feats[0].clone());
        p[i] += h;
        m[i] -= h;
        let fd = (loss_at(&p) - loss_at(&m)) / (2.0 * h as f64);
        let ad = grad[i] as f64;
        eprintln!("feature {i}: autodiff {ad}, finite difference {fd}");
        assert!(ad.abs() > 1e-2, "feature {i}: a non-trivial gradient");
        assert!(
            (fd - ad).abs() < 2e-3 * fd.abs().max(1.0),
            "feature {i}: autodiff {ad}, finite difference {fd}"
        );
    }
    // Columns past ric (rot6d, velocities, contacts) do not enter.
    for t in 0..frames {
        assert!(
            grad[idx(t, RIC.end)..idx(t, FEATURE_DIM)]
                .iter()
                .all(|g| *g == 0.0)
        );
    }
}

#[test]
fn hand_vjp_matches_the_burn_gradient() {
    let frames = 60;
    let feats = clip_features(frames);
    let device = Device::flex().autodiff();
    for (b, f) in feats.iter().enumerate() {
        let w = weights(frames, b as f32);
        let x = batch(std::slice::from_ref(f), frames, &device).require_grad();
        let wt = Tensor::<4>::from_data(
            TensorData::new(flat(&w), [1, frames, NUM_JOINTS, 3]),
            &device,
        );
        let grads = (recover_from_ric_tensor(x.clone()) * wt).sum().backward();
        let want = x
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        let mut got = vec![f32::NAN; frames * FEATURE_DIM];
        recover_from_ric_vjp(f, frames, &w, &mut got);
        let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        for (i, (a, e)) in got.iter().zip(&want).enumerate() {
            assert!(
                (a - e).abs() <= 1e-5 * scale.max(1.0),
                "clip {b}, feature {i} (frame {}, column {}): hand {a}, burn {e}",
                i / FEATURE_DIM,
                i % FEATURE_DIM
            );
        }
    }
}
