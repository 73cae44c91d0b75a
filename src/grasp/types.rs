//! The output of the grasp optimisation (SPEC §5): one optimised hand pose per person, hand and
//! contact phase, with every energy term recorded. Shared by the `grasp` step (producer), the
//! `transitions` step, the hand metrics and the exporters (consumers).

use crate::hand::POSE_DIM;
use crate::scene::Hand;
use crate::scene::phases::FrameRange;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// How the candidates of a phase were initialised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GraspInit {
    /// The paper's method: wrist at the cylinder's upper base, aligned with its axis, with the
    /// cylinder regulariser `E_reg` on.
    Cylinder,
    /// The no-cylinder ablation (paper §5.5): wrist 3–5 cm from the mean input wrist in a random
    /// direction, random orientation, no `E_reg`.
    Random,
}

/// The energy terms of one hand pose, unweighted (the weighted total is `total`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyTerms {
    /// The weighted sum that the optimiser minimised.
    pub total: f32,
    /// Force closure `‖nᵀG‖²_F` over the chosen contacts.
    pub fc: f32,
    /// `Σ |sdf(c_i)|` over the chosen contacts (m).
    pub dis: f32,
    /// Penetration of object surface samples into the hand (m, summed depths).
    pub pen: f32,
    /// Self-penetration of keypoint spheres (m, summed overlaps).
    pub spen: f32,
    /// Gaussian pose prior `‖(θ−μ)/σ‖²`.
    pub prior: f32,
    /// Cylinder regulariser (m, summed distances outside); 0 without a cylinder.
    pub reg: f32,
    /// Joint-limit penalty (rad, summed violations).
    pub joints: f32,
}

/// The optimised grasp of one hand in one contact phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseGrasp {
    /// Person index in the scene.
    pub person: usize,
    /// Which hand (the left hand uses the mirrored asset).
    pub hand: Hand,
    /// Index of the phase in `ContactPhases::phases(person, hand)`.
    pub phase: usize,
    /// The contact frames of the phase.
    pub contact: FrameRange,
    /// The hand pose `h` (SPEC §1): wrist rotation, wrist translation in the **object frame**,
    /// 15 finger rotations. Always `POSE_DIM` (51) long; see [`PhaseGrasp::pose`].
    pub h: Vec<f32>,
    /// The energy terms of `h` with the object unperturbed.
    pub energy: EnergyTerms,
    /// The candidate vertex indices of the final contact points: hand-mesh vertex indices, each
    /// one of the asset's `contact_vertices`.
    pub contacts: Vec<u32>,
    /// `w̄`, the mean inlier input wrist, object frame.
    pub mean_wrist: Vec3,
    /// Distance of the grasp's wrist from `w̄` (m): the "semantic drift" of the ablation.
    pub drift: f32,
    /// Fraction of hand vertices inside the mean cylinder (r, p_upper, p_lower) of the phase.
    pub inside_cylinder: f32,
    /// Scene frame whose cylinder seeded the winning candidate.
    pub frame: usize,
    /// How the candidates were initialised.
    pub init: GraspInit,
}

impl PhaseGrasp {
    /// `h` as a fixed-size pose; `None` if it is not `POSE_DIM` long (a corrupt value).
    pub fn pose(&self) -> Option<[f32; POSE_DIM]> {
        self.h.as_slice().try_into().ok()
    }
}

/// Every grasp of a scene, ordered by (person, hand, phase).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Grasps {
    /// The grasps.
    pub grasps: Vec<PhaseGrasp>,
    /// Candidates per phase (frames × wrist perturbations).
    pub candidates: usize,
    /// Optimisation steps per candidate.
    pub steps: usize,
    /// Phases that were skipped or needed a fallback, with the reason.
    #[serde(default)]
    pub notes: Vec<GraspNote>,
}

/// What happened to a phase that could not be optimised as specified.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoteKind {
    /// Not optimised (e.g. fewer than 3 frames); no [`PhaseGrasp`] for it.
    Skipped,
    /// The cylinder axis missed the object, or its mean wrist lay inside it; the cylinders
    /// were moved onto the surface.
    CylinderMoved,
}

/// A recorded skip or fallback of one phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspNote {
    /// Person index.
    pub person: usize,
    /// Hand.
    pub hand: Hand,
    /// Phase index.
    pub phase: usize,
    /// Skip or fallback.
    pub kind: NoteKind,
    /// Human-readable reason.
    pub message: String,
}

impl Grasps {
    /// The grasp of `person`'s `hand` in its phase number `phase`, if it was optimised.
    pub fn get(&self, person: usize, hand: Hand, phase: usize) -> Option<&PhaseGrasp> {
        self.grasps
            .iter()
            .find(|g| g.person == person && g.hand == hand && g.phase == phase)
    }
}
