//! Differentiable `recover_from_ric` (features → joints) for the Stage 2 losses:
//!
//! - [`recover_from_ric_tensor`]: the burn version over `[B, T, 263] → [B, T, 22, 3]`, built from
//!   tensor ops only (cumsum, sin/cos, slices), so autodiff gives dL/dfeatures;
//! - [`recover_from_ric_vjp`]: its hand-written vector–Jacobian product on plain `f32` (joint
//!   cotangent → feature cotangent), for the fast DNO path ([`crate::model::FastChain`]).
//!
//! Both follow [`super::recover_from_ric`] (see its docs for the formulas): with
//! `θ_t = Σ_{k<t} ω_k`, `c_t = cos 2θ_t`, `s_t = sin 2θ_t` and the inverse root rotation
//! `R_t(x, z) = (c_t x − s_t z, s_t x + c_t z)` (y unchanged),
//! `root_t = Σ_{k=1..t} R_k v_{k−1}` and joint `j ≥ 1` is `R_t ric_t[j] + root_t` (xz), `ric_y`.
//! Only feature columns `0..67` receive gradient.

use burn::tensor::Tensor;
use glam::Vec3;

use super::{FEATURE_DIM, NUM_JOINTS, RIC, ROOT_LIN_VEL, ROOT_ROT_VEL, ROOT_Y};

/// Joints `[B, T, 22, 3]` from features `[B, T, 263]` (the tensor form of
/// [`super::recover_from_ric`]; differentiable on an autodiff device).
///
/// # Panics
/// If the last dimension is not 263 or `T = 0`.
pub fn recover_from_ric_tensor(features: Tensor<3>) -> Tensor<4> {
    let [b, t, f] = features.dims();
    assert_eq!(f, FEATURE_DIM, "feature size");
    assert!(t >= 1, "at least one frame");
    let device = features.device();
    let col = |i: usize| features.clone().narrow(2, i, 1); // [B, T, 1]
    // θ_t = Σ_{k<t} ω_k: the inclusive cumsum of ω shifted one frame down.
    let omega = col(ROOT_ROT_VEL.start);
    let shifted = |x: Tensor<3>| {
        Tensor::cat(
            vec![Tensor::zeros([b, 1, 1], &device), x.narrow(1, 0, t - 1)],
            1,
        )
    };
    let theta = shifted(omega).cumsum(1).mul_scalar(2.0);
    let (c, s) = (theta.clone().cos(), theta.sin()); // [B, T, 1]
    // root_t = Σ_{k=1..t} R_k v_{k−1}.
    let vx = shifted(col(ROOT_LIN_VEL.start));
    let vz = shifted(col(ROOT_LIN_VEL.start + 1));
    let root_x = (c.clone() * vx.clone() - s.clone() * vz.clone()).cumsum(1);
    let root_z = (s.clone() * vx + c.clone() * vz).cumsum(1);
    let root_y = col(ROOT_Y.start);
    // Joints 1..21: R_t ric + root (xz).
    let ric = features
        .clone()
        .narrow(2, RIC.start, RIC.len())
        .reshape([b, t, NUM_JOINTS - 1, 3]);
    let axis = |i: usize| ric.clone().narrow(3, i, 1).reshape([b, t, NUM_JOINTS - 1]);
    let (rx, ry, rz) = (axis(0), axis(1), axis(2));
    let jx = c.clone() * rx.clone() - s.clone() * rz.clone() + root_x.clone();
    let jz = s * rx + c * rz + root_z.clone();
    let x = Tensor::cat(vec![root_x, jx], 2); // [B, T, 22]
    let y = Tensor::cat(vec![root_y, ry], 2);
    let z = Tensor::cat(vec![root_z, jz], 2);
    Tensor::stack::<4>(vec![x, y, z], 3)
}

/// The feature cotangent `[frames, 263]` (row-major, written into `d_features`) of
/// [`super::recover_from_ric`] at `features` `[frames, 263]`, given the joint cotangent
/// `d_joints` `[frames, 22]` (dL/dp per joint). Columns outside `0..67` get 0.
///
/// # Panics
/// If `features`, `d_joints` or `d_features` is shorter than `frames` frames.
pub fn recover_from_ric_vjp(
    features: &[f32],
    frames: usize,
    d_joints: &[Vec3],
    d_features: &mut [f32],
) {
    let n = frames;
    assert!(features.len() >= n * FEATURE_DIM, "features too short");
    assert!(
        d_joints.len() >= n * NUM_JOINTS,
        "joint cotangent too short"
    );
    assert!(
        d_features.len() >= n * FEATURE_DIM,
        "feature cotangent too short"
    );
    let d_features = &mut d_features[..n * FEATURE_DIM];
    d_features.fill(0.0);
    let row = |t: usize| &features[t * FEATURE_DIM..(t + 1) * FEATURE_DIM];
    // Forward quantities: the doubled angle per frame (accumulated as the plain version does).
    let mut angle = Vec::with_capacity(n);
    let mut theta = 0.0f32;
    for t in 0..n {
        if t > 0 {
            theta += row(t - 1)[ROOT_ROT_VEL.start];
        }
        angle.push(2.0 * theta);
    }
    // Backward, last frame first: `acc` = Σ_{t' ≥ t} (cotangent on root_t'), `dphi_acc` =
    // Σ_{t' > t} dL/dθ_t'.
    let mut acc = (0.0f32, 0.0f32);
    let mut dtheta_after = 0.0f32;
    for t in (0..n).rev() {
        let (s, c) = angle[t].sin_cos();
        let f = row(t);
        let g = &d_joints[t * NUM_JOINTS..(t + 1) * NUM_JOINTS];
        let out = &mut d_features[t * FEATURE_DIM..(t + 1) * FEATURE_DIM];
        let mut root = (g[0].x, g[0].z);
        out[ROOT_Y.start] = g[0].y;
        let mut dphi = 0.0f32;
        for (j, &gj) in g.iter().enumerate().skip(1) {
            let o = RIC.start + (j - 1) * 3;
            let (x, z) = (f[o], f[o + 2]);
            out[o] = c * gj.x + s * gj.z;
            out[o + 1] = gj.y;
            out[o + 2] = -s * gj.x + c * gj.z;
            dphi += gj.x * (-s * x - c * z) + gj.z * (c * x - s * z);
            root.0 += gj.x;
            root.1 += gj.z;
        }
        acc.0 += root.0;
        acc.1 += root.1;
        if t > 0 {
            // d_t = R_t v_{t−1} feeds every root_{t' ≥ t}.
            let prev = row(t - 1);
            let (vx, vz) = (prev[ROOT_LIN_VEL.start], prev[ROOT_LIN_VEL.start + 1]);
            let d_prev = &mut d_features[(t - 1) * FEATURE_DIM..t * FEATURE_DIM];
            d_prev[ROOT_LIN_VEL.start] = c * acc.0 + s * acc.1;
            d_prev[ROOT_LIN_VEL.start + 1] = -s * acc.0 + c * acc.1;
            dphi += acc.0 * (-s * vx - c * vz) + acc.1 * (c * vx - s * vz);
        }
        // ω_t feeds θ_{t'} for every t' > t.
        d_features[t * FEATURE_DIM + ROOT_ROT_VEL.start] = dtheta_after;
        dtheta_after += 2.0 * dphi;
    }
}
