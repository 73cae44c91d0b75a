//! The K-step DDIM chain `z ↦ x̂₀` on the frozen-weight [`FastPrior`] and its exact gradient
//! dL/dz given dL/dx̂₀: the forward keeps one [`Tape`] per model call, the backward walks them in
//! reverse (the DDIM update `x_prev = c₀ f(x, t) + c₁ x` is linear, so the adjoint of a state is
//! `c₀ f'ᵀ a + c₁ a`). The same timesteps and coefficients as [`super::schedule::ddim_chain`].
//!
//! All buffers are allocated once in [`FastChain::new`] and reused by every step, so a DNO
//! iteration allocates nothing.

use super::fast::{FastPrior, Tape, Workspace};
use super::prior::Denoiser;
use super::schedule::CosineSchedule;
use burn::tensor::{Tensor, TensorData};

/// A reusable K-step DDIM chain over one `[frames, F]` sequence (DNO optimises persons one
/// after another; batch items are separate chains).
#[derive(Clone, Debug)]
pub struct FastChain {
    prior: FastPrior,
    /// The DDIM timesteps in increasing order (`ts[0] = 0`).
    timesteps: Vec<usize>,
    /// `(c₀, c₁)` of the update from `ts[i]` to `ts[i − 1]`, at index `i` (index 0 unused).
    coefs: Vec<(f32, f32)>,
    frames: usize,
    tapes: Vec<Tape>,
    work: Workspace,
    x: Vec<f32>,
    x0: Vec<f32>,
    adj: Vec<f32>,
    scaled: Vec<f32>,
}

impl FastChain {
    /// A chain of `steps` DDIM steps ([`CosineSchedule::ddim_timesteps`]) over `frames` frames.
    ///
    /// # Panics
    /// If `frames` is 0 or above the prior's `max_frames`, or `steps` is 0.
    pub fn new(prior: FastPrior, schedule: &CosineSchedule, steps: usize, frames: usize) -> Self {
        assert!(
            frames >= 1 && frames <= prior.max_frames(),
            "{frames} frames, max {}",
            prior.max_frames()
        );
        let timesteps = schedule.ddim_timesteps(steps);
        let coefs = (0..timesteps.len())
            .map(|i| {
                if i == 0 {
                    (1.0, 0.0)
                } else {
                    let (c0, c1) = schedule.ddim_coefficients(timesteps[i], Some(timesteps[i - 1]));
                    (c0 as f32, c1 as f32)
                }
            })
            .collect();
        let n = frames * prior.feature_dim();
        Self {
            tapes: vec![Tape::default(); timesteps.len()],
            prior,
            timesteps,
            coefs,
            frames,
            work: Workspace::default(),
            x: vec![0.0; n],
            x0: vec![0.0; n],
            adj: vec![0.0; n],
            scaled: vec![0.0; n],
        }
    }

    /// The prior the chain runs.
    pub fn prior(&self) -> &FastPrior {
        &self.prior
    }

    /// Frames per sequence.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// x̂₀ `[frames, F]` from the noise `z` `[frames, F]` (row-major), recording the tapes for
    /// [`FastChain::backward`].
    ///
    /// # Panics
    /// If `z.len() != frames · F`.
    pub fn forward(&mut self, z: &[f32]) -> &[f32] {
        assert_eq!(z.len(), self.x.len(), "z size");
        self.x.copy_from_slice(z);
        for i in (0..self.timesteps.len()).rev() {
            self.prior.forward(
                &self.x,
                self.frames,
                self.timesteps[i],
                &mut self.tapes[i],
                &mut self.work,
                &mut self.x0,
            );
            if i > 0 {
                let (c0, c1) = self.coefs[i];
                for (x, x0) in self.x.iter_mut().zip(&self.x0) {
                    *x = *x0 * c0 + *x * c1;
                }
            }
        }
        &self.x0
    }

    /// dL/dz `[frames, F]` of the last [`FastChain::forward`] given dL/dx̂₀ `[frames, F]`.
    ///
    /// # Panics
    /// If a slice length is not `frames · F`.
    pub fn backward(&mut self, d_x0: &[f32], d_z: &mut [f32]) {
        assert_eq!(d_x0.len(), self.x.len(), "d_x0 size");
        assert_eq!(d_z.len(), self.x.len(), "d_z size");
        self.adj.copy_from_slice(d_x0);
        // Step 0: x̂₀ = f(x₀, t₀).
        self.prior
            .backward(&self.tapes[0], &self.adj, &mut self.work, d_z, false);
        for i in 1..self.timesteps.len() {
            // a_i = c₀ f_iᵀ(a_{i−1}) + c₁ a_{i−1}, with a_{i−1} in d_z.
            let (c0, c1) = self.coefs[i];
            for ((s, a), d) in self
                .scaled
                .iter_mut()
                .zip(self.adj.iter_mut())
                .zip(d_z.iter())
            {
                *s = *d * c0;
                *a = *d * c1;
            }
            self.prior.backward(
                &self.tapes[i],
                &self.scaled,
                &mut self.work,
                &mut self.adj,
                true,
            );
            d_z.copy_from_slice(&self.adj);
        }
    }
}

impl Denoiser for FastPrior {
    /// The fast forward on each batch item (no tape kept); the output lives on `x_t`'s device.
    fn denoise(&self, x_t: Tensor<3>, t: &[usize]) -> Tensor<3> {
        let [b, n, f] = x_t.dims();
        assert!(
            t.len() == 1 || t.len() == b,
            "{} timesteps for batch {b}",
            t.len()
        );
        let device = x_t.device();
        let input = x_t
            .into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .unwrap_or_default();
        let mut out = vec![0.0f32; b * n * f];
        let (mut tape, mut work) = (Tape::default(), Workspace::default());
        for i in 0..b {
            let ti = t[if t.len() == 1 { 0 } else { i }];
            let range = i * n * f..(i + 1) * n * f;
            self.forward(
                &input[range.clone()],
                n,
                ti,
                &mut tape,
                &mut work,
                &mut out[range],
            );
        }
        Tensor::from_data(TensorData::new(out, [b, n, f]), &device)
    }
}
