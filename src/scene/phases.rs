//! Contact phases (SPEC §5): per hand of every person, the frame ranges of approach, holding and
//! release, and the object's moving segments. Made by [`crate::motion::contact`]; read by the
//! grasp and hand stages, the metrics and the plots.

use serde::{Deserialize, Serialize};

use super::Hand;

/// A half-open frame range `[start, end)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FrameRange {
    /// First frame.
    pub start: usize,
    /// One past the last frame.
    pub end: usize,
}

impl FrameRange {
    /// `[start, end)`.
    pub fn new(start: usize, end: usize) -> Self {
        Self { start, end }
    }

    /// Number of frames (0 when `end ≤ start`).
    pub fn len(&self) -> usize {
        self.end.saturating_sub(self.start)
    }

    /// Whether the range holds no frame.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether frame `t` is in the range.
    pub fn contains(&self, t: usize) -> bool {
        self.start <= t && t < self.end
    }

    /// The frames of the range.
    pub fn frames(&self) -> std::ops::Range<usize> {
        self.start..self.end.max(self.start)
    }

    /// Whether the two ranges share a frame.
    pub fn intersects(&self, other: &FrameRange) -> bool {
        self.start.max(other.start) < self.end.min(other.end)
    }
}

/// The interaction a contact phase belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Interaction {
    /// One person moves the object.
    Single,
    /// Several persons move it together.
    Joint,
    /// It passes from one person to the next.
    Handover,
    /// Contact while the object rests (only with `static-contacts`).
    Static,
}

/// One contact phase of one hand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Phase {
    /// Pre-contact range (ends at `contact.start`).
    pub pre: FrameRange,
    /// Contact range.
    pub contact: FrameRange,
    /// Post-contact range (starts at `contact.end`).
    pub post: FrameRange,
    /// The frames of `contact` whose smoothed label was `true` (sorted), the grasp batch.
    pub observed: Vec<usize>,
    /// The interaction the phase belongs to.
    pub interaction: Interaction,
}

/// Per-frame label of a hand.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PhaseLabel {
    /// Not interacting.
    #[default]
    None,
    /// Approaching (pre-contact).
    Pre,
    /// Holding (contact).
    Contact,
    /// Releasing (post-contact).
    Post,
}

/// A moving segment of the object and how the refinement explained it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MovingSegment {
    /// The moving frames.
    pub range: FrameRange,
    /// The applied interaction, `None` when nobody was in contact.
    pub interaction: Option<Interaction>,
    /// Indices of the persons holding the object during the segment.
    pub holders: Vec<usize>,
}

/// The contact phases of every hand of every person.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactPhases {
    /// Number of frames `T`.
    pub frames: usize,
    /// Object moving labels, `T`.
    pub moving: Vec<bool>,
    /// Moving segments in time order.
    pub segments: Vec<MovingSegment>,
    /// Per person, per hand (`[left, right]`), the phases in time order (disjoint contact ranges).
    pub hands: Vec<[Vec<Phase>; 2]>,
}

impl ContactPhases {
    /// The phases of `hand` of person `person` (empty for an unknown person).
    pub fn phases(&self, person: usize, hand: Hand) -> &[Phase] {
        self.hands
            .get(person)
            .map(|h| h[hand.index()].as_slice())
            .unwrap_or(&[])
    }

    /// Per-frame labels of one hand, `T` long (contact wins over pre/post).
    pub fn labels(&self, person: usize, hand: Hand) -> Vec<PhaseLabel> {
        let mut out = vec![PhaseLabel::None; self.frames];
        let phases = self.phases(person, hand);
        for (range, label) in phases
            .iter()
            .flat_map(|p| [(p.pre, PhaseLabel::Pre), (p.post, PhaseLabel::Post)])
            .chain(phases.iter().map(|p| (p.contact, PhaseLabel::Contact)))
        {
            for t in range.frames().take_while(|&t| t < self.frames) {
                out[t] = label;
            }
        }
        out
    }
}
