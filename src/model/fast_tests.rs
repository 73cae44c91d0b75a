//! The fast frozen-weight path against burn: forward values, the chain gradient vs burn autodiff
//! and vs central finite differences, and bit-identical results with 1 and 2 rayon threads.

use super::fast::{FastPrior, Tape, Workspace};
use super::fast_chain::FastChain;
use super::prior::{Denoiser, FEATURE_DIM, PriorConfig};
use super::schedule::{CosineSchedule, ddim_chain, ddim_sample};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};

fn wave(n: usize, a: f32, b: f32) -> Vec<f32> {
    (0..n).map(|i| ((i as f32) * a + b).sin()).collect()
}

fn tensor(values: Vec<f32>, frames: usize, device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, [1, frames, FEATURE_DIM]), device)
}

fn values(x: Tensor<3>) -> Vec<f32> {
    x.into_data().try_into_vec::<f32>().unwrap()
}

/// max |a − b| / max |b|.
fn rel_error(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs() as f64));
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((*x as f64 - *y as f64).abs()));
    diff / scale.max(1e-12)
}

#[test]
fn forward_matches_burn_on_the_small_config() {
    let device = Device::flex();
    let prior = PriorConfig::small().init(&device, 11);
    let fast = FastPrior::from_prior(&prior);
    for (frames, t) in [(120, 500), (7, 0), (64, 999)] {
        let x = wave(frames * FEATURE_DIM, 0.618, 0.3);
        let want = values(prior.forward(tensor(x.clone(), frames, &device), &[t]));
        let mut got = vec![0.0; x.len()];
        let (mut tape, mut work) = (Tape::default(), Workspace::default());
        fast.forward(&x, frames, t, &mut tape, &mut work, &mut got);
        let err = rel_error(&got, &want);
        assert!(err < 1e-4, "{frames} frames, t {t}: relative error {err}");
    }
    // The Denoiser impl (batch of two, one timestep each) gives the same values as burn.
    let x = wave(2 * 9 * FEATURE_DIM, 0.37, 0.0);
    let xt = Tensor::<3>::from_data(TensorData::new(x, [2, 9, FEATURE_DIM]), &device);
    let want = values(prior.forward(xt.clone(), &[3, 900]));
    let got = values(fast.denoise(xt, &[3, 900]));
    assert!(rel_error(&got, &want) < 1e-4);
}

/// dL/dz of the burn autodiff chain for L = Σ w ⊙ x̂₀.
fn burn_chain_grad(
    config: &PriorConfig,
    seed: u64,
    z: &[f32],
    w: &[f32],
    frames: usize,
    steps: usize,
) -> (Vec<f32>, Vec<f32>) {
    let device = Device::flex().autodiff();
    let model = config.init(&device, seed).no_grad();
    let schedule = CosineSchedule::default();
    let z = tensor(z.to_vec(), frames, &device).require_grad();
    let x0 = ddim_chain(&model, &schedule, z.clone(), steps);
    let loss = (x0.clone() * tensor(w.to_vec(), frames, &device)).sum();
    let grads = loss.backward();
    (values(x0.detach()), values(z.grad(&grads).expect("dL/dz")))
}

#[test]
fn chain_gradient_matches_burn_autodiff() {
    for (config, frames, steps) in [(PriorConfig::tiny(), 8, 4), (PriorConfig::small(), 40, 3)] {
        let n = frames * FEATURE_DIM;
        let z = wave(n, 0.731, 0.1);
        let w = wave(n, 0.291, 1.0);
        let (x0_burn, grad_burn) = burn_chain_grad(&config, 5, &z, &w, frames, steps);
        let prior = config.init(&Device::flex(), 5);
        let mut chain = FastChain::new(
            FastPrior::from_prior(&prior),
            &CosineSchedule::default(),
            steps,
            frames,
        );
        let x0 = chain.forward(&z).to_vec();
        let mut grad = vec![0.0; n];
        chain.backward(&w, &mut grad);
        let (ex, eg) = (rel_error(&x0, &x0_burn), rel_error(&grad, &grad_burn));
        assert!(ex < 1e-4, "d {}: x̂₀ relative error {ex}", config.d_model);
        assert!(
            eg < 1e-3,
            "d {}: gradient relative error {eg}",
            config.d_model
        );
        // Sampling through the Denoiser impl is the same chain.
        let sampled = values(ddim_sample(
            chain.prior(),
            &CosineSchedule::default(),
            tensor(z.clone(), frames, &Device::flex()),
            steps,
        ));
        assert!(rel_error(&sampled, &x0) < 1e-5);
    }
}

#[test]
fn chain_gradient_matches_finite_differences() {
    let config = PriorConfig::tiny();
    let frames = 8;
    let n = frames * FEATURE_DIM;
    let prior = config.init(&Device::flex(), 3);
    let mut chain = FastChain::new(
        FastPrior::from_prior(&prior),
        &CosineSchedule::default(),
        3,
        frames,
    );
    let z0 = wave(n, 0.913, 0.2);
    let w = wave(n, 0.377, 0.5);
    chain.forward(&z0);
    let mut grad = vec![0.0; n];
    chain.backward(&w, &mut grad);
    let mut loss_at = |z: &[f32]| -> f64 {
        chain
            .forward(z)
            .iter()
            .zip(&w)
            .map(|(a, b)| *a as f64 * *b as f64)
            .sum()
    };
    let h = 1e-2f32;
    for idx in [
        0,
        100,
        7 * FEATURE_DIM + 5,
        3 * FEATURE_DIM + 262,
        5 * FEATURE_DIM + 131,
    ] {
        let (mut plus, mut minus) = (z0.clone(), z0.clone());
        plus[idx] += h;
        minus[idx] -= h;
        let fd = (loss_at(&plus) - loss_at(&minus)) / (2.0 * h as f64);
        let ad = grad[idx] as f64;
        assert!(ad.abs() > 1e-3, "z[{idx}]: a non-trivial gradient");
        let rel = (fd - ad).abs() / fd.abs().max(ad.abs());
        assert!(
            rel < 1e-2,
            "z[{idx}]: fast VJP {ad}, finite difference {fd}"
        );
    }
}

#[test]
fn identical_bits_with_one_and_two_threads() {
    let prior = PriorConfig::small().init(&Device::flex(), 2);
    let frames = 120;
    let n = frames * FEATURE_DIM;
    let z = wave(n, 0.123, 0.4);
    let w = wave(n, 0.777, 0.0);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut chain = FastChain::new(
                FastPrior::from_prior(&prior),
                &CosineSchedule::default(),
                2,
                frames,
            );
            let x0 = chain.forward(&z).to_vec();
            let mut grad = vec![0.0; n];
            chain.backward(&w, &mut grad);
            // A second step on the same buffers gives the same bits as the first.
            let again = chain.forward(&z).to_vec();
            assert_eq!(again, x0);
            (x0, grad)
        })
    };
    let one = run(1);
    assert!(one.0.iter().chain(&one.1).all(|v| v.is_finite()));
    assert_eq!(one, run(2));
}
