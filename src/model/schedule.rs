//! The cosine noise schedule of improved DDPM / MDM and deterministic DDIM (η = 0) sampling,
//! inversion and the differentiable K-step chain that DNO optimises through.
//!
//! Timesteps are `0..T` (T = 1000): x_t = √ᾱ_t x₀ + √(1−ᾱ_t) ε, with
//! ᾱ_t = ∏_{s≤t} (1 − β_s), β_t = min(1 − f((t+1)/T) / f(t/T), 0.999),
//! f(u) = cos²((u + s)/(1 + s) · π/2), s = 0.008 (Nichol & Dhariwal 2021, as in MDM).
//!
//! A K-step DDIM run visits K timesteps spread evenly over `0..T` and always including both
//! ends, `t_i = round(i (T−1)/(K−1))` (see [`CosineSchedule::ddim_timesteps`]): it starts at
//! t = T−1, where x_t is pure noise (ᾱ ≈ 0), and its last model call at t = 0 returns x̂₀.
//! Every step is a linear combination of tensors (`c₀ x̂₀ + c₁ x_t`), so the chain is
//! differentiable end to end on an autodiff device.

use super::prior::Denoiser;
use burn::tensor::Tensor;

/// The offset s of the cosine schedule.
pub const COSINE_S: f64 = 0.008;
/// The largest β.
pub const MAX_BETA: f64 = 0.999;
/// MDM's number of diffusion timesteps.
pub const NUM_TIMESTEPS: usize = 1000;

/// ᾱ of the cosine schedule over `0..T`, in f64.
#[derive(Clone, Debug, PartialEq)]
pub struct CosineSchedule {
    alphas_cumprod: Vec<f64>,
}

impl Default for CosineSchedule {
    /// MDM's schedule: T = 1000.
    fn default() -> Self {
        Self::new(NUM_TIMESTEPS)
    }
}

impl CosineSchedule {
    /// The cosine schedule with `num_timesteps` steps (`num_timesteps ≥ 1`).
    pub fn new(num_timesteps: usize) -> Self {
        assert!(num_timesteps >= 1, "at least one timestep");
        let t_max = num_timesteps as f64;
        let f = |u: f64| ((u + COSINE_S) / (1.0 + COSINE_S) * std::f64::consts::FRAC_PI_2).cos();
        let mut cumprod = 1.0;
        let alphas_cumprod = (0..num_timesteps)
            .map(|t| {
                let ratio = (f((t + 1) as f64 / t_max) / f(t as f64 / t_max)).powi(2);
                let beta = (1.0 - ratio).min(MAX_BETA);
                cumprod *= 1.0 - beta;
                cumprod
            })
            .collect();
        Self { alphas_cumprod }
    }

    /// The number of diffusion timesteps T.
    pub fn num_timesteps(&self) -> usize {
        self.alphas_cumprod.len()
    }

    /// ᾱ_t; `None` is the clean end (ᾱ = 1), one step before t = 0.
    pub fn alpha_bar(&self, t: Option<usize>) -> f64 {
        t.map_or(1.0, |t| self.alphas_cumprod[t])
    }

    /// β_t = 1 − ᾱ_t / ᾱ_{t−1}.
    pub fn beta(&self, t: usize) -> f64 {
        1.0 - self.alphas_cumprod[t] / self.alpha_bar(t.checked_sub(1))
    }

    /// The `steps` timesteps of a DDIM run in increasing order: `round(i (T−1)/(steps−1))`,
    /// i.e. both 0 and T−1 are included; one step is `[T−1]`.
    pub fn ddim_timesteps(&self, steps: usize) -> Vec<usize> {
        assert!(steps >= 1, "at least one DDIM step");
        let last = self.num_timesteps() - 1;
        if steps == 1 {
            return vec![last];
        }
        let mut ts: Vec<usize> = (0..steps)
            .map(|i| ((i * last) as f64 / (steps - 1) as f64).round() as usize)
            .collect();
        ts.dedup();
        ts
    }

    /// The coefficients `(c₀, c₁)` of the η = 0 DDIM update from timestep `from` to `to`:
    /// x_to = c₀ x̂₀ + c₁ x_from, where ε̂ = (x_from − √ᾱ_from x̂₀)/√(1−ᾱ_from) and
    /// x_to = √ᾱ_to x̂₀ + √(1−ᾱ_to) ε̂. `None` means the clean end (ᾱ = 1), valid as `to` only.
    pub fn ddim_coefficients(&self, from: usize, to: Option<usize>) -> (f64, f64) {
        let a_from = self.alpha_bar(Some(from));
        let a_to = self.alpha_bar(to);
        let c1 = ((1.0 - a_to) / (1.0 - a_from)).sqrt();
        let c0 = a_to.sqrt() - c1 * a_from.sqrt();
        (c0, c1)
    }
}

/// One deterministic DDIM step (η = 0) from timestep `t` to `t_prev` given the model's x̂₀:
/// x_prev = √ᾱ_prev x̂₀ + √(1−ᾱ_prev) ε̂, ε̂ = (x_t − √ᾱ_t x̂₀)/√(1−ᾱ_t).
///
/// `t_prev = None` is the clean end (returns x̂₀). The same formula with `t_prev > t` is the DDIM
/// inversion step. Differentiable in both tensors.
///
/// # Shapes
/// `x_t`, `x0_pred` and the output: `[B, T, F]`.
pub fn ddim_step(
    schedule: &CosineSchedule,
    x_t: Tensor<3>,
    x0_pred: Tensor<3>,
    t: usize,
    t_prev: Option<usize>,
) -> Tensor<3> {
    let (c0, c1) = schedule.ddim_coefficients(t, t_prev);
    x0_pred.mul_scalar(c0) + x_t.mul_scalar(c1)
}

/// The differentiable K-step DDIM chain z ↦ x̂₀: `steps` model calls at
/// [`CosineSchedule::ddim_timesteps`] from the noisiest down to t = 0, built only from tensor
/// ops. On an autodiff device with `z.require_grad()` (and the model's parameters frozen with
/// `no_grad()` if only dL/dz is wanted), `loss.backward()` then yields dL/dz.
///
/// # Shapes
/// `z` and the output: `[B, T, F]`.
pub fn ddim_chain(
    model: &impl Denoiser,
    schedule: &CosineSchedule,
    z: Tensor<3>,
    steps: usize,
) -> Tensor<3> {
    let ts = schedule.ddim_timesteps(steps);
    let mut x = z;
    for i in (0..ts.len()).rev() {
        let x0 = model.denoise(x.clone(), &[ts[i]]);
        x = if i == 0 {
            x0
        } else {
            ddim_step(schedule, x, x0, ts[i], Some(ts[i - 1]))
        };
    }
    x
}

/// DDIM sampling (η = 0) of x̂₀ from the noise `z` in `steps` model calls; the same chain as
/// [`ddim_chain`], detached from any autodiff graph (deterministic: the same model and `z`
/// give the same result).
///
/// # Shapes
/// `z` and the output: `[B, T, F]`.
pub fn ddim_sample(
    model: &impl Denoiser,
    schedule: &CosineSchedule,
    z: Tensor<3>,
    steps: usize,
) -> Tensor<3> {
    ddim_chain(model, schedule, z.detach(), steps).detach()
}

/// DDIM inversion: the noise z that the `steps`-step [`ddim_sample`] maps (approximately) back
/// to `x0`. The clean input is taken as x at t = 0 and moved up the same timesteps with the
/// inversion step x_{t_{i+1}} = c₀ f(x_{t_i}, t_i) + c₁ x_{t_i} (the usual x_t ≈ x_{t−1}
/// approximation, as in MDM/DNO's `ddim_reverse_sample_loop`); `steps − 1` model calls
/// (one for `steps = 1`, from t = 0 straight to T−1). Detached and deterministic.
///
/// # Shapes
/// `x0` and the output: `[B, T, F]`.
pub fn ddim_invert(
    model: &impl Denoiser,
    schedule: &CosineSchedule,
    x0: Tensor<3>,
    steps: usize,
) -> Tensor<3> {
    let mut ts = schedule.ddim_timesteps(steps);
    if ts[0] != 0 {
        ts.insert(0, 0);
    }
    let mut x = x0.detach();
    for pair in ts.windows(2) {
        let x0_pred = model.denoise(x.clone(), &[pair[0]]).detach();
        x = ddim_step(schedule, x, x0_pred, pair[0], Some(pair[1]));
    }
    x
}

/// A standard normal from two uniforms of `rng` (Box–Muller, cosine branch): the noise of
/// training, sampling and the tests.
pub fn standard_normal(rng: &mut rand_chacha::ChaCha8Rng) -> f32 {
    use rand::Rng;
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::prior::{FEATURE_DIM, PriorConfig};
    use burn::module::Module;
    use burn::tensor::{Device, TensorData};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn normal(n: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| super::standard_normal(&mut rng)).collect()
    }

    fn tensor(values: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
        Tensor::from_data(TensorData::new(values, shape), device)
    }

    fn values(x: Tensor<3>) -> Vec<f32> {
        x.into_data().as_slice::<f32>().unwrap().to_vec()
    }

    fn tiny() -> PriorConfig {
        PriorConfig::tiny()
    }

    /// The Bayes-optimal denoiser of data ~ N(0, σ² I): x̂₀ = √ᾱ σ² / (ᾱ σ² + 1 − ᾱ) · x_t.
    struct Gaussian {
        schedule: CosineSchedule,
        var: f64,
    }

    impl Denoiser for Gaussian {
        fn denoise(&self, x_t: Tensor<3>, t: &[usize]) -> Tensor<3> {
            let a = self.schedule.alpha_bar(Some(t[0]));
            x_t.mul_scalar(a.sqrt() * self.var / (a * self.var + 1.0 - a))
        }
    }

    #[test]
    fn cosine_schedule_matches_the_closed_form() {
        let s = CosineSchedule::default();
        assert_eq!(s.num_timesteps(), 1000);
        let f = |u: f64| ((u + COSINE_S) / (1.0 + COSINE_S) * std::f64::consts::FRAC_PI_2).cos();
        for t in [0, 1, 10, 250, 500, 750, 900, 980] {
            let closed = (f((t + 1) as f64 / 1000.0) / f(0.0)).powi(2);
            assert!((s.alpha_bar(Some(t)) - closed).abs() < 1e-12, "t = {t}");
        }
        assert!((1.0 - s.alpha_bar(Some(0)) - 4.1e-5).abs() < 1e-6);
        assert!(s.alpha_bar(Some(999)) < 1e-8);
        for t in 1..1000 {
            assert!(s.alpha_bar(Some(t)) < s.alpha_bar(Some(t - 1)));
            assert!(s.beta(t) <= MAX_BETA + 1e-12 && s.beta(t) > 0.0);
        }
        assert!(
            (s.beta(999) - MAX_BETA).abs() < 1e-12,
            "the last beta is clipped"
        );
        assert_eq!(s.alpha_bar(None), 1.0);
    }

    #[test]
    fn ddim_timesteps_span_the_schedule() {
        let s = CosineSchedule::default();
        assert_eq!(
            s.ddim_timesteps(10),
            vec![0, 111, 222, 333, 444, 555, 666, 777, 888, 999]
        );
        assert_eq!(s.ddim_timesteps(1), vec![999]);
        assert_eq!(s.ddim_timesteps(2), vec![0, 999]);
        assert_eq!(s.ddim_timesteps(1000), (0..1000).collect::<Vec<_>>());
        assert_eq!(s.ddim_timesteps(5000).len(), 1000);
    }

    #[test]
    fn ddim_step_is_exact_and_invertible() {
        let device = Device::flex();
        let s = CosineSchedule::default();
        let shape = [1, 3, 4];
        let x0 = tensor(normal(12, 1), shape, &device);
        let eps = tensor(normal(12, 2), shape, &device);
        let noisy = |t: usize| {
            let a = s.alpha_bar(Some(t));
            x0.clone().mul_scalar(a.sqrt()) + eps.clone().mul_scalar((1.0 - a).sqrt())
        };
        // With the true x₀, a DDIM step lands exactly on the same trajectory.
        let stepped = values(ddim_step(&s, noisy(700), x0.clone(), 700, Some(300)));
        for (a, b) in stepped.iter().zip(values(noisy(300))) {
            assert!((a - b).abs() < 1e-5);
        }
        assert_eq!(
            values(ddim_step(&s, noisy(5), x0.clone(), 5, None)),
            values(x0.clone())
        );
        // Down then up with the same x̂₀ returns the start.
        let x = noisy(400);
        let down = ddim_step(&s, x.clone(), x0.clone(), 400, Some(100));
        let up = ddim_step(&s, down, x0, 100, Some(400));
        for (a, b) in values(up).iter().zip(values(x)) {
            assert!((a - b).abs() < 1e-5);
        }
    }

    #[test]
    fn gaussian_inversion_round_trips() {
        // With the exact denoiser of data ~ N(0, σ²) the DDIM ODE is a per-coordinate scaling:
        // inversion maps x₀ to ≈ x₀/σ, and sampling maps it back; the x_t ≈ x_{t−1}
        // approximation of the inversion vanishes as the steps get finer (3 % at 100 steps,
        // 0.3 % at 1000).
        let device = Device::flex();
        let schedule = CosineSchedule::default();
        let model = Gaussian {
            schedule: schedule.clone(),
            var: 0.25,
        };
        let x0 = tensor(
            normal(2 * 4 * 3, 3).iter().map(|v| v * 0.5).collect(),
            [2, 4, 3],
            &device,
        );
        let z = ddim_invert(&model, &schedule, x0.clone(), 1000);
        let back = values(ddim_sample(&model, &schedule, z.clone(), 1000));
        for ((a, b), zi) in back.iter().zip(values(x0)).zip(values(z)) {
            assert!((a - b).abs() < 0.01 * b.abs(), "round trip {a} vs {b}");
            assert!(
                (zi - 2.0 * b).abs() < 0.01 * b.abs(),
                "z {zi} vs x0 / σ {}",
                2.0 * b
            );
        }
    }

    #[test]
    fn sampling_and_inversion_are_deterministic() {
        let device = Device::flex();
        let schedule = CosineSchedule::default();
        let shape = [1, 8, FEATURE_DIM];
        let run = |seed: u64| {
            let model = tiny().init(&device, seed);
            let z = tensor(normal(8 * FEATURE_DIM, 11), shape, &device);
            let x0 = values(ddim_sample(&model, &schedule, z, 4));
            let inv = values(ddim_invert(
                &model,
                &schedule,
                tensor(x0.clone(), shape, &device),
                4,
            ));
            (x0, inv)
        };
        let (x0, inv) = run(5);
        assert!(x0.iter().chain(&inv).all(|v| v.is_finite()));
        assert_eq!(run(5), (x0.clone(), inv));
        assert_ne!(run(6).0, x0);
    }

    #[test]
    fn chain_gradient_matches_finite_differences() {
        let device = Device::flex().autodiff();
        let schedule = CosineSchedule::default();
        let model = tiny().init(&device, 3).no_grad();
        let shape = [1, 8, FEATURE_DIM];
        let n = 8 * FEATURE_DIM;
        let z0 = normal(n, 21);
        let w = normal(n, 22);
        let steps = 3;

        let z = tensor(z0.clone(), shape, &device).require_grad();
        let x0 = ddim_chain(&model, &schedule, z.clone(), steps);
        let loss = (x0 * tensor(w.clone(), shape, &device)).sum();
        let grads = loss.backward();
        let grad = z.grad(&grads).expect("dL/dz");
        assert_eq!(grad.dims(), shape);
        let grad = values(grad);

        let loss_at = |z: Vec<f32>| -> f64 {
            let x0 = values(ddim_chain(
                &model,
                &schedule,
                tensor(z, shape, &device),
                steps,
            ));
            x0.iter().zip(&w).map(|(a, b)| *a as f64 * *b as f64).sum()
        };
        let h = 1e-2f32;
        for idx in [0, 100, 7 * FEATURE_DIM + 5, 3 * FEATURE_DIM + 262] {
            let mut plus = z0.clone();
            plus[idx] += h;
            let mut minus = z0.clone();
            minus[idx] -= h;
            let fd = (loss_at(plus) - loss_at(minus)) / (2.0 * h as f64);
            let ad = grad[idx] as f64;
            let rel = (fd - ad).abs() / fd.abs().max(ad.abs()).max(1e-3);
            assert!(ad.abs() > 1e-3, "z[{idx}]: a non-trivial gradient");
            assert!(
                rel < 1e-2,
                "z[{idx}]: autodiff {ad}, finite difference {fd}"
            );
        }
    }
}
