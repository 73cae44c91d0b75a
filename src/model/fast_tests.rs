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

/// Every weight's gradient of L = mean((f(x_t, t) − x₀)²) on a batch of three sequences:
/// the fast engine against burn autodiff, and against a central finite difference for a few
/// entries.
#[test]
fn weight_gradients_match_burn_autodiff() {
    use super::train_engine::FastEngine;
    use super::weights::{self, NamedParam};
    use burn::module::{ModuleVisitor, Param};
    use burn::optim::GradientsParams;

    let config = PriorConfig {
        layers: 2,
        max_frames: 12,
        ..PriorConfig::tiny()
    };
    let (batch, frames) = (3, 9);
    let n = batch * frames * FEATURE_DIM;
    let xt = wave(n, 0.618, 0.3);
    let x0 = wave(n, 0.271, 1.1);
    let ts = [3, 500, 999];

    let device = Device::flex().autodiff();
    let model = weights::with_index_ids(config.init(&device, 5));
    let shape = [batch, frames, FEATURE_DIM];
    let pred = model.forward(
        Tensor::from_data(TensorData::new(xt.clone(), shape), &device),
        &ts,
    );
    let target = Tensor::<3>::from_data(TensorData::new(x0.clone(), shape), &device);
    let loss = (pred - target).powi_scalar(2).mean();
    let want_loss: f32 = loss.clone().into_scalar();
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    struct Collect<'a>(&'a GradientsParams, Vec<Vec<f32>>);
    impl ModuleVisitor for Collect<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let g = self
                .0
                .get::<D>(param.id)
                .expect("a gradient for every weight");
            self.1.push(values_of(g));
        }
    }
    fn values_of<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .unwrap()
    }
    let mut burn_grads = Collect(&grads, Vec::new());
    model.visit(&mut burn_grads);

    let params = weights::parameters(&model);
    let mut engine = FastEngine::new(&config, params.clone());
    let (loss, fast) = engine.loss_and_grads(&x0, &xt, &ts, frames).unwrap();
    assert!(
        (loss - want_loss).abs() < 1e-4 * want_loss,
        "{loss} vs {want_loss}"
    );
    assert_eq!(fast.len(), burn_grads.1.len());
    // Relative to each tensor's largest entry, floored at 1e-3 of the largest gradient
    // anywhere: the key bias has an exactly zero gradient (softmax ignores a per-row shift),
    // so both sides are rounding noise there.
    let global = burn_grads
        .1
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(f64::from(v.abs())));
    for (g, want) in fast.iter().zip(&burn_grads.1) {
        let scale = want
            .iter()
            .fold(0.0f64, |m, v| m.max(f64::from(v.abs())))
            .max(1e-3 * global);
        let diff = g
            .values
            .iter()
            .zip(want)
            .fold(0.0f64, |m, (a, b)| m.max(f64::from((a - b).abs())));
        assert!(
            diff / scale < 2e-3,
            "{}: relative error {}",
            g.name,
            diff / scale
        );
    }

    // Finite differences (f64 loss of the fast forward) on three entries of three tensors.
    let loss_at = |params: &[NamedParam]| -> f64 {
        let mut e = FastEngine::new(&config, params.to_vec());
        f64::from(e.loss_and_grads(&x0, &xt, &ts, frames).unwrap().0)
    };
    for (which, entry) in [(0, 17), (8, 5), (fast.len() - 2, 40)] {
        let h = 1e-2f32;
        let mut plus = params.clone();
        plus[which].values[entry] += h;
        let mut minus = params.clone();
        minus[which].values[entry] -= h;
        let fd = (loss_at(&plus) - loss_at(&minus)) / (2.0 * f64::from(h));
        let got = f64::from(fast[which].values[entry]);
        assert!(
            (fd - got).abs() < 2e-2 * fd.abs().max(1e-3),
            "{} [{entry}]: fd {fd} vs {got}",
            fast[which].name
        );
    }
}
