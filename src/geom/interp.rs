//! Interpolation primitives (SPEC §1): cubic / slerp resampling and gap filling of per-frame series.
//!
//! A *series* is one value per frame, `T` long, sampled uniformly; frame `i` lies at time `i / fps`.
//! All arithmetic is done in f64: the `Vec3` / `Quat` functions are thin wrappers over the
//! `DVec3` / `DQuat` ones. Nothing here panics on user data: empty series give empty results,
//! invalid frame rates give an unchanged copy, and non-finite or zero quaternions read as identity.
//!
//! **Resampling** keeps the duration: `T` input frames at `fps_in` span `(T − 1) / fps_in` seconds
//! and the output holds the frames `k / fps_out` for `k = 0, 1, …` while `k / fps_out ≤ (T − 1) /
//! fps_in` (rounded down, with a relative tolerance of 1e-9 so that e.g. 31 frames at 30 fps give
//! exactly 21 frames at 20 fps); see [`resampled_len`]. Positions use uniform Catmull-Rom
//! (central-difference tangents; at the two ends the second-order one-sided difference, i.e. a
//! quadratically extrapolated ghost point), so constant, linear and quadratic signals are
//! reproduced exactly. Rotations use piecewise slerp along the shortest arc.
//!
//! **Gap filling** replaces the frames marked invalid. A run of invalid frames between two valid
//! frames `L` and `R` is filled with a cubic Hermite (positions) or slerp (rotations) between
//! them; the Hermite tangents are finite differences over the valid neighbours of `L` and `R` on
//! the far side of the gap (second order when two neighbours are valid, first order with one, the
//! chord `(p_R − p_L) / (R − L)` with none). Runs touching the start or the end are held constant
//! at the nearest valid value ([`GapEnds::Hold`]) or extrapolated with the one-sided velocity
//! ([`GapEnds::Extrapolate`]).

use std::ops::Range;

use glam::{DQuat, DVec3, Quat, Vec3};

/// Relative tolerance used to snap sample positions onto integer frames.
const SNAP: f64 = 1e-9;

/// How gap filling treats invalid runs that touch the first or the last frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GapEnds {
    /// Hold the nearest valid value constant.
    #[default]
    Hold,
    /// Continue with the one-sided velocity at the nearest valid frame (linear for positions,
    /// constant angular velocity for rotations).
    Extrapolate,
}

/// Whether both frame rates are finite and positive.
pub fn rates_ok(fps_in: f64, fps_out: f64) -> bool {
    fps_in.is_finite() && fps_out.is_finite() && fps_in > 0.0 && fps_out > 0.0
}

/// Number of frames after resampling `t` frames from `fps_in` to `fps_out` at equal duration:
/// `⌊(t − 1) · fps_out / fps_in + ε⌋ + 1` (`ε` a relative 1e-9), 0 for `t = 0`, and `t` when a
/// rate is not finite and positive.
pub fn resampled_len(t: usize, fps_in: f64, fps_out: f64) -> usize {
    if t == 0 {
        return 0;
    }
    if !rates_ok(fps_in, fps_out) {
        return t;
    }
    let x = (t - 1) as f64 * fps_out / fps_in;
    ((x + SNAP * x.max(1.0)).floor() as usize).saturating_add(1)
}

/// Input frame position (fractional) of output frame `k`, clamped to `[0, t − 1]`.
fn source_position(k: usize, t: usize, fps_in: f64, fps_out: f64) -> f64 {
    let s = k as f64 * fps_in / fps_out;
    let r = s.round();
    let s = if (s - r).abs() <= SNAP * s.max(1.0) {
        r
    } else {
        s
    };
    s.clamp(0.0, t.saturating_sub(1) as f64)
}

/// Segment index `i` (`0 ≤ i ≤ t − 2`) and local parameter `u ∈ [0, 1]` of fractional frame `s`;
/// requires `t ≥ 2`. A NaN `s` reads as 0.
fn segment(s: f64, t: usize) -> (usize, f64) {
    let s = if s.is_nan() {
        0.0
    } else {
        s.clamp(0.0, (t - 1) as f64)
    };
    let i = (s.floor() as usize).min(t - 2);
    (i, (s - i as f64).clamp(0.0, 1.0))
}

/// Cubic Hermite interpolation between `p0` (tangent `m0`) and `p1` (tangent `m1`) at `u ∈ [0, 1]`;
/// tangents are in units per segment.
pub fn hermite(p0: DVec3, m0: DVec3, p1: DVec3, m1: DVec3, u: f64) -> DVec3 {
    let (u2, u3) = (u * u, u * u * u);
    p0 * (2.0 * u3 - 3.0 * u2 + 1.0)
        + m0 * (u3 - 2.0 * u2 + u)
        + p1 * (-2.0 * u3 + 3.0 * u2)
        + m1 * (u3 - u2)
}

/// Catmull-Rom tangent (per frame) of `series` at frame `i`: central difference inside,
/// second-order one-sided difference at the ends (first order when `T = 2`, zero when `T = 1`).
fn catmull_rom_tangent(p: &[DVec3], i: usize) -> DVec3 {
    let t = p.len();
    match (t, i) {
        (0 | 1, _) => DVec3::ZERO,
        (2, _) => p[1] - p[0],
        (_, 0) => (-3.0 * p[0] + 4.0 * p[1] - p[2]) * 0.5,
        (_, i) if i + 1 == t => (3.0 * p[i] - 4.0 * p[i - 1] + p[i - 2]) * 0.5,
        (_, i) => (p[i + 1] - p[i - 1]) * 0.5,
    }
}

/// Catmull-Rom sample of `series` (`T` long) at fractional frame `s` (clamped to `[0, T − 1]`);
/// `None` when the series is empty.
pub fn sample_cubic(series: &[DVec3], s: f64) -> Option<DVec3> {
    match series.len() {
        0 => None,
        1 => Some(series[0]),
        t => {
            let (i, u) = segment(s, t);
            let (m0, m1) = (
                catmull_rom_tangent(series, i),
                catmull_rom_tangent(series, i + 1),
            );
            Some(hermite(series[i], m0, series[i + 1], m1, u))
        }
    }
}

/// A unit quaternion: `q` normalised, or the identity when `q` is zero or not finite.
pub fn unit_quat(q: DQuat) -> DQuat {
    let n = q.length();
    if n.is_finite() && n > 1e-12 {
        q / n
    } else {
        DQuat::IDENTITY
    }
}

/// Slerp from `a` to `b` along the shortest arc at `u` (extrapolates for `u ∉ [0, 1]`); the inputs
/// are normalised first and the result is a unit quaternion. `u = 0` returns the normalised `a`.
pub fn slerp(a: DQuat, b: DQuat, u: f64) -> DQuat {
    let a = unit_quat(a);
    let mut b = unit_quat(b);
    if u == 0.0 {
        return a;
    }
    if a.dot(b) < 0.0 {
        b = -b;
    }
    unit_quat(a * quat_exp(quat_log(a.conjugate() * b) * u))
}

/// Rotation vector (axis × angle, angle in `[0, π]`) of a quaternion; the sign of `q` is ignored.
pub fn quat_log(q: DQuat) -> DVec3 {
    let q = unit_quat(q);
    let q = if q.w < 0.0 { -q } else { q };
    let v = q.xyz();
    let s = v.length();
    if s < 1e-12 {
        // Small-angle limit: angle ≈ 2·s, so axis × angle ≈ 2·v.
        return 2.0 * v;
    }
    v * (2.0 * s.atan2(q.w) / s)
}

/// Quaternion of a rotation vector (axis × angle).
pub fn quat_exp(v: DVec3) -> DQuat {
    if v.is_finite() {
        DQuat::from_scaled_axis(v)
    } else {
        DQuat::IDENTITY
    }
}

/// Rotation angle (radians, `[0, π]`) between two rotations.
pub fn quat_angle(a: DQuat, b: DQuat) -> f64 {
    quat_log(unit_quat(a).conjugate() * unit_quat(b)).length()
}

/// Piecewise-slerp sample of `series` (`T` long) at fractional frame `s`; `None` when empty.
pub fn sample_slerp(series: &[DQuat], s: f64) -> Option<DQuat> {
    match series.len() {
        0 => None,
        1 => Some(unit_quat(series[0])),
        t => {
            let (i, u) = segment(s, t);
            Some(slerp(series[i], series[i + 1], u))
        }
    }
}

/// Catmull-Rom resampling of a position series, `T` → [`resampled_len`]`(T, fps_in, fps_out)`.
pub fn resample_dvec3(series: &[DVec3], fps_in: f64, fps_out: f64) -> Vec<DVec3> {
    if !rates_ok(fps_in, fps_out) {
        return series.to_vec();
    }
    let t = series.len();
    (0..resampled_len(t, fps_in, fps_out))
        .filter_map(|k| sample_cubic(series, source_position(k, t, fps_in, fps_out)))
        .collect()
}

/// Slerp resampling of a rotation series, `T` → [`resampled_len`]`(T, fps_in, fps_out)`; unit
/// quaternions out.
pub fn resample_dquat(series: &[DQuat], fps_in: f64, fps_out: f64) -> Vec<DQuat> {
    if !rates_ok(fps_in, fps_out) {
        return series.iter().map(|q| unit_quat(*q)).collect();
    }
    let t = series.len();
    (0..resampled_len(t, fps_in, fps_out))
        .filter_map(|k| sample_slerp(series, source_position(k, t, fps_in, fps_out)))
        .collect()
}

/// [`resample_dvec3`] for `Vec3` series.
pub fn resample_vec3(series: &[Vec3], fps_in: f64, fps_out: f64) -> Vec<Vec3> {
    let d: Vec<DVec3> = series.iter().map(|v| v.as_dvec3()).collect();
    resample_dvec3(&d, fps_in, fps_out)
        .iter()
        .map(|v| v.as_vec3())
        .collect()
}

/// Resample a `T × J` row-major array of positions, returning `T' × J`.
pub fn resample_positions(
    data: &[Vec3],
    t: usize,
    j: usize,
    fps_in: f64,
    fps_out: f64,
) -> Vec<Vec3> {
    let n = resampled_len(t, fps_in, fps_out);
    let mut out = vec![Vec3::ZERO; n * j];
    for joint in 0..j {
        let track: Vec<DVec3> = (0..t).map(|f| data[f * j + joint].as_dvec3()).collect();
        for (k, v) in resample_dvec3(&track, fps_in, fps_out).iter().enumerate() {
            out[k * j + joint] = v.as_vec3();
        }
    }
    out
}

/// [`resample_dquat`] for `Quat` series.
pub fn resample_quat(series: &[Quat], fps_in: f64, fps_out: f64) -> Vec<Quat> {
    let d: Vec<DQuat> = series.iter().map(|q| q.as_dquat()).collect();
    resample_dquat(&d, fps_in, fps_out)
        .iter()
        .map(|q| q.as_quat())
        .collect()
}

/// Whether frame `t` is valid; frames beyond the end of the mask count as valid.
fn is_valid(valid: &[bool], t: usize) -> bool {
    valid.get(t).copied().unwrap_or(true)
}

/// Maximal runs of invalid frames of a `t`-frame series.
pub fn invalid_runs(valid: &[bool], t: usize) -> Vec<Range<usize>> {
    let mut runs = Vec::new();
    let mut start = None;
    for i in 0..t {
        match (is_valid(valid, i), start) {
            (false, None) => start = Some(i),
            (true, Some(a)) => {
                runs.push(a..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(a) = start {
        runs.push(a..t);
    }
    runs
}

/// Tangent (per frame) at the valid boundary frame `b` of a gap, from its valid neighbours on the
/// side away from the gap (`dir = -1`: frames `b − 1, b − 2`; `dir = +1`: `b + 1, b + 2`).
fn boundary_tangent(p: &[DVec3], valid: &[bool], b: usize, dir: isize) -> Option<DVec3> {
    let at = |k: isize| -> Option<DVec3> {
        let i = usize::try_from(b as isize + dir * k).ok()?;
        (i < p.len() && is_valid(valid, i)).then(|| p[i])
    };
    let sign = dir as f64;
    match (at(1), at(2)) {
        (Some(p1), Some(p2)) => Some((4.0 * p1 - 3.0 * p[b] - p2) * 0.5 * sign),
        (Some(p1), None) => Some((p1 - p[b]) * sign),
        _ => None,
    }
}

/// Values for the frames `run` of `series`, treating them as invalid and their neighbours
/// `run.start − 1` and `run.end` (when inside the series) as valid; `valid` decides which frames
/// further out may serve for tangents. Returns `run.len()` values (the original values when the
/// run covers the whole series; empty when the run is empty or out of range).
pub fn fill_run_dvec3(
    series: &[DVec3],
    valid: &[bool],
    run: Range<usize>,
    ends: GapEnds,
) -> Vec<DVec3> {
    let t = series.len();
    if run.start >= run.end || run.end > t {
        return Vec::new();
    }
    let left = run.start.checked_sub(1);
    let right = (run.end < t).then_some(run.end);
    run.map(|i| match (left, right) {
        (Some(l), Some(r)) => {
            let d = (r - l) as f64;
            let chord = (series[r] - series[l]) / d;
            let ml = boundary_tangent(series, valid, l, -1).unwrap_or(chord);
            let mr = boundary_tangent(series, valid, r, 1).unwrap_or(chord);
            hermite(series[l], ml * d, series[r], mr * d, (i - l) as f64 / d)
        }
        (Some(l), None) => match ends {
            GapEnds::Hold => series[l],
            GapEnds::Extrapolate => {
                let m = boundary_tangent(series, valid, l, -1).unwrap_or(DVec3::ZERO);
                series[l] + m * (i - l) as f64
            }
        },
        (None, Some(r)) => match ends {
            GapEnds::Hold => series[r],
            GapEnds::Extrapolate => {
                let m = boundary_tangent(series, valid, r, 1).unwrap_or(DVec3::ZERO);
                series[r] - m * (r - i) as f64
            }
        },
        (None, None) => series[i],
    })
    .collect()
}

/// Rotation counterpart of [`fill_run_dvec3`]: slerp between the boundary frames; ends held or
/// extrapolated with the angular velocity between the boundary frame and its valid neighbour.
pub fn fill_run_dquat(
    series: &[DQuat],
    valid: &[bool],
    run: Range<usize>,
    ends: GapEnds,
) -> Vec<DQuat> {
    let t = series.len();
    if run.start >= run.end || run.end > t {
        return Vec::new();
    }
    let left = run.start.checked_sub(1);
    let right = (run.end < t).then_some(run.end);
    // Rotation vector per frame from `b` towards its neighbour `n`, when that neighbour is valid.
    let omega = |b: usize, n: Option<usize>| -> DVec3 {
        match n {
            Some(n) if n < t && is_valid(valid, n) => {
                quat_log(unit_quat(series[b]).conjugate() * unit_quat(series[n]))
            }
            _ => DVec3::ZERO,
        }
    };
    run.map(|i| match (left, right) {
        (Some(l), Some(r)) => slerp(series[l], series[r], (i - l) as f64 / (r - l) as f64),
        (Some(l), None) => match ends {
            GapEnds::Hold => unit_quat(series[l]),
            GapEnds::Extrapolate => {
                // ω points from l towards l − 1; step away from it.
                let w = omega(l, l.checked_sub(1));
                unit_quat(unit_quat(series[l]) * quat_exp(-w * (i - l) as f64))
            }
        },
        (None, Some(r)) => match ends {
            GapEnds::Hold => unit_quat(series[r]),
            GapEnds::Extrapolate => {
                let w = omega(r, Some(r + 1));
                unit_quat(unit_quat(series[r]) * quat_exp(-w * (r - i) as f64))
            }
        },
        (None, None) => unit_quat(series[i]),
    })
    .collect()
}

/// Fill every invalid run of a position series (`T` values, `valid` a `T` mask; missing mask
/// entries count as valid). With no valid frame the series is returned unchanged.
pub fn fill_gaps_dvec3(series: &[DVec3], valid: &[bool], ends: GapEnds) -> Vec<DVec3> {
    let mut out = series.to_vec();
    for run in invalid_runs(valid, series.len()) {
        let start = run.start;
        for (k, v) in fill_run_dvec3(series, valid, run, ends)
            .into_iter()
            .enumerate()
        {
            out[start + k] = v;
        }
    }
    out
}

/// Fill every invalid run of a rotation series by slerp (see [`fill_gaps_dvec3`]); every output
/// quaternion is normalised.
pub fn fill_gaps_dquat(series: &[DQuat], valid: &[bool], ends: GapEnds) -> Vec<DQuat> {
    let mut out: Vec<DQuat> = series.iter().map(|q| unit_quat(*q)).collect();
    for run in invalid_runs(valid, series.len()) {
        let start = run.start;
        for (k, q) in fill_run_dquat(series, valid, run, ends)
            .into_iter()
            .enumerate()
        {
            out[start + k] = q;
        }
    }
    out
}

/// [`fill_gaps_dvec3`] for `Vec3` series, ends held constant.
pub fn fill_gaps_vec3(series: &[Vec3], valid: &[bool]) -> Vec<Vec3> {
    let d: Vec<DVec3> = series.iter().map(|v| v.as_dvec3()).collect();
    let filled = fill_gaps_dvec3(&d, valid, GapEnds::Hold);
    filled.iter().map(|v| v.as_vec3()).collect()
}

/// [`fill_gaps_dquat`] for `Quat` series, ends held constant.
pub fn fill_gaps_quat(series: &[Quat], valid: &[bool]) -> Vec<Quat> {
    let d: Vec<DQuat> = series.iter().map(|q| q.as_dquat()).collect();
    let filled = fill_gaps_dquat(&d, valid, GapEnds::Hold);
    filled.iter().map(|q| q.as_quat()).collect()
}

#[cfg(test)]
#[path = "interp_tests.rs"]
mod tests;
