//! Contact metrics (SPEC §7): contact precision / recall / F1 against ground truth, contact
//! coverage (CC) and hand–object penetration.
//!
//! **Per-frame contact** *(OMOMO / CHOIS)*: a frame is in contact when the palm point of either
//! hand is within [`CONTACT_THRESHOLD`] = 6 cm of the object surface. The palm point is the mean of
//! the palm vertices when a hand mesh exists ([`palm_point_from_vertices`]), or, for joint-only
//! data, the wrist moved [`PALM_OFFSET`] = 8 cm further along the forearm (elbow → wrist)
//! ([`palm_point_from_joints`]).
//!
//! **Distances** come from the caller as a closure `dist(point, frame) -> f32`: the distance (m)
//! from a world point to the object surface at frame `frame` (the object posed by that frame's
//! pose), so any mesh query (an SDF, parry3d) plugs in. It may be unsigned or signed (negative
//! inside the object): a point counts as near when `dist < threshold`, so a point inside the
//! object always counts. A NaN distance never counts.
//!
//! **Scores**: precision = TP / (TP + FP), recall = TP / (TP + FN), F1 = 2PR / (P + R). Empty
//! denominators: precision is 1 when nothing is predicted (no false positive was made) and recall
//! is 1 when nothing is true (nothing could be missed); F1 is 0 when `P + R = 0`. So an empty
//! prediction of an empty truth scores 1 / 1 / 1, and an empty prediction of a non-empty truth
//! 1 / 0 / 0.
//!
//! **Coverage** and **penetration** are averaged over the caller's contact frames (a `T`-long
//! mask; usually the ground-truth or the predicted contact frames). Both are NaN (missing in the
//! table) without any contact frame.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::pose::{ShapeError, require_joint};
use crate::scene::{ELBOWS, Person, WRISTS};

/// Distance (m) from the wrist to the palm point along the forearm, for joint-only data.
pub const PALM_OFFSET: f32 = 0.08;
/// Palm-to-surface distance (m) below which a frame is in contact.
pub const CONTACT_THRESHOLD: f32 = 0.06;
/// Vertex-to-surface distance (m) below which a hand vertex covers the surface (CC).
pub const COVERAGE_THRESHOLD: f32 = 0.005;

/// Contact classification counts and scores.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactScores {
    /// TP / (TP + FP); 1 when nothing is predicted.
    pub precision: f64,
    /// TP / (TP + FN); 1 when nothing is true.
    pub recall: f64,
    /// 2PR / (P + R); 0 when `P + R = 0`.
    pub f1: f64,
    /// Frames predicted and true.
    pub tp: usize,
    /// Frames predicted but not true.
    pub fp: usize,
    /// Frames true but not predicted.
    pub fn_: usize,
}

impl ContactScores {
    /// Scores from counts, with the 0/0 conventions of the module documentation.
    pub fn from_counts(tp: usize, fp: usize, fn_: usize) -> Self {
        let ratio = |num: usize, den: usize| {
            if den == 0 {
                1.0
            } else {
                num as f64 / den as f64
            }
        };
        let precision = ratio(tp, tp + fp);
        let recall = ratio(tp, tp + fn_);
        let f1 = if precision + recall > 0.0 {
            2.0 * precision * recall / (precision + recall)
        } else {
            0.0
        };
        Self {
            precision,
            recall,
            f1,
            tp,
            fp,
            fn_,
        }
    }

    /// Pooled scores of several sequences or persons: counts summed, then scored.
    pub fn pooled(scores: &[ContactScores]) -> Self {
        let (tp, fp, fn_) = scores
            .iter()
            .fold((0, 0, 0), |(a, b, c), s| (a + s.tp, b + s.fp, c + s.fn_));
        Self::from_counts(tp, fp, fn_)
    }
}

/// Frame-by-frame scores of `predicted` against `truth` (both `T` long).
pub fn contact_scores(predicted: &[bool], truth: &[bool]) -> Result<ContactScores, ShapeError> {
    if predicted.len() != truth.len() {
        return Err(ShapeError::Mismatch {
            what: "frame counts of predicted and true contacts".into(),
            left: predicted.len(),
            right: truth.len(),
        });
    }
    let (mut tp, mut fp, mut fn_) = (0, 0, 0);
    for (&p, &g) in predicted.iter().zip(truth) {
        match (p, g) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, true) => fn_ += 1,
            (false, false) => {}
        }
    }
    Ok(ContactScores::from_counts(tp, fp, fn_))
}

/// Palm point of joint-only data: `wrist + 8 cm · (wrist − elbow)/‖wrist − elbow‖`. The wrist
/// itself when elbow and wrist coincide.
pub fn palm_point_from_joints(elbow: Vec3, wrist: Vec3) -> Vec3 {
    wrist + (wrist - elbow).normalize_or_zero() * PALM_OFFSET
}

/// Palm point of a hand mesh: the mean of its palm vertices; `None` without vertices.
pub fn palm_point_from_vertices(palm_vertices: &[Vec3]) -> Option<Vec3> {
    if palm_vertices.is_empty() {
        return None;
    }
    Some(palm_vertices.iter().copied().sum::<Vec3>() / palm_vertices.len() as f32)
}

/// Joint-only palm points of a person, `T` long, `[left, right]` per frame (elbows 18/19, wrists
/// 20/21; needs `J ≥ 22`).
pub fn palm_points(person: &Person) -> Result<Vec<[Vec3; 2]>, ShapeError> {
    let t = require_joint(person, WRISTS[1], "the joint-only palm point")?;
    Ok((0..t)
        .map(|f| {
            [0, 1].map(|h| {
                palm_point_from_joints(person.joint(f, ELBOWS[h]), person.joint(f, WRISTS[h]))
            })
        })
        .collect())
}

/// Per-frame contact flags from palm points (`T × 2`, any source): frame `t` is in contact when
/// `dist(palm, t) < threshold` for either hand.
pub fn contacts_from_palms(
    palms: &[[Vec3; 2]],
    dist: &dyn Fn(Vec3, usize) -> f32,
    threshold: f32,
) -> Vec<bool> {
    palms
        .iter()
        .enumerate()
        .map(|(t, hands)| hands.iter().any(|p| dist(*p, t) < threshold))
        .collect()
}

/// Per-frame contact flags (`T` long) of a joint-only person: either joint-only palm point within
/// [`CONTACT_THRESHOLD`] of the surface.
pub fn person_contacts(
    person: &Person,
    dist: &dyn Fn(Vec3, usize) -> f32,
) -> Result<Vec<bool>, ShapeError> {
    Ok(contacts_from_palms(
        &palm_points(person)?,
        dist,
        CONTACT_THRESHOLD,
    ))
}

fn check_mask<T>(per_frame: &[T], contact: &[bool], what: &str) -> Result<(), ShapeError> {
    if per_frame.len() != contact.len() {
        return Err(ShapeError::Mismatch {
            what: format!("frame counts of {what} and the contact mask"),
            left: per_frame.len(),
            right: contact.len(),
        });
    }
    Ok(())
}

/// Contact coverage (CC), % (0–100): over the frames `t` with `contact[t]`, the share of the hand
/// vertices `hand_vertices_per_frame[t]` (world, metres; both hands or one, as the caller
/// chooses) with `dist(v, t) <` [`COVERAGE_THRESHOLD`] = 5 mm, pooled over all those vertices.
/// Both inputs are `T` long. NaN when the contact frames hold no vertex.
pub fn contact_coverage(
    hand_vertices_per_frame: &[Vec<Vec3>],
    contact: &[bool],
    dist: &dyn Fn(Vec3, usize) -> f32,
) -> Result<f64, ShapeError> {
    check_mask(hand_vertices_per_frame, contact, "hand vertices")?;
    let (mut near, mut total) = (0usize, 0usize);
    for (t, verts) in hand_vertices_per_frame.iter().enumerate() {
        if !contact[t] {
            continue;
        }
        total += verts.len();
        near += verts
            .iter()
            .filter(|v| dist(**v, t) < COVERAGE_THRESHOLD)
            .count();
    }
    Ok(if total == 0 {
        f64::NAN
    } else {
        near as f64 / total as f64 * 100.0
    })
}

/// Hand–object penetration over the contact frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PenetrationStats {
    /// The metric: mean depth (cm) of the object surface samples inside the hand mesh, pooled over
    /// every inside sample of every contact frame; 0 when no sample is inside; NaN without
    /// contact frames.
    pub mean_depth_cm: f64,
    /// Deepest sample over the contact frames, cm (0 when none is inside; NaN without contact
    /// frames).
    pub max_depth_cm: f64,
    /// Number of inside samples counted.
    pub inside_samples: usize,
    /// Number of contact frames.
    pub contact_frames: usize,
}

/// Penetration from precomputed depths: `depths_per_frame[t]` holds the depth (m, positive) of
/// object surface samples inside the hand mesh at frame `t` — just the inside ones, or all samples
/// with outside ones ≤ 0: entries that are not positive and finite are ignored. Only the frames
/// with `contact[t]` count; both inputs are `T` long.
pub fn penetration_stats(
    depths_per_frame: &[Vec<f32>],
    contact: &[bool],
) -> Result<PenetrationStats, ShapeError> {
    check_mask(depths_per_frame, contact, "penetration depths")?;
    let (mut sum, mut max, mut inside, mut frames) = (0.0f64, 0.0f64, 0usize, 0usize);
    for (depths, _) in depths_per_frame.iter().zip(contact).filter(|(_, c)| **c) {
        frames += 1;
        for &d in depths {
            if d.is_finite() && d > 0.0 {
                sum += f64::from(d);
                max = max.max(f64::from(d));
                inside += 1;
            }
        }
    }
    let (mean, max) = match (frames, inside) {
        (0, _) => (f64::NAN, f64::NAN),
        (_, 0) => (0.0, 0.0),
        _ => (sum / inside as f64 * 100.0, max * 100.0),
    };
    Ok(PenetrationStats {
        mean_depth_cm: mean,
        max_depth_cm: max,
        inside_samples: inside,
        contact_frames: frames,
    })
}

/// Penetration (cm): [`PenetrationStats::mean_depth_cm`] of [`penetration_stats`].
pub fn penetration_depth_cm(
    depths_per_frame: &[Vec<f32>],
    contact: &[bool],
) -> Result<f64, ShapeError> {
    penetration_stats(depths_per_frame, contact).map(|s| s.mean_depth_cm)
}

/// Penetration depths from a hand SDF, ready for [`penetration_stats`]: for every contact frame
/// `t` (`contact` is `T` long), the depths `−hand_sdf(s, t)` of the `object_samples` `s` with a
/// negative value (inside the hand). `hand_sdf(sample, frame)` is the signed distance (m,
/// negative inside) of a sample — given as passed, typically in the object frame, so the closure
/// applies that frame's object pose — to the hand mesh at that frame. Non-contact frames are left
/// empty and not evaluated. Returns `T` vectors.
pub fn sample_depths(
    object_samples: &[Vec3],
    contact: &[bool],
    hand_sdf: &dyn Fn(Vec3, usize) -> f32,
) -> Vec<Vec<f32>> {
    contact
        .iter()
        .enumerate()
        .map(|(t, &c)| {
            if !c {
                return Vec::new();
            }
            object_samples
                .iter()
                .map(|s| -hand_sdf(*s, t))
                .filter(|d| *d > 0.0)
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::NUM_BODY_JOINTS;

    #[test]
    fn scores_from_counts() {
        let s = contact_scores(
            &[true, true, false, false, true],
            &[true, false, true, false, true],
        )
        .unwrap();
        assert_eq!((s.tp, s.fp, s.fn_), (2, 1, 1));
        assert!((s.precision - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.recall - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.f1 - 2.0 / 3.0).abs() < 1e-12);
        let perfect = contact_scores(&[true, false], &[true, false]).unwrap();
        assert_eq!(
            (perfect.precision, perfect.recall, perfect.f1),
            (1.0, 1.0, 1.0)
        );
    }

    #[test]
    fn zero_denominators() {
        // Nothing predicted, nothing true.
        let s = contact_scores(&[false; 4], &[false; 4]).unwrap();
        assert_eq!((s.precision, s.recall, s.f1), (1.0, 1.0, 1.0));
        // Nothing predicted, something true.
        let s = contact_scores(&[false; 3], &[true, false, true]).unwrap();
        assert_eq!((s.precision, s.recall, s.f1), (1.0, 0.0, 0.0));
        // Something predicted, nothing true.
        let s = contact_scores(&[true, false], &[false, false]).unwrap();
        assert_eq!((s.precision, s.recall, s.f1), (0.0, 1.0, 0.0));
        // Empty sequences.
        let s = contact_scores(&[], &[]).unwrap();
        assert_eq!(s.f1, 1.0);
        assert!(contact_scores(&[true], &[]).is_err());
        // Pooling sums counts.
        let a = ContactScores::from_counts(1, 0, 1);
        let b = ContactScores::from_counts(1, 2, 0);
        assert_eq!(
            ContactScores::pooled(&[a, b]),
            ContactScores::from_counts(2, 2, 1)
        );
    }

    #[test]
    fn palm_point() {
        let p = palm_point_from_joints(Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.3, 1.0, 0.0));
        assert!((p - Vec3::new(0.38, 1.0, 0.0)).length() < 1e-6);
        assert_eq!(palm_point_from_joints(Vec3::ONE, Vec3::ONE), Vec3::ONE);
        assert_eq!(
            palm_point_from_vertices(&[Vec3::ZERO, Vec3::new(2.0, 0.0, 4.0)]),
            Some(Vec3::new(1.0, 0.0, 2.0))
        );
        assert_eq!(palm_point_from_vertices(&[]), None);
    }

    #[test]
    fn per_frame_contact_of_a_person() {
        // Arms along +x: elbow at x = 0, wrist at x = 0.25 → palm point at x = 0.33. The object
        // surface is the plane x = s_t; distance |x − s_t|. Left arm at y = 1, right arm at y = 2.
        let planes = [0.40f32, 0.38, 0.30, 1.0];
        let t = planes.len();
        let joints = (0..t * NUM_BODY_JOINTS)
            .map(|i| {
                let j = i % NUM_BODY_JOINTS;
                let y = if j.is_multiple_of(2) { 1.0 } else { 2.0 };
                match j {
                    18 | 19 => Vec3::new(0.0, y, 0.0),
                    20 | 21 => Vec3::new(0.25, y, 0.0),
                    _ => Vec3::ZERO,
                }
            })
            .collect();
        let person = Person {
            name: "p".into(),
            num_joints: NUM_BODY_JOINTS,
            joints,
            rotations: None,
        };
        let dist = |p: Vec3, f: usize| (p.x - planes[f]).abs();
        // 0.07 → no, 0.05 → yes, 0.03 → yes, 0.67 → no.
        assert_eq!(
            person_contacts(&person, &dist).unwrap(),
            vec![false, true, true, false]
        );
        let few = Person {
            num_joints: 3,
            joints: vec![Vec3::ZERO; 6],
            ..person
        };
        assert!(person_contacts(&few, &dist).is_err());
    }

    #[test]
    fn coverage() {
        // Surface y = 0, signed (negative below). Frame 0: 1 of 4 vertices near (+ one inside);
        // frame 1 not a contact frame; frame 2: 2 of 2 near. Pooled (1 + 1 + 2) / 6.
        let verts = vec![
            vec![
                Vec3::new(0.0, 0.001, 0.0),
                Vec3::new(0.0, -0.02, 0.0),
                Vec3::new(0.0, 0.01, 0.0),
                Vec3::new(0.0, 0.2, 0.0),
            ],
            vec![Vec3::ZERO; 3],
            vec![Vec3::new(0.0, 0.004, 0.0), Vec3::new(0.0, 0.0, 0.0)],
        ];
        let dist = |p: Vec3, _: usize| p.y;
        let cc = contact_coverage(&verts, &[true, false, true], &dist).unwrap();
        assert!((cc - 4.0 / 6.0 * 100.0).abs() < 1e-9, "{cc}");
        assert!(
            contact_coverage(&verts, &[false; 3], &dist)
                .unwrap()
                .is_nan()
        );
        assert!(contact_coverage(&verts, &[true], &dist).is_err());
    }

    #[test]
    fn penetration() {
        let depths = vec![
            vec![0.01, 0.03, -0.5],
            vec![0.5],
            vec![f32::NAN, 0.02],
            vec![],
        ];
        let contact = [true, false, true, true];
        let s = penetration_stats(&depths, &contact).unwrap();
        assert_eq!((s.inside_samples, s.contact_frames), (3, 3));
        assert!((s.mean_depth_cm - 2.0).abs() < 1e-6, "{s:?}");
        assert!((s.max_depth_cm - 3.0).abs() < 1e-5);
        let none = penetration_stats(&[vec![], vec![-0.1]], &[true, true]).unwrap();
        assert_eq!((none.mean_depth_cm, none.max_depth_cm), (0.0, 0.0));
        assert!(penetration_depth_cm(&depths, &[false; 4]).unwrap().is_nan());
        assert!(penetration_depth_cm(&depths, &[true]).is_err());
    }

    #[test]
    fn penetration_from_an_sdf() {
        // Hand = ball of radius 0.05 at the origin at frame 0, far away at frame 1.
        let samples = [
            Vec3::ZERO,
            Vec3::new(0.04, 0.0, 0.0),
            Vec3::new(0.2, 0.0, 0.0),
        ];
        let sdf = |p: Vec3, t: usize| {
            let c = if t == 0 { Vec3::ZERO } else { Vec3::splat(9.0) };
            p.distance(c) - 0.05
        };
        let depths = sample_depths(&samples, &[true, true, false], &sdf);
        assert_eq!(depths.len(), 3);
        assert_eq!(depths[0].len(), 2);
        assert!(depths[1].is_empty() && depths[2].is_empty());
        let cm = penetration_depth_cm(&depths, &[true, true, false]).unwrap();
        // Depths 5 cm and 1 cm → mean 3 cm.
        assert!((cm - 3.0).abs() < 1e-5, "{cm}");
    }
}
