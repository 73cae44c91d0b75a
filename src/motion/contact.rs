//! Stage 1 — contact labels and contact phases (SPEC §5, paper §3.2 "Identifying Contact Phase").
//!
//! Pipeline, for a scene of `T` frames at `fps`, with `w = max(1, round(window·fps))` frames
//! (6 at 30 fps, 4 at 20 fps, 12 at 60 fps):
//!
//! 1. **Raw hand labels** ([`raw_hand_contact`]): frame `t` is in contact when the *signed*
//!    distance from the wrist, mapped into the object frame, to the mesh is `< distance` (a wrist
//!    inside the object counts as contact). Missing or non-finite data → `false`.
//! 2. **Smoothing** ([`smooth_labels`]), the sliding-window rule: a *closing* then an *opening*
//!    with the window `w` — every run of `false` strictly between two `true` frames and shorter
//!    than `w` becomes `true`; then every run of `true` shorter than `min(w, T)` becomes `false`.
//!    So gaps of ≤ `w − 1` frames are bridged and blips of ≤ `w − 1` frames are dropped.
//! 3. **Object moving** ([`object_moving`]): with `h = max(1, ⌊w/2⌋)`, the speed at `t` is the
//!    displacement between frames `max(t−h, 0)` and `min(t+h, T−1)` divided by their time span
//!    (likewise the rotation angle for the angular speed); moving when the speed exceeds
//!    `moving-speed` or the angular speed exceeds `moving-angular-speed`; the labels are then
//!    smoothed with the rule of step 2.
//! 4. **Refinement** ([`refine_contacts`]), the paper's rule "when an object is in motion at
//!    least one person must be in contact", per *moving segment* `M = [s, e)` (a run of moving
//!    frames). Person `p` *participates* in `M` when its contact (either hand) covers at least
//!    `need = min(w, |M|)` frames of `M`; a hand of a participant takes part when it alone covers
//!    `need` frames (otherwise the participant's hand with the most frames does). Scenario:
//!    - forced by `scenario`, or, for [`Scenario::Auto`]: no participant → the segment stays
//!      untouched (recorded with `interaction: None`, no contact is invented for a person who
//!      never came near); one → [`Interaction::Single`]; several → [`Interaction::Joint`] when the
//!      frames of `M` where ≥ 2 participants are in contact make up at least `joint-fraction` of
//!      the frames where ≥ 1 is, else [`Interaction::Handover`];
//!    - **single / joint**: each participant's contact is exactly `M` (forced `single` keeps only
//!      the participant with the most contact frames);
//!    - **handover**: participants ordered by their first contact frame in `M`; each one's
//!      contact is its own span in `M` (first to last contact frame), the first starts at `s`,
//!      the last ends at `e`, and consecutive participants overlap by at least
//!      `handover-overlap` (a gap or a shorter overlap is replaced by an overlap of that length
//!      centred on it). The union is then exactly `M`.
//!
//!    **Object at rest**: contact runs that touch no moving segment are dropped (hands merely near
//!    a resting object get no phase), unless `static-contacts` is set, in which case each such
//!    smoothed run becomes a phase with [`Interaction::Static`].
//! 5. **Phases**: each contact range `[s, e)` gets a pre range `[s − round(pre·fps), s)` and a
//!    post range `[e, e + round(post·fps))`, clipped to `[0, T)`; between two phases of the same
//!    hand the gap is split at its midpoint so that a post range never overlaps the next pre range.
//!
//! Output types are serde-serialisable (they are cached).

use glam::{DQuat, Vec3};
use serde::{Deserialize, Serialize};

use crate::geom::mesh_query::MeshQuery;
use crate::graph::step::{ParamError, check_non_negative, check_positive, check_range};
use crate::scene::phases::{ContactPhases, FrameRange, Interaction, MovingSegment, Phase};
use crate::scene::{Hand, ObjectTrack, Person};

/// Which multi-person scenario the refinement applies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// Decide per moving segment (see the module documentation).
    #[default]
    Auto,
    /// Joint manipulation: every participant holds the object for the whole motion.
    Joint,
    /// Handover: participants hold it in turn with short overlaps.
    Handover,
    /// Single person: only the main participant holds it.
    Single,
}

/// Parameters of the contact labels and phases (SPEC §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ContactParams {
    /// Wrist-to-surface distance below which a hand is in contact, metres (default 0.08).
    pub distance: f64,
    /// Smoothing window, seconds (default 0.2 = 6 frames at 30 fps).
    pub window: f64,
    /// Object speed above which it moves, m/s (default 0.03).
    pub moving_speed: f64,
    /// Object angular speed above which it moves, degrees/s (default 5).
    pub moving_angular_speed: f64,
    /// Length of the pre-contact phase, seconds (default 1).
    pub pre_phase: f64,
    /// Length of the post-contact phase, seconds (default 1).
    pub post_phase: f64,
    /// Scenario of the refinement (default auto).
    pub scenario: Scenario,
    /// Auto: fraction of the touched moving frames held by ≥ 2 participants at or above which
    /// the segment is a joint manipulation (default 0.5).
    pub joint_fraction: f64,
    /// Handover: least overlap of consecutive holders, seconds (default 0.2).
    pub handover_overlap: f64,
    /// Keep contact runs while the object is at rest as static phases (default false).
    pub static_contacts: bool,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            distance: 0.08,
            window: 0.2,
            moving_speed: 0.03,
            moving_angular_speed: 5.0,
            pre_phase: 1.0,
            post_phase: 1.0,
            scenario: Scenario::Auto,
            joint_fraction: 0.5,
            handover_overlap: 0.2,
            static_contacts: false,
        }
    }
}

impl ContactParams {
    /// Range checks, naming the kebab-case key.
    pub fn check(&self) -> Result<(), ParamError> {
        check_positive("distance", self.distance)?;
        check_positive("window", self.window)?;
        check_positive("moving-speed", self.moving_speed)?;
        check_positive("moving-angular-speed", self.moving_angular_speed)?;
        check_non_negative("pre-phase", self.pre_phase)?;
        check_non_negative("post-phase", self.post_phase)?;
        check_non_negative("handover-overlap", self.handover_overlap)?;
        check_range("joint-fraction", self.joint_fraction, 0.0..=1.0)
    }

    /// The smoothing window in frames at `fps`: `max(1, round(window·fps))`.
    pub fn window_frames(&self, fps: f64) -> usize {
        seconds_to_frames(self.window, fps).max(1)
    }
}

/// `round(seconds·fps)`, 0 for invalid input.
fn seconds_to_frames(seconds: f64, fps: f64) -> usize {
    let f = (seconds * fps).round();
    if f.is_finite() && f > 0.0 {
        f.min(u32::MAX as f64) as usize
    } else {
        0
    }
}

/// Raw (unsmoothed) contact labels of one hand, `T = track.poses.len()` long: signed
/// wrist-to-surface distance in the object frame `< params.distance`.
pub fn raw_hand_contact(
    person: &Person,
    hand: Hand,
    track: &ObjectTrack,
    mesh: &MeshQuery,
    params: &ContactParams,
) -> Vec<bool> {
    let j = hand.wrist_joint();
    let usable = j < person.num_joints;
    track
        .poses
        .iter()
        .enumerate()
        .map(|(t, pose)| {
            if !usable || t >= person.frames() {
                return false;
            }
            let w = pose.inverse_transform_point(person.joint(t, j));
            // signed < threshold ⇔ unsigned < threshold or inside; the inside test (the costlier
            // one on open meshes) only runs for points beyond the threshold. NaN compares false.
            let d = mesh.distance(w);
            f64::from(d) < params.distance || (d.is_finite() && mesh.contains(w))
        })
        .collect()
}

/// Smoothed contact labels of one hand, `T = track.poses.len()` long (raw labels, then
/// [`smooth_labels`] with the window at `fps`).
pub fn hand_contact_labels(
    person: &Person,
    hand: Hand,
    track: &ObjectTrack,
    mesh: &MeshQuery,
    fps: f64,
    params: &ContactParams,
) -> Vec<bool> {
    let raw = raw_hand_contact(person, hand, track, mesh, params);
    smooth_labels(&raw, params.window_frames(fps))
}

/// The runs of `true` in `labels`, in order.
pub fn runs(labels: &[bool]) -> Vec<FrameRange> {
    let mut out = Vec::new();
    let mut start = None;
    for (t, &l) in labels.iter().enumerate() {
        match (l, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                out.push(FrameRange::new(s, t));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(FrameRange::new(s, labels.len()));
    }
    out
}

/// Closing then opening with a window of `window` frames: interior `false` runs shorter than
/// `window` become `true`, then `true` runs shorter than `min(window, len)` become `false`.
pub fn smooth_labels(labels: &[bool], window: usize) -> Vec<bool> {
    let window = window.max(1);
    let mut out = labels.to_vec();
    let on = runs(labels);
    for pair in on.windows(2) {
        if pair[1].start - pair[0].end < window {
            out[pair[0].end..pair[1].start].fill(true);
        }
    }
    let min_run = window.min(labels.len());
    for r in runs(&out) {
        if r.len() < min_run {
            out[r.frames()].fill(false);
        }
    }
    out
}

/// Object moving labels, `T = track.poses.len()` long (see step 3 of the module documentation).
pub fn object_moving(track: &ObjectTrack, fps: f64, params: &ContactParams) -> Vec<bool> {
    let n = track.poses.len();
    if n < 2 || !(fps.is_finite() && fps > 0.0) {
        return vec![false; n];
    }
    let w = params.window_frames(fps);
    let h = (w / 2).max(1);
    let speed_limit = params.moving_speed;
    let angular_limit = params.moving_angular_speed.to_radians();
    let raw: Vec<bool> = (0..n)
        .map(|t| {
            let (a, b) = (t.saturating_sub(h), (t + h).min(n - 1));
            let dt = (b - a) as f64 / fps;
            let (pa, pb) = (&track.poses[a], &track.poses[b]);
            let dist = f64::from(pb.translation.distance(pa.translation));
            let angle = rotation_angle(pa.rotation.as_dquat(), pb.rotation.as_dquat());
            let (speed, angular) = (dist / dt, angle / dt);
            // NaN compares false: non-finite poses never count as moving.
            speed > speed_limit || angular > angular_limit
        })
        .collect();
    smooth_labels(&raw, w)
}

/// Angle of the rotation taking `a` to `b`, radians in `[0, π]` (NaN for invalid quaternions).
fn rotation_angle(a: DQuat, b: DQuat) -> f64 {
    let (a, b) = (a.normalize(), b.normalize());
    let d = a.inverse() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

/// The whole stage: smoothed labels of every hand, moving labels, refinement and phases.
/// `T = track.poses.len()`; `persons` are indexed as in the scene.
pub fn contact_phases(
    persons: &[Person],
    track: &ObjectTrack,
    mesh: &MeshQuery,
    fps: f64,
    params: &ContactParams,
) -> ContactPhases {
    let labels: Vec<[Vec<bool>; 2]> = persons
        .iter()
        .map(|p| Hand::BOTH.map(|h| hand_contact_labels(p, h, track, mesh, fps, params)))
        .collect();
    let moving = object_moving(track, fps, params);
    refine_contacts(&labels, &moving, fps, params)
}

/// Refine smoothed hand labels (`hand_labels[person][hand]`, each ideally `T` long; shorter
/// vectors read as `false`, longer ones are cut) against the moving labels (`T` long) into
/// contact phases (steps 4–5 of the module documentation).
pub fn refine_contacts(
    hand_labels: &[[Vec<bool>; 2]],
    moving: &[bool],
    fps: f64,
    params: &ContactParams,
) -> ContactPhases {
    let n = moving.len();
    let labels: Vec<[Vec<bool>; 2]> = hand_labels
        .iter()
        .map(|hands| {
            hands.clone().map(|mut l| {
                l.resize(n, false);
                l
            })
        })
        .collect();
    let w = params.window_frames(fps);
    let overlap = seconds_to_frames(params.handover_overlap, fps).max(1);

    // (person, hand) → contact ranges with their interaction.
    let mut contacts: Vec<[Vec<(FrameRange, Interaction)>; 2]> =
        vec![[Vec::new(), Vec::new()]; labels.len()];
    let mut segments = Vec::new();
    let moving_runs = runs(moving);
    for &m in &moving_runs {
        let (interaction, holders) = refine_segment(&labels, m, w, overlap, params);
        for (p, hands, range) in &holders {
            for &h in hands {
                contacts[*p][h.index()].push((*range, interaction.unwrap_or(Interaction::Single)));
            }
        }
        segments.push(MovingSegment {
            range: m,
            interaction,
            holders: holders.iter().map(|(p, _, _)| *p).collect(),
        });
    }
    if params.static_contacts {
        for (p, hands) in labels.iter().enumerate() {
            for h in Hand::BOTH {
                for r in runs(&hands[h.index()]) {
                    if !moving_runs.iter().any(|m| m.intersects(&r)) {
                        contacts[p][h.index()].push((r, Interaction::Static));
                    }
                }
            }
        }
    }

    let pre = seconds_to_frames(params.pre_phase, fps);
    let post = seconds_to_frames(params.post_phase, fps);
    let hands = contacts
        .into_iter()
        .enumerate()
        .map(|(p, per_hand)| {
            let mut i = 0;
            per_hand.map(|ranges| {
                let phases = build_phases(ranges, &labels[p][i], n, pre, post);
                i += 1;
                phases
            })
        })
        .collect();
    ContactPhases {
        frames: n,
        moving: moving.to_vec(),
        segments,
        hands,
    }
}

/// One holder of a segment: person, its hands, its contact range.
type Holder = (usize, Vec<Hand>, FrameRange);

/// Scenario and holders of one moving segment `m`.
fn refine_segment(
    labels: &[[Vec<bool>; 2]],
    m: FrameRange,
    w: usize,
    overlap: usize,
    params: &ContactParams,
) -> (Option<Interaction>, Vec<Holder>) {
    let need = w.min(m.len()).max(1);
    let count = |l: &[bool]| l[m.frames()].iter().filter(|&&b| b).count();
    let either = |p: usize, t: usize| labels[p][0][t] || labels[p][1][t];

    // Participants with their hands and contact-frame counts.
    let mut part: Vec<(usize, Vec<Hand>, usize)> = Vec::new();
    for (p, hands) in labels.iter().enumerate() {
        let n_p = m.frames().filter(|&t| either(p, t)).count();
        if n_p < need {
            continue;
        }
        let per_hand = Hand::BOTH.map(|h| count(&hands[h.index()]));
        let mut hs: Vec<Hand> = Hand::BOTH
            .into_iter()
            .filter(|h| per_hand[h.index()] >= need)
            .collect();
        if hs.is_empty() {
            hs.push(if per_hand[1] > per_hand[0] {
                Hand::Right
            } else {
                Hand::Left
            });
        }
        part.push((p, hs, n_p));
    }
    if part.is_empty() {
        return (None, Vec::new());
    }
    let interaction = match params.scenario {
        _ if part.len() == 1 => Interaction::Single,
        Scenario::Single => Interaction::Single,
        Scenario::Joint => Interaction::Joint,
        Scenario::Handover => Interaction::Handover,
        Scenario::Auto => {
            let (mut shared, mut touched) = (0usize, 0usize);
            for t in m.frames() {
                let k = part.iter().filter(|(p, _, _)| either(*p, t)).count();
                shared += usize::from(k >= 2);
                touched += usize::from(k >= 1);
            }
            if shared as f64 >= params.joint_fraction * touched as f64 {
                Interaction::Joint
            } else {
                Interaction::Handover
            }
        }
    };
    let holders = match interaction {
        Interaction::Single => {
            // The participant with the most contact frames (first on ties).
            let best = part
                .iter()
                .enumerate()
                .max_by_key(|(i, (_, _, n))| (*n, std::cmp::Reverse(*i)))
                .map(|(i, _)| i)
                .unwrap_or(0);
            let (p, hs, _) = part.swap_remove(best);
            vec![(p, hs, m)]
        }
        Interaction::Joint | Interaction::Static => {
            part.into_iter().map(|(p, hs, _)| (p, hs, m)).collect()
        }
        Interaction::Handover => handover(part, m, overlap, &either),
    };
    (Some(interaction), holders)
}

/// Handover ranges: own spans, first from `m.start`, last to `m.end`, consecutive overlaps of at
/// least `overlap` frames (clipped to `m`).
fn handover(
    part: Vec<(usize, Vec<Hand>, usize)>,
    m: FrameRange,
    overlap: usize,
    either: &dyn Fn(usize, usize) -> bool,
) -> Vec<Holder> {
    let mut spans: Vec<(usize, Vec<Hand>, usize, usize)> = part
        .into_iter()
        .map(|(p, hs, _)| {
            let first = m.frames().find(|&t| either(p, t)).unwrap_or(m.start);
            let last = m.frames().rev().find(|&t| either(p, t)).unwrap_or(first);
            (p, hs, first, last + 1)
        })
        .collect();
    spans.sort_by_key(|(p, _, a, b)| (*a, *b, *p));
    if let Some(first) = spans.first_mut() {
        first.2 = m.start;
    }
    if let Some(last) = spans.last_mut() {
        last.3 = m.end;
    }
    for i in 1..spans.len() {
        let (b_prev, a_next) = (spans[i - 1].3 as i64, spans[i].2 as i64);
        if b_prev < a_next + overlap as i64 {
            let mid = (b_prev + a_next).div_euclid(2);
            let half_lo = (overlap / 2) as i64;
            let half_hi = overlap as i64 - half_lo;
            let new_a = (mid - half_lo).clamp(m.start as i64, a_next);
            let new_b = (mid + half_hi).clamp(b_prev, m.end as i64);
            spans[i].2 = new_a as usize;
            spans[i - 1].3 = new_b as usize;
        }
    }
    spans
        .into_iter()
        .map(|(p, hs, a, b)| (p, hs, FrameRange::new(a, b)))
        .collect()
}

/// Sorted, merged phases of one hand with pre/post ranges; `labels` is the hand's smoothed labels.
fn build_phases(
    mut ranges: Vec<(FrameRange, Interaction)>,
    labels: &[bool],
    n: usize,
    pre: usize,
    post: usize,
) -> Vec<Phase> {
    ranges.retain(|(r, _)| !r.is_empty());
    ranges.sort_by_key(|(r, _)| (r.start, r.end));
    let mut merged: Vec<(FrameRange, Interaction)> = Vec::new();
    for (r, i) in ranges {
        match merged.last_mut() {
            Some((last, _)) if r.start <= last.end => last.end = last.end.max(r.end),
            _ => merged.push((r, i)),
        }
    }
    let k = merged.len();
    (0..k)
        .map(|i| {
            let (c, interaction) = merged[i];
            let lo = if i == 0 {
                0
            } else {
                let prev = merged[i - 1].0.end;
                prev + (c.start - prev) / 2
            };
            let hi = if i + 1 == k {
                n
            } else {
                let next = merged[i + 1].0.start;
                c.end + (next - c.end) / 2
            };
            Phase {
                pre: FrameRange::new(c.start.saturating_sub(pre).max(lo), c.start),
                contact: c,
                post: FrameRange::new(c.end, (c.end + post).min(hi).min(n).max(c.end)),
                observed: c
                    .frames()
                    .filter(|&t| labels.get(t) == Some(&true))
                    .collect(),
                interaction,
            }
        })
        .collect()
}

/// Wrist positions of `person`'s `hand` in the object frame, `T = track.poses.len()` long
/// (`None` where data is missing or non-finite).
pub fn wrist_in_object(person: &Person, hand: Hand, track: &ObjectTrack) -> Vec<Option<Vec3>> {
    joint_in_object(person, hand.wrist_joint(), track)
}

/// Positions of joint `j` of `person` in the object frame, `T = track.poses.len()` long
/// (`None` where data is missing or non-finite).
pub fn joint_in_object(person: &Person, j: usize, track: &ObjectTrack) -> Vec<Option<Vec3>> {
    track
        .poses
        .iter()
        .enumerate()
        .map(|(t, pose)| {
            if j >= person.num_joints || t >= person.frames() {
                return None;
            }
            let p = pose.inverse_transform_point(person.joint(t, j));
            p.is_finite().then_some(p)
        })
        .collect()
}

#[cfg(test)]
#[path = "contact_tests.rs"]
mod tests;
