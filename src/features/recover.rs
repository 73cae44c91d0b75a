//! `recover_from_ric`: HumanML3D features → joint positions (MDM `recover_root_rot_pos` +
//! `recover_from_ric`), the exact inverse of the position part of
//! [`crate::features::to_features`].
//!
//! For feature frames `t = 0..T'` (`(T', 263)` in, `(T', 22, 3)` out):
//! - half-angle `θ_t = Σ_{k<t} ω_k` (`ω` = column 0), root rotation `r_t = (cos θ_t, 0, sin θ_t, 0)`
//!   (w, x, y, z), i.e. a rotation by `2θ_t` about +y, world → facing frame;
//! - root xz `x_t = Σ_{k<t} r_{k+1}⁻¹·(v_k.x, 0, v_k.z)` (`v` = columns 1..3), root y = column 3;
//! - joint `j ≥ 1`: `r_t⁻¹·ric_t[j] + (x_t.x, 0, x_t.z)` (ric y is the absolute height).
//!
//! Only columns `0..67` are read (root + ric); rot6d, local velocities and contacts are ignored.
//! The output is in the canonical frame of the features (see
//! [`crate::features::Canonical::to_world`] to go back to the input frame).
//!
//! Tensor port: `θ = cumsum(shift(ω))`, `x = cumsum(shift(rotate(qinv(r), v)))` along time, then
//! one broadcast rotation of the `(T', 21, 3)` ric block — all differentiable.

use glam::{Quat, Vec3};

use super::{FEATURE_DIM, NUM_JOINTS, RIC, ROOT_LIN_VEL, ROOT_ROT_VEL, ROOT_Y};

/// Features `(frames, 263)` row-major → joints `(T', 22, 3)` row-major, `T' = frames`.
///
/// Never panics: if `features` holds fewer than `frames × 263` values, only the complete frames
/// present are recovered (`T' = min(frames, features.len() / 263)`); extra values are ignored.
pub fn recover_from_ric(features: &[f32], frames: usize) -> Vec<Vec3> {
    let n = frames.min(features.len() / FEATURE_DIM);
    let row = |t: usize| &features[t * FEATURE_DIM..(t + 1) * FEATURE_DIM];

    let mut out = Vec::with_capacity(n * NUM_JOINTS);
    let mut theta = 0.0f32;
    let mut root_x = 0.0f32;
    let mut root_z = 0.0f32;
    for t in 0..n {
        let f = row(t);
        if t > 0 {
            let prev = row(t - 1);
            theta += prev[ROOT_ROT_VEL.start];
        }
        let r_inv = yaw_quat(theta).inverse();
        if t > 0 {
            let prev = row(t - 1);
            let v = Vec3::new(prev[ROOT_LIN_VEL.start], 0.0, prev[ROOT_LIN_VEL.start + 1]);
            let d = r_inv * v;
            root_x += d.x;
            root_z += d.z;
        }
        out.push(Vec3::new(root_x, f[ROOT_Y.start], root_z));
        for j in 1..NUM_JOINTS {
            let o = RIC.start + (j - 1) * 3;
            let q = Vec3::new(f[o], f[o + 1], f[o + 2]);
            let p = r_inv * q;
            out.push(Vec3::new(p.x + root_x, p.y, p.z + root_z));
        }
    }
    out
}

/// Quaternion of the root rotation for the half-angle `a`: `(w, x, y, z) = (cos a, 0, sin a, 0)`,
/// a rotation by `2a` about +y (the HumanML3D `recover_root_rot_pos` convention).
pub(crate) fn yaw_quat(half_angle: f32) -> Quat {
    let (s, c) = half_angle.sin_cos();
    Quat::from_xyzw(0.0, s, 0.0, c)
}
