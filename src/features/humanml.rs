//! Joints → HumanML3D 263-d features (the `process_file` step of HumanML3D's
//! `motion_representation`), re-derived for mochi.
//!
//! # Pipeline (one sequence, `T` frames of 22 joints, `(T, 22, 3)`)
//! 1. **Validate**: `T ≥ 2`, the length a multiple of 22, every coordinate finite.
//! 2. **Facing**: per frame the across vector `a_t = (p[r_hip] − p[l_hip]) + (p[r_sdr] − p[l_sdr])`
//!    (face joints `[2, 1, 17, 16]`), normalised; forward `f_t = ŷ × a_t = (a_z, 0, −a_x)`,
//!    `(T, 3)`; optionally Gaussian-smoothed over time (HumanML3D: σ = 20 frames at 20 fps,
//!    `mode='nearest'`, truncate 4σ; here σ = `forward_smooth_s · fps` frames), renormalised.
//!    Heading `φ_t = atan2(f_x, f_z)`, `(T,)`.
//! 3. **Canonicalise** (HumanML3D: floor, XZ at origin, face +z): `p_c = R_y(−φ_0)·(p − o)` with
//!    `o = (root_0.x, floor, root_0.z)`; `floor` = the lowest y of the foot joints
//!    `[7, 10, 8, 11]` over the whole clip. After this the (smoothed) forward at frame 0 is +z.
//!    [`Canonical`] records `o` and `φ_0` so the caller can undo it.
//! 4. **Root rotation**: `r_t = R_y(2·θ_t)` maps the world into the root's facing frame
//!    (`r_t·f_t = +z`). The stored velocity is the half-angle increment
//!    `ω_t = −wrap(φ_{t+1} − φ_t)/2` (HumanML3D: `arcsin(y)` of `r_{t+1}·r_t⁻¹` with `w ≥ 0`), and
//!    `θ_t = Σ_{k<t} ω_k` is re-accumulated *from the stored f32 values*, so the features use
//!    exactly the rotation that [`crate::features::recover_from_ric`] will integrate (`θ_0 = 0`).
//! 5. **Features** for `t = 0..T−1` (`(T−1, 263)`):
//!    - `ω_t`;
//!    - root linear velocity `(r_{t+1}·(root_{t+1} − root_t))_{x,z}`;
//!    - root height `root_t.y`;
//!    - ric: `r_t·(p_t[j] − (root_t.x, 0, root_t.z))` for `j = 1..21` (y stays absolute height);
//!    - rot6d: inverse kinematics (below), first two columns of each local rotation matrix;
//!    - local velocity: `r_t·(p_{t+1}[j] − p_t[j])` for all 22 joints;
//!    - foot contacts: `‖p_{t+1}[j] − p_t[j]‖² < feet_threshold·(20/fps)²` for
//!      `j ∈ [7, 10, 8, 11]` (HumanML3D: 0.002 m² per frame² at 20 fps, i.e. 4.47 cm/frame =
//!      0.89 m/s; HumanML3D also defines height factors `[3, 2]` but never uses them, nor do we).
//!
//! # Inverse kinematics (rot6d)
//! HumanML3D `Skeleton.inverse_kinematics_np`: along every kinematic chain, starting from the
//! root rotation `R = r_t`, each bone `parent → child` gets the minimal rotation `q_uv` taking the
//! raw offset direction `u = RAW_OFFSETS[child]` onto the observed bone direction `v`; the local
//! rotation stored at `child` is `R⁻¹·q_uv`, then `R = q_uv`. A zero-length bone gets `v = u`
//! (identity), as in the later "fixed" versions of that code, instead of a NaN. Only bone
//! directions enter, so the IK needs no target skeleton. rot6d is not used by
//! `recover_from_ric`.
//!
//! # Differences from HumanML3D (documented choices)
//! - **No uniform-skeleton retargeting.** HumanML3D rescales every clip to one target skeleton
//!   (subject 000021) before computing features. mochi's prior must reproduce the user's own
//!   person (DNO's L_body compares joint positions with the input), so the bone lengths are kept:
//!   the features describe the input skeleton as it is.
//! - **Face direction.** HumanML3D's IK unpacks the face joints as `l_hip, r_hip, …`, which flips
//!   the hip term of the across vector (its `process_file` uses the right order). We use the
//!   right order in both places; `humanml3d_hip_bug = true` reproduces the flipped IK heading.
//! - **Frame 0.** HumanML3D canonicalises with the raw frame-0 heading but forces the smoothed
//!   root rotation of frame 0 to the identity, which leaves a jump in `ω_0`. We canonicalise with
//!   the same (smoothed) heading the root rotation uses, so `θ_0 = 0` holds without a jump. With
//!   `forward_smooth_s = 0` the two agree exactly.
//! - **Floor** from the foot joints rather than all joints (the same for standing motion).
//! - The contact threshold scales with the frame rate (SPEC §1); at 20 fps it is HumanML3D's.

use glam::{Mat3, Quat, Vec3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::recover::yaw_quat;
use super::{
    CONTACT_JOINTS, FACE_JOINTS, FEATURE_DIM, FOOT_CONTACT, LOCAL_VEL, NUM_JOINTS, RAW_OFFSETS,
    RIC, ROOT_LIN_VEL, ROOT_ROT_VEL, ROOT_Y, ROT6D,
};
use crate::scene::KINEMATIC_CHAINS;

/// The frame rate HumanML3D's thresholds are defined at.
pub const HUMANML_FPS: f32 = 20.0;

/// Errors of [`to_features`]; every data error names the frame (and joint) at fault.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FeatureError {
    /// Fewer than two frames: no velocity can be formed.
    #[error("motion has {frames} frame(s); at least 2 are needed (features have T-1 frames)")]
    TooFewFrames {
        /// Number of complete frames found.
        frames: usize,
    },
    /// The joint array is not a whole number of 22-joint frames.
    #[error("frame {frame} is incomplete: {joints} joint(s), expected {NUM_JOINTS} per frame")]
    IncompleteFrame {
        /// Index of the incomplete (last) frame.
        frame: usize,
        /// Joints present in that frame.
        joints: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("frame {frame}, joint {joint}: non-finite position {value:?}")]
    NonFinite {
        /// Frame index.
        frame: usize,
        /// Joint index.
        joint: usize,
        /// The offending position.
        value: [f32; 3],
    },
    /// Hips and shoulders give no horizontal facing direction.
    #[error(
        "frame {frame}: cannot determine the facing direction (hip/shoulder across vector is vertical or zero)"
    )]
    NoFacing {
        /// Frame index.
        frame: usize,
    },
    /// A configuration value is out of range.
    #[error("invalid feature configuration: {0}")]
    BadConfig(String),
}

/// Parameters of the feature extraction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FeatureConfig {
    /// Frame rate of the input, frames per second (the prior runs at 20, SPEC §1).
    pub fps: f32,
    /// Squared per-frame displacement below which a foot joint is in contact, defined at 20 fps
    /// (HumanML3D: 0.002 m²); scaled by `(20/fps)²`.
    pub feet_threshold: f32,
    /// Standard deviation, in seconds, of the temporal Gaussian smoothing of the forward
    /// direction (HumanML3D: 20 frames at 20 fps = 1 s). 0 disables smoothing.
    pub forward_smooth_s: f32,
    /// Reproduce HumanML3D's swapped hip term in the IK heading (off: the correct across vector).
    pub humanml3d_hip_bug: bool,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            fps: HUMANML_FPS,
            feet_threshold: 0.002,
            forward_smooth_s: 1.0,
            humanml3d_hip_bug: false,
        }
    }
}

impl FeatureConfig {
    /// The default configuration at frame rate `fps`.
    pub fn at_fps(fps: f32) -> Self {
        FeatureConfig {
            fps,
            ..FeatureConfig::default()
        }
    }

    fn check(&self) -> Result<(), FeatureError> {
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(FeatureError::BadConfig(format!(
                "fps must be finite and > 0, got {}",
                self.fps
            )));
        }
        if !(self.feet_threshold.is_finite() && self.feet_threshold >= 0.0) {
            return Err(FeatureError::BadConfig(format!(
                "feet_threshold must be finite and >= 0, got {}",
                self.feet_threshold
            )));
        }
        if !(self.forward_smooth_s.is_finite() && self.forward_smooth_s >= 0.0) {
            return Err(FeatureError::BadConfig(format!(
                "forward_smooth_s must be finite and >= 0, got {}",
                self.forward_smooth_s
            )));
        }
        Ok(())
    }
}

/// The rigid canonicalisation applied before the features: `p_c = R_y(−yaw)·(p − origin)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Canonical {
    /// `(root_0.x, floor, root_0.z)` in the input frame.
    pub origin: Vec3,
    /// Heading of the (smoothed) forward direction at frame 0, radians about +y from +z.
    pub yaw: f32,
}

impl Canonical {
    /// Input frame → canonical frame.
    pub fn to_canonical(&self, p: Vec3) -> Vec3 {
        Quat::from_rotation_y(-self.yaw) * (p - self.origin)
    }

    /// Canonical frame → input frame (undo the canonicalisation).
    pub fn to_world(&self, p: Vec3) -> Vec3 {
        Quat::from_rotation_y(self.yaw) * p + self.origin
    }
}

/// HumanML3D features of one sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// Number of feature frames (`T − 1`).
    pub frames: usize,
    /// `(frames, 263)` row-major.
    pub data: Vec<f32>,
    /// The canonicalisation that was applied to the input.
    pub canonical: Canonical,
}

impl Features {
    /// Feature frame `t`, 263 long (`None` out of range).
    pub fn frame(&self, t: usize) -> Option<&[f32]> {
        self.data.get(t * FEATURE_DIM..(t + 1) * FEATURE_DIM)
    }

    /// Joints recovered from these features ([`crate::features::recover_from_ric`]) and mapped
    /// back to the input frame, `(frames, 22, 3)`: frame `t` approximates input frame `t`.
    pub fn recover_world(&self) -> Vec<Vec3> {
        let mut j = super::recover_from_ric(&self.data, self.frames);
        j.iter_mut().for_each(|p| *p = self.canonical.to_world(*p));
        j
    }

    /// Foot contacts of frame `t`: left ankle, left toe, right ankle, right toe.
    pub fn contacts(&self, t: usize) -> Option<[bool; 4]> {
        let f = self.frame(t)?;
        let c = &f[FOOT_CONTACT];
        Some([c[0] > 0.5, c[1] > 0.5, c[2] > 0.5, c[3] > 0.5])
    }
}

/// [`to_features_with`] with the default configuration at frame rate `fps` (the thresholds are
/// defined at 20 fps and scale with time; pass the real rate of `joints`).
///
/// `joints`: `(T, 22, 3)` row-major (`joints[t * 22 + j]`), metres, y up.
pub fn to_features(joints: &[Vec3], fps: f32) -> Result<Features, FeatureError> {
    to_features_with(joints, &FeatureConfig::at_fps(fps))
}

/// Joints `(T, 22, 3)` → features `(T − 1, 263)`; see the module documentation for the maths.
pub fn to_features_with(joints: &[Vec3], config: &FeatureConfig) -> Result<Features, FeatureError> {
    config.check()?;
    let t_len = validate(joints)?;
    let frame = |t: usize| &joints[t * NUM_JOINTS..(t + 1) * NUM_JOINTS];

    // Facing: (T,) headings of the (smoothed) forward direction, input frame.
    let root_heading = headings(joints, t_len, config, !config.humanml3d_hip_bug)?;
    // Canonicalisation uses the correct across vector (HumanML3D process_file).
    let canon_heading = if config.humanml3d_hip_bug {
        headings(joints, t_len, config, true)?[0]
    } else {
        root_heading[0]
    };

    let floor = (0..t_len)
        .flat_map(|t| CONTACT_JOINTS.iter().map(move |&j| frame(t)[j].y))
        .fold(f32::INFINITY, f32::min);
    let root0 = frame(0)[0];
    let canonical = Canonical {
        origin: Vec3::new(root0.x, floor, root0.z),
        yaw: canon_heading,
    };
    // (T, 22, 3) canonical positions.
    let pos: Vec<Vec3> = joints.iter().map(|&p| canonical.to_canonical(p)).collect();
    let cframe = |t: usize| &pos[t * NUM_JOINTS..(t + 1) * NUM_JOINTS];

    // Root rotation velocity ω (T−1,) and the re-accumulated half-angles θ (T,).
    let mut omega = Vec::with_capacity(t_len - 1);
    for t in 0..t_len - 1 {
        let mut d = root_heading[t + 1] - root_heading[t];
        d = wrap_pi(d);
        omega.push(-0.5 * d);
    }
    // θ_0 = 0: the root rotation of frame 0 is the identity (exact when the canonical heading is
    // the root heading; with the hip-bug option HumanML3D forces it the same way).
    let mut theta = Vec::with_capacity(t_len);
    let mut acc = 0.0f32;
    theta.push(acc);
    for &w in &omega {
        acc += w;
        theta.push(acc);
    }
    let rot: Vec<Quat> = theta.iter().map(|&a| yaw_quat(a)).collect();

    let contact_thr = config.feet_threshold * (HUMANML_FPS / config.fps).powi(2);
    let mut data = vec![0.0f32; (t_len - 1) * FEATURE_DIM];
    for t in 0..t_len - 1 {
        let row = &mut data[t * FEATURE_DIM..(t + 1) * FEATURE_DIM];
        let p = cframe(t);
        let pn = cframe(t + 1);
        let r = rot[t];
        let root = p[0];

        row[ROOT_ROT_VEL.start] = omega[t];
        let v = rot[t + 1] * (pn[0] - root);
        row[ROOT_LIN_VEL.start] = v.x;
        row[ROOT_LIN_VEL.start + 1] = v.z;
        row[ROOT_Y.start] = root.y;

        let root_xz = Vec3::new(root.x, 0.0, root.z);
        for (k, pj) in p.iter().enumerate().skip(1) {
            let q = r * (*pj - root_xz);
            let o = RIC.start + (k - 1) * 3;
            row[o..o + 3].copy_from_slice(&q.to_array());
        }

        let local = inverse_kinematics(p, r);
        for (k, lq) in local.iter().enumerate().skip(1) {
            let m = Mat3::from_quat(*lq);
            let o = ROT6D.start + (k - 1) * 6;
            row[o..o + 3].copy_from_slice(&m.x_axis.to_array());
            row[o + 3..o + 6].copy_from_slice(&m.y_axis.to_array());
        }

        for j in 0..NUM_JOINTS {
            let lv = r * (pn[j] - p[j]);
            let o = LOCAL_VEL.start + j * 3;
            row[o..o + 3].copy_from_slice(&lv.to_array());
        }

        for (k, &j) in CONTACT_JOINTS.iter().enumerate() {
            let d2 = (pn[j] - p[j]).length_squared();
            row[FOOT_CONTACT.start + k] = if d2 < contact_thr { 1.0 } else { 0.0 };
        }
    }

    Ok(Features {
        frames: t_len - 1,
        data,
        canonical,
    })
}

fn wrap_pi(mut d: f32) -> f32 {
    use std::f32::consts::PI;
    if !d.is_finite() {
        return 0.0;
    }
    d = (d + PI).rem_euclid(2.0 * PI) - PI;
    d
}

/// Check the shape and finiteness; returns `T`.
fn validate(joints: &[Vec3]) -> Result<usize, FeatureError> {
    let t_len = joints.len() / NUM_JOINTS;
    let rest = joints.len() % NUM_JOINTS;
    if rest != 0 {
        return Err(FeatureError::IncompleteFrame {
            frame: t_len,
            joints: rest,
        });
    }
    for (i, p) in joints.iter().enumerate() {
        if !p.is_finite() {
            return Err(FeatureError::NonFinite {
                frame: i / NUM_JOINTS,
                joint: i % NUM_JOINTS,
                value: p.to_array(),
            });
        }
    }
    if t_len < 2 {
        return Err(FeatureError::TooFewFrames { frames: t_len });
    }
    Ok(t_len)
}

/// Headings `φ_t = atan2(f_x, f_z)` of the forward directions, `(T,)`, input frame.
/// `correct_hips = false` reproduces HumanML3D's IK, whose hip term is `p[l_hip] − p[r_hip]`.
fn headings(
    joints: &[Vec3],
    t_len: usize,
    config: &FeatureConfig,
    correct_hips: bool,
) -> Result<Vec<f32>, FeatureError> {
    let [r_hip, l_hip, r_sdr, l_sdr] = FACE_JOINTS;
    // (T, 2): forward (x, z) per frame.
    let mut fwd = Vec::with_capacity(t_len);
    for t in 0..t_len {
        let p = &joints[t * NUM_JOINTS..(t + 1) * NUM_JOINTS];
        let hips = if correct_hips {
            p[r_hip] - p[l_hip]
        } else {
            p[l_hip] - p[r_hip]
        };
        let across = hips + (p[r_sdr] - p[l_sdr]);
        let n = across.length();
        if n.is_nan() || n <= 1e-6 {
            return Err(FeatureError::NoFacing { frame: t });
        }
        let a = across / n;
        // ŷ × a = (a_z, 0, −a_x)
        fwd.push([a.z, -a.x]);
    }
    let sigma = config.forward_smooth_s * config.fps;
    let fwd = if sigma > 0.0 {
        gaussian_smooth_nearest(&fwd, sigma)
    } else {
        fwd
    };
    fwd.iter()
        .enumerate()
        .map(|(t, f)| {
            if f[0].hypot(f[1]) > 1e-6 {
                Ok(f[0].atan2(f[1]))
            } else {
                Err(FeatureError::NoFacing { frame: t })
            }
        })
        .collect()
}

/// `scipy.ndimage.gaussian_filter1d(x, sigma, axis=0, mode='nearest')` (truncate 4σ) of a
/// `(T, 2)` signal.
fn gaussian_smooth_nearest(x: &[[f32; 2]], sigma: f32) -> Vec<[f32; 2]> {
    let radius = (4.0 * sigma + 0.5) as usize;
    let radius = radius.min(100_000);
    let mut w: Vec<f64> = (0..=2 * radius)
        .map(|i| {
            let d = i as f64 - radius as f64;
            (-0.5 * d * d / (sigma as f64 * sigma as f64)).exp()
        })
        .collect();
    let s: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= s);
    let n = x.len() as isize;
    (0..n)
        .map(|t| {
            let mut acc = [0.0f64; 2];
            for (k, &wk) in w.iter().enumerate() {
                let i = (t + k as isize - radius as isize).clamp(0, n - 1) as usize;
                acc[0] += wk * x[i][0] as f64;
                acc[1] += wk * x[i][1] as f64;
            }
            [acc[0] as f32, acc[1] as f32]
        })
        .collect()
}

/// Local joint rotations of one frame by HumanML3D's chain IK, `(22,)` quaternions; index 0 is the
/// root rotation `root`, index `c` the rotation of the bone `parent(c) → c` relative to its parent.
///
/// `p`: `(22, 3)` canonical joint positions; `root`: the root (facing) rotation of the frame.
pub fn inverse_kinematics(p: &[Vec3], root: Quat) -> [Quat; NUM_JOINTS] {
    let mut local = [Quat::IDENTITY; NUM_JOINTS];
    local[0] = root;
    if p.len() < NUM_JOINTS {
        return local;
    }
    for chain in KINEMATIC_CHAINS {
        let mut r = root;
        for w in chain.windows(2) {
            let (parent, child) = (w[0], w[1]);
            let u = Vec3::from_array(RAW_OFFSETS[child]);
            let bone = p[child] - p[parent];
            let len = bone.length();
            let v = if len > 1e-9 && len.is_finite() {
                bone / len
            } else {
                u
            };
            let q_uv = Quat::from_rotation_arc(u, v);
            let q_loc = (r.inverse() * q_uv).normalize();
            local[child] = q_loc;
            r = q_uv;
        }
    }
    local
}
