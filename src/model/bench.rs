//! Speed of the prior on the CPU (`flex`): one denoiser forward and one DNO step (SPEC §9, §10),
//! and one training step on each engine ([`bench_train`]).

use super::fast::{FastPrior, Tape, Workspace};
use super::fast_chain::FastChain;
use super::prior::PriorConfig;
use super::schedule::{CosineSchedule, ddim_chain};
use crate::backend::Backend;
use burn::module::Module;
use burn::tensor::{Tensor, TensorData};
use std::time::Instant;

/// The frames of a DNO window (6 s at 20 fps).
pub const BENCH_FRAMES: usize = 120;
/// The DDIM steps of a DNO step.
pub const BENCH_DDIM_STEPS: usize = 10;

/// Median wall-clock seconds of the measured operations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchFigures {
    /// One denoiser forward on the fast frozen-weight path ([`FastPrior`]), batch 1, 120 frames.
    pub forward_s: f64,
    /// One DNO step on the fast path ([`FastChain`]): the 10-step DDIM chain forward plus the
    /// backward to dL/dz of L = ‖x̂₀ − target‖², batch 1, 120 frames.
    pub dno_step_s: f64,
    /// One denoiser forward on burn flex, no autodiff.
    pub forward_burn_s: f64,
    /// The same DNO step on burn flex autodiff (parameters frozen with `no_grad()`), including
    /// reading the gradient back.
    pub dno_step_burn_s: f64,
}

/// Measure the medians of `runs` (≥ 1, after one warm-up each) forwards and DNO steps of a prior
/// with `config` (random seeded weights; speed does not depend on them), on the fast path and on
/// burn flex.
pub fn bench_prior(config: &PriorConfig, runs: usize) -> BenchFigures {
    let runs = runs.max(1);
    let frames = BENCH_FRAMES.min(config.max_frames);
    let shape = [1, frames, config.feature_dim];
    let count = frames * config.feature_dim;
    let input: Vec<f32> = (0..count).map(|i| ((i as f32) * 0.618).sin()).collect();
    let target: Vec<f32> = (0..count).map(|i| ((i as f32) * 0.271).cos()).collect();
    let schedule = CosineSchedule::default();

    let (device, _) = Backend::Flex.device();
    let model = config.init(&device, 0);
    let forward = median(runs, || {
        let x = Tensor::<3>::from_data(TensorData::new(input.clone(), shape), &device);
        let y = model.forward(x, &[500]);
        std::hint::black_box(y.into_data());
    });

    let ad = device.autodiff();
    let model = config.init(&ad, 0).no_grad();
    let target_values = target.clone();
    let target = Tensor::<3>::from_data(TensorData::new(target, shape), &ad);
    let dno = median(runs, || {
        let z = Tensor::<3>::from_data(TensorData::new(input.clone(), shape), &ad).require_grad();
        let x0 = ddim_chain(&model, &schedule, z.clone(), BENCH_DDIM_STEPS);
        let loss = (x0 - target.clone()).square().sum();
        let grads = loss.backward();
        let grad = z.grad(&grads).expect("dL/dz");
        std::hint::black_box(grad.into_data());
    });

    let fast = FastPrior::from_prior(&model);
    let (mut tape, mut work) = (Tape::default(), Workspace::default());
    let mut out = vec![0.0f32; count];
    let fast_forward = median(runs, || {
        fast.forward(&input, frames, 500, &mut tape, &mut work, &mut out);
        std::hint::black_box(&out);
    });
    let mut chain = FastChain::new(fast, &schedule, BENCH_DDIM_STEPS, frames);
    let (mut d_x0, mut d_z) = (vec![0.0f32; count], vec![0.0f32; count]);
    let fast_dno = median(runs, || {
        let x0 = chain.forward(&input);
        for ((g, a), b) in d_x0.iter_mut().zip(x0).zip(&target_values) {
            *g = 2.0 * (a - b);
        }
        chain.backward(&d_x0, &mut d_z);
        std::hint::black_box(&d_z);
    });

    BenchFigures {
        forward_s: fast_forward,
        dno_step_s: fast_dno,
        forward_burn_s: forward,
        dno_step_burn_s: dno,
    }
}

/// Median seconds of one training step (forward, backward, AdamW) of each engine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainBench {
    /// burn flex autodiff + `burn::optim::AdamW`.
    pub burn_step_s: f64,
    /// The fast engine (plain f32 on the gemm path, weight gradients, AdamW).
    pub fast_step_s: f64,
    /// The batch's loss after the runs, burn and fast (the same batch: the same value up to
    /// rounding, as a check that both trained the same model).
    pub losses: (f32, f32),
}

/// Time `runs` (≥ 1, after one warm-up) training steps of a fresh `config` model (seed 0) on
/// each engine, on one synthetic batch of `batch` windows of `frames` frames.
pub fn bench_train(config: &PriorConfig, batch: usize, frames: usize, runs: usize) -> TrainBench {
    use super::train_config::TrainParams;
    use super::train_engine::Engine;
    let frames = frames.min(config.max_frames);
    let count = batch * frames * config.feature_dim;
    let x0: Vec<f32> = (0..count).map(|i| ((i as f32) * 0.618).sin()).collect();
    let xt: Vec<f32> = (0..count).map(|i| ((i as f32) * 0.271).cos()).collect();
    let ts: Vec<usize> = (0..batch).map(|i| (i * 37) % 1000).collect();
    let time = |backend: &str| {
        let p = TrainParams {
            backend: backend.into(),
            ..TrainParams::default()
        };
        let mut engine = Engine::fresh(config, &p);
        let mut loss = f32::NAN;
        let s = median(runs.max(1), || {
            loss = engine
                .step(x0.clone(), xt.clone(), &ts, frames, 1e-4, &p)
                .unwrap_or(f32::NAN);
        });
        (s, loss)
    };
    let (burn_step_s, burn_loss) = time("flex");
    let (fast_step_s, fast_loss) = time("fast");
    TrainBench {
        burn_step_s,
        fast_step_s,
        losses: (burn_loss, fast_loss),
    }
}

/// The median seconds of `runs` calls of `f`, after one untimed warm-up call.
fn median(runs: usize, mut f: impl FnMut()) -> f64 {
    f();
    let times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    crate::stats::median(&times).unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_runs_on_a_tiny_prior() {
        let config = PriorConfig {
            layers: 1,
            d_model: 16,
            heads: 2,
            ff: 32,
            max_frames: 8,
            ..PriorConfig::small()
        };
        let t = bench_train(&config, 2, 6, 1);
        assert!(t.burn_step_s > 0.0 && t.fast_step_s > 0.0, "{t:?}");
        // Two steps each from the same start on the same batch: the same loss up to rounding.
        let (a, b) = t.losses;
        assert!((a - b).abs() <= 1e-3 * a.abs(), "{t:?}");
        let figures = bench_prior(&config, 1);
        // Figures only, no timing comparison (a loaded machine may reorder them).
        for v in [
            figures.forward_s,
            figures.dno_step_s,
            figures.forward_burn_s,
            figures.dno_step_burn_s,
        ] {
            assert!(v > 0.0 && v.is_finite(), "{figures:?}");
        }
    }

    /// Where a DNO step's time goes: the tracked forward chain vs the backward pass.
    #[test]
    #[ignore = "timing; run in release"]
    fn dno_step_breakdown() {
        let config = PriorConfig::small();
        let shape = [1, BENCH_FRAMES, config.feature_dim];
        let count = BENCH_FRAMES * config.feature_dim;
        let input: Vec<f32> = (0..count).map(|i| ((i as f32) * 0.618).sin()).collect();
        let schedule = CosineSchedule::default();
        let ad = Backend::Flex.device().0.autodiff();
        let model = config.init(&ad, 0).no_grad();
        let (mut fwd, mut bwd) = (Vec::new(), Vec::new());
        for _ in 0..4 {
            let z =
                Tensor::<3>::from_data(TensorData::new(input.clone(), shape), &ad).require_grad();
            let start = Instant::now();
            let loss = ddim_chain(&model, &schedule, z.clone(), BENCH_DDIM_STEPS)
                .square()
                .sum();
            let _ = loss.to_data();
            let mid = Instant::now();
            let grads = loss.backward();
            let _ = z.grad(&grads).unwrap().into_data();
            fwd.push(mid.duration_since(start).as_secs_f64());
            bwd.push(mid.elapsed().as_secs_f64());
        }
        println!(
            "tracked K=10 forward {:?} s, backward {:?} s",
            &fwd[1..],
            &bwd[1..]
        );
    }

    /// `cargo test --release --lib model::bench -- --ignored --nocapture` prints the figures.
    #[test]
    #[ignore = "timing; run in release"]
    fn bench_small_and_mdm() {
        for (name, config) in [("small", PriorConfig::small()), ("mdm", PriorConfig::mdm())] {
            let f = bench_prior(&config, 5);
            println!(
                "{name}: forward {:.1} ms (burn {:.1}), DNO step (K=10) {:.1} ms (burn {:.1})",
                f.forward_s * 1e3,
                f.forward_burn_s * 1e3,
                f.dno_step_s * 1e3,
                f.dno_step_burn_s * 1e3
            );
        }
    }
}
