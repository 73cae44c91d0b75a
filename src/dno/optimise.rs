//! The optimisation of one window (SPEC §6, paper §3.3): `z` from the DDIM inversion of the
//! input, then `steps` Adam steps on `z` through the K-step DDIM chain of the prior with exact
//! gradients (the fast path, [`FastChain`]), per-sample gradient normalisation, the decorrelation
//! regulariser and a small perturbation each step. [`Mode::Direct`] (the "w/o prior" ablation)
//! optimises the same objectives on the joints themselves.
//!
//! Per step: `x̂₀ = chain(z)` (normalised) → features `x̂₀·std + mean` → `recover_from_ric` →
//! world joints through the input window's canonical frame → objectives; the gradient goes back
//! the same way (rotation, [`recover_from_ric_vjp`], `·std`, [`FastChain::backward`]).

use super::adam::{Adam, decorrelation, learning_rate, normalise};
use super::objectives::{J, Targets, Terms, evaluate};
use super::params::{DnoParams, Init, Mode};
use crate::features::{Normalizer, recover_from_ric, recover_from_ric_vjp, to_features};
use crate::model::schedule::standard_normal;
use crate::model::{CosineSchedule, FastChain, FastPrior, ddim_invert};
use burn::tensor::{Device, Tensor, TensorData};
use glam::{Quat, Vec3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The prior as the optimisation uses it.
#[derive(Clone, Debug)]
pub struct PriorParts {
    /// The frozen-weight network.
    pub fast: FastPrior,
    /// The feature normalisation of its training data.
    pub stats: Normalizer,
}

/// One optimisation step's record.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepLog {
    /// The step.
    pub step: u32,
    /// The learning rate used.
    pub lr: f32,
    /// The decorrelation regulariser (0 in `direct` mode).
    pub decorrelation: f64,
    /// The objective terms at this step's x̂₀ (before the update).
    pub terms: Terms,
}

/// The result of one window.
#[derive(Clone, Debug)]
pub struct WindowResult {
    /// Refined world joints, `window × 22`.
    pub joints: Vec<Vec3>,
    /// One record per step, then one for the result (step = `steps`).
    pub log: Vec<StepLog>,
}

/// Errors of the window optimisation.
#[derive(Debug, thiserror::Error)]
pub enum OptimiseError {
    /// The input window cannot be turned into features.
    #[error("features of the input window: {0}")]
    Features(#[from] crate::features::FeatureError),
    /// The normaliser does not fit the features.
    #[error("normalisation: {0}")]
    Stats(#[from] crate::features::StatsError),
    /// The window is longer than the prior accepts.
    #[error("window of {frames} frames, the prior accepts at most {max}")]
    TooLong {
        /// Window frames.
        frames: usize,
        /// The prior's limit.
        max: usize,
    },
}

/// Optimise one window. `input` is `(window + 1) × 22` world joints at the prior's rate (the
/// features' source), `targets` covers `window` frames. `tick` is called after every step.
pub fn optimise_window(
    prior: Option<&PriorParts>,
    input: &[Vec3],
    targets: &Targets,
    p: &DnoParams,
    seed: u64,
    tick: &(dyn Fn() + Sync),
) -> Result<WindowResult, OptimiseError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    match (p.mode, prior) {
        (Mode::Prior, Some(prior)) => through_prior(prior, input, targets, p, &mut rng, tick),
        _ => direct(targets, p, &mut rng, tick),
    }
}

fn sigma(n: usize, s: f32, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
    (0..n)
        .map(|_| {
            if s == 0.0 {
                Vec3::ZERO
            } else {
                let x = standard_normal(rng);
                let y = standard_normal(rng);
                let z = standard_normal(rng);
                s * Vec3::new(x, y, z)
            }
        })
        .collect()
}

fn through_prior(
    prior: &PriorParts,
    input: &[Vec3],
    targets: &Targets,
    p: &DnoParams,
    rng: &mut ChaCha8Rng,
    tick: &(dyn Fn() + Sync),
) -> Result<WindowResult, OptimiseError> {
    let n = targets.frames;
    let feats = to_features(input, p.fps as f32)?;
    let f = prior.fast.feature_dim();
    if feats.frames != n || n > prior.fast.max_frames() {
        return Err(OptimiseError::TooLong {
            frames: feats.frames,
            max: prior.fast.max_frames(),
        });
    }
    let canonical = feats.canonical;
    // The world → canonical rotation carries the joint gradient back (to_world is a rotation
    // about y plus a translation).
    let to_canonical = Quat::from_rotation_y(-canonical.yaw);
    let mut x0 = feats.data.clone();
    prior.stats.normalise(&mut x0)?;
    let schedule = CosineSchedule::default();
    let device = Device::flex();
    let mut z = match p.init {
        Init::Inversion => {
            let z0 = Tensor::<3>::from_data(TensorData::new(x0, [1, n, f]), &device);
            ddim_invert(&prior.fast, &schedule, z0, p.ddim_steps)
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .unwrap_or_else(|_| vec![0.0; n * f])
        }
        Init::Random => (0..n * f).map(|_| standard_normal(rng)).collect(),
    };
    standardise_if_wide(&mut z);
    let mut chain = FastChain::new(prior.fast.clone(), &schedule, p.ddim_steps, n);
    let mut adam = Adam::new(z.len());
    let (mut g_world, mut g_canon) = (vec![Vec3::ZERO; n * J], vec![Vec3::ZERO; n * J]);
    let (mut d_feat, mut d_z) = (vec![0.0f32; n * f], vec![0.0f32; n * f]);
    let mut log = Vec::with_capacity(p.steps + 1);
    let decode = |x0: &[f32]| -> (Vec<f32>, Vec<Vec3>) {
        let mut feat = x0.to_vec();
        for row in feat.chunks_exact_mut(f) {
            for ((v, m), s) in row.iter_mut().zip(&prior.stats.mean).zip(&prior.stats.std) {
                *v = *v * s + m;
            }
        }
        let mut joints = recover_from_ric(&feat, n);
        joints.iter_mut().for_each(|q| *q = canonical.to_world(*q));
        (feat, joints)
    };
    for step in 0..p.steps {
        let (feat, joints) = decode(chain.forward(&z));
        let noise = sigma(n * J, p.sigma, rng);
        g_world.fill(Vec3::ZERO);
        let terms = evaluate(
            &joints,
            targets,
            &p.weights_at(step),
            &p.shape(),
            &noise,
            &mut g_world,
        );
        for (c, w) in g_canon.iter_mut().zip(&g_world) {
            *c = to_canonical * *w;
        }
        recover_from_ric_vjp(&feat, n, &g_canon, &mut d_feat);
        for row in d_feat.chunks_exact_mut(f) {
            for (v, s) in row.iter_mut().zip(&prior.stats.std) {
                *v *= s;
            }
        }
        chain.backward(&d_feat, &mut d_z);
        let reg = decorrelation(&z, n, f, p.decorrelate, &mut d_z);
        if p.normalise_gradient {
            normalise(&mut d_z);
        }
        let lr = learning_rate(p.lr, step, p.steps, p.warmup);
        adam.step(&mut z, &d_z, lr);
        if p.perturb > 0.0 {
            let scale = p.perturb * lr / p.lr.max(f32::MIN_POSITIVE);
            z.iter_mut()
                .for_each(|v| *v += scale * standard_normal(rng));
        }
        log.push(StepLog {
            step: step as u32,
            lr,
            decorrelation: reg,
            terms,
        });
        tick();
    }
    let (_, joints) = decode(chain.forward(&z));
    log.push(final_record(&joints, targets, p));
    Ok(WindowResult { joints, log })
}

/// A DDIM latent is ~N(0, I). The inversion's first step divides the prior's error at t = 0 by
/// √(1 − ᾱ₀) (≈ 1/160 for the cosine schedule), so a prior that is not the identity at t = 0
/// returns a latent with a std of tens; the decorrelation regulariser then swamps the objectives.
/// Such a latent (std > 1) is standardised to mean 0, std 1; a well-trained prior's is left alone.
pub fn standardise_if_wide(z: &mut [f32]) {
    let n = z.len().max(1) as f64;
    let mean = z.iter().map(|v| f64::from(*v)).sum::<f64>() / n;
    let var = z
        .iter()
        .map(|v| (f64::from(*v) - mean).powi(2))
        .sum::<f64>()
        / n;
    let std = var.sqrt();
    if std.is_finite() && std > 1.0 {
        z.iter_mut()
            .for_each(|v| *v = ((f64::from(*v) - mean) / std) as f32);
    }
}

fn direct(
    targets: &Targets,
    p: &DnoParams,
    rng: &mut ChaCha8Rng,
    tick: &(dyn Fn() + Sync),
) -> Result<WindowResult, OptimiseError> {
    let n = targets.frames;
    let mut x: Vec<f32> = targets.input.iter().flat_map(|v| v.to_array()).collect();
    let mut adam = Adam::new(x.len());
    let mut g = vec![Vec3::ZERO; n * J];
    let mut flat = vec![0.0f32; x.len()];
    let mut log = Vec::with_capacity(p.steps + 1);
    for step in 0..p.steps {
        let joints: Vec<Vec3> = x.chunks_exact(3).map(Vec3::from_slice).collect();
        let noise = sigma(n * J, p.sigma, rng);
        g.fill(Vec3::ZERO);
        let terms = evaluate(
            &joints,
            targets,
            &p.weights_at(step),
            &p.shape(),
            &noise,
            &mut g,
        );
        for (d, v) in flat.chunks_exact_mut(3).zip(&g) {
            d.copy_from_slice(&v.to_array());
        }
        if p.normalise_gradient {
            normalise(&mut flat);
        }
        let lr = learning_rate(p.direct_lr, step, p.steps, p.warmup);
        adam.step(&mut x, &flat, lr);
        log.push(StepLog {
            step: step as u32,
            lr,
            decorrelation: 0.0,
            terms,
        });
        tick();
    }
    let joints: Vec<Vec3> = x.chunks_exact(3).map(Vec3::from_slice).collect();
    log.push(final_record(&joints, targets, p));
    Ok(WindowResult { joints, log })
}

/// The terms of the result with every term at its final weight and no jitter.
fn final_record(joints: &[Vec3], targets: &Targets, p: &DnoParams) -> StepLog {
    let mut g = vec![Vec3::ZERO; joints.len()];
    let zero = vec![Vec3::ZERO; joints.len()];
    let terms = evaluate(
        joints,
        targets,
        &p.weights_at(p.steps),
        &p.shape(),
        &zero,
        &mut g,
    );
    StepLog {
        step: p.steps as u32,
        lr: 0.0,
        decorrelation: 0.0,
        terms,
    }
}
