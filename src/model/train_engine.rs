//! The two engines of one training step ([`super::train`]): **burn** (the [`Prior`] module on an
//! autodiff device, `burn::optim`'s AdamW; flex on the CPU or wgpu) and **fast** (the plain-f32
//! [`FastPrior`] with its weight gradients on the `gemm` path and an AdamW of the same rule,
//! CPU only). Both take the batch of [`super::train::draw_batch`], minimise
//! mean((f(x_t, t) − x₀)²) and hand the trainer their weights as the named parameter list (for
//! the EMA and the released file), so the loop, the loss log and the EMA are shared.
//!
//! The fast engine's arithmetic is independent of the thread count (see [`super::fast_ops`]);
//! its checkpoint is `model.mpw` plus the Adam moments `adam_m.mpw` / `adam_v.mpw` (f32, the
//! same file format) with the step count in the trainer's `state.json`.

use std::borrow::Cow;
use std::path::Path;

use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use rayon::prelude::*;

use super::fast::{FastPrior, Tape, Workspace};
use super::prior::{FEATURE_DIM, Prior, PriorConfig};
use super::train_config::TrainParams;
use super::train_error::{TrainError, io_err};
use super::weights::{self, Dtype, NamedParam};

/// AdamW's constants (burn's defaults, which the burn engine uses too).
const BETA_1: f32 = 0.9;
const BETA_2: f32 = 0.999;
const EPSILON: f32 = 1e-5;

/// One training engine (see the module docs); built once per run, so the unboxed burn variant's
/// size does not matter.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Engine {
    /// burn autodiff + `burn::optim::AdamW`.
    Burn {
        model: Prior,
        optim: ModuleOptimizer,
        device: Device,
        label: &'static str,
    },
    /// [`FastPrior`] with weight gradients + the AdamW below.
    Fast(Box<FastEngine>),
}

/// The fast engine's state.
pub(crate) struct FastEngine {
    config: PriorConfig,
    params: Vec<NamedParam>,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    /// Adam steps taken (bias correction).
    time: u64,
    tape: Tape,
    work: Workspace,
}

fn burn_optimizer(p: &TrainParams) -> ModuleOptimizer {
    let c = AdamWConfig::new().with_weight_decay(p.weight_decay);
    match p.grad_clip {
        Some(v) => c
            .with_grad_clipping(Some(
                burn::optim::grad_clipping::GradientClippingConfig::Norm(v),
            ))
            .init(),
        None => c.init(),
    }
}

impl Engine {
    /// A fresh model of `config` drawn from `p.seed` (the same initial weights for both).
    pub fn fresh(config: &PriorConfig, p: &TrainParams) -> Self {
        if p.backend == "fast" {
            let init = config.init(&Device::flex(), p.seed);
            Engine::Fast(Box::new(FastEngine::new(
                config,
                weights::parameters(&init),
            )))
        } else {
            let (device, label) = crate::backend::device_named(&p.backend);
            let device = device.autodiff();
            let model = weights::with_index_ids(config.init(&device, p.seed));
            Engine::Burn {
                model,
                optim: burn_optimizer(p),
                device,
                label,
            }
        }
    }

    /// The engine saved in the checkpoint folder `ckpt` by [`Engine::save`] after `steps` steps.
    pub fn load(ckpt: &Path, p: &TrainParams, steps: usize) -> Result<Self, TrainError> {
        let model_path = ckpt.join("model.mpw");
        if p.backend == "fast" {
            let (config, params) = read_params(&model_path)?;
            let mut e = FastEngine::new(&config, params);
            for (name, slot) in [("adam_m.mpw", &mut e.m), ("adam_v.mpw", &mut e.v)] {
                let (_, moments) = read_params(&ckpt.join(name))?;
                if moments.len() != slot.len()
                    || moments
                        .iter()
                        .zip(slot.iter())
                        .any(|(a, b)| a.values.len() != b.len())
                {
                    return Err(io_err(&ckpt.join(name), "moments do not match the model"));
                }
                *slot = moments.into_iter().map(|p| p.values).collect();
            }
            e.time = steps as u64;
            Ok(Engine::Fast(Box::new(e)))
        } else {
            let (device, label) = crate::backend::device_named(&p.backend);
            let device = device.autodiff();
            let (_, model) = weights::load(&model_path, &device)?;
            let optim_path = ckpt.join("optim.bpk");
            let optim = burn_optimizer(p)
                .load(&optim_path)
                .map_err(|e| io_err(&optim_path, format!("{e:?}")))?;
            Ok(Engine::Burn {
                model,
                optim,
                device,
                label,
            })
        }
    }

    /// The backend that runs (for `train.json`).
    pub fn label(&self) -> &'static str {
        match self {
            Engine::Burn { label, .. } => label,
            Engine::Fast(_) => "fast-f32",
        }
    }

    /// The current weights, in [`weights::parameters`] order.
    pub fn params(&self) -> Cow<'_, [NamedParam]> {
        match self {
            Engine::Burn { model, .. } => Cow::Owned(weights::parameters(model)),
            Engine::Fast(e) => Cow::Borrowed(&e.params),
        }
    }

    /// One optimiser step on the batch `[B, len, F]` at learning rate `lr`; the loss before it.
    pub fn step(
        &mut self,
        x0: Vec<f32>,
        xt: Vec<f32>,
        ts: &[usize],
        len: usize,
        lr: f64,
        p: &TrainParams,
    ) -> Result<f32, TrainError> {
        match self {
            Engine::Burn {
                model,
                optim,
                device,
                ..
            } => {
                let shape = [ts.len(), len, FEATURE_DIM];
                let x0 = Tensor::<3>::from_data(TensorData::new(x0, shape), &*device);
                let xt = Tensor::<3>::from_data(TensorData::new(xt, shape), &*device);
                let pred = model.forward(xt, ts);
                let loss = (pred - x0).powi_scalar(2).mean();
                let value: f32 = loss.clone().into_scalar();
                if value.is_finite() {
                    let grads = GradientsParams::from_grads(loss.backward(), &*model);
                    *model = optim.step(lr, model.clone(), grads);
                }
                Ok(value)
            }
            Engine::Fast(e) => {
                let (value, grads) = e.loss_and_grads(&x0, &xt, ts, len)?;
                if value.is_finite() {
                    e.adamw(&grads, lr as f32, p);
                }
                Ok(value)
            }
        }
    }

    /// Write the model and optimiser state into `ckpt` (the trainer writes `state.json` last).
    pub fn save(&self, ckpt: &Path, config: &PriorConfig) -> Result<(), TrainError> {
        let model_path = ckpt.join("model.mpw");
        match self {
            Engine::Burn { model, optim, .. } => {
                weights::save(model, config, &model_path, Dtype::F32)?;
                let optim_path = ckpt.join("optim.bpk");
                optim
                    .save(&optim_path)
                    .map_err(|e| io_err(&optim_path, format!("{e:?}")))
            }
            Engine::Fast(e) => {
                weights::save_params(config, &e.params, &model_path, Dtype::F32)?;
                for (name, moments) in [("adam_m.mpw", &e.m), ("adam_v.mpw", &e.v)] {
                    let list: Vec<NamedParam> = e
                        .params
                        .iter()
                        .zip(moments)
                        .map(|(p, values)| NamedParam {
                            name: p.name.clone(),
                            dims: p.dims.clone(),
                            values: values.clone(),
                        })
                        .collect();
                    weights::save_params(config, &list, &ckpt.join(name), Dtype::F32)?;
                }
                Ok(())
            }
        }
    }
}

fn read_params(path: &Path) -> Result<(PriorConfig, Vec<NamedParam>), TrainError> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    let (config, _, params) = weights::decode(&bytes, path)?;
    Ok((config, params))
}

impl FastEngine {
    /// An engine at `params` with zero moments.
    pub fn new(config: &PriorConfig, params: Vec<NamedParam>) -> Self {
        let zeros = || params.iter().map(|p| vec![0.0; p.values.len()]).collect();
        Self {
            config: config.clone(),
            m: zeros(),
            v: zeros(),
            params,
            time: 0,
            tape: Tape::for_training(),
            work: Workspace::default(),
        }
    }

    /// The loss mean((f(x_t, t) − x₀)²) of the batch `[B, len, F]` and its gradient with
    /// respect to every weight (in [`weights::parameters`] order).
    pub fn loss_and_grads(
        &mut self,
        x0: &[f32],
        xt: &[f32],
        ts: &[usize],
        len: usize,
    ) -> Result<(f32, Vec<NamedParam>), TrainError> {
        let net = FastPrior::from_params(&self.config, &self.params).map_err(TrainError::Model)?;
        let mut pred = vec![0.0f32; xt.len()];
        net.forward_batch(xt, len, ts, &mut self.tape, &mut self.work, &mut pred);
        let count = pred.len() as f32;
        let mut sum = 0.0f64;
        for (y, &target) in pred.iter_mut().zip(x0) {
            let e = *y - target;
            sum += f64::from(e) * f64::from(e);
            *y = 2.0 * e / count;
        }
        let mut grads = net.zeros_like();
        net.backward_batch(&self.tape, &pred, &mut self.work, None, Some(&mut grads));
        Ok(((sum / f64::from(count)) as f32, grads.to_params()))
    }

    /// One AdamW step (burn's rule: per-parameter norm clipping, decoupled weight decay
    /// θ ← θ(1 − lr·λ), bias-corrected moments, θ ← θ − lr · m̂ / (√v̂ + ε)).
    fn adamw(&mut self, grads: &[NamedParam], lr: f32, p: &TrainParams) {
        self.time += 1;
        let t = self.time.min(i32::MAX as u64) as i32;
        let (c1, c2) = (1.0 - BETA_1.powi(t), 1.0 - BETA_2.powi(t));
        let decay = 1.0 - lr * p.weight_decay;
        let clip = p.grad_clip;
        self.params
            .par_iter_mut()
            .zip(self.m.par_iter_mut())
            .zip(self.v.par_iter_mut())
            .zip(grads.par_iter())
            .for_each(|(((theta, m), v), g)| {
                let scale = clip.map_or(1.0, |c| {
                    let norm = g.values.iter().map(|x| x * x).sum::<f32>().sqrt();
                    (c / (norm + f32::MIN_POSITIVE)).min(1.0)
                });
                for (((w, m), v), &g) in theta.values.iter_mut().zip(m).zip(v).zip(&g.values) {
                    let g = g * scale;
                    *m = BETA_1 * *m + (1.0 - BETA_1) * g;
                    *v = BETA_2 * *v + (1.0 - BETA_2) * g * g;
                    let delta = (*m / c1) / ((*v / c2).sqrt() + EPSILON);
                    *w = *w * decay - lr * delta;
                }
            });
    }
}
