//! Stage 1 — arm cylinders (SPEC §5 "Cylinders", paper §3.2 "Regularization", §4 ">2 people").
//!
//! For one hand and one contact phase, with wrist `w_l` and elbow `e_l` in the object frame at
//! each contact frame `l`:
//!
//! 1. **Outliers**: mean `μ` and sample covariance `Σ` of the wrist positions (`1/(K−1)`, or 0 for
//!    one frame), regularised as `Σ + λI` with `λ = max(min-variance, 1e-6·tr Σ)` so that one
//!    frame, identical frames or collinear wrists stay invertible; frames with
//!    `(w − μ)ᵀ(Σ + λI)⁻¹(w − μ) > chi2` (`χ²₃(0.80) = 4.642`) are dropped (single pass, as in the
//!    paper; at least the frame with the smallest distance always stays). With `K` frames the
//!    largest possible distance² is `(K−1)²/K`, so outliers can only be found for `K ≥ 7`.
//! 2. `w̄` = mean inlier wrist; per inlier frame `l`: `p_upper = w̄ + (e_l − w_l)`,
//!    `p_lower = w̄ − δ(e_l − w_l)`; radius `r`.
//! 3. The **mean cylinder** of a phase is `w̄ + ā`, `w̄ − δā` with `ā` the mean inlier arm
//!    `e_l − w_l` ([`Cylinders::mean_segment`]).
//!
//! **Repulsion** ([`repel`], >2 people): two arm cylinders *collide* when they belong to different
//! persons, their contact ranges share a frame, and the distance between their mean segments is
//! `< r₁ + r₂ + margin` (i.e. they are treated as capsules, a superset of capped cylinders).
//! Pairs are resolved one at a time (Gauss–Seidel sweeps, at most `repulsion-iterations` sweeps):
//! the push direction `n` is the unit vector between the closest points of the two segments
//! (from the other to this one; for touching segments the normal of both axes, or any
//! perpendicular of a parallel axis); each cylinder translates rigidly (mean wrist and every
//! per-frame base) by half the missing clearance, `±n·(r₁ + r₂ + margin − d)/2`. Moving convex
//! sets apart along `n` by `k` raises their distance by at least `k`, so each push clears its
//! pair. When a mesh is given, during the first half of the sweeps each push is first projected
//! onto the tangent plane of the object at that cylinder's mean wrist (keeping the wrists on the
//! object surface rather than pushing them off or into it), unless that tangent component is
//! shorter than half of `n`; the later sweeps push along `n` itself so the loop converges.

use glam::{DMat3, DVec3, Vec3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geom::mesh_query::MeshQuery;
use crate::graph::step::{ParamError, check_non_negative, check_positive};
use crate::motion::contact::joint_in_object;
use crate::scene::Hand;
use crate::scene::phases::{FrameRange, Phase};
use crate::scene::{ObjectTrack, Person};

/// Parameters of the arm cylinders (SPEC §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct CylinderParams {
    /// Cylinder radius, metres (default 0.07).
    pub radius: f32,
    /// Elongation factor of the lower base, δ (default 0.8).
    pub delta: f32,
    /// Squared-Mahalanobis outlier threshold (default χ²₃(0.80) = 4.642).
    pub chi2: f64,
    /// Floor of the covariance regularisation λ, m² (default 1e-6, i.e. 1 mm).
    pub min_variance: f64,
    /// Extra clearance required between cylinders of different persons, metres (default 0.005).
    pub repulsion_margin: f32,
    /// Most repulsion sweeps over all pairs (default 200).
    pub repulsion_iterations: usize,
}

impl Default for CylinderParams {
    fn default() -> Self {
        Self {
            radius: 0.07,
            delta: 0.8,
            chi2: 4.642,
            min_variance: 1e-6,
            repulsion_margin: 0.005,
            repulsion_iterations: 200,
        }
    }
}

impl CylinderParams {
    /// Range checks, naming the kebab-case key.
    pub fn check(&self) -> Result<(), ParamError> {
        check_positive("radius", self.radius)?;
        check_non_negative("delta", self.delta)?;
        check_positive("chi2", self.chi2)?;
        check_positive("min-variance", self.min_variance)?;
        check_non_negative("repulsion-margin", self.repulsion_margin)
    }
}

/// Why no cylinder could be built.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum CylinderError {
    /// No frame had finite wrist and elbow positions.
    #[error("no contact frame has finite wrist and elbow positions")]
    NoFrames,
    /// The frame, wrist and elbow lists differ in length.
    #[error("{frames} frames but {wrists} wrists and {elbows} elbows")]
    LengthMismatch {
        /// Number of frames.
        frames: usize,
        /// Number of wrist positions.
        wrists: usize,
        /// Number of elbow positions.
        elbows: usize,
    },
}

/// A capped cylinder axis: the centres of its upper (elbow side) and lower (hand side) bases.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Centre of the upper base, object frame.
    pub upper: Vec3,
    /// Centre of the lower base, object frame.
    pub lower: Vec3,
}

impl Segment {
    /// The part of the axis from the point at signed offset `from` (metres along the axis from
    /// `wrist`'s projection, positive towards `upper`) down to `lower`; e.g. `from = −0.02` with
    /// `wrist = w̄` gives SPEC's late-stage "w̄ − 0.02 m down to p_lower". A degenerate axis is
    /// returned unchanged.
    pub fn lower_part(&self, wrist: Vec3, from: f32) -> Segment {
        let axis = self.upper - self.lower;
        let len = axis.length();
        if len <= 1e-9 || !len.is_finite() {
            return *self;
        }
        let u = axis / len;
        let s = ((wrist - self.lower).dot(u) + from).clamp(0.0, len);
        Segment {
            upper: self.lower + u * s,
            lower: self.lower,
        }
    }

    fn translate(&mut self, d: Vec3) {
        self.upper += d;
        self.lower += d;
    }
}

/// One frame's cylinder.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CylinderFrame {
    /// Scene frame index.
    pub frame: usize,
    /// `p_upper = w̄ + (e_l − w_l)`, object frame.
    pub upper: Vec3,
    /// `p_lower = w̄ − δ(e_l − w_l)`, object frame.
    pub lower: Vec3,
}

impl CylinderFrame {
    /// The axis of this frame's cylinder.
    pub fn segment(&self) -> Segment {
        Segment {
            upper: self.upper,
            lower: self.lower,
        }
    }
}

/// The cylinders of one hand in one contact phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cylinders {
    /// `w̄`, the mean inlier wrist, object frame.
    pub mean_wrist: Vec3,
    /// The inlier scene frames, ascending.
    pub inliers: Vec<usize>,
    /// One cylinder per inlier frame, in the order of `inliers`.
    pub frames: Vec<CylinderFrame>,
    /// Radius, metres.
    pub radius: f32,
    /// Elongation factor δ used for the lower bases.
    pub delta: f32,
}

impl Cylinders {
    /// The mean cylinder axis `(w̄ + ā, w̄ − δā)`, `ā` the mean inlier arm `e − w`.
    pub fn mean_segment(&self) -> Segment {
        let n = self.frames.len().max(1) as f32;
        let arm = self
            .frames
            .iter()
            .map(|f| (f.upper - f.lower) / (1.0 + self.delta))
            .sum::<Vec3>()
            / n;
        Segment {
            upper: self.mean_wrist + arm,
            lower: self.mean_wrist - self.delta * arm,
        }
    }

    /// Translate every part rigidly by `d`.
    pub fn translate(&mut self, d: Vec3) {
        self.mean_wrist += d;
        for f in &mut self.frames {
            f.upper += d;
            f.lower += d;
        }
    }
}

/// Build the cylinders from object-frame wrist and elbow positions at the given scene `frames`
/// (three equally long lists; frames with non-finite positions are skipped).
pub fn cylinders_from_arm(
    frames: &[usize],
    wrists: &[Vec3],
    elbows: &[Vec3],
    params: &CylinderParams,
) -> Result<Cylinders, CylinderError> {
    if frames.len() != wrists.len() || frames.len() != elbows.len() {
        return Err(CylinderError::LengthMismatch {
            frames: frames.len(),
            wrists: wrists.len(),
            elbows: elbows.len(),
        });
    }
    let mut data: Vec<(usize, DVec3, DVec3)> = frames
        .iter()
        .zip(wrists.iter().zip(elbows))
        .filter(|(_, (w, e))| w.is_finite() && e.is_finite())
        .map(|(&f, (w, e))| (f, w.as_dvec3(), e.as_dvec3()))
        .collect();
    data.sort_by_key(|d| d.0);
    data.dedup_by_key(|d| d.0);
    if data.is_empty() {
        return Err(CylinderError::NoFrames);
    }

    let d2 = mahalanobis2(
        &data.iter().map(|d| d.1).collect::<Vec<_>>(),
        params.min_variance,
    );
    let mut keep: Vec<bool> = d2.iter().map(|&d| d <= params.chi2).collect();
    if !keep.iter().any(|&k| k) {
        let best = (0..d2.len())
            .min_by(|&a, &b| d2[a].total_cmp(&d2[b]))
            .unwrap_or(0);
        keep[best] = true;
    }
    let inl: Vec<&(usize, DVec3, DVec3)> = data
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(d, _)| d)
        .collect();
    let mean = inl.iter().map(|d| d.1).sum::<DVec3>() / inl.len() as f64;
    let delta = f64::from(params.delta);
    Ok(Cylinders {
        mean_wrist: mean.as_vec3(),
        inliers: inl.iter().map(|d| d.0).collect(),
        frames: inl
            .iter()
            .map(|&&(frame, w, e)| CylinderFrame {
                frame,
                upper: (mean + (e - w)).as_vec3(),
                lower: (mean - delta * (e - w)).as_vec3(),
            })
            .collect(),
        radius: params.radius,
        delta: params.delta,
    })
}

/// Squared Mahalanobis distances of `points` to their mean under the regularised covariance.
fn mahalanobis2(points: &[DVec3], min_variance: f64) -> Vec<f64> {
    let n = points.len();
    let mean = points.iter().copied().sum::<DVec3>() / n as f64;
    let mut cov = DMat3::ZERO;
    for p in points {
        let d = *p - mean;
        cov += DMat3::from_cols(d * d.x, d * d.y, d * d.z);
    }
    if n > 1 {
        cov *= 1.0 / (n - 1) as f64;
    }
    let trace = cov.x_axis.x + cov.y_axis.y + cov.z_axis.z;
    let lambda = min_variance.max(1e-6 * trace);
    let inv = (cov + DMat3::from_diagonal(DVec3::splat(lambda))).inverse();
    points
        .iter()
        .map(|p| {
            let d = *p - mean;
            let v = d.dot(inv * d);
            if v.is_finite() {
                v.max(0.0)
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

/// The cylinders of `person`'s `hand` over the given scene frames (object frame from `track`).
pub fn arm_cylinders(
    person: &Person,
    hand: Hand,
    track: &ObjectTrack,
    frames: &[usize],
    params: &CylinderParams,
) -> Result<Cylinders, CylinderError> {
    let wrists = joint_in_object(person, hand.wrist_joint(), track);
    let elbows = joint_in_object(person, hand.elbow_joint(), track);
    let (mut fs, mut ws, mut es) = (Vec::new(), Vec::new(), Vec::new());
    for &f in frames {
        if let (Some(Some(w)), Some(Some(e))) = (wrists.get(f), elbows.get(f)) {
            fs.push(f);
            ws.push(*w);
            es.push(*e);
        }
    }
    cylinders_from_arm(&fs, &ws, &es, params)
}

/// The cylinders of one contact phase: its observed frames (the grasp batch), or every contact
/// frame when none was observed.
pub fn phase_cylinders(
    person: &Person,
    hand: Hand,
    track: &ObjectTrack,
    phase: &Phase,
    params: &CylinderParams,
) -> Result<Cylinders, CylinderError> {
    let frames: Vec<usize> = if phase.observed.is_empty() {
        phase.contact.frames().collect()
    } else {
        phase.observed.clone()
    };
    arm_cylinders(person, hand, track, &frames, params)
}

/// Distance from `point` to the solid capped cylinder of axis `segment` and `radius` (0 inside).
/// A degenerate axis (length ≤ 1e-9) is treated as a ball of `radius` around `segment.lower`.
pub fn distance_outside(segment: &Segment, radius: f32, point: Vec3) -> f32 {
    let axis = segment.upper - segment.lower;
    let len = axis.length();
    let rel = point - segment.lower;
    if len <= 1e-9 || !len.is_finite() {
        return (rel.length() - radius).max(0.0);
    }
    let u = axis / len;
    let t = rel.dot(u);
    let radial = (rel - u * t).length();
    let dr = (radial - radius).max(0.0);
    let dt = (-t).max(t - len).max(0.0);
    (dr * dr + dt * dt).sqrt()
}

/// Closest points `(on a, on b)` of two segments (Ericson, *Real-Time Collision Detection* 5.1.9).
pub fn closest_points(a: &Segment, b: &Segment) -> (Vec3, Vec3) {
    let (p1, q1, p2, q2) = (
        a.lower.as_dvec3(),
        a.upper.as_dvec3(),
        b.lower.as_dvec3(),
        b.upper.as_dvec3(),
    );
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (aa, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    const EPS: f64 = 1e-18;
    let (s, t) = if aa <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if aa <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / aa).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = aa * e - b * b;
            let mut s = if denom > EPS * aa * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / aa).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / aa).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    ((p1 + d1 * s).as_vec3(), (p2 + d2 * t).as_vec3())
}

/// Distance between two segments.
pub fn segment_distance(a: &Segment, b: &Segment) -> f32 {
    let (ca, cb) = closest_points(a, b);
    ca.distance(cb)
}

/// One arm cylinder taking part in the repulsion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmCylinder {
    /// Person index (cylinders of the same person never repel).
    pub person: usize,
    /// The hand.
    pub hand: Hand,
    /// The contact range of the phase (cylinders repel only when these share a frame).
    pub contact: FrameRange,
    /// The cylinders, translated in place by [`repel`].
    pub cylinders: Cylinders,
}

/// What [`repel`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RepulsionReport {
    /// Sweeps run.
    pub iterations: usize,
    /// Pair pushes applied.
    pub pushes: usize,
    /// Whether no colliding pair is left.
    pub converged: bool,
}

/// Push apart the cylinders of different persons until no pair collides (see the module
/// documentation); `mesh` (object frame) keeps the pushes tangential to the surface when given.
pub fn repel(
    arms: &mut [ArmCylinder],
    mesh: Option<&MeshQuery>,
    params: &CylinderParams,
) -> RepulsionReport {
    let margin = params.repulsion_margin.max(0.0);
    let sweeps = params.repulsion_iterations;
    let mut pushes = 0;
    let pairs: Vec<(usize, usize)> = (0..arms.len())
        .flat_map(|i| (i + 1..arms.len()).map(move |j| (i, j)))
        .filter(|&(i, j)| {
            arms[i].person != arms[j].person && arms[i].contact.intersects(&arms[j].contact)
        })
        .collect();
    let mut segs: Vec<Segment> = arms.iter().map(|a| a.cylinders.mean_segment()).collect();
    let radii: Vec<f32> = arms.iter().map(|a| a.cylinders.radius).collect();
    let collides = |segs: &[Segment], i: usize, j: usize| -> Option<(f32, f32)> {
        let need = radii[i] + radii[j] + margin;
        let d = segment_distance(&segs[i], &segs[j]);
        (d.is_finite() && d < need).then_some((d, need))
    };
    for sweep in 0..sweeps {
        let tangential = mesh.filter(|_| sweep < sweeps / 2);
        let mut any = false;
        for &(i, j) in &pairs {
            let Some((d, need)) = collides(&segs, i, j) else {
                continue;
            };
            any = true;
            pushes += 1;
            let n = push_direction(&segs[i], &segs[j], &arms[i].cylinders, &arms[j].cylinders);
            // Slightly more than half the missing clearance, so float rounding cannot stall.
            let k = (need - d) * 0.5 + 1e-6 * need.max(1.0);
            let di = surface_push(tangential, arms[i].cylinders.mean_wrist, n) * k;
            let dj = surface_push(tangential, arms[j].cylinders.mean_wrist, -n) * k;
            arms[i].cylinders.translate(di);
            arms[j].cylinders.translate(dj);
            segs[i].translate(di);
            segs[j].translate(dj);
        }
        if !any {
            return RepulsionReport {
                iterations: sweep,
                pushes,
                converged: true,
            };
        }
    }
    let converged = pairs.iter().all(|&(i, j)| collides(&segs, i, j).is_none());
    RepulsionReport {
        iterations: sweeps,
        pushes,
        converged,
    }
}

/// Unit direction pushing segment `a` away from `b`.
fn push_direction(a: &Segment, b: &Segment, ca: &Cylinders, cb: &Cylinders) -> Vec3 {
    let (pa, pb) = closest_points(a, b);
    let d = pa - pb;
    let len = d.length();
    if len > 1e-6 {
        return d / len;
    }
    // Touching axes: the common normal, else any perpendicular of the axis.
    let (ua, ub) = (a.upper - a.lower, b.upper - b.lower);
    let mut n = ua.cross(ub);
    if n.length_squared() <= 1e-12 {
        let axis = if ua.length_squared() > 1e-12 { ua } else { ub };
        n = if axis.length_squared() > 1e-12 {
            axis.any_orthonormal_vector()
        } else {
            Vec3::X
        };
    }
    let n = n.normalize_or(Vec3::X);
    let hint = ca.mean_wrist - cb.mean_wrist;
    if n.dot(hint) < 0.0 { -n } else { n }
}

/// `n` projected on the tangent plane at `wrist` when it keeps at least half its length.
fn surface_push(mesh: Option<&MeshQuery>, wrist: Vec3, n: Vec3) -> Vec3 {
    let Some(sp) = mesh.and_then(|m| m.project(wrist)) else {
        return n;
    };
    let t = n - sp.normal * n.dot(sp.normal);
    let len = t.length();
    if len >= 0.5 && len.is_finite() {
        t / len
    } else {
        n
    }
}

#[cfg(test)]
#[path = "cylinder_tests.rs"]
mod tests;
