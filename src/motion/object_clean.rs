//! Stage 0 — object trajectory cleanup (SPEC §4).
//!
//! Paper: "We compute temporal accelerations between consecutive frames and identify noisy object
//! poses based on abrupt changes in acceleration, where the missing object poses are filled via
//! interpolation". Here, for poses `p_t` (translation) and `R_t` (rotation) at `fps`:
//!
//! - translation acceleration `a_t = (p_{t+1} − 2p_t + p_{t−1})·fps²`; angular velocity
//!   `ω_t = log(R_t⁻¹R_{t+1})·fps` (body frame), angular acceleration `α_t = (ω_t − ω_{t−1})·fps`;
//! - acceleration change `j_t = |a_t − a_{t−1}|·fps` (m/s³) and `|α_t − α_{t−1}|·fps` (rad/s³),
//!   `t = 2 … T−2`, each involving the frames `t−2 … t+1`;
//! - robust z-score `z = (j − median) / max(1.4826·MAD, min_jerk_scale)`, median and MAD computed
//!   once per channel on the input.
//!
//! Frames are then marked invalid and refilled from the remaining valid frames (cubic Hermite for
//! translation, slerp for rotation, [`crate::geom::interp`]):
//!
//! 1. Non-finite (or zero-quaternion) frames are invalid from the start (not counted in the budget).
//! 2. **Stop-and-jump**: a run of frozen frames (pose unchanged within 1e-6 m / 1e-6 rad) that is
//!    preceded by motion and followed by a jump catching up the missed motion (jump ≥ 1.5× the
//!    neighbouring steps and within ½–2× `(run length + 1) × mean neighbouring step`), with an
//!    outlier z at the jump, is marked invalid as a whole (the first frame of the frozen pose is a
//!    genuine sample and stays).
//! 3. Greedy: while the largest z over both channels is ≥ `threshold` and the budget
//!    `⌊max_repairs_fraction·T⌋` is not spent, mark the frame among the valid frames that this
//!    `j_t` involves whose value is furthest from its leave-one-out interpolation (in the channel
//!    of that z), refill, recompute the jerks. The leave-one-out residual localises a spike better
//!    than `|a|`, which a genuine acceleration can dominate.
//!
//! Invalid runs touching the first or last frame are extrapolated with the one-sided velocity
//! ([`GapEnds::Extrapolate`]) rather than held, so that repairing an end frame of a moving object
//! does not create a new velocity jump. Sequences with `T < 4` (or an invalid `fps`) are returned
//! unchanged. Valid frames are returned bit-identical.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::geom::interp::{self, GapEnds, quat_angle, quat_log, unit_quat};
use crate::graph::step::{ParamError, check_positive, check_range};
use crate::scene::Pose;

/// Pose change below which a frame counts as frozen (metres and radians).
const FROZEN_TOL: f64 = 1e-6;
/// Consistency factor turning a MAD into a standard deviation for normal data.
const MAD_TO_SIGMA: f64 = 1.4826;

/// Parameters of [`clean_object_track`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct CleanParams {
    /// Robust z-score above which an acceleration change is an outlier (default 6).
    pub threshold: f64,
    /// Floor of the robust scale of the acceleration change, m/s³ and rad/s³ (default 20).
    pub min_jerk_scale: f64,
    /// Most frames repaired by detection, as a fraction of `T` (default 0.25).
    pub max_repairs_fraction: f64,
}

impl Default for CleanParams {
    fn default() -> Self {
        Self {
            threshold: 6.0,
            min_jerk_scale: 20.0,
            max_repairs_fraction: 0.25,
        }
    }
}

impl CleanParams {
    /// Range checks, naming the kebab-case key.
    pub fn check(&self) -> Result<(), ParamError> {
        check_positive("threshold", self.threshold)?;
        check_positive("min-jerk-scale", self.min_jerk_scale)?;
        check_range("max-repairs-fraction", self.max_repairs_fraction, 0.0..=1.0)
    }
}

/// Output of [`clean_object_track`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CleanResult {
    /// Cleaned poses, `T` (same length as the input).
    pub poses: Vec<Pose>,
    /// Repaired (interpolated) frames, sorted ascending, unique.
    pub repaired: Vec<u32>,
}

/// A trajectory in f64.
struct Track {
    pos: Vec<DVec3>,
    rot: Vec<DQuat>,
}

impl Track {
    /// Refill the invalid frames of `self` from its valid ones.
    fn refill(&self, valid: &[bool]) -> Track {
        Track {
            pos: interp::fill_gaps_dvec3(&self.pos, valid, GapEnds::Extrapolate),
            rot: interp::fill_gaps_dquat(&self.rot, valid, GapEnds::Extrapolate),
        }
    }

    /// Acceleration change per channel (0 translation, 1 rotation); entry `k` involves the frames
    /// `k … k+3`; each `T − 3` long.
    fn jerks(&self, fps: f64) -> [Vec<f64>; 2] {
        let f3 = fps * fps * fps;
        let p = &self.pos;
        let tr = p
            .windows(4)
            .map(|w| (w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).length() * f3)
            .collect();
        let omega: Vec<DVec3> = self
            .rot
            .windows(2)
            .map(|w| quat_log(w[0].conjugate() * w[1]))
            .collect();
        let rot = omega
            .windows(3)
            .map(|w| (w[2] - 2.0 * w[1] + w[0]).length() * f3)
            .collect();
        [tr, rot]
    }

    /// Distance of frame `f` (in `channel`) from its interpolation with `f` also invalid.
    fn loo_residual(&self, valid: &[bool], f: usize, channel: usize) -> f64 {
        let t = self.pos.len();
        let mut a = f;
        while a > 0 && !valid[a - 1] {
            a -= 1;
        }
        let mut b = f + 1;
        while b < t && !valid[b] {
            b += 1;
        }
        if channel == 0 {
            let v = interp::fill_run_dvec3(&self.pos, valid, a..b, GapEnds::Extrapolate);
            v.get(f - a).map_or(0.0, |v| (*v - self.pos[f]).length())
        } else {
            let q = interp::fill_run_dquat(&self.rot, valid, a..b, GapEnds::Extrapolate);
            q.get(f - a).map_or(0.0, |q| quat_angle(*q, self.rot[f]))
        }
    }
}

/// Robust location and scale `(median, max(1.4826·MAD, floor))` of the finite values of `x`.
fn robust_stats(x: &[f64], floor: f64) -> (f64, f64) {
    let median = |v: &[f64]| crate::stats::median(v).unwrap_or(0.0);
    let v: Vec<f64> = x.iter().copied().filter(|x| x.is_finite()).collect();
    let med = median(&v);
    let dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
    let scale = (MAD_TO_SIGMA * median(&dev)).max(floor);
    (
        med,
        if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1e-12
        },
    )
}

/// Robust z-scores of both channels.
fn zscores(j: &[Vec<f64>; 2], stats: &[(f64, f64); 2]) -> [Vec<f64>; 2] {
    let z = |c: usize| j[c].iter().map(|x| (x - stats[c].0) / stats[c].1).collect();
    [z(0), z(1)]
}

/// Runs of frozen frames followed by a catch-up jump with an outlier z (stop-and-jump artefacts).
fn stalls(tr: &Track, z: &[Vec<f64>; 2], threshold: f64) -> Vec<std::ops::Range<usize>> {
    let t = tr.pos.len();
    let step = |c: usize, i: usize| -> f64 {
        if c == 0 {
            (tr.pos[i] - tr.pos[i - 1]).length()
        } else {
            quat_angle(tr.rot[i - 1], tr.rot[i])
        }
    };
    let frozen = |i: usize| step(0, i) <= FROZEN_TOL && step(1, i) <= FROZEN_TOL;
    let mut out = Vec::new();
    let mut i = 1;
    while i < t {
        if !frozen(i) {
            i += 1;
            continue;
        }
        let a = i - 1;
        let mut b = i;
        while b + 1 < t && frozen(b + 1) {
            b += 1;
        }
        i = b + 1;
        if a == 0 || b + 1 >= t {
            continue;
        }
        let run = (b - a) as f64;
        let catch_up = |c: usize| {
            let jump = step(c, b + 1);
            let before = step(c, a);
            let after = if b + 2 < t { step(c, b + 2) } else { before };
            let ratio = jump / ((run + 1.0) * 0.5 * (before + after));
            jump > FROZEN_TOL && jump >= 1.5 * before.max(after) && (0.5..=2.0).contains(&ratio)
        };
        let window = b.saturating_sub(2)..(b + 1).min(z[0].len());
        let z_jump = z
            .iter()
            .flat_map(|zc| zc.get(window.clone()).unwrap_or(&[]).iter())
            .fold(f64::MIN, |m, v| m.max(*v));
        if (catch_up(0) || catch_up(1)) && z_jump >= threshold {
            out.push(a + 1..b + 1);
        }
    }
    out
}

/// Largest z over both channels: `(index k, channel, z)`; NaNs are skipped.
fn max_z(z: &[Vec<f64>; 2]) -> Option<(usize, usize, f64)> {
    let mut best: Option<(usize, usize, f64)> = None;
    for (c, zc) in z.iter().enumerate() {
        for (k, v) in zc.iter().enumerate() {
            if v.is_finite() && best.is_none_or(|b| *v > b.2) {
                best = Some((k, c, *v));
            }
        }
    }
    best
}

/// Clean an object trajectory (`poses`, `T` long, at `fps`): detect noisy poses from abrupt changes
/// of acceleration and stop-and-jump artefacts, and refill them by interpolation (see the module
/// documentation). Returns `T` poses and the sorted repaired frames.
pub fn clean_object_track(poses: &[Pose], fps: f64, p: &CleanParams) -> CleanResult {
    let t = poses.len();
    let unchanged = || CleanResult {
        poses: poses.to_vec(),
        repaired: Vec::new(),
    };
    if t < 4 || !fps.is_finite() || fps <= 0.0 {
        return unchanged();
    }
    let finite = |x: &Pose| {
        x.translation.is_finite() && x.rotation.is_finite() && x.rotation.length() > 1e-6
    };
    let mut valid: Vec<bool> = poses.iter().map(finite).collect();
    if !valid.iter().any(|v| *v) {
        return unchanged();
    }
    let orig = Track {
        pos: poses.iter().map(|x| x.translation.as_dvec3()).collect(),
        rot: poses
            .iter()
            .map(|x| unit_quat(x.rotation.as_dquat()))
            .collect(),
    };
    let mut cur = orig.refill(&valid);
    let j0 = cur.jerks(fps);
    let stats = [
        robust_stats(&j0[0], p.min_jerk_scale),
        robust_stats(&j0[1], p.min_jerk_scale),
    ];
    let frac = p.max_repairs_fraction;
    let budget = if frac.is_finite() {
        (frac.clamp(0.0, 1.0) * t as f64).floor() as usize
    } else {
        0
    };
    let mut used = 0;
    for run in stalls(&cur, &zscores(&j0, &stats), p.threshold) {
        if used + run.len() <= budget {
            used += run.len();
            run.for_each(|f| valid[f] = false);
        }
    }
    loop {
        cur = orig.refill(&valid);
        let Some((k, channel, z)) = max_z(&zscores(&cur.jerks(fps), &stats)) else {
            break;
        };
        if z.partial_cmp(&p.threshold).is_none_or(|o| o.is_lt()) || used >= budget {
            break;
        }
        // Valid frames that this j involves (k … k+3), widened when all are already invalid.
        let pick = (0..3).find_map(|r: usize| {
            let lo = k.saturating_sub(r);
            let hi = (k + 3 + r).min(t - 1);
            (lo..=hi)
                .filter(|&f| valid[f])
                .map(|f| (f, orig.loo_residual(&valid, f, channel)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
        });
        let Some((f, _)) = pick else { break };
        valid[f] = false;
        used += 1;
    }
    let mut out = poses.to_vec();
    let mut repaired = Vec::new();
    for f in 0..t {
        if valid[f] {
            continue;
        }
        let mut q = cur.rot[f].as_quat();
        if f > 0 && q.dot(out[f - 1].rotation) < 0.0 {
            q = -q;
        }
        out[f] = Pose {
            rotation: q,
            translation: cur.pos[f].as_vec3(),
        };
        repaired.push(f as u32);
    }
    CleanResult {
        poses: out,
        repaired,
    }
}

#[cfg(test)]
#[path = "object_clean_tests.rs"]
mod tests;
