//! The backward half of [`FastPrior`]: the exact vector–Jacobian product with respect to the
//! input of a taped forward (no weight gradients).

use super::*;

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
        let (d, f, n) = (self.d, self.features, tape.frames);
        let s = n + 1;
        assert_eq!(d_out.len(), n * f, "d_out size");
        assert_eq!(d_x.len(), n * f, "d_x size");
        self.prepare_work(work, n);
        // dL/dx₂ of the last layer: zero on the time token, d_out W_outᵀ on the frames.
        work.x[..d].fill(0.0);
        matmul(
            &mut work.x,
            d,
            d,
            View::rows(d_out, f),
            self.output.view().t(),
            n,
            f,
            d,
            1.0,
            false,
        );
        for (layer, lt) in self.layers.iter().zip(&tape.layers).rev() {
            self.layer_backward(layer, lt, work, s);
        }
        matmul(
            d_x,
            0,
            f,
            View::rows(&work.x, d).at(1, 0),
            self.input.view().t(),
            n,
            d,
            f,
            1.0,
            accumulate,
        );
    }

    /// One layer's backward: `work.x` holds dL/dx₂ `[S, d]` and receives dL/dx (layer input).
    fn layer_backward(&self, layer: &Layer, lt: &LayerTape, work: &mut Workspace, s: usize) {
        let (d, h, ff) = (self.d, self.heads, self.ff);
        let dk = d / h;
        let scale = 1.0 / (dk as f32).sqrt();
        let sd = s * d;
        // dv = LN₂ᵀ(dx₂); dx₁ = dv + (dv W₂ᵀ ⊙ gelu') W₁ᵀ.
        layer_norm_backward(
            &work.x[..sd],
            &lt.xhat2,
            &lt.rstd2,
            &layer.norm2.gamma,
            &mut work.u[..sd],
        );
        let fbuf = &mut work.f[..s * ff];
        matmul(
            fbuf,
            0,
            ff,
            View::rows(&work.u, d),
            layer.ff2.view().t(),
            s,
            d,
            ff,
            1.0,
            false,
        );
        mul_in_place(fbuf, &lt.gelu_grad);
        work.x[..sd].copy_from_slice(&work.u[..sd]);
        matmul(
            &mut work.x,
            0,
            d,
            View::rows(&work.f[..s * ff], ff),
            layer.ff1.view().t(),
            s,
            ff,
            d,
            1.0,
            true,
        );
        // du = LN₁ᵀ(dx₁); dctx = du W_oᵀ.
        layer_norm_backward(
            &work.x[..sd],
            &lt.xhat1,
            &lt.rstd1,
            &layer.norm1.gamma,
            &mut work.u[..sd],
        );
        matmul(
            &mut work.ctx,
            0,
            d,
            View::rows(&work.u, d),
            layer.out.view().t(),
            s,
            d,
            d,
            1.0,
            false,
        );
        // Per head: dP = dctx Vᵀ, dV = Pᵀ dctx, dS = softmaxᵀ(dP), dQ = dS K/√dk, dK = dSᵀ Q/√dk.
        let qkv = &lt.qkv;
        let dctx = &work.ctx;
        let out = Dst::of(&mut work.dqkv);
        work.dp
            .par_chunks_mut(s * s)
            .zip(lt.p.par_chunks(s * s))
            .enumerate()
            .for_each(|(head, (dp, p))| {
                let q = View::rows(qkv, 3 * d).at(0, head * dk);
                let k = View::rows(qkv, 3 * d).at(0, d + head * dk);
                let v = View::rows(qkv, 3 * d).at(0, 2 * d + head * dk);
                let dc = View::rows(dctx, d).at(0, head * dk);
                matmul(dp, 0, s, dc, v.t(), s, dk, s, 1.0, false);
                // SAFETY: each head writes its own q, k and v columns of dqkv.
                unsafe {
                    matmul_into(
                        out,
                        2 * d + head * dk,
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
                        head * dk,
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
                        d + head * dk,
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
        // dx = du + dqkv W_qkvᵀ.
        work.x[..sd].copy_from_slice(&work.u[..sd]);
        matmul(
            &mut work.x,
            0,
            d,
            View::rows(&work.dqkv, 3 * d),
            layer.qkv.view().t(),
            s,
            3 * d,
            d,
            1.0,
            true,
        );
    }
}
