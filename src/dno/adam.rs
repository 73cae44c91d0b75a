//! The optimiser of DNO *(DNO)*: Adam with a linear warm-up and cosine decay, per-sample gradient
//! normalisation, and the noise decorrelation regulariser on `z`.

/// Adam state over one flat parameter vector.
#[derive(Clone, Debug)]
pub struct Adam {
    m: Vec<f32>,
    v: Vec<f32>,
    t: i32,
    beta1: f32,
    beta2: f32,
    eps: f32,
}

impl Adam {
    /// Zeroed moments for `n` parameters (β₁ 0.9, β₂ 0.999, ε 1e-8).
    pub fn new(n: usize) -> Self {
        Adam {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }

    /// One step `x ← x − lr · m̂ / (√v̂ + ε)` with gradient `g`.
    pub fn step(&mut self, x: &mut [f32], g: &[f32], lr: f32) {
        self.t += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 - b1.powi(self.t);
        let c2 = 1.0 - b2.powi(self.t);
        for (((x, g), m), v) in x.iter_mut().zip(g).zip(&mut self.m).zip(&mut self.v) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *x -= lr * (*m / c1) / ((*v / c2).sqrt() + self.eps);
        }
    }
}

/// The learning rate at `step` of `steps`: linear warm-up over `warmup` steps to `lr`, then
/// cosine decay to 0 at the last step.
pub fn learning_rate(lr: f32, step: usize, steps: usize, warmup: usize) -> f32 {
    if step < warmup {
        return lr * (step + 1) as f32 / warmup as f32;
    }
    let span = steps.saturating_sub(warmup).max(1) as f32;
    let u = (step - warmup) as f32 / span;
    lr * 0.5 * (1.0 + (std::f32::consts::PI * u).cos())
}

/// Divide `g` by its L2 norm (left alone when the norm is 0 or not finite).
pub fn normalise(g: &mut [f32]) {
    let norm = g
        .iter()
        .map(|v| f64::from(*v) * f64::from(*v))
        .sum::<f64>()
        .sqrt();
    if norm.is_finite() && norm > 0.0 {
        let inv = (1.0 / norm) as f32;
        g.iter_mut().for_each(|v| *v *= inv);
    }
}

/// The decorrelation regulariser of DNO on noise `z` `[frames, F]` (row-major): at every
/// temporal scale (the sequence, then its pairwise means, … until at most 8 frames remain),
/// `(mean_{t,c} z_s[t,c] · z_s[t−1 mod T_s, c])²`, summed. Adds `weight · dR/dz` into `grad`
/// and returns `R`.
pub fn decorrelation(
    z: &[f32],
    frames: usize,
    features: usize,
    weight: f32,
    grad: &mut [f32],
) -> f64 {
    assert_eq!(z.len(), frames * features, "z size");
    // The scales, finest first; each coarser one halves the frames (odd tails dropped).
    let mut scales: Vec<(Vec<f32>, usize)> = vec![(z.to_vec(), frames)];
    while scales.last().is_some_and(|(_, n)| *n > 8) {
        let (prev, n) = scales
            .last()
            .map(|(v, n)| (v.clone(), *n))
            .unwrap_or_default();
        let half = n / 2;
        let mut next = vec![0.0f32; half * features];
        for t in 0..half {
            for c in 0..features {
                next[t * features + c] =
                    0.5 * (prev[2 * t * features + c] + prev[(2 * t + 1) * features + c]);
            }
        }
        scales.push((next, half));
    }
    let mut total = 0.0f64;
    // Gradients per scale, then pulled back to the finest by the pooling's adjoint.
    let mut grads: Vec<Vec<f32>> = scales.iter().map(|(v, _)| vec![0.0; v.len()]).collect();
    for (s, (v, n)) in scales.iter().enumerate() {
        let count = (n * features) as f64;
        let mut sum = 0.0f64;
        for t in 0..*n {
            let p = (t + n - 1) % n;
            for c in 0..features {
                sum += f64::from(v[t * features + c]) * f64::from(v[p * features + c]);
            }
        }
        let m = sum / count;
        total += m * m;
        // d m²/dv[t] = 2m (v[t−1] + v[t+1]) / count.
        let k = (2.0 * m / count) as f32 * weight;
        for t in 0..*n {
            let (p, nx) = ((t + n - 1) % n, (t + 1) % n);
            for c in 0..features {
                grads[s][t * features + c] += k * (v[p * features + c] + v[nx * features + c]);
            }
        }
    }
    for s in (1..scales.len()).rev() {
        let half = scales[s].1;
        let (fine, coarse) = grads.split_at_mut(s);
        let fine = &mut fine[s - 1];
        for t in 0..half {
            for c in 0..features {
                let g = 0.5 * coarse[0][t * features + c];
                fine[2 * t * features + c] += g;
                fine[(2 * t + 1) * features + c] += g;
            }
        }
    }
    for (g, d) in grad.iter_mut().zip(&grads[0]) {
        *g += d;
    }
    total
}
