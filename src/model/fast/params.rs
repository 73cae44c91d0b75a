//! [`FastPrior`] to and from the prior's named parameter list (burn's visit order and names,
//! [`NamedParam`]): the trainer keeps its weights, moments and EMA in that list, builds the
//! network from it each step and reads the gradients back into it.

use super::*;
use crate::model::prior::PriorConfig;
use crate::model::weights::NamedParam;

/// Reads the named parameters in order, checking each name and shape.
struct Cursor<'a> {
    params: &'a [NamedParam],
    next: usize,
}

impl Cursor<'_> {
    fn take(&mut self, name: &str, dims: &[usize]) -> Result<Vec<f32>, String> {
        let p = self
            .params
            .get(self.next)
            .ok_or_else(|| format!("`{name}` is missing"))?;
        self.next += 1;
        if p.name != name || p.dims != dims || p.values.len() != dims.iter().product::<usize>() {
            return Err(format!(
                "expected `{name}` {dims:?}, found `{}` {:?}",
                p.name, p.dims
            ));
        }
        Ok(p.values.clone())
    }

    fn dense(&mut self, prefix: &str, d_in: usize, d_out: usize) -> Result<Dense, String> {
        Ok(Dense {
            w: self.take(&format!("{prefix}.weight"), &[d_in, d_out])?,
            b: self.take(&format!("{prefix}.bias"), &[d_out])?,
            d_in,
            d_out,
        })
    }

    fn norm(&mut self, prefix: &str, d: usize) -> Result<Norm, String> {
        Ok(Norm {
            gamma: self.take(&format!("{prefix}.gamma"), &[d])?,
            beta: self.take(&format!("{prefix}.beta"), &[d])?,
        })
    }
}

fn param(name: String, dims: Vec<usize>, values: Vec<f32>) -> NamedParam {
    NamedParam { name, dims, values }
}

fn dense_params(out: &mut Vec<NamedParam>, prefix: &str, dense: &Dense) {
    out.push(param(
        format!("{prefix}.weight"),
        vec![dense.d_in, dense.d_out],
        dense.w.clone(),
    ));
    out.push(param(
        format!("{prefix}.bias"),
        vec![dense.d_out],
        dense.b.clone(),
    ));
}

/// Columns `c0..c0 + cols` of a `[d_in, d_out]` dense layer as its own layer.
fn columns(dense: &Dense, c0: usize, cols: usize) -> Dense {
    let w = dense
        .w
        .chunks_exact(dense.d_out)
        .flat_map(|row| row[c0..c0 + cols].iter().copied())
        .collect();
    Dense {
        w,
        b: dense.b[c0..c0 + cols].to_vec(),
        d_in: dense.d_in,
        d_out: cols,
    }
}

impl FastPrior {
    /// The network of `config` with the parameters `params` (in the order and with the names
    /// of [`crate::model::weights::parameters`]).
    ///
    /// # Errors
    /// A message naming the first parameter that is missing or has another name or shape.
    pub fn from_params(config: &PriorConfig, params: &[NamedParam]) -> Result<Self, String> {
        let (d, f, ff) = (config.d_model, config.feature_dim, config.ff);
        let mut c = Cursor { params, next: 0 };
        let input = c.dense("input", f, d)?;
        let time_in = c.dense("time_in", d, d)?;
        let time_out = c.dense("time_out", d, d)?;
        let mut layers = Vec::with_capacity(config.layers);
        for l in 0..config.layers {
            let p = format!("encoder.layers.{l}");
            let q = c.dense(&format!("{p}.mha.query"), d, d)?;
            let k = c.dense(&format!("{p}.mha.key"), d, d)?;
            let v = c.dense(&format!("{p}.mha.value"), d, d)?;
            let out = c.dense(&format!("{p}.mha.output"), d, d)?;
            let ff1 = c.dense(&format!("{p}.pwff.linear_inner"), d, ff)?;
            let ff2 = c.dense(&format!("{p}.pwff.linear_outer"), ff, d)?;
            let norm1 = c.norm(&format!("{p}.norm_1"), d)?;
            let norm2 = c.norm(&format!("{p}.norm_2"), d)?;
            layers.push(Layer {
                qkv: Dense::concat(&[q, k, v]),
                out,
                ff1,
                ff2,
                norm1,
                norm2,
            });
        }
        let output = c.dense("output", d, f)?;
        if c.next != params.len() {
            return Err(format!(
                "{} parameters left over after `output.bias`",
                params.len() - c.next
            ));
        }
        Ok(Self::assemble(
            input,
            time_in,
            time_out,
            layers,
            output,
            config.heads,
            config.max_frames,
        ))
    }

    /// Every weight as the named parameter list (the inverse of [`FastPrior::from_params`]);
    /// on a gradient accumulator ([`FastPrior::zeros_like`]) these are the gradients.
    pub fn to_params(&self) -> Vec<NamedParam> {
        let d = self.d;
        let mut out = Vec::new();
        dense_params(&mut out, "input", &self.input);
        dense_params(&mut out, "time_in", &self.time_in);
        dense_params(&mut out, "time_out", &self.time_out);
        for (l, layer) in self.layers.iter().enumerate() {
            let p = format!("encoder.layers.{l}");
            for (i, part) in ["query", "key", "value"].iter().enumerate() {
                dense_params(
                    &mut out,
                    &format!("{p}.mha.{part}"),
                    &columns(&layer.qkv, i * d, d),
                );
            }
            dense_params(&mut out, &format!("{p}.mha.output"), &layer.out);
            dense_params(&mut out, &format!("{p}.pwff.linear_inner"), &layer.ff1);
            dense_params(&mut out, &format!("{p}.pwff.linear_outer"), &layer.ff2);
            for (name, norm) in [("norm_1", &layer.norm1), ("norm_2", &layer.norm2)] {
                out.push(param(
                    format!("{p}.{name}.gamma"),
                    vec![d],
                    norm.gamma.clone(),
                ));
                out.push(param(
                    format!("{p}.{name}.beta"),
                    vec![d],
                    norm.beta.clone(),
                ));
            }
        }
        dense_params(&mut out, "output", &self.output);
        out
    }

    /// The same network with every weight 0: an accumulator for
    /// [`FastPrior::backward_batch`]'s weight gradients.
    pub fn zeros_like(&self) -> Self {
        let mut z = self.clone();
        z.fill_zero();
        z
    }

    /// Set every weight to 0 (reuse a gradient accumulator).
    pub fn fill_zero(&mut self) {
        let zero = |v: &mut Vec<f32>| v.iter_mut().for_each(|x| *x = 0.0);
        for dense in [
            &mut self.input,
            &mut self.time_in,
            &mut self.time_out,
            &mut self.output,
        ] {
            zero(&mut dense.w);
            zero(&mut dense.b);
        }
        for layer in &mut self.layers {
            for dense in [
                &mut layer.qkv,
                &mut layer.out,
                &mut layer.ff1,
                &mut layer.ff2,
            ] {
                zero(&mut dense.w);
                zero(&mut dense.b);
            }
            for norm in [&mut layer.norm1, &mut layer.norm2] {
                zero(&mut norm.gamma);
                zero(&mut norm.beta);
            }
        }
    }
}
