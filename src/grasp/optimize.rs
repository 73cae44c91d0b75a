//! The DexGraspNet annealing optimiser for one candidate (SPEC §5, paper §3.2).
//!
//! Per step `k` (0-based, `K` steps):
//! 1. RMSProp-like proposal `h' = h − s_k g / (√ema + 1e-6)` with `s_k = s₀·0.95^⌊k/50⌋` and,
//!    as in DexGraspNet's code, `ema ← μ g² + (1 − μ) ema` (`μ = 0.98`). DexGraspNet averages
//!    `g²` over the batch; here each candidate keeps its own `ema`, so candidates are
//!    independent (parallel and deterministic whatever the thread count).
//! 2. Each of the 4 contact indices is redrawn uniformly among the candidates with probability
//!    0.5 (Metropolis–Hastings proposal).
//! 3. `E' = E(h', contacts')`; accept when `U < exp((E − E')/T_k)`, `T_k = 18·0.95^⌊k/30⌋`
//!    (a non-finite `E'` is rejected).
//!
//! **Object perturbation.** Each candidate draws one displacement once (axis uniform on the
//! sphere, angle uniform in `[0, rotation]`, translation uniform in the ball of radius
//! `translation`); it is applied scaled by `1 − k/(fraction·K)` and is zero from step
//! `fraction·K` on (a fixed direction per candidate, annealed linearly to zero, so the landscape
//! changes smoothly rather than jumping every step).
//!
//! **Cylinder.** `E_reg` uses the candidate's frame cylinder for the first half of the steps,
//! then its [`lower_part`](crate::motion::cylinder::Segment::lower_part) from `w̄ − 0.02 m`.

use std::ops::Bound;

use glam::{Mat3, Quat, Vec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::energy::{
    EnergyWeights, Evaluation, HandModel, N_CONTACTS, ObjectModel, Perturb, RegCylinder, RegWeight,
    Scratch, evaluate,
};
use crate::graph::step::{
    ParamError, check_count, check_non_negative, check_positive, check_range,
};
use crate::hand::{HandError, POSE_DIM};

/// Annealing schedule (SPEC §5 defaults, DexGraspNet).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct AnnealParams {
    /// Steps per candidate (default 6000; set from the step's top-level `steps`).
    #[serde(skip)]
    pub steps: usize,
    /// Initial step size s₀ (default 0.005).
    pub step_size: f32,
    /// Step-size decay per period (default 0.95).
    pub step_decay: f32,
    /// Step-size period in steps (default 50).
    pub step_period: usize,
    /// EMA factor μ (default 0.98).
    pub mu: f32,
    /// Initial temperature (default 18).
    pub temperature: f32,
    /// Temperature decay per period (default 0.95).
    pub temperature_decay: f32,
    /// Temperature period in steps (default 30).
    pub temperature_period: usize,
    /// Probability of redrawing each contact index (default 0.5).
    pub switch_probability: f64,
}

impl Default for AnnealParams {
    fn default() -> Self {
        Self {
            steps: 6000,
            step_size: 0.005,
            step_decay: 0.95,
            step_period: 50,
            mu: 0.98,
            temperature: 18.0,
            temperature_decay: 0.95,
            temperature_period: 30,
            switch_probability: 0.5,
        }
    }
}

impl AnnealParams {
    /// An error naming the key for unusable values.
    pub fn check(&self) -> Result<(), ParamError> {
        check_positive("step-size", self.step_size)?;
        check_positive("step-decay", self.step_decay)?;
        check_positive("temperature", self.temperature)?;
        check_positive("temperature-decay", self.temperature_decay)?;
        check_range("mu", self.mu, (Bound::Excluded(0.0), Bound::Included(1.0)))?;
        check_count("step-period", self.step_period, 1..=usize::MAX)?;
        check_count(
            "temperature-period",
            self.temperature_period,
            1..=usize::MAX,
        )?;
        check_range("switch-probability", self.switch_probability, 0.0..=1.0)
    }
}

/// Object-pose perturbation during the first part of the optimisation (SPEC §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct PerturbParams {
    /// Largest rotation angle (rad, default 0.2).
    pub rotation: f32,
    /// Largest translation (m, default 0.10).
    pub translation: f32,
    /// Fraction of the steps during which it is applied (default 0.2).
    pub fraction: f32,
}

impl Default for PerturbParams {
    fn default() -> Self {
        Self {
            rotation: 0.2,
            translation: 0.10,
            fraction: 0.2,
        }
    }
}

impl PerturbParams {
    /// An error naming the key for unusable values.
    pub fn check(&self) -> Result<(), ParamError> {
        check_non_negative("rotation", self.rotation)?;
        check_non_negative("translation", self.translation)?;
        check_range("fraction", self.fraction, 0.0..=1.0)
    }
}

/// A uniformly random unit vector.
pub fn random_unit(rng: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let l2 = v.length_squared();
        if l2 > 1e-4 && l2 <= 1.0 {
            return v / l2.sqrt();
        }
    }
}

/// A rotation with a uniformly random axis and an angle uniform in `[0, max_angle]`.
pub fn random_rotation_within(rng: &mut ChaCha8Rng, max_angle: f32) -> Quat {
    let axis = random_unit(rng);
    let angle = rng.random::<f32>() * max_angle;
    Quat::from_axis_angle(axis, angle)
}

/// The cylinders of one candidate: the full axis, then the late-stage lower part.
#[derive(Clone, Copy, Debug)]
pub struct CandidateCylinder {
    /// First half of the steps.
    pub early: RegCylinder,
    /// Second half.
    pub late: RegCylinder,
}

/// One optimisation problem.
pub struct Problem<'a> {
    /// The hand.
    pub hand: &'a HandModel,
    /// The object.
    pub object: ObjectModel<'a>,
    /// Weights.
    pub weights: &'a EnergyWeights,
    /// `λ_reg`.
    pub reg: RegWeight,
    /// Schedule.
    pub anneal: &'a AnnealParams,
    /// Object perturbation.
    pub perturb: &'a PerturbParams,
}

/// The state a candidate ends in.
#[derive(Clone, Debug)]
pub struct Optimised {
    /// Final pose.
    pub h: [f32; POSE_DIM],
    /// Final contact indices (into `contact_vertices`).
    pub contacts: [u16; N_CONTACTS],
    /// Accepted steps.
    pub accepted: usize,
}

/// Runs the annealing from `h0` (see the module documentation); `rng` drives every random draw.
pub fn optimise(
    p: &Problem,
    h0: [f32; POSE_DIM],
    cylinder: Option<&CandidateCylinder>,
    rng: &mut ChaCha8Rng,
    scratch: &mut Scratch,
) -> Result<Optimised, HandError> {
    let a = p.anneal;
    let nc = p.hand.candidates();
    if nc == 0 || nc > u16::MAX as usize {
        return Err(HandError::Pose(
            "the hand has no usable contact candidates".into(),
        ));
    }
    let mut contacts: [u16; N_CONTACTS] = std::array::from_fn(|_| rng.random_range(0..nc) as u16);
    // The candidate's object displacement (drawn even when unused, to keep streams aligned).
    let q = random_rotation_within(rng, p.perturb.rotation);
    let tr = random_unit(rng) * p.perturb.translation * rng.random::<f32>().cbrt();
    let (axis, angle) = q.to_axis_angle();
    let end = (p.perturb.fraction * a.steps as f32).floor();
    let perturb_at = |k: usize| -> Perturb {
        let lam = if end > 0.0 {
            (1.0 - k as f32 / end).max(0.0)
        } else {
            0.0
        };
        if lam <= 0.0 {
            return Perturb::IDENTITY;
        }
        Perturb {
            rot: Mat3::from_axis_angle(axis, angle * lam),
            trans: tr * lam,
        }
    };
    let cyl_at = |k: usize| cylinder.map(|c| if 2 * k < a.steps { c.early } else { c.late });
    let eval = |h: &[f32; POSE_DIM], c: &[u16; N_CONTACTS], k: usize, s: &mut Scratch| {
        evaluate(
            p.hand,
            &p.object,
            h,
            c,
            &perturb_at(k),
            cyl_at(k).as_ref().and_then(|c| p.reg.on(c)),
            p.weights,
            s,
            true,
        )
    };
    let mut h = h0;
    let mut cur: Evaluation = eval(&h, &contacts, 0, scratch)?;
    let mut ema = [0.0f32; POSE_DIM];
    let mut accepted = 0;
    for k in 0..a.steps {
        let s = a.step_size * a.step_decay.powi((k / a.step_period) as i32);
        let mut hn = h;
        for i in 0..POSE_DIM {
            let g = cur.grad[i];
            ema[i] = a.mu * g * g + (1.0 - a.mu) * ema[i];
            hn[i] = h[i] - g * s / (ema[i].sqrt() + 1e-6);
        }
        let mut cn = contacts;
        for c in &mut cn {
            if rng.random_bool(a.switch_probability) {
                *c = rng.random_range(0..nc) as u16;
            }
        }
        let temperature =
            a.temperature * a.temperature_decay.powi((k / a.temperature_period) as i32);
        let u: f32 = rng.random();
        let Ok(next) = eval(&hn, &cn, k + 1, scratch) else {
            continue;
        };
        let e_new = next.terms.total;
        if e_new.is_finite() && u < ((cur.terms.total - e_new) / temperature).exp() {
            h = hn;
            contacts = cn;
            cur = next;
            accepted += 1;
        }
    }
    Ok(Optimised {
        h,
        contacts,
        accepted,
    })
}
