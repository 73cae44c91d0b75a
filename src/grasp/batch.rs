//! One phase's batch of candidates: frame choice, initialisation, parallel optimisation and the
//! choice of the result (SPEC §5 "Grasp optimisation").
//!
//! **Batch.** Up to `frames` cylinder frames evenly spread over the phase's inlier frames, ×
//! `perturbations` wrist orientations each (a rotation about a uniformly random axis by an angle
//! uniform in `[0, 15°]`, all `B` random).
//!
//! **Cylinder init.** Wrist at the frame's `p_upper` (or at `w̄` with `init-at = "wrist"`); the
//! fingers (`−x` for the right hand, `+x` for the left) along the axis towards `p_lower`; the
//! roll puts the palm normal (`−y`) on the direction from the wrist towards the object, taken as
//! `−∇sdf(w̄)` (the way to the nearest surface point from the mean wrist) projected
//! perpendicular to the axis; when that projection is too short (< 0.1, the object straight
//! along the axis) the direction from `w̄` to the centre of the SDF box is used instead, and
//! failing that any perpendicular. Fingers at the prior mean.
//!
//! **Random init** (ablation): wrist 3–5 cm from `w̄` in a uniformly random direction, a
//! uniformly random orientation, no `E_reg`.
//!
//! **Result.** Every candidate's final pose is re-evaluated with the object unperturbed (and the
//! late-stage cylinder) and ranked by its total (ties: the lowest candidate index). The
//! `polish` best (default 4; 1 is SPEC §5's plain best-of-batch) are each settled onto the
//! surface ([`super::settle`], unless `settle.enabled = false`), refined with a
//! contact-coverage pull ([`super::refine`], unless `refine.steps = 0`) and settled again; the
//! one with the lowest refined objective ([`super::refine::Refinement::objective`]: the SPEC
//! energy plus the coverage and inside terms) wins (ties: the better-ranked one), and its
//! energy terms are recorded for that final pose.
//! On the grasp benchmark (two seeds) `polish = 4` against 1 kept the mean coverage (≈ 30 %)
//! and cut the worst scene's mean penetration from 0.57 to 0.13 cm.
//!
//! **Determinism.** Candidate `c` of (person, hand, phase) draws from its own ChaCha8 stream
//! seeded by [`candidate_seed`]; results are collected in candidate order, so the output does
//! not depend on the number of rayon threads.

use glam::{Mat3, Quat, Vec3};
use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::energy::{Perturb, RegCylinder, Scratch, evaluate};
use super::optimize::{CandidateCylinder, Problem, optimise, random_rotation_within, random_unit};
use super::refine::{RefineParams, Refinement};
use super::settle::{SettleParams, settle};
use super::types::{GraspInit, PhaseGrasp};
use crate::hand::{HandError, POSE_DIM, forward};
use crate::motion::cylinder::{Cylinders, distance_outside};
use crate::scene::Hand;
use crate::scene::phases::FrameRange;
use crate::seed::sub_seed;

/// Where the cylinder init puts the wrist.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitAt {
    /// The frame's upper base `p_upper` (SPEC).
    #[default]
    Upper,
    /// The mean input wrist `w̄`.
    Wrist,
}

/// The batch layout.
#[derive(Clone, Debug, PartialEq)]
pub struct BatchConfig {
    /// Most frames per phase (SPEC 32).
    pub frames: usize,
    /// Wrist-orientation perturbations per frame (SPEC 8).
    pub perturbations: usize,
    /// Largest wrist-orientation perturbation (rad, SPEC 15°).
    pub orientation: f32,
    /// Initialisation.
    pub init: GraspInit,
    /// Wrist position of the cylinder init.
    pub init_at: InitAt,
    /// Settling of the chosen grasp ([`super::settle`]).
    pub settle: SettleParams,
    /// Contact refinement of the settled grasp ([`super::refine`]).
    pub refine: RefineParams,
    /// How many of the lowest-energy candidates are settled and refined (default 4); the
    /// one with the lowest refined objective wins.
    pub polish: usize,
}

impl Default for BatchConfig {
    fn default() -> Self {
        Self {
            frames: 32,
            perturbations: 8,
            orientation: 15f32.to_radians(),
            init: GraspInit::Cylinder,
            init_at: InitAt::Upper,
            settle: SettleParams::default(),
            refine: RefineParams::default(),
            polish: 4,
        }
    }
}

/// One candidate's result: its score (the total energy, or after polishing the refined
/// objective), pose, contacts and cylinder frame.
struct Candidate {
    score: f32,
    h: [f32; POSE_DIM],
    contacts: [u16; 4],
    frame: usize,
}

/// Which phase a batch optimises (for the seed and the result).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PhaseId {
    /// Person index.
    pub person: usize,
    /// Hand.
    pub hand: Hand,
    /// Phase index.
    pub phase: usize,
    /// Contact frames.
    pub contact: FrameRange,
}

/// The RNG seed of one candidate: the sub-seed of (person, hand, phase, candidate).
pub fn candidate_seed(seed: u64, id: &PhaseId, candidate: usize) -> u64 {
    sub_seed(
        seed,
        &[
            id.person as u64,
            id.hand.index() as u64,
            id.phase as u64,
            candidate as u64,
        ],
    )
}

/// `n` indices evenly spread over `0..len` (all of them when `len ≤ n`).
pub fn even_indices(len: usize, n: usize) -> Vec<usize> {
    if len <= n {
        return (0..len).collect();
    }
    if n <= 1 {
        return vec![0; n.min(len)];
    }
    (0..n)
        .map(|i| ((i * (len - 1)) as f64 / (n - 1) as f64).round() as usize)
        .collect()
}

/// The base wrist rotation of the cylinder init: fingers along `axis` (unit, towards `p_lower`),
/// palm normal on `palm` (made perpendicular to `axis`).
pub fn aligned_rotation(side: Hand, axis: Vec3, palm: Vec3) -> Mat3 {
    let finger_sign = if side == Hand::Right { -1.0 } else { 1.0 };
    let x = finger_sign * axis;
    let mut d = palm - axis * palm.dot(axis);
    if d.length_squared() < 1e-8 {
        d = axis.any_orthonormal_vector();
    }
    let y = -d.normalize();
    Mat3::from_cols(x, y, x.cross(y))
}

/// Palm direction at `mean_wrist` for an axis (see the module documentation).
fn palm_direction(sdf: &crate::geom::sdf::SdfGrid, mean_wrist: Vec3, axis: Vec3) -> Vec3 {
    let perp = |v: Vec3| v - axis * v.dot(axis);
    let (_, g) = sdf.sample_with_gradient(mean_wrist);
    let d = perp(-g.normalize_or_zero());
    if d.length() >= 0.1 {
        return d;
    }
    let dims = sdf.dims().map(|d| d.saturating_sub(1) as f32);
    let centre = sdf.origin() + Vec3::from_array(dims) * (0.5 * sdf.voxel());
    let d = perp((centre - mean_wrist).normalize_or_zero());
    if d.length() >= 0.1 {
        d
    } else {
        axis.any_orthonormal_vector()
    }
}

fn pose_from(rot: Mat3, wrist: Vec3, fingers: &[f32]) -> [f32; POSE_DIM] {
    let r = Quat::from_mat3(&rot).normalize().to_scaled_axis();
    let mut h = [0.0f32; POSE_DIM];
    h[0..3].copy_from_slice(&r.to_array());
    h[3..6].copy_from_slice(&wrist.to_array());
    for (x, m) in h[6..].iter_mut().zip(fingers) {
        *x = *m;
    }
    h
}

/// A uniformly random rotation (Shoemake).
fn random_rotation(rng: &mut ChaCha8Rng) -> Quat {
    let (u1, u2, u3): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let tau = std::f32::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Quat::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

/// Optimises one phase's batch and returns its grasp. `cylinders` are in the object frame;
/// `seed` is the step's seed. `progress` advances by one per finished candidate.
pub fn optimise_phase(
    problem: &Problem,
    cylinders: &Cylinders,
    config: &BatchConfig,
    id: &PhaseId,
    seed: u64,
    progress: &ProgressBar,
) -> Result<PhaseGrasp, HandError> {
    let asset = &problem.hand.asset;
    let wbar = cylinders.mean_wrist;
    if !wbar.is_finite() || cylinders.frames.is_empty() {
        return Err(HandError::Pose("the phase has no finite cylinder".into()));
    }
    let chosen = even_indices(cylinders.frames.len(), config.frames.max(1));
    let per = config.perturbations.max(1);
    let n = chosen.len() * per;
    let sdf = problem.object.sdf;
    let run = |c: usize| -> Result<Candidate, HandError> {
        let frame = &cylinders.frames[chosen[c / per]];
        let mut rng = ChaCha8Rng::seed_from_u64(candidate_seed(seed, id, c));
        let h0 = match config.init {
            GraspInit::Cylinder => {
                let axis = (frame.lower - frame.upper).normalize_or_zero();
                let axis = if axis == Vec3::ZERO {
                    Vec3::NEG_Y
                } else {
                    axis
                };
                let base = aligned_rotation(asset.side, axis, palm_direction(sdf, wbar, axis));
                let jitter = Mat3::from_quat(random_rotation_within(&mut rng, config.orientation));
                let wrist = match config.init_at {
                    InitAt::Upper => frame.upper,
                    InitAt::Wrist => wbar,
                };
                pose_from(jitter * base, wrist, &asset.prior.mean)
            }
            GraspInit::Random => {
                let dir = random_unit(&mut rng);
                let dist = rng.random_range(0.03..=0.05);
                let rot = Mat3::from_quat(random_rotation(&mut rng));
                pose_from(rot, wbar + dir * dist, &asset.prior.mean)
            }
        };
        let seg = frame.segment();
        let cyl = CandidateCylinder {
            early: RegCylinder {
                segment: seg,
                radius: cylinders.radius,
            },
            late: RegCylinder {
                segment: seg.lower_part(wbar, -0.02),
                radius: cylinders.radius,
            },
        };
        let mut scratch = Scratch::default();
        let out = optimise(problem, h0, Some(&cyl), &mut rng, &mut scratch)?;
        let fin = evaluate(
            problem.hand,
            &problem.object,
            &out.h,
            &out.contacts,
            &Perturb::IDENTITY,
            problem.reg.on(&cyl.late),
            problem.weights,
            &mut scratch,
            false,
        )?;
        progress.inc(1);
        Ok(Candidate {
            score: fin.terms.total,
            h: out.h,
            contacts: out.contacts,
            frame: frame.frame,
        })
    };
    let results: Vec<Result<_, HandError>> = (0..n).into_par_iter().map(run).collect();
    let mut ranked = Vec::with_capacity(n);
    let mut first_err = None;
    for r in results {
        match r {
            Ok(r) if r.score.is_finite() => ranked.push(r),
            Ok(_) => {}
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    if ranked.is_empty() {
        return Err(
            first_err.unwrap_or_else(|| HandError::Pose("every candidate ended non-finite".into()))
        );
    }
    // Lowest total first, ties by candidate index (a stable sort of candidate order).
    ranked.sort_by(|a, b| a.score.total_cmp(&b.score));
    ranked.truncate(config.polish.max(1));
    let late = cylinders.frames[0].segment().lower_part(wbar, -0.02);
    let polish = |c: &Candidate| {
        let Candidate {
            h, contacts, frame, ..
        } = c;
        let segment = cylinders
            .frames
            .iter()
            .find(|f| f.frame == *frame)
            .map(|f| f.segment().lower_part(wbar, -0.02))
            .unwrap_or(late);
        let reg = RegCylinder {
            segment,
            radius: cylinders.radius,
        };
        let h = settle(asset, h, sdf, &config.settle)?;
        let refinement = Refinement {
            hand: problem.hand,
            object: &problem.object,
            contacts,
            reg: problem.reg.on(&reg),
            weights: problem.weights,
            params: &config.refine,
        };
        let h = refinement.refine(&h)?;
        let h = settle(asset, &h, sdf, &config.settle)?;
        let score = refinement.objective(&h)?;
        let polished = Candidate {
            score,
            h,
            contacts: *contacts,
            frame: *frame,
        };
        Ok::<_, HandError>((polished, reg))
    };
    let polished: Vec<Result<_, HandError>> = ranked.par_iter().map(polish).collect();
    let mut best: Option<(Candidate, RegCylinder)> = None;
    for r in polished {
        let r = r?;
        if r.0.score.is_finite() && best.as_ref().is_none_or(|b| r.0.score < b.0.score) {
            best = Some(r);
        }
    }
    let Some((
        Candidate {
            h, contacts, frame, ..
        },
        reg,
    )) = best
    else {
        return Err(HandError::Pose(
            "every polished candidate ended non-finite".into(),
        ));
    };
    let mut scratch = Scratch::default();
    let fin = evaluate(
        problem.hand,
        &problem.object,
        &h,
        &contacts,
        &Perturb::IDENTITY,
        problem.reg.on(&reg),
        problem.weights,
        &mut scratch,
        false,
    )?;
    let posed = forward(asset, &h)?;
    let mean = cylinders.mean_segment();
    let inside = posed
        .vertices
        .iter()
        .filter(|v| distance_outside(&mean, cylinders.radius, **v) <= 0.0)
        .count() as f32
        / posed.vertices.len().max(1) as f32;
    let wrist = posed.joints.first().copied().unwrap_or(Vec3::NAN);
    Ok(PhaseGrasp {
        person: id.person,
        hand: id.hand,
        phase: id.phase,
        contact: id.contact,
        h: h.to_vec(),
        energy: fin.terms,
        contacts: contacts
            .iter()
            .map(|&c| asset.contact_vertices[c as usize])
            .collect(),
        mean_wrist: wbar,
        drift: wrist.distance(wbar),
        inside_cylinder: inside,
        frame,
        init: config.init,
    })
}
