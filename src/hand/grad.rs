//! Differentiable hand kinematics: hand-written reverse mode (vector–Jacobian products) of the
//! forward kinematics and linear-blend skinning of [`super::kinematics`], plus the gradients of
//! the pose prior and of the joint-limit penalty.
//!
//! Why hand-written rather than burn autodiff: the grasp optimiser runs ≥ 64 candidates ×
//! 6000 steps in 30 s on 2 cores, i.e. ≈ 40 µs per candidate-step for *everything*. The model
//! is tiny (16 joints, ~1600 vertices, ~3200 skin weights), so a tensor framework's per-op
//! overhead dominates: burn autodiff (flex) measured ≈ 2.5 µs per op (a 4-op graph + backward on
//! a 1×3 tensor: ≈ 10 µs, release), and one candidate's kinematics is ≥ 50 ops even when
//! batched over joints. The closed-form VJP here costs ≈ 2.4 µs per candidate-step for the 80
//! contact vertices, 28 keypoints and 16 joints and ≈ 22 µs for the full mesh (release; 3.2 and
//! 31 µs in the opt-level-1 test profile), see [`bench_vjp`] / [`bench_vjp_sparse`] and the
//! ignored test `bench_report`. The sparse path is allocation-free and trivially parallel over
//! candidates.
//!
//! # Math
//! With `A_j = A_p R(θ_j)`, `D_j = D_p + (A_p − I)(J_j − J_p)`, `A_0 = R(h[0..3])`,
//! `D_0 = h[3..6] + (A_0 − I) J_0`, every output is a point `x = p + Σ_j w_j (D_j + (A_j − I)
//! (p − J_j))` (vertices: skin weights; joints, tips and keypoints: one rigid joint). The
//! backward pass accumulates `∂L/∂D_j = Σ w g` and `∂L/∂A_j = Σ w g (p − J_j)ᵀ`, walks the tree
//! leaves-first (`∂L/∂A_p += ∂L/∂A_j R_jᵀ + ∂L/∂D_j (J_j − J_p)ᵀ`, `∂L/∂R_j = A_pᵀ ∂L/∂A_j`)
//! and maps each `∂L/∂R` to the rotation vector by differentiating Rodrigues' formula
//! `R = I + a K + b K²` (`K = [θ]×`, `a = sin t / t`, `b = (1 − cos t) / t²`):
//! `∂R/∂θ_k = a E_k + b (E_k K + K E_k) + θ_k (c K + d K²)` with `c = a'/t`, `d = b'/t`
//! (`E_k = [e_k]×`). The coefficients are evaluated in f64, with Taylor series below
//! `t = 0.1` (exact at `θ = 0`); the rest of the pass is f32.

use std::hint::black_box;
use std::time::Instant;

use glam::{DMat3, DVec3, Mat3, Quat, Vec3};

use super::kinematics::{POSE_DIM, PosedHand, TIP_JOINTS};
use super::{HandAsset, HandError, NUM_FINGER_JOINTS, NUM_JOINTS};

/// Everything the backward pass needs from a forward pass (≈ 2.4 KB inline, no heap: cheap to
/// keep one per candidate).
#[derive(Debug, Clone)]
pub struct Tape {
    h: [f32; POSE_DIM],
    /// Rest joint positions `J_j`.
    rest: [Vec3; NUM_JOINTS],
    /// Global rotations `A_j`.
    global: [Mat3; NUM_JOINTS],
    /// `A_j − I` (kept to reproduce [`forward`](super::kinematics::forward) bit for bit).
    global_minus_i: [Mat3; NUM_JOINTS],
    /// Local rotations `R(θ_j)` (`R_0 = A_0`).
    local: [Mat3; NUM_JOINTS],
    /// Displacements `D_j = P_j − J_j`.
    disp: [Vec3; NUM_JOINTS],
    /// Parents (the wrist's entry is unused).
    parents: [usize; NUM_JOINTS],
}

fn v3(p: [f32; 3]) -> Vec3 {
    Vec3::from_array(p)
}

/// The same rotation as `kinematics` (glam quaternion → matrix).
fn rot(r: &[f32]) -> Mat3 {
    Mat3::from_quat(Quat::from_scaled_axis(Vec3::new(r[0], r[1], r[2])))
}

fn pose_offset(j: usize) -> usize {
    if j == 0 { 0 } else { 6 + 3 * (j - 1) }
}

impl Tape {
    /// Records the joint transforms of pose `h` (no skinning: evaluate only the outputs you
    /// need with [`Tape::vertex`], [`Tape::keypoint`], …). Errors on non-finite poses and
    /// inconsistent assets, like [`forward`](super::kinematics::forward).
    pub fn new(asset: &HandAsset, h: &[f32; POSE_DIM]) -> Result<Tape, HandError> {
        if let Some(i) = h.iter().position(|x| !x.is_finite()) {
            return Err(HandError::Pose(format!("component {i} is not finite")));
        }
        // Only the O(1) structure is checked here (per-vertex data is bounds-checked where
        // used), so that a sparse step does not pay for validating every skin weight.
        let structural = asset.joints.len() == NUM_JOINTS
            && asset.parents.len() == NUM_JOINTS
            && (1..NUM_JOINTS).all(|j| matches!(asset.parents[j], Some(p) if p < j));
        if !structural {
            return Err(HandError::Pose(
                "hand asset is inconsistent (run `HandAsset::validate`)".into(),
            ));
        }
        let mut tape = Tape {
            h: *h,
            rest: std::array::from_fn(|j| v3(asset.joints[j])),
            global: [Mat3::IDENTITY; NUM_JOINTS],
            global_minus_i: [Mat3::ZERO; NUM_JOINTS],
            local: [Mat3::IDENTITY; NUM_JOINTS],
            disp: [Vec3::ZERO; NUM_JOINTS],
            parents: std::array::from_fn(|j| asset.parents[j].unwrap_or(0)),
        };
        // The same operations as `kinematics::joint_transforms`, so the results are identical.
        let rest = tape.rest;
        tape.local[0] = rot(&h[0..3]);
        tape.global[0] = tape.local[0];
        tape.disp[0] = Vec3::new(h[3], h[4], h[5]) + (tape.global[0] - Mat3::IDENTITY) * rest[0];
        for j in 1..NUM_JOINTS {
            let p = tape.parents[j];
            let o = pose_offset(j);
            tape.local[j] = rot(&h[o..o + 3]);
            tape.global[j] = tape.global[p] * tape.local[j];
            tape.disp[j] = tape.disp[p] + (tape.global[p] - Mat3::IDENTITY) * (rest[j] - rest[p]);
        }
        for j in 0..NUM_JOINTS {
            tape.global_minus_i[j] = tape.global[j] - Mat3::IDENTITY;
        }
        Ok(tape)
    }

    /// The recorded pose.
    pub fn pose(&self) -> &[f32; POSE_DIM] {
        &self.h
    }

    /// Global joint rotations `A_j`.
    pub fn rotations(&self) -> &[Mat3; NUM_JOINTS] {
        &self.global
    }

    /// Posed joint positions.
    pub fn joints(&self) -> [Vec3; NUM_JOINTS] {
        std::array::from_fn(|j| self.rest[j] + self.disp[j])
    }

    /// A point rigidly attached to joint `j` (rest position `p`), posed.
    pub fn rigid(&self, j: usize, p: Vec3) -> Option<Vec3> {
        (j < NUM_JOINTS).then(|| p + self.disp[j] + self.global_minus_i[j] * (p - self.rest[j]))
    }

    /// Skinned vertex `i` (bit-identical to [`forward`](super::kinematics::forward)'s), `None` when out of range.
    pub fn vertex(&self, asset: &HandAsset, i: usize) -> Option<Vec3> {
        let v = v3(*asset.vertices.get(i)?);
        let mut delta = Vec3::ZERO;
        for &(j, x) in asset.weights.get(i)? {
            let j = j as usize;
            if j >= NUM_JOINTS {
                return None;
            }
            delta += x * (self.disp[j] + self.global_minus_i[j] * (v - self.rest[j]));
        }
        Some(v + delta)
    }

    /// Posed keypoint centre `k`.
    pub fn keypoint(&self, asset: &HandAsset, k: usize) -> Option<Vec3> {
        let kp = asset.keypoints.get(k)?;
        self.rigid(kp.joint, v3(kp.position))
    }

    /// Posed fingertip `t` (index, middle, pinky, ring, thumb).
    pub fn tip(&self, asset: &HandAsset, t: usize) -> Option<Vec3> {
        self.rigid(*TIP_JOINTS.get(t)?, v3(*asset.tips.get(t)?))
    }
}

/// Forward kinematics with a tape: the outputs equal [`forward`](super::kinematics::forward)'s exactly (same operations,
/// checked bit for bit by the tests), with the same errors for bad poses and assets.
pub fn forward_with_tape(
    asset: &HandAsset,
    h: &[f32; POSE_DIM],
) -> Result<(PosedHand, Tape), HandError> {
    let tape = Tape::new(asset, h)?;
    let inconsistent =
        || HandError::Pose("hand asset is inconsistent (run `HandAsset::validate`)".into());
    if asset.weights.len() != asset.vertices.len() || asset.tips.len() != TIP_JOINTS.len() {
        return Err(inconsistent());
    }
    let vertices = (0..asset.vertices.len())
        .map(|i| tape.vertex(asset, i))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(inconsistent)?;
    let keypoints = (0..asset.keypoints.len())
        .map(|k| tape.keypoint(asset, k))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(inconsistent)?;
    let tips = (0..TIP_JOINTS.len())
        .map(|t| tape.tip(asset, t))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(inconsistent)?;
    let posed = PosedHand {
        rotations: tape.global.to_vec(),
        joints: tape.joints().to_vec(),
        tips,
        vertices,
        keypoints,
    };
    Ok((posed, tape))
}

/// Cotangents `∂L/∂output` of every output kind. Empty slices mean zero; non-empty dense
/// slices must have the output's full length.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cotangents<'a> {
    /// Dense `∂L/∂v_i` (empty or one per vertex).
    pub vertices: &'a [Vec3],
    /// Sparse `(vertex index, ∂L/∂v)` pairs (repeated indices add up).
    pub sparse_vertices: &'a [(u32, Vec3)],
    /// `∂L/∂P_j` (empty or 16).
    pub joints: &'a [Vec3],
    /// `∂L/∂tip` (empty or 5).
    pub tips: &'a [Vec3],
    /// `∂L/∂keypoint` (empty or one per keypoint).
    pub keypoints: &'a [Vec3],
}

/// Per-joint accumulators: `s_j = Σ w g`, `m_j = Σ w g pᵀ` (columns).
struct Acc {
    s: [Vec3; NUM_JOINTS],
    m: [Mat3; NUM_JOINTS],
}

impl Acc {
    fn new() -> Acc {
        Acc {
            s: [Vec3::ZERO; NUM_JOINTS],
            m: [Mat3::ZERO; NUM_JOINTS],
        }
    }

    #[inline(always)]
    fn add(&mut self, j: usize, wg: Vec3, p: Vec3) {
        if let (Some(s), Some(m)) = (self.s.get_mut(j), self.m.get_mut(j)) {
            *s += wg;
            m.x_axis += wg * p.x;
            m.y_axis += wg * p.y;
            m.z_axis += wg * p.z;
        }
    }

    fn add_vertex(&mut self, asset: &HandAsset, i: usize, g: Vec3) -> Result<(), HandError> {
        let (Some(v), Some(w)) = (asset.vertices.get(i), asset.weights.get(i)) else {
            return Err(HandError::Pose(format!(
                "vertex index {i} out of range ({} vertices)",
                asset.vertices.len().min(asset.weights.len())
            )));
        };
        let v = v3(*v);
        for &(j, x) in w {
            self.add(j as usize, x * g, v);
        }
        Ok(())
    }
}

fn outer(a: Vec3, b: Vec3) -> Mat3 {
    Mat3::from_cols(a * b.x, a * b.y, a * b.z)
}

fn check_len(what: &str, got: usize, want: usize) -> Result<(), HandError> {
    if got != 0 && got != want {
        return Err(HandError::Pose(format!(
            "{what} cotangent has {got} entries, expected {want} (or none)"
        )));
    }
    Ok(())
}

/// The general VJP: `∂L/∂h` for the given output cotangents.
pub fn backward_all(
    asset: &HandAsset,
    tape: &Tape,
    ct: &Cotangents,
) -> Result<[f32; POSE_DIM], HandError> {
    check_len("vertex", ct.vertices.len(), asset.vertices.len())?;
    check_len("joint", ct.joints.len(), NUM_JOINTS)?;
    check_len("tip", ct.tips.len(), TIP_JOINTS.len())?;
    check_len("keypoint", ct.keypoints.len(), asset.keypoints.len())?;
    let mut acc = Acc::new();
    if !ct.vertices.is_empty() {
        if asset.weights.len() != asset.vertices.len() {
            return Err(HandError::Pose("asset weights/vertices mismatch".into()));
        }
        for ((v, w), &g) in asset.vertices.iter().zip(&asset.weights).zip(ct.vertices) {
            let v = v3(*v);
            for &(j, x) in w {
                acc.add(j as usize, x * g, v);
            }
        }
    }
    for &(i, g) in ct.sparse_vertices {
        acc.add_vertex(asset, i as usize, g)?;
    }
    for (j, &g) in ct.joints.iter().enumerate() {
        acc.add(j, g, tape.rest[j]);
    }
    for ((t, &j), &g) in asset.tips.iter().zip(&TIP_JOINTS).zip(ct.tips) {
        acc.add(j, g, v3(*t));
    }
    for (k, &g) in asset.keypoints.iter().zip(ct.keypoints) {
        acc.add(k.joint, g, v3(k.position));
    }
    Ok(propagate(tape, &acc))
}

/// Tree backward + rotation-vector VJPs.
fn propagate(tape: &Tape, acc: &Acc) -> [f32; POSE_DIM] {
    // ∂L/∂A_j = Σ w g (p − J_j)ᵀ = m_j − s_j J_jᵀ, ∂L/∂D_j = s_j.
    let mut ga: [Mat3; NUM_JOINTS] =
        std::array::from_fn(|j| acc.m[j] - outer(acc.s[j], tape.rest[j]));
    let mut gd = acc.s;
    let mut out = [0.0f32; POSE_DIM];
    for j in (1..NUM_JOINTS).rev() {
        let p = tape.parents[j].min(j - 1);
        let (gaj, gdj) = (ga[j], gd[j]);
        gd[p] += gdj;
        ga[p] += gaj * tape.local[j].transpose() + outer(gdj, tape.rest[j] - tape.rest[p]);
        let gr = tape.global[p].transpose() * gaj;
        let o = pose_offset(j);
        let g = rotation_vjp([tape.h[o], tape.h[o + 1], tape.h[o + 2]], gr);
        out[o..o + 3].copy_from_slice(&g);
    }
    ga[0] += outer(gd[0], tape.rest[0]);
    let g = rotation_vjp([tape.h[0], tape.h[1], tape.h[2]], ga[0]);
    out[0..3].copy_from_slice(&g);
    out[3..6].copy_from_slice(&gd[0].to_array());
    out
}

/// `∂L/∂h` of `L(vertices, joints)` given dense `∂L/∂v` (empty or one per vertex) and `∂L/∂P_j`
/// (empty or 16).
pub fn backward(
    asset: &HandAsset,
    tape: &Tape,
    d_vertices: &[Vec3],
    d_joints: &[Vec3],
) -> Result<[f32; POSE_DIM], HandError> {
    backward_all(
        asset,
        tape,
        &Cotangents {
            vertices: d_vertices,
            joints: d_joints,
            ..Cotangents::default()
        },
    )
}

/// Like [`backward`] for a subset of vertices: `(vertex index, ∂L/∂v)` pairs. Out-of-range
/// indices are errors.
pub fn backward_sparse(
    asset: &HandAsset,
    tape: &Tape,
    d_vertices: &[(u32, Vec3)],
    d_joints: &[Vec3],
) -> Result<[f32; POSE_DIM], HandError> {
    backward_all(
        asset,
        tape,
        &Cotangents {
            sparse_vertices: d_vertices,
            joints: d_joints,
            ..Cotangents::default()
        },
    )
}

fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}

/// `w` with `⟨M, [u]×⟩ = u · w`.
fn vee(m: DMat3) -> DVec3 {
    DVec3::new(
        m.y_axis.z - m.z_axis.y,
        m.z_axis.x - m.x_axis.z,
        m.x_axis.y - m.y_axis.x,
    )
}

fn frob(a: DMat3, b: DMat3) -> f64 {
    a.x_axis.dot(b.x_axis) + a.y_axis.dot(b.y_axis) + a.z_axis.dot(b.z_axis)
}

/// Rodrigues coefficients `a = sin t/t`, `b = (1−cos t)/t²`, `c = a'/t`, `d = b'/t` of `t² = t2`.
fn rodrigues_coeffs(t2: f64) -> (f64, f64, f64, f64) {
    if t2 < 0.01 {
        let t4 = t2 * t2;
        let t6 = t4 * t2;
        (
            1.0 - t2 / 6.0 + t4 / 120.0 - t6 / 5040.0,
            0.5 - t2 / 24.0 + t4 / 720.0 - t6 / 40320.0,
            -1.0 / 3.0 + t2 / 30.0 - t4 / 840.0 + t6 / 45360.0,
            -1.0 / 12.0 + t2 / 180.0 - t4 / 6720.0 + t6 / 453600.0,
        )
    } else {
        let t = t2.sqrt();
        let (s, c) = t.sin_cos();
        (
            s / t,
            (1.0 - c) / t2,
            (t * c - s) / (t2 * t),
            (t * s - 2.0 * (1.0 - c)) / (t2 * t2),
        )
    }
}

/// VJP of the rotation-vector → matrix map: `∂L/∂θ` from `G = ∂L/∂R(θ)` (exact, including
/// `θ = 0`; f64 internally). Non-finite inputs give non-finite outputs, never a panic.
pub fn rotation_vjp(theta: [f32; 3], g: Mat3) -> [f32; 3] {
    let r = DVec3::new(theta[0] as f64, theta[1] as f64, theta[2] as f64);
    let g = g.as_dmat3();
    let (a, b, c, d) = rodrigues_coeffs(r.length_squared());
    let k = skew(r);
    let w1 = vee(g);
    let w2 = -vee(g * k + k * g);
    let radial = c * frob(g, k) + d * frob(g, k * k);
    (a * w1 + b * w2 + r * radial).as_vec3().to_array()
}

/// `E_prior = ‖(θ−μ)/σ‖²` over the 45 finger components of `h` and its gradient (zero on the
/// wrist components). The energy equals [`super::PosePrior::energy`].
pub fn prior_energy_grad(asset: &HandAsset, h: &[f32; POSE_DIM]) -> (f32, [f32; POSE_DIM]) {
    let prior = &asset.prior;
    let e = prior.energy(&h[6..]);
    let mut g = [0.0f32; POSE_DIM];
    for ((gi, t), (m, s)) in g[6..]
        .iter_mut()
        .zip(&h[6..])
        .zip(prior.mean.iter().zip(&prior.std))
    {
        *gi = 2.0 * (t - m) / (s * s);
    }
    (e, g)
}

/// The joint-limit penalty `E_joints = Σ_j violation(θ_j)` ([`super::JointLimit::violation`]:
/// the L1 amounts of the projections `axes[k] · θ_j` outside `[lower[k], upper[k]]`) and its
/// (sub)gradient `Σ_k ±axes[k]` per violated component (0 inside and on the bounds). The energy
/// equals [`super::kinematics::limit_violation`].
pub fn limit_energy_grad(asset: &HandAsset, h: &[f32; POSE_DIM]) -> (f32, [f32; POSE_DIM]) {
    let mut e = 0.0f32;
    let mut g = [0.0f32; POSE_DIM];
    for (j, l) in asset.limits.iter().take(NUM_FINGER_JOINTS).enumerate() {
        let o = 6 + 3 * j;
        let theta = [h[o], h[o + 1], h[o + 2]];
        e += l.violation(theta);
        let p = l.project(theta);
        for (((pk, lo), hi), axis) in p.iter().zip(&l.lower).zip(&l.upper).zip(&l.axes) {
            let sign = if pk < lo {
                -1.0
            } else if pk > hi {
                1.0
            } else {
                continue;
            };
            for (gc, ac) in g[o..o + 3].iter_mut().zip(axis) {
                *gc += sign * ac;
            }
        }
    }
    (e, g)
}

/// Deterministic pseudo-random pose (±0.6 rad, ±0.1 m) and cotangents for the benchmarks.
fn bench_inputs(n: usize) -> ([f32; POSE_DIM], Vec<Vec3>) {
    let mut s = 0x9e37_79b9u32;
    let mut u = move || {
        s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (s >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
    };
    let mut h = [0.0f32; POSE_DIM];
    for (i, x) in h.iter_mut().enumerate() {
        *x = if (3..6).contains(&i) { 0.1 } else { 0.6 } * u();
    }
    let g = (0..n).map(|_| Vec3::new(u(), u(), u())).collect();
    (h, g)
}

fn median_of(xs: Vec<f64>) -> f64 {
    crate::stats::median(&xs).unwrap_or(f64::NAN)
}

/// Median seconds of one [`forward_with_tape`] (full skinning) + dense [`backward`] over all
/// vertices and joints, over `iters` timed repetitions. NaN if the asset is unusable or
/// `iters == 0`.
pub fn bench_vjp(asset: &HandAsset, iters: usize) -> f64 {
    let (h, gv) = bench_inputs(asset.vertices.len() + NUM_JOINTS);
    let (dv, dj) = gv.split_at(asset.vertices.len());
    let mut times = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t0 = Instant::now();
        let Ok((posed, tape)) = forward_with_tape(asset, black_box(&h)) else {
            return f64::NAN;
        };
        black_box(&posed);
        let Ok(g) = backward(asset, &tape, black_box(dv), black_box(dj)) else {
            return f64::NAN;
        };
        black_box(g);
        times.push(t0.elapsed().as_secs_f64());
    }
    median_of(times)
}

/// Median seconds of one sparse step as the grasp optimiser does it: [`Tape::new`], posing the
/// asset's contact vertices and keypoints, and [`backward_all`] for them (plus the joints).
/// NaN if the asset is unusable or `iters == 0`.
pub fn bench_vjp_sparse(asset: &HandAsset, iters: usize) -> f64 {
    let nc = asset.contact_vertices.len();
    let nk = asset.keypoints.len();
    let (h, g) = bench_inputs(nc + nk + NUM_JOINTS);
    let mut sparse: Vec<(u32, Vec3)> = asset
        .contact_vertices
        .iter()
        .zip(&g)
        .map(|(&i, &g)| (i, g))
        .collect();
    let dk = &g[nc..nc + nk];
    let dj = &g[nc + nk..];
    let mut pts = Vec::with_capacity(nc + nk);
    let mut times = Vec::with_capacity(iters);
    for _ in 0..iters {
        let t0 = Instant::now();
        let Ok(tape) = Tape::new(asset, black_box(&h)) else {
            return f64::NAN;
        };
        pts.clear();
        for &i in &asset.contact_vertices {
            pts.push(tape.vertex(asset, i as usize).unwrap_or(Vec3::ZERO));
        }
        for k in 0..nk {
            pts.push(tape.keypoint(asset, k).unwrap_or(Vec3::ZERO));
        }
        black_box(&pts);
        // A loss would turn the points into cotangents here; reuse fixed ones.
        for (s, p) in sparse.iter_mut().zip(&pts) {
            s.1 += 0.0 * *p;
        }
        let ct = Cotangents {
            sparse_vertices: black_box(&sparse),
            keypoints: black_box(dk),
            joints: black_box(dj),
            ..Cotangents::default()
        };
        let Ok(grad) = backward_all(asset, &tape, &ct) else {
            return f64::NAN;
        };
        black_box(grad);
        times.push(t0.elapsed().as_secs_f64());
    }
    median_of(times)
}

#[cfg(test)]
#[path = "grad_tests.rs"]
mod tests;
