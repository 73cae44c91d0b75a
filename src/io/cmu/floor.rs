//! [`clip_to_person`] puts the feet on y = 0 with [`level_and_ground`]. First it levels the
//! floor: each 1 s window of the clip gives one floor point (the mean of its 10 % lowest samples
//! of the lower toe joint, `left_foot`/`right_foot`); a plane is fitted through these points by
//! least squares, ridge-regularised so that a clip that stays in place keeps its tilt near zero,
//! refitted once without outliers, and the clip is rotated about a horizontal axis so that this
//! plane is level (tilt capped at [`MAX_LEVEL_TILT_DEG`]). The captured floors tilt by up to
//! 1.5° (`train/walking/walking_1`: 0.85°, its per-second floor points spread over 4.1 cm before
//! and 0.5 cm after levelling; `train/walking_extra/walking_15`: 1.5°, 6.0 → 0.0 cm). Then it
//! shifts y so that the [`GROUND_PERCENTILE`] (5th percentile) over frames of the lower toe height
//! is [`GROUND_CLEARANCE_M`] = 2 cm (the toe joint sits at the ball of the foot, about 2 cm above
//! the sole). A percentile rather than the minimum keeps a few frames of marker noise from
//! lifting the whole clip. Facing and horizontal position are kept.
//!

use glam::{DQuat, DVec3, Vec3};
use serde::Serialize;

use crate::scene::{NUM_BODY_JOINTS, Person, TOES};

/// Height of the lower toe joint at the [`GROUND_PERCENTILE`] after grounding, metres.
pub const GROUND_CLEARANCE_M: f32 = 0.02;
/// Percentile (fraction) of the lower toe height set to [`GROUND_CLEARANCE_M`].
pub const GROUND_PERCENTILE: f64 = 0.05;
/// Largest floor tilt that [`level_and_ground`] corrects, degrees (larger fits are capped).
pub const MAX_LEVEL_TILT_DEG: f64 = 3.0;

/// How [`level_and_ground`] moved a clip.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Grounding {
    /// Tilt of the fitted floor that was levelled, degrees.
    pub tilt_deg: f32,
    /// Vertical shift applied after levelling, metres.
    pub shift_m: f32,
}

/// Level the floor and put the feet on y = 0 (see the module doc): rotate about a horizontal
/// axis so the plane fitted under the lower toe joint is level, then shift y so the
/// [`GROUND_PERCENTILE`] of the lower toe height is [`GROUND_CLEARANCE_M`]. `fps` sets the 1 s
/// windows of the floor fit. Works on 22- or 52-joint persons (local rotations, if any, follow:
/// the root translation and the root rotation turn with the joints); an empty person is left
/// alone.
pub fn level_and_ground(person: &mut Person, fps: f64) -> Grounding {
    let nj = person.num_joints;
    let frames = person.frames();
    if frames == 0 || nj < NUM_BODY_JOINTS {
        return Grounding::default();
    }
    let lower_toe = |joints: &[Vec3], t: usize| {
        let (a, b) = (joints[t * nj + TOES[0]], joints[t * nj + TOES[1]]);
        if a.y <= b.y { a } else { b }
    };
    let samples: Vec<DVec3> = (0..frames)
        .map(|t| lower_toe(&person.joints, t).as_dvec3())
        .filter(|p| p.is_finite())
        .collect();
    let mut grounding = Grounding::default();
    if let Some((normal, pivot)) = fit_floor(&samples, fps) {
        let tilt = normal.angle_between(DVec3::Y);
        if tilt > 1e-6 {
            let q = DQuat::from_rotation_arc(normal, DVec3::Y);
            let turn = |p: &mut Vec3| *p = (pivot + q * (p.as_dvec3() - pivot)).as_vec3();
            person.joints.iter_mut().for_each(turn);
            if let Some(rot) = &mut person.rotations {
                rot.root_translation.iter_mut().for_each(turn);
                let per_frame = rot.local.len().checked_div(frames).unwrap_or(0);
                for root in rot.local.iter_mut().step_by(per_frame.max(1)) {
                    *root = (q * root.as_dquat()).normalize().as_quat();
                }
            }
            grounding.tilt_deg = tilt.to_degrees() as f32;
        }
    }
    let heights: Vec<f32> = (0..frames)
        .map(|t| lower_toe(&person.joints, t).y)
        .filter(|y| y.is_finite())
        .collect();
    if let Some(h) = percentile(heights, GROUND_PERCENTILE) {
        let shift = GROUND_CLEARANCE_M - h;
        for p in &mut person.joints {
            p.y += shift;
        }
        if let Some(rot) = &mut person.rotations {
            rot.root_translation.iter_mut().for_each(|p| p.y += shift);
        }
        grounding.shift_m = shift;
    }
    grounding
}

/// The `q`-quantile (0–1, nearest rank below) of finite values; `None` when empty.
pub(super) fn percentile(mut v: Vec<f32>, q: f64) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f32::total_cmp);
    let i = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).floor() as usize;
    Some(v[i])
}

/// Length of the windows whose lowest foot samples stand for the floor, seconds.
const FLOOR_WINDOW_S: f64 = 1.0;
/// Fraction of each window's samples (the lowest) averaged into its floor point.
const FLOOR_LOW_FRACTION: f64 = 0.1;
/// Ridge weight of the floor slope, m²: slopes measured over less horizontal spread (standard
/// deviation) than ≈ 0.3 m shrink towards level.
const FLOOR_RIDGE_M2: f64 = 0.3 * 0.3;

/// Fit the floor `y = a·x + b·z + c` under per-frame foot samples: each window of
/// [`FLOOR_WINDOW_S`] gives one floor point (the mean of its [`FLOOR_LOW_FRACTION`] lowest
/// samples, so every part of the path counts once whatever the foot does in between); a
/// ridge-regularised least-squares plane through the points, refitted once without outliers
/// (residual beyond 3 robust standard deviations and 1 cm); the tilt capped at
/// [`MAX_LEVEL_TILT_DEG`]. Returns the unit normal (y > 0) and a point on the plane.
fn fit_floor(samples: &[DVec3], fps: f64) -> Option<(DVec3, DVec3)> {
    let window = if fps.is_finite() && fps > 0.0 {
        ((FLOOR_WINDOW_S * fps).round() as usize).max(1)
    } else {
        samples.len().max(1)
    };
    let points: Vec<DVec3> = samples
        .chunks(window)
        .filter(|c| c.len() * 2 >= window.min(samples.len()))
        .map(|chunk| {
            let mut c = chunk.to_vec();
            c.sort_by(|u, v| u.y.total_cmp(&v.y));
            let k = ((c.len() as f64 * FLOOR_LOW_FRACTION).ceil() as usize).clamp(1, c.len());
            c[..k].iter().copied().sum::<DVec3>() / k as f64
        })
        .collect();
    let plane = |pts: &[DVec3]| -> Option<(f64, f64, DVec3)> {
        if pts.is_empty() {
            return None;
        }
        let n = pts.len() as f64;
        let centre = pts.iter().copied().sum::<DVec3>() / n;
        let (mut sxx, mut sxz, mut szz, mut sxy, mut szy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for p in pts {
            let d = *p - centre;
            sxx += d.x * d.x;
            sxz += d.x * d.z;
            szz += d.z * d.z;
            sxy += d.x * d.y;
            szy += d.z * d.y;
        }
        let ridge = FLOOR_RIDGE_M2 * n;
        let (m00, m01, m11) = (sxx + ridge, sxz, szz + ridge);
        let det = m00 * m11 - m01 * m01;
        if !(det.is_finite() && det > 0.0) {
            return None;
        }
        let a = (m11 * sxy - m01 * szy) / det;
        let b = (m00 * szy - m01 * sxy) / det;
        Some((a, b, centre))
    };
    let (mut a, mut b, mut centre) = plane(&points)?;
    let residual =
        |p: &DVec3, a: f64, b: f64, c: DVec3| p.y - c.y - a * (p.x - c.x) - b * (p.z - c.z);
    let mut abs: Vec<f32> = points
        .iter()
        .map(|p| residual(p, a, b, centre).abs() as f32)
        .collect();
    abs.sort_by(f32::total_cmp);
    let mad = f64::from(abs[abs.len() / 2]) * 1.4826;
    let limit = (3.0 * mad).max(0.01);
    let inliers: Vec<DVec3> = points
        .iter()
        .copied()
        .filter(|p| residual(p, a, b, centre).abs() <= limit)
        .collect();
    if inliers.len() < points.len()
        && let Some(refit) = plane(&inliers)
    {
        (a, b, centre) = refit;
    }
    let mut normal = DVec3::new(-a, 1.0, -b).normalize();
    let max = MAX_LEVEL_TILT_DEG.to_radians();
    if normal.angle_between(DVec3::Y) > max {
        let horizontal = DVec3::new(normal.x, 0.0, normal.z).normalize_or_zero();
        normal = DVec3::Y * max.cos() + horizontal * max.sin();
    }
    normal.is_finite().then_some((normal, centre))
}
