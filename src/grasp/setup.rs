//! The whole scene: cylinders of every (person, hand, contact phase), the bad-input checks and
//! fallbacks, and one batch optimisation per phase.
//!
//! - **Too few frames**: a phase whose batch frames (its observed frames, or all its contact
//!   frames when none was observed) number fewer than `min-frames` (3) is skipped with a
//!   `tracing::warn!` and a [`NoteKind::Skipped`] note.
//! - **Non-finite arm data**: frames whose wrist or elbow is not finite are dropped by the
//!   cylinder fit; when none is left the phase is an error ([`GraspError::Cylinder`]).
//! - **A cylinder that misses the object**: when the smallest SDF value along the mean cylinder
//!   axis (33 samples) exceeds `r + reach-margin`, every cylinder of the phase is translated
//!   along `−∇sdf` at the closest axis sample until that sample is `r/2` from the surface
//!   (the cylinder then overlaps the object and `E_reg` stays on); recorded as a
//!   [`NoteKind::CylinderMoved`] note. `mean_wrist` and `drift` keep referring to the input `w̄`.
//! - **A hand out of reach** (a mochi addition, `hand-reach` 0.035 m, 0 = off): the whole axis
//!   may pass near the object (a forearm through a stool's seat) while the hand's part of it,
//!   from `w̄` to `p_lower` (17 samples), stays away: the arm hangs beside or under the object
//!   and the hand, held in the cylinder, ends up touching it with the heel only or not at all.
//!   When that part's smallest SDF value exceeds `hand-reach`, every cylinder of the phase is
//!   translated along `−∇sdf` at its closest sample by that sample's distance, onto the surface
//!   where it is flat ([`HAND_REACH_TARGET`]); also a [`NoteKind::CylinderMoved`] note. Checked
//!   after the two fallbacks above (at most one of the three moves a phase).
//! - **A wrist inside the object** (a mochi addition, `inside-margin` 0.05 m, 0 = off): noisy
//!   captures (SPEC §9's 15 cm root noise) often put the whole arm into the object, so the
//!   cylinder bounds the hand to the object's interior and the optimum is a hand squeezed out
//!   sideways with little contact. When `sdf(w̄) < −inside-margin`, every cylinder of the phase
//!   is translated along `∇sdf(w̄)` until `w̄` lies [`INSIDE_TARGET`] outside the surface (the
//!   composer's wrist offset; the forearm direction is kept); also a
//!   [`NoteKind::CylinderMoved`] note.
//! - **≥ 3 persons**: the cylinders are pushed apart with [`repel`] first (object mesh given).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::batch::{BatchConfig, InitAt, PhaseId, optimise_phase};
use super::energy::{EnergyWeights, HandModel, ObjectModel, RegWeight};
use super::optimize::{AnnealParams, PerturbParams, Problem};
use super::refine::RefineParams;
use super::settle::SettleParams;
use super::types::{GraspInit, GraspNote, Grasps, NoteKind};
use super::volume::SampleGrid;
use crate::geom::mesh_query::MeshQuery;
use crate::geom::sdf::SdfGrid;
use crate::geom::surface::sample_surface;
use crate::graph::step::{ParamError, check_count, check_non_negative};
use crate::hand::{HandError, HandModels};
use crate::motion::cylinder::{
    ArmCylinder, CylinderError, CylinderParams, Cylinders, phase_cylinders, repel,
};
use crate::scene::Hand;
use crate::scene::Scene;
use crate::scene::phases::ContactPhases;
use crate::seed::{GRASP_SURFACE_TAG, tagged};

/// Parameters of the grasp optimisation (the `grasp` step's params).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct GraspParams {
    /// Optimisation steps per candidate (default 6000).
    pub steps: usize,
    /// Most frames per phase (default 32).
    pub frames: usize,
    /// Wrist-orientation perturbations per frame (default 8).
    pub perturbations: usize,
    /// Largest wrist-orientation perturbation, degrees (default 15).
    pub orientation_deg: f32,
    /// Energy weights.
    pub weights: EnergyWeights,
    /// `λ_reg` (default 100).
    pub lambda_reg: f32,
    /// `cylinder` (paper) or `random` (no-cylinder ablation).
    pub init: GraspInit,
    /// Wrist position of the cylinder init: `upper` (SPEC) or `wrist`.
    pub init_at: InitAt,
    /// The arm cylinders.
    pub cylinder: CylinderParams,
    /// Object-pose perturbation.
    pub perturbation: PerturbParams,
    /// The annealing schedule (its step count is `steps`).
    pub anneal: AnnealParams,
    /// Object surface samples for `E_pen` (default 2000).
    pub samples: usize,
    /// Fewest batch frames a phase needs (default 3).
    pub min_frames: usize,
    /// Slack beyond `r` before a cylinder counts as missing the object (m, default 0.02).
    pub reach_margin: f32,
    /// Depth of the mean wrist inside the object from which the cylinders are moved out (m,
    /// default 0.05, 0 = off).
    pub inside_margin: f32,
    /// Distance from the object beyond which the hand's part of the cylinder axis (`w̄` to
    /// `p_lower`) counts as out of reach and the cylinders are moved onto the surface (m,
    /// default 0.035, 0 = off).
    pub hand_reach: f32,
    /// Settling of the chosen grasp onto the surface (a mochi addition, on by default).
    pub settle: SettleParams,
    /// Contact refinement of the settled grasp (a mochi addition, on by default).
    pub refine: RefineParams,
    /// Lowest-energy candidates settled and refined before the choice (default 4, 1..=64).
    pub polish: usize,
}

impl Default for GraspParams {
    fn default() -> Self {
        Self {
            steps: 6000,
            frames: 32,
            perturbations: 8,
            orientation_deg: 15.0,
            weights: EnergyWeights::default(),
            lambda_reg: 100.0,
            init: GraspInit::Cylinder,
            init_at: InitAt::Upper,
            cylinder: CylinderParams::default(),
            perturbation: PerturbParams::default(),
            anneal: AnnealParams::default(),
            samples: 2000,
            min_frames: 3,
            reach_margin: 0.02,
            inside_margin: 0.05,
            hand_reach: 0.035,
            settle: SettleParams::default(),
            refine: RefineParams::default(),
            polish: 4,
        }
    }
}

impl GraspParams {
    /// An error naming the key path for unusable values.
    pub fn check(&self) -> Result<(), ParamError> {
        check_count("frames", self.frames, 1..=usize::MAX)?;
        check_count("perturbations", self.perturbations, 1..=usize::MAX)?;
        check_non_negative("orientation-deg", self.orientation_deg)?;
        check_non_negative("lambda-reg", self.lambda_reg)?;
        check_non_negative("reach-margin", self.reach_margin)?;
        check_non_negative("inside-margin", self.inside_margin)?;
        check_non_negative("hand-reach", self.hand_reach)?;
        check_count("samples", self.samples, 1..=usize::MAX)?;
        check_count("polish", self.polish, 1..=64)?;
        self.weights.check().map_err(|e| e.under("weights"))?;
        self.cylinder.check().map_err(|e| e.under("cylinder"))?;
        self.perturbation
            .check()
            .map_err(|e| e.under("perturbation"))?;
        self.anneal.check().map_err(|e| e.under("anneal"))?;
        self.settle.check().map_err(|e| e.under("settle"))?;
        self.refine.check().map_err(|e| e.under("refine"))
    }

    /// The schedule with `steps` applied.
    pub fn schedule(&self) -> AnnealParams {
        AnnealParams {
            steps: self.steps,
            ..self.anneal.clone()
        }
    }

    /// The batch layout.
    pub fn batch(&self) -> BatchConfig {
        BatchConfig {
            frames: self.frames,
            perturbations: self.perturbations,
            orientation: self.orientation_deg.to_radians(),
            init: self.init,
            init_at: self.init_at,
            settle: self.settle.clone(),
            refine: self.refine.clone(),
            polish: self.polish,
        }
    }
}

/// Errors of the grasp optimisation.
#[derive(Debug, thiserror::Error)]
pub enum GraspError {
    /// The cylinders of a phase could not be built.
    #[error("person {person} {hand:?} hand, phase {phase}: {source}")]
    Cylinder {
        /// Person.
        person: usize,
        /// Hand.
        hand: Hand,
        /// Phase.
        phase: usize,
        /// Cause.
        #[source]
        source: CylinderError,
    },
    /// A phase's optimisation failed (degenerate data).
    #[error("person {person} {hand:?} hand, phase {phase}: {source}")]
    Phase {
        /// Person.
        person: usize,
        /// Hand.
        hand: Hand,
        /// Phase.
        phase: usize,
        /// Cause.
        #[source]
        source: HandError,
    },
    /// The hand asset or the object is unusable.
    #[error("{0}")]
    Input(String),
}

/// The grasp models of both sides of `hands` (`[left, right]`).
pub fn hand_models(hands: &HandModels) -> [HandModel; 2] {
    let [left, right] = hands.hands.clone();
    [HandModel::new(left), HandModel::new(right)]
}

/// The `E_pen` sample grid of a mesh: `n` area-weighted surface samples.
pub fn surface_grid(mesh: &crate::scene::Mesh, n: usize, seed: u64) -> SampleGrid {
    let pts: Vec<Vec3> = sample_surface(mesh, n, seed)
        .into_iter()
        .map(|s| s.0)
        .collect();
    SampleGrid::new(&pts, 0.02)
}

/// The sample of `n + 1` evenly spaced points from `a` to `b` with the smallest finite SDF value.
fn closest_sample(sdf: &SdfGrid, a: Vec3, b: Vec3, n: usize) -> Option<(Vec3, f32)> {
    (0..=n)
        .map(|i| a.lerp(b, i as f32 / n as f32))
        .map(|p| (p, sdf.sample(p)))
        .filter(|(_, s)| s.is_finite())
        .min_by(|x, y| x.1.total_cmp(&y.1))
}

/// Translates `cylinders` along `−∇sdf(at)` by `s − target`, `s = sdf(at)`; `None` where the
/// gradient vanishes, else the length of the move.
fn move_towards(
    cylinders: &mut Cylinders,
    sdf: &SdfGrid,
    at: Vec3,
    s: f32,
    target: f32,
) -> Option<f32> {
    let g = sdf.gradient(at).normalize_or_zero();
    if g == Vec3::ZERO {
        return None;
    }
    let shift = -g * (s - target);
    cylinders.translate(shift);
    Some(shift.length())
}

/// Moves `cylinders` onto the object when their mean axis misses it (see the module
/// documentation); returns the reason when it did.
pub fn reach_fallback(cylinders: &mut Cylinders, sdf: &SdfGrid, margin: f32) -> Option<String> {
    let seg = cylinders.mean_segment();
    let (best, s) = closest_sample(sdf, seg.upper, seg.lower, 32)?;
    let r = cylinders.radius;
    if s <= r + margin {
        return None;
    }
    let moved = move_towards(cylinders, sdf, best, s, 0.5 * r)?;
    Some(format!(
        "cylinder axis is {s:.3} m from the object (> r + margin = {:.3} m); moved by {moved:.3} m \
         towards the surface",
        r + margin,
    ))
}

/// Moves `cylinders` until the hand's part of their mean axis touches the object when that
/// part stays farther than `reach` from it (see the module documentation); returns the reason
/// when it did. `reach = 0` turns it off.
pub fn hand_reach_fallback(cylinders: &mut Cylinders, sdf: &SdfGrid, reach: f32) -> Option<String> {
    if reach <= 0.0 {
        return None;
    }
    let seg = cylinders.mean_segment();
    let (best, s) = closest_sample(sdf, cylinders.mean_wrist, seg.lower, 16)?;
    if s <= reach {
        return None;
    }
    let moved = move_towards(cylinders, sdf, best, s, HAND_REACH_TARGET)?;
    Some(format!(
        "the hand's part of the cylinder axis is {s:.3} m from the object (> hand-reach = \
         {reach:.3} m); moved by {moved:.3} m towards the surface"
    ))
}

/// Where [`hand_reach_fallback`] puts the closest point of the hand's axis part: on the
/// surface (m), so that the palm, a centimetre or two off the axis, can lie on it.
pub const HAND_REACH_TARGET: f32 = 0.0;

/// How far outside the surface [`inside_fallback`] puts the mean wrist (m).
pub const INSIDE_TARGET: f32 = 0.005;

/// Moves `cylinders` out of the object when their mean wrist lies deeper than `margin` inside
/// it (see the module documentation); returns the reason when it did. `margin = 0` turns it off.
pub fn inside_fallback(cylinders: &mut Cylinders, sdf: &SdfGrid, margin: f32) -> Option<String> {
    let w = cylinders.mean_wrist;
    let s = sdf.sample(w);
    if margin <= 0.0 || !s.is_finite() || s >= -margin {
        return None;
    }
    let g = sdf.gradient(w).normalize_or_zero();
    if g == Vec3::ZERO {
        return None;
    }
    let mut shift = g * (INSIDE_TARGET - s);
    // The SDF gradient is a local direction: step until the wrist is really outside.
    for _ in 0..4 {
        let d = sdf.sample(w + shift);
        if !d.is_finite() || d >= 0.5 * INSIDE_TARGET {
            break;
        }
        shift += sdf.gradient(w + shift).normalize_or_zero() * (INSIDE_TARGET - d);
    }
    cylinders.translate(shift);
    Some(format!(
        "mean wrist is {:.3} m inside the object (> inside-margin = {margin:.3} m); cylinders \
         moved by {:.3} m out of it",
        -s,
        shift.length()
    ))
}

/// Largest median `|sdf|` (m) at the mesh's vertices for an SDF that belongs to the mesh.
pub const SDF_MATCH_TOLERANCE: f32 = 0.005;

/// Checks that `sdf` was baked from `mesh` (as the scene uses it): the median `|sdf|` over up
/// to 256 evenly chosen vertices must be at most [`SDF_MATCH_TOLERANCE`]. Catches an SDF baked
/// from the file of a mesh that `compose` turned, or from another object.
pub fn check_sdf_matches(mesh: &crate::scene::Mesh, sdf: &SdfGrid) -> Result<(), GraspError> {
    let n = mesh.vertices.len();
    if n == 0 {
        return Err(GraspError::Input("the object mesh has no vertex".into()));
    }
    let step = n.div_ceil(256);
    let mut d: Vec<f32> = mesh
        .vertices
        .iter()
        .step_by(step)
        .map(|v| sdf.sample(*v).abs())
        .collect();
    d.sort_by(f32::total_cmp);
    let median = d[d.len() / 2];
    if median.is_finite() && median <= SDF_MATCH_TOLERANCE {
        return Ok(());
    }
    Err(GraspError::Input(format!(
        "the SDF does not belong to the scene's object mesh (median |sdf| at its vertices is \
         {:.1} mm > {:.1} mm); bake it from the scene (`object-mesh` → `sdf.object`)",
        median * 1000.0,
        SDF_MATCH_TOLERANCE * 1000.0
    )))
}

/// Grasps for every (person, hand, contact phase) of `scene`. `progress(len, what)` makes the
/// per-phase progress bar.
pub fn grasp_scene(
    scene: &Scene,
    phases: &ContactPhases,
    sdf: &SdfGrid,
    params: &GraspParams,
    hand: &HandModels,
    seed: u64,
    progress: &dyn Fn(u64, &str) -> indicatif::ProgressBar,
) -> Result<Grasps, GraspError> {
    check_sdf_matches(&scene.mesh, sdf)?;
    let hands = hand_models(hand);
    let samples = surface_grid(&scene.mesh, params.samples, tagged(seed, GRASP_SURFACE_TAG));
    if samples.is_empty() {
        return Err(GraspError::Input(
            "the object mesh has no usable face".into(),
        ));
    }
    let mut notes = Vec::new();
    let mut arms: Vec<(usize, ArmCylinder)> = Vec::new();
    for (pi, person) in scene.persons.iter().enumerate() {
        for hand in Hand::BOTH {
            for (k, phase) in phases.phases(pi, hand).iter().enumerate() {
                let n = if phase.observed.is_empty() {
                    phase.contact.len()
                } else {
                    phase.observed.len()
                };
                let note = |kind, message: String| GraspNote {
                    person: pi,
                    hand,
                    phase: k,
                    kind,
                    message,
                };
                if n < params.min_frames {
                    let msg = format!("{n} frames (fewer than min-frames = {})", params.min_frames);
                    tracing::warn!(person = pi, ?hand, phase = k, "grasp skipped: {msg}");
                    notes.push(note(NoteKind::Skipped, msg));
                    continue;
                }
                let cyl = phase_cylinders(person, hand, &scene.object, phase, &params.cylinder)
                    .map_err(|source| GraspError::Cylinder {
                        person: pi,
                        hand,
                        phase: k,
                        source,
                    })?;
                arms.push((
                    k,
                    ArmCylinder {
                        person: pi,
                        hand,
                        contact: phase.contact,
                        cylinders: cyl,
                    },
                ));
            }
        }
    }
    let inputs: Vec<Vec3> = arms.iter().map(|a| a.1.cylinders.mean_wrist).collect();
    if scene.persons.len() >= 3 {
        let query = MeshQuery::new(&scene.mesh).map_err(|e| GraspError::Input(e.to_string()))?;
        let mut list: Vec<ArmCylinder> = arms.iter().map(|a| a.1.clone()).collect();
        let report = repel(&mut list, Some(&query), &params.cylinder);
        tracing::debug!(?report, "cylinders repelled");
        for (a, c) in arms.iter_mut().zip(list) {
            a.1 = c;
        }
    }
    let schedule = params.schedule();
    let batch = params.batch();
    let mut grasps = Vec::new();
    for ((k, arm), input) in arms.iter_mut().zip(inputs) {
        let (pi, hand) = (arm.person, arm.hand);
        let moved = inside_fallback(&mut arm.cylinders, sdf, params.inside_margin)
            .or_else(|| reach_fallback(&mut arm.cylinders, sdf, params.reach_margin))
            .or_else(|| hand_reach_fallback(&mut arm.cylinders, sdf, params.hand_reach));
        if let Some(msg) = moved {
            tracing::warn!(person = pi, ?hand, phase = *k, "grasp fallback: {msg}");
            notes.push(GraspNote {
                person: pi,
                hand,
                phase: *k,
                kind: NoteKind::CylinderMoved,
                message: msg,
            });
        }
        let hand_model = &hands[hand.index()];
        let problem = Problem {
            hand: hand_model,
            object: ObjectModel {
                sdf,
                samples: &samples,
            },
            weights: &params.weights,
            reg: RegWeight::new(params.init, params.lambda_reg),
            anneal: &schedule,
            perturb: &params.perturbation,
        };
        let id = PhaseId {
            person: pi,
            hand,
            phase: *k,
            contact: arm.contact,
        };
        let n = batch.frames.min(arm.cylinders.frames.len()) * batch.perturbations;
        let pb = progress(n as u64, &format!("grasp p{pi} {hand:?} #{k}"));
        let mut g =
            optimise_phase(&problem, &arm.cylinders, &batch, &id, seed, &pb).map_err(|source| {
                GraspError::Phase {
                    person: pi,
                    hand,
                    phase: *k,
                    source,
                }
            })?;
        pb.finish_and_clear();
        let wrist = glam::Vec3::from_slice(&g.h[3..6]);
        g.mean_wrist = input;
        g.drift = wrist.distance(input);
        grasps.push(g);
    }
    grasps.sort_by_key(|g| (g.person, g.hand.index(), g.phase));
    Ok(Grasps {
        grasps,
        candidates: batch.frames * batch.perturbations,
        steps: params.steps,
        notes,
    })
}
