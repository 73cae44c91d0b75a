//! The backward half of [`FastPrior`]: the vector–Jacobian product of a taped forward with
//! respect to its input (DNO, frozen weights) and, for a training tape, the weight gradients
//! (the prior's trainer, [`super::super::fast_train`]).

use super::*;

/// `dst[c] += Σ_r src[r, c]` over the rows of `src` `[rows, dst.len()]`.
fn add_column_sums(dst: &mut [f32], src: &[f32]) {
    for row in src.chunks_exact(dst.len()) {
        for (a, b) in dst.iter_mut().zip(row) {
            *a += b;
        }
    }
}

/// `dst[c] += Σ_r a[r, c] · b[r, c]` (the γ gradient of a layer norm).
fn add_column_dots(dst: &mut [f32], a: &[f32], b: &[f32]) {
    let n = dst.len();
    for (ra, rb) in a.chunks_exact(n).zip(b.chunks_exact(n)) {
        for ((o, x), y) in dst.iter_mut().zip(ra).zip(rb) {
            *o += x * y;
        }
    }
}

/// `g.w += aᵀ · dy` and `g.b += Σ dy` for a dense layer whose input rows were `a` `[rows, d_in]`
/// and whose output cotangent is `dy` `[rows, d_out]`.
fn dense_grads(g: &mut Dense, a: View<'_>, dy: View<'_>, rows: usize) {
    let (d_in, d_out) = (g.d_in, g.d_out);
    matmul(&mut g.w, 0, d_out, a.t(), dy, d_in, rows, d_out, 1.0, true);
    for r in 0..rows {
        let off = dy.off + r * dy.rs;
        for (c, b) in g.b.iter_mut().enumerate() {
            *b += dy.data[off + c * dy.cs];
        }
    }
}

impl FastPrior {
    /// The input cotangent of the forward that recorded `tape`: `d_x = (∂x̂₀/∂x_t)ᵀ d_out`,
    /// both `[frames, F]`; the weights are frozen. With `accumulate`, `d_x += …`.
    ///
    /// # Panics
    /// If a slice length does not match the taped forward.
    pub fn backward(
        &self,
        tape: &Tape,
        d_out: &[f32],
        work: &mut Workspace,
        d_x: &mut [f32],
        accumulate: bool,
    ) {
        assert_eq!(d_x.len(), d_out.len(), "d_x size");
        self.backward_batch(tape, d_out, work, Some((d_x, accumulate)), None);
    }

    /// The backward of a batched forward ([`FastPrior::forward_batch`]): `d_out` is
    /// `[B, frames, F]`; `d_x` (if given) receives (or, with its flag, accumulates) the input
    /// cotangent, and `grads` (if given, shaped like `self`, e.g. [`FastPrior::zeros_like`])
    /// accumulates the gradient of every weight, which needs a tape from
    /// [`Tape::for_training`].
    ///
    /// # Panics
    /// If a slice length does not match the taped forward, or `grads` is asked of a tape that
    /// did not record for training.
    pub fn backward_batch(
        &self,
        tape: &Tape,
        d_out: &[f32],
        work: &mut Workspace,
        d_x: Option<(&mut [f32], bool)>,
        mut grads: Option<&mut FastPrior>,
    ) {
        let (d, f, n, batch) = (self.d, self.features, tape.frames, tape.batch);
        let s = n + 1;
        assert_eq!(d_out.len(), batch * n * f, "d_out size");
        assert!(
            grads.is_none() || tape.train,
            "weight gradients need a training tape"
        );
        self.prepare_work(work, batch, n);
        // dL/dx₂ of the last layer: zero on the time tokens, d_out W_outᵀ on the frames.
        for b in 0..batch {
            work.x[b * s * d..(b * s + 1) * d].fill(0.0);
            matmul(
                &mut work.x,
                (b * s + 1) * d,
                d,
                View::rows(d_out, f).at(b * n, 0),
                self.output.view().t(),
                n,
                f,
                d,
                1.0,
                false,
            );
            if let Some(g) = grads.as_deref_mut() {
                dense_grads(
                    &mut g.output,
                    View::rows(&tape.x_last, d).at(b * s + 1, 0),
                    View::rows(d_out, f).at(b * n, 0),
                    n,
                );
            }
        }
        for (l, (layer, lt)) in self.layers.iter().zip(&tape.layers).enumerate().rev() {
            let g = grads.as_deref_mut().map(|g| &mut g.layers[l]);
            self.layer_backward(layer, lt, work, batch, s, g);
        }
        if let Some((d_x, accumulate)) = d_x {
            assert_eq!(d_x.len(), batch * n * f, "d_x size");
            for b in 0..batch {
                matmul(
                    d_x,
                    b * n * f,
                    f,
                    View::rows(&work.x, d).at(b * s + 1, 0),
                    self.input.view().t(),
                    n,
                    d,
                    f,
                    1.0,
                    accumulate,
                );
            }
        }
        if let Some(g) = grads {
            for b in 0..batch {
                dense_grads(
                    &mut g.input,
                    View::rows(&tape.x_t, f).at(b * n, 0),
                    View::rows(&work.x, d).at(b * s + 1, 0),
                    n,
                );
            }
            // The time MLP: the token rows b·S of dX.
            let tokens = View {
                data: &work.x,
                off: 0,
                rs: s * d,
                cs: 1,
            };
            dense_grads(&mut g.time_out, View::rows(&tape.t_hid, d), tokens, batch);
            let dh = &mut work.u[..batch * d];
            matmul(
                dh,
                0,
                d,
                tokens,
                self.time_out.view().t(),
                batch,
                d,
                d,
                1.0,
                false,
            );
            // SiLU'(v) = σ(v) (1 + v (1 − σ(v))).
            for (o, &v) in dh.iter_mut().zip(&tape.t_pre) {
                let sig = 1.0 / (1.0 + (-v).exp());
                *o *= sig * (1.0 + v * (1.0 - sig));
            }
            dense_grads(
                &mut g.time_in,
                View::rows(&tape.temb, d),
                View::rows(&work.u[..batch * d], d),
                batch,
            );
        }
    }

    /// One layer's backward: `work.x` holds dL/dx₂ `[B·S, d]` and receives dL/dx (the layer
    /// input); `grads` accumulates the layer's weight gradients.
    fn layer_backward(
        &self,
        layer: &Layer,
        lt: &LayerTape,
        work: &mut Workspace,
        batch: usize,
        s: usize,
        mut grads: Option<&mut Layer>,
    ) {
        let (d, h, ff) = (self.d, self.heads, self.ff);
        let rows = batch * s;
        let dk = d / h;
        let scale = 1.0 / (dk as f32).sqrt();
        let sd = rows * d;
        if let Some(g) = grads.as_deref_mut() {
            add_column_dots(&mut g.norm2.gamma, &work.x[..sd], &lt.xhat2);
            add_column_sums(&mut g.norm2.beta, &work.x[..sd]);
        }
        // dv = LN₂ᵀ(dx₂); dx₁ = dv + (dv W₂ᵀ ⊙ gelu') W₁ᵀ.
        layer_norm_backward(
            &work.x[..sd],
            &lt.xhat2,
            &lt.rstd2,
            &layer.norm2.gamma,
            &mut work.u[..sd],
        );
        if let Some(g) = grads.as_deref_mut() {
            dense_grads(
                &mut g.ff2,
                View::rows(&lt.g, ff),
                View::rows(&work.u, d),
                rows,
            );
        }
        let fbuf = &mut work.f[..rows * ff];
        matmul(
            fbuf,
            0,
            ff,
            View::rows(&work.u, d),
            layer.ff2.view().t(),
            rows,
            d,
            ff,
            1.0,
            false,
        );
        mul_in_place(fbuf, &lt.gelu_grad);
        if let Some(g) = grads.as_deref_mut() {
            dense_grads(
                &mut g.ff1,
                View::rows(&lt.x1, d),
                View::rows(&work.f[..rows * ff], ff),
                rows,
            );
        }
        work.x[..sd].copy_from_slice(&work.u[..sd]);
        matmul(
            &mut work.x,
            0,
            d,
            View::rows(&work.f[..rows * ff], ff),
            layer.ff1.view().t(),
            rows,
            ff,
            d,
            1.0,
            true,
        );
        if let Some(g) = grads.as_deref_mut() {
            add_column_dots(&mut g.norm1.gamma, &work.x[..sd], &lt.xhat1);
            add_column_sums(&mut g.norm1.beta, &work.x[..sd]);
        }
        // du = LN₁ᵀ(dx₁); dctx = du W_oᵀ.
        layer_norm_backward(
            &work.x[..sd],
            &lt.xhat1,
            &lt.rstd1,
            &layer.norm1.gamma,
            &mut work.u[..sd],
        );
        if let Some(g) = grads.as_deref_mut() {
            dense_grads(
                &mut g.out,
                View::rows(&lt.ctx, d),
                View::rows(&work.u, d),
                rows,
            );
        }
        matmul(
            &mut work.ctx,
            0,
            d,
            View::rows(&work.u, d),
            layer.out.view().t(),
            rows,
            d,
            d,
            1.0,
            false,
        );
        // Per sequence and head: dP = dctx Vᵀ, dV = Pᵀ dctx, dS = softmaxᵀ(dP),
        // dQ = dS K/√dk, dK = dSᵀ Q/√dk.
        let qkv = &lt.qkv;
        let dctx = &work.ctx;
        let out = Dst::of(&mut work.dqkv);
        work.dp
            .par_chunks_mut(s * s)
            .zip(lt.p.par_chunks(s * s))
            .enumerate()
            .for_each(|(bh, (dp, p))| {
                let (b, head) = (bh / h, bh % h);
                let q = View::rows(qkv, 3 * d).at(b * s, head * dk);
                let k = View::rows(qkv, 3 * d).at(b * s, d + head * dk);
                let v = View::rows(qkv, 3 * d).at(b * s, 2 * d + head * dk);
                let dc = View::rows(dctx, d).at(b * s, head * dk);
                let row0 = b * s * 3 * d;
                matmul(dp, 0, s, dc, v.t(), s, dk, s, 1.0, false);
                // SAFETY: each (sequence, head) writes its own rows and q, k, v columns of dqkv.
                unsafe {
                    matmul_into(
                        out,
                        row0 + 2 * d + head * dk,
                        3 * d,
                        View::rows(p, s).t(),
                        dc,
                        s,
                        s,
                        dk,
                        1.0,
                        false,
                    );
                    softmax_backward(dp, p, s);
                    matmul_into(
                        out,
                        row0 + head * dk,
                        3 * d,
                        View::rows(dp, s),
                        k,
                        s,
                        s,
                        dk,
                        scale,
                        false,
                    );
                    matmul_into(
                        out,
                        row0 + d + head * dk,
                        3 * d,
                        View::rows(dp, s).t(),
                        q,
                        s,
                        s,
                        dk,
                        scale,
                        false,
                    );
                }
            });
        if let Some(g) = grads {
            dense_grads(
                &mut g.qkv,
                View::rows(&lt.x_in, d),
                View::rows(&work.dqkv, 3 * d),
                rows,
            );
        }
        // dx = du + dqkv W_qkvᵀ.
        work.x[..sd].copy_from_slice(&work.u[..sd]);
        matmul(
            &mut work.x,
            0,
            d,
            View::rows(&work.dqkv, 3 * d),
            layer.qkv.view().t(),
            rows,
            3 * d,
            d,
            1.0,
            true,
        );
    }
}
