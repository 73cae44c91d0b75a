//! A plain-f32 copy of the [`Prior`]: the same network read out of the burn module (or the
//! named parameter list, [`FastPrior::from_params`]), a forward pass `x_t [B, T, F] ↦ x̂₀` that
//! records what its backward needs (a [`Tape`]), the exact vector–Jacobian product with
//! respect to the input (DNO, frozen weights) and, for a training tape, the weight gradients
//! (the prior's fast trainer). Matmuls run on `gemm` ([`super::fast_ops`]), elementwise work is
//! fused (bias + GELU, bias + residual + layer norm, softmax) and all buffers are reused, so a
//! DNO step allocates nothing once its [`Tape`] and [`Workspace`] exist.
//!
//! Layout per encoder layer (burn's post-norm `TransformerEncoderLayer`, GELU, no dropout):
//! `x₁ = LN₁(x + MHA(x))`, `x₂ = LN₂(x₁ + W₂ gelu(W₁ x₁))`; the time token is
//! `time_out(silu(time_in(sinusoid(t))))` prepended at position 0, then the sinusoidal PE.

use super::fast_ops::{
    Dst, View, bias_gelu, layer_norm, layer_norm_backward, matmul, matmul_into, mul_in_place,
    softmax_backward, softmax_rows,
};
use super::prior::Prior;
use burn::nn::LayerNorm;
use burn::nn::Linear;
use rayon::prelude::*;

mod backward;
mod params;

/// A dense layer `y = x W + b`, `W` `[d_in, d_out]` row-major (burn's layout).
#[derive(Clone, Debug)]
struct Dense {
    w: Vec<f32>,
    b: Vec<f32>,
    d_in: usize,
    d_out: usize,
}

impl Dense {
    fn from_linear(linear: &Linear) -> Self {
        let [d_in, d_out] = linear.weight.val().dims();
        let w = floats(linear.weight.val());
        let b = linear
            .bias
            .as_ref()
            .map_or_else(|| vec![0.0; d_out], |b| floats(b.val()));
        Self { w, b, d_in, d_out }
    }

    /// `W_q | W_k | W_v` side by side: `[d, 3d]`.
    fn concat(parts: &[Dense]) -> Self {
        let d_in = parts[0].d_in;
        let d_out: usize = parts.iter().map(|p| p.d_out).sum();
        let mut w = Vec::with_capacity(d_in * d_out);
        for r in 0..d_in {
            for p in parts {
                w.extend_from_slice(&p.w[r * p.d_out..(r + 1) * p.d_out]);
            }
        }
        let b = parts.iter().flat_map(|p| p.b.iter().copied()).collect();
        Self { w, b, d_in, d_out }
    }

    fn view(&self) -> View<'_> {
        View::rows(&self.w, self.d_out)
    }
}

fn floats<const D: usize>(t: burn::tensor::Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .unwrap_or_default()
}

#[derive(Clone, Debug)]
struct Norm {
    gamma: Vec<f32>,
    beta: Vec<f32>,
}

impl Norm {
    fn from_layer_norm(norm: &LayerNorm) -> Self {
        let gamma = floats(norm.gamma.val());
        let beta = norm
            .beta
            .as_ref()
            .map_or_else(|| vec![0.0; gamma.len()], |b| floats(b.val()));
        Self { gamma, beta }
    }
}

#[derive(Clone, Debug)]
struct Layer {
    qkv: Dense,
    out: Dense,
    ff1: Dense,
    ff2: Dense,
    norm1: Norm,
    norm2: Norm,
}

/// The prior's weights as plain f32 arrays (see the module docs).
#[derive(Clone, Debug)]
pub struct FastPrior {
    input: Dense,
    time_in: Dense,
    time_out: Dense,
    layers: Vec<Layer>,
    output: Dense,
    pe: Vec<f32>,
    d: usize,
    heads: usize,
    ff: usize,
    features: usize,
    max_frames: usize,
}

/// What one forward pass leaves for its backward (`batch` sequences of `frames` frames).
///
/// A tape made by [`Tape::for_training`] also records what the weight gradients need (each
/// layer's input, attention context, normalised output and GELU activations, the time MLP, the
/// input features and the last hidden state); the DNO tape ([`Tape::default`]) does not.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    frames: usize,
    batch: usize,
    train: bool,
    layers: Vec<LayerTape>,
    /// `[B, d]` timestep sinusoids, `time_in` pre-activations and their SiLU (training only).
    temb: Vec<f32>,
    t_pre: Vec<f32>,
    t_hid: Vec<f32>,
    /// `[B·T, F]` input features and `[B·S, d]` last hidden state (training only).
    x_t: Vec<f32>,
    x_last: Vec<f32>,
}

impl Tape {
    /// A tape that keeps what [`FastPrior::backward_batch`] needs for the weight gradients.
    pub fn for_training() -> Self {
        Self {
            train: true,
            ..Self::default()
        }
    }
}

#[derive(Clone, Debug, Default)]
struct LayerTape {
    /// `[R, 3d]` queries | keys | values (`R = B·S` rows).
    qkv: Vec<f32>,
    /// `[B, heads, S, S]` attention weights.
    p: Vec<f32>,
    /// `[R, d]` normalised input of LN₁ and `[R]` its 1/σ.
    xhat1: Vec<f32>,
    rstd1: Vec<f32>,
    /// `[R, ff]` GELU derivative at the first feed-forward layer's output.
    gelu_grad: Vec<f32>,
    xhat2: Vec<f32>,
    rstd2: Vec<f32>,
    /// Training only: `[R, d]` layer input, attention context and LN₁ output; `[R, ff]` GELU
    /// activations.
    x_in: Vec<f32>,
    ctx: Vec<f32>,
    x1: Vec<f32>,
    g: Vec<f32>,
}

/// Scratch buffers of one forward/backward, reused between calls.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    x: Vec<f32>,
    u: Vec<f32>,
    ctx: Vec<f32>,
    f: Vec<f32>,
    dqkv: Vec<f32>,
    dp: Vec<f32>,
    temb: Vec<f32>,
}

fn resize(v: &mut Vec<f32>, n: usize) {
    v.resize(n, 0.0);
}

/// `dst` = `src` where the tape records (training), nothing otherwise.
fn record(train: bool, dst: &mut Vec<f32>, src: &[f32]) {
    if train {
        dst.clear();
        dst.extend_from_slice(src);
    }
}

impl FastPrior {
    /// Read the weights out of a burn [`Prior`] (on any device).
    ///
    /// # Panics
    /// If an encoder layer is pre-norm (the [`Prior`] is post-norm by construction).
    pub fn from_prior(prior: &Prior) -> Self {
        let layers = prior
            .encoder
            .layers
            .iter()
            .map(|l| {
                assert!(
                    !l.norm_first,
                    "the fast path implements the post-norm layer"
                );
                Layer {
                    qkv: Dense::concat(&[
                        Dense::from_linear(&l.mha.query),
                        Dense::from_linear(&l.mha.key),
                        Dense::from_linear(&l.mha.value),
                    ]),
                    out: Dense::from_linear(&l.mha.output),
                    ff1: Dense::from_linear(&l.pwff.linear_inner),
                    ff2: Dense::from_linear(&l.pwff.linear_outer),
                    norm1: Norm::from_layer_norm(&l.norm_1),
                    norm2: Norm::from_layer_norm(&l.norm_2),
                }
            })
            .collect::<Vec<_>>();
        let heads = prior.encoder.layers.first().map_or(1, |l| l.mha.n_heads);
        Self::assemble(
            Dense::from_linear(&prior.input),
            Dense::from_linear(&prior.time_in),
            Dense::from_linear(&prior.time_out),
            layers,
            Dense::from_linear(&prior.output),
            heads,
            prior.max_frames,
        )
    }

    /// The network from its parts (the sizes are read off the parts).
    fn assemble(
        input: Dense,
        time_in: Dense,
        time_out: Dense,
        layers: Vec<Layer>,
        output: Dense,
        heads: usize,
        max_frames: usize,
    ) -> Self {
        let d = input.d_out;
        let ff = layers.first().map_or(0, |l| l.ff1.d_out);
        let features = input.d_in;
        Self {
            input,
            time_in,
            time_out,
            layers,
            output,
            pe: (0..=max_frames)
                .flat_map(|p| sinusoid(p as f64, d))
                .collect(),
            d,
            heads,
            ff,
            features,
            max_frames,
        }
    }

    /// Per-frame feature size F.
    pub fn feature_dim(&self) -> usize {
        self.features
    }

    /// The longest accepted sequence.
    pub fn max_frames(&self) -> usize {
        self.max_frames
    }

    /// Predict x̂₀ `[frames, F]` from `x_t` `[frames, F]` (row-major) at timestep `t`, recording
    /// the [`Tape`] for [`FastPrior::backward`].
    ///
    /// # Panics
    /// If `frames` is 0 or above `max_frames`, or a slice length is not `frames · F`.
    pub fn forward(
        &self,
        x_t: &[f32],
        frames: usize,
        t: usize,
        tape: &mut Tape,
        work: &mut Workspace,
        out: &mut [f32],
    ) {
        self.forward_batch(x_t, frames, &[t], tape, work, out);
    }

    /// [`FastPrior::forward`] of `ts.len()` sequences of `frames` frames at once: `x_t` and
    /// `out` are `[B, frames, F]`, sequence `b` at timestep `ts[b]`. The dense layers run on
    /// all `B·(frames + 1)` tokens in one product; attention is per sequence and head. With one
    /// sequence this is exactly the single-sequence arithmetic.
    ///
    /// # Panics
    /// If `ts` is empty, `frames` is 0 or above `max_frames`, or a slice length is not
    /// `B · frames · F`.
    pub fn forward_batch(
        &self,
        x_t: &[f32],
        frames: usize,
        ts: &[usize],
        tape: &mut Tape,
        work: &mut Workspace,
        out: &mut [f32],
    ) {
        let (d, f, n, batch) = (self.d, self.features, frames, ts.len());
        assert!(batch >= 1, "an empty batch");
        assert!(
            n >= 1 && n <= self.max_frames,
            "{n} frames, max {}",
            self.max_frames
        );
        assert_eq!(x_t.len(), batch * n * f, "x_t size");
        assert_eq!(out.len(), batch * n * f, "output size");
        let s = n + 1;
        self.prepare(tape, work, batch, n);
        let train = tape.train;

        // The time tokens (row b·S): time_out(silu(time_in(sinusoid(t_b)))).
        work.temb.clear();
        for &t in ts {
            work.temb.extend(sinusoid(t as f64, d));
        }
        let hidden = &mut work.u[..batch * d];
        matmul(
            hidden,
            0,
            d,
            View::rows(&work.temb, d),
            self.time_in.view(),
            batch,
            d,
            d,
            1.0,
            false,
        );
        for row in hidden.chunks_exact_mut(d) {
            for (h, b) in row.iter_mut().zip(&self.time_in.b) {
                *h += b;
            }
        }
        record(train, &mut tape.t_pre, hidden);
        for h in hidden.iter_mut() {
            let v = *h;
            *h = v / (1.0 + (-v).exp());
        }
        record(train, &mut tape.temb, &work.temb);
        record(train, &mut tape.t_hid, &work.u[..batch * d]);
        record(train, &mut tape.x_t, x_t);
        let x = &mut work.x;
        matmul(
            x,
            0,
            s * d,
            View::rows(&work.u[..batch * d], d),
            self.time_out.view(),
            batch,
            d,
            d,
            1.0,
            false,
        );
        // Frames: x_t W_in + b_in, then + PE on every token.
        for b in 0..batch {
            let seq = b * s * d;
            for (v, bias) in x[seq..seq + d].iter_mut().zip(&self.time_out.b) {
                *v += bias;
            }
            matmul(
                x,
                seq + d,
                d,
                View::rows(x_t, f).at(b * n, 0),
                self.input.view(),
                n,
                f,
                d,
                1.0,
                false,
            );
            for (r, row) in x[seq..seq + s * d].chunks_exact_mut(d).enumerate() {
                let bias: &[f32] = if r == 0 { &[] } else { &self.input.b };
                for (c, v) in row.iter_mut().enumerate() {
                    *v += self.pe[r * d + c] + bias.get(c).copied().unwrap_or(0.0);
                }
            }
        }

        for (layer, lt) in self.layers.iter().zip(tape.layers.iter_mut()) {
            self.layer_forward(layer, lt, work, batch, s, train);
        }
        record(train, &mut tape.x_last, &work.x[..batch * s * d]);

        for b in 0..batch {
            matmul(
                out,
                b * n * f,
                f,
                View::rows(&work.x, d).at(b * s + 1, 0),
                self.output.view(),
                n,
                d,
                f,
                1.0,
                false,
            );
        }
        for row in out.chunks_exact_mut(f) {
            for (v, b) in row.iter_mut().zip(&self.output.b) {
                *v += b;
            }
        }
    }

    fn prepare(&self, tape: &mut Tape, work: &mut Workspace, batch: usize, n: usize) {
        let (d, h, ff, s) = (self.d, self.heads, self.ff, n + 1);
        let rows = batch * s;
        self.prepare_work(work, batch, n);
        tape.frames = n;
        tape.batch = batch;
        tape.layers
            .resize_with(self.layers.len(), LayerTape::default);
        for lt in &mut tape.layers {
            resize(&mut lt.qkv, rows * 3 * d);
            resize(&mut lt.p, batch * h * s * s);
            resize(&mut lt.xhat1, rows * d);
            resize(&mut lt.rstd1, rows);
            resize(&mut lt.gelu_grad, rows * ff);
            resize(&mut lt.xhat2, rows * d);
            resize(&mut lt.rstd2, rows);
        }
    }

    /// Size the scratch buffers for `batch` sequences of `n` frames (no reallocation once they
    /// are large enough).
    fn prepare_work(&self, work: &mut Workspace, batch: usize, n: usize) {
        let (d, h, ff, s) = (self.d, self.heads, self.ff, n + 1);
        let rows = batch * s;
        resize(&mut work.x, rows * d);
        resize(&mut work.u, rows * d);
        resize(&mut work.ctx, rows * d);
        resize(&mut work.f, rows * ff.max(d));
        resize(&mut work.dqkv, rows * 3 * d);
        resize(&mut work.dp, batch * h * s * s);
    }

    /// One encoder layer on `work.x` `[B·S, d]` in place.
    fn layer_forward(
        &self,
        layer: &Layer,
        lt: &mut LayerTape,
        work: &mut Workspace,
        batch: usize,
        s: usize,
        train: bool,
    ) {
        let (d, h, ff) = (self.d, self.heads, self.ff);
        let rows = batch * s;
        let rd = rows * d;
        let dk = d / h;
        let scale = 1.0 / (dk as f32).sqrt();
        record(train, &mut lt.x_in, &work.x[..rd]);
        // qkv = x W + b.
        matmul(
            &mut lt.qkv,
            0,
            3 * d,
            View::rows(&work.x, d),
            layer.qkv.view(),
            rows,
            d,
            3 * d,
            1.0,
            false,
        );
        for row in lt.qkv.chunks_exact_mut(3 * d) {
            for (v, b) in row.iter_mut().zip(&layer.qkv.b) {
                *v += b;
            }
        }
        // Per sequence and head: P = softmax(Q Kᵀ/√dk), ctx = P V.
        let qkv = &lt.qkv;
        let ctx = Dst::of(&mut work.ctx);
        lt.p.par_chunks_mut(s * s).enumerate().for_each(|(bh, p)| {
            let (b, head) = (bh / h, bh % h);
            let q = View::rows(qkv, 3 * d).at(b * s, head * dk);
            let k = View::rows(qkv, 3 * d).at(b * s, d + head * dk);
            let v = View::rows(qkv, 3 * d).at(b * s, 2 * d + head * dk);
            matmul(p, 0, s, q, k.t(), s, dk, s, scale, false);
            softmax_rows(p, s);
            // SAFETY: each (sequence, head) writes its own rows and columns of ctx.
            unsafe {
                matmul_into(
                    ctx,
                    b * s * d + head * dk,
                    d,
                    View::rows(p, s),
                    v,
                    s,
                    s,
                    dk,
                    1.0,
                    false,
                )
            };
        });
        record(train, &mut lt.ctx, &work.ctx[..rd]);
        // u = x + ctx W_o (+ b_o inside the norm); x₁ = LN₁(u).
        work.u[..rd].copy_from_slice(&work.x[..rd]);
        matmul(
            &mut work.u,
            0,
            d,
            View::rows(&work.ctx, d),
            layer.out.view(),
            rows,
            d,
            d,
            1.0,
            true,
        );
        let n1 = &layer.norm1;
        layer_norm(
            &work.u[..rd],
            &layer.out.b,
            &n1.gamma,
            &n1.beta,
            &mut lt.xhat1,
            &mut lt.rstd1,
            &mut work.x[..rd],
        );
        record(train, &mut lt.x1, &work.x[..rd]);
        // Feed-forward: g = gelu(x₁ W₁ + b₁); v = x₁ + g W₂ (+ b₂); x₂ = LN₂(v).
        let fbuf = &mut work.f[..rows * ff];
        matmul(
            fbuf,
            0,
            ff,
            View::rows(&work.x, d),
            layer.ff1.view(),
            rows,
            d,
            ff,
            1.0,
            false,
        );
        bias_gelu(fbuf, &mut lt.gelu_grad, &layer.ff1.b);
        record(train, &mut lt.g, fbuf);
        work.u[..rd].copy_from_slice(&work.x[..rd]);
        matmul(
            &mut work.u,
            0,
            d,
            View::rows(&work.f[..rows * ff], ff),
            layer.ff2.view(),
            rows,
            ff,
            d,
            1.0,
            true,
        );
        let n2 = &layer.norm2;
        layer_norm(
            &work.u[..rd],
            &layer.ff2.b,
            &n2.gamma,
            &n2.beta,
            &mut lt.xhat2,
            &mut lt.rstd2,
            &mut work.x[..rd],
        );
    }
}

/// The sinusoidal encoding of a position (the same formula as [`Prior`]'s): channel `2i` is
/// `sin(p / 10000^(2i/d))`, channel `2i+1` the cosine.
fn sinusoid(pos: f64, d: usize) -> impl Iterator<Item = f32> {
    (0..d).map(move |c| {
        let i = (c / 2) as f64;
        let angle = pos * (-(2.0 * i) * 10000f64.ln() / d as f64).exp();
        (if c % 2 == 0 { angle.sin() } else { angle.cos() }) as f32
    })
}
