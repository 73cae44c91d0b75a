//! The unconditional MDM-style denoiser: a transformer encoder over motion frames that predicts
//! the clean motion x₀ from a noisy x_t and its diffusion timestep.
//!
//! Architecture (following MDM, *Human Motion Diffusion Model*, Tevet et al. 2023):
//!
//! ```text
//! x_t [B,T,F] ── Linear F→d ──────────────────────────┐
//! t   [B]     ── sinusoid(t) [B,d] ── Linear–SiLU–Linear ── token [B,1,d]
//!                                                       │
//!            cat([token, frames], dim 1) [B,T+1,d] + sinusoidal PE(0..=T)
//!            ── TransformerEncoder (post-norm, GELU) ── drop token ── Linear d→F ── x̂₀ [B,T,F]
//! ```
//!
//! The timestep embedding is **prepended as a token** (as MDM does) rather than added to every
//! frame: attention then decides per frame how much of the noise level to use, and the frame
//! tokens keep the same positional encoding as in MDM (the time token takes position 0).
//! The positional encoding is the fixed sinusoidal one of MDM (no parameters), so `max_frames`
//! only bounds the sequence length that the model accepts.

use burn::module::{Module, ModuleMapper, Param};
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::activation::silu;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The HumanML3D feature size (SPEC §6).
pub const FEATURE_DIM: usize = 263;

/// Hyper-parameters of the [`Prior`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorConfig {
    /// Transformer encoder layers.
    pub layers: usize,
    /// Model (token) width d.
    pub d_model: usize,
    /// Attention heads (must divide `d_model`).
    pub heads: usize,
    /// Width of the position-wise feed-forward layer.
    pub ff: usize,
    /// Dropout rate inside the encoder (0 for DNO; MDM trains with 0.1).
    #[serde(default)]
    pub dropout: f64,
    /// Per-frame feature size (263 for HumanML3D features).
    #[serde(default = "default_feature_dim")]
    pub feature_dim: usize,
    /// The longest sequence (frames) the model accepts.
    #[serde(default = "default_max_frames")]
    pub max_frames: usize,
}

fn default_feature_dim() -> usize {
    FEATURE_DIM
}

fn default_max_frames() -> usize {
    120
}

impl PriorConfig {
    /// The default CPU prior: 4 layers, d = 256, 4 heads, ff 1024 (≈ 3.4 M parameters).
    pub fn small() -> Self {
        Self {
            layers: 4,
            d_model: 256,
            heads: 4,
            ff: 1024,
            dropout: 0.0,
            feature_dim: FEATURE_DIM,
            max_frames: 120,
        }
    }

    /// The MDM-sized prior: 8 layers, d = 512, 4 heads, ff 1024 (≈ 17.6 M parameters).
    ///
    /// MDM's own `ff_size` is 1024, which gives the parameter count of SPEC §6/§10
    /// (17.6 M here; 17.9 M in MDM with its text/action embeddings); ff 2048 would be 26.0 M.
    pub fn mdm() -> Self {
        Self {
            layers: 8,
            d_model: 512,
            heads: 4,
            ff: 1024,
            ..Self::small()
        }
    }

    /// Build a [`Prior`] on `device` with parameters drawn deterministically from `seed`.
    ///
    /// The parameters come from a ChaCha8 stream of `seed` (not from the backend's global RNG,
    /// which tests running in parallel share): linear weights `[d_in, d_out]` and their biases
    /// ~ U(±1/√d_in) (PyTorch's default), layer norms γ = 1, β = 0. The same seed gives
    /// bit-identical parameters on every run and device.
    ///
    /// # Panics
    /// If `heads` does not divide `d_model` or `d_model` is odd (the sinusoidal encodings pair
    /// sine and cosine channels).
    pub fn init(&self, device: &Device, seed: u64) -> Prior {
        assert!(
            self.heads > 0 && self.d_model.is_multiple_of(self.heads),
            "heads must divide d_model"
        );
        assert!(
            self.d_model.is_multiple_of(2),
            "d_model must be even for the sinusoidal encodings"
        );
        let d = self.d_model;
        // Zero initialisers: nothing touches the backend RNG; `SeededInit` fills the values.
        let linear = |d_in: usize, d_out: usize| {
            LinearConfig::new(d_in, d_out)
                .with_initializer(Initializer::Zeros)
                .init(device)
        };
        let prior = Prior {
            input: linear(self.feature_dim, d),
            time_in: linear(d, d),
            time_out: linear(d, d),
            encoder: TransformerEncoderConfig::new(d, self.ff, self.heads, self.layers)
                .with_dropout(self.dropout)
                .with_initializer(Initializer::Zeros)
                .init(device),
            output: linear(d, self.feature_dim),
            pe: sinusoidal_table(self.max_frames + 1, d),
            d_model: d,
            feature_dim: self.feature_dim,
            max_frames: self.max_frames,
        };
        prior.map(&mut SeededInit::new(seed))
    }
}

/// Anything that predicts x₀ from `(x_t, t)`: the [`Prior`], or an analytic denoiser in tests.
pub trait Denoiser {
    /// Predict x̂₀ `[B,T,F]` from `x_t` `[B,T,F]` at diffusion timesteps `t` (one per batch
    /// item, or a single one for the whole batch).
    fn denoise(&self, x_t: Tensor<3>, t: &[usize]) -> Tensor<3>;
}

/// The MDM-style x₀-predicting transformer denoiser (see the module docs for the layout).
#[derive(Module, Debug)]
pub struct Prior {
    /// Input projection, features F → d.
    pub input: Linear,
    /// First layer of the timestep MLP (d → d), followed by SiLU.
    pub time_in: Linear,
    /// Second layer of the timestep MLP (d → d).
    pub time_out: Linear,
    /// The transformer encoder over `[time token, frames]`.
    pub encoder: TransformerEncoder,
    /// Output projection, d → F.
    pub output: Linear,
    /// Sinusoidal positional table `[(max_frames + 1) · d]`, row-major (fixed, not a parameter).
    #[module(skip)]
    pe: Vec<f32>,
    /// Model width d.
    pub d_model: usize,
    /// Per-frame feature size F.
    pub feature_dim: usize,
    /// Longest accepted sequence.
    pub max_frames: usize,
}

impl Prior {
    /// Predict x̂₀ from a noisy motion.
    ///
    /// # Shapes
    /// - `x_t`: `[B, T, F]` with `T ≤ max_frames`, `F = feature_dim`
    /// - `t`: `B` timesteps (or one, shared by the batch), each in `0..num_timesteps`
    /// - output: `[B, T, F]`, the predicted clean motion x̂₀
    ///
    /// # Panics
    /// On a shape mismatch, `T > max_frames`, or `t.len()` not `1` or `B`.
    pub fn forward(&self, x_t: Tensor<3>, t: &[usize]) -> Tensor<3> {
        let [b, n, f] = x_t.dims();
        assert_eq!(f, self.feature_dim, "feature size");
        assert!(
            n >= 1 && n <= self.max_frames,
            "{n} frames, max {}",
            self.max_frames
        );
        assert!(
            t.len() == 1 || t.len() == b,
            "{} timesteps for batch {b}",
            t.len()
        );
        let d = self.d_model;
        let device = x_t.device();

        let frames = self.input.forward(x_t); // [B, T, d]

        let mut temb = Vec::with_capacity(b * d);
        for i in 0..b {
            temb.extend(sinusoid(t[if t.len() == 1 { 0 } else { i }] as f64, d));
        }
        let temb = Tensor::<2>::from_data(TensorData::new(temb, [b, d]), &device);
        let token = self
            .time_out
            .forward(silu(self.time_in.forward(temb)))
            .unsqueeze_dim::<3>(1); // [B, 1, d]

        let pe = Tensor::<2>::from_data(
            TensorData::new(self.pe[..(n + 1) * d].to_vec(), [n + 1, d]),
            &device,
        )
        .unsqueeze_dim::<3>(0); // [1, T+1, d]
        let seq = Tensor::cat(vec![token, frames], 1) + pe; // [B, T+1, d]

        let h = self
            .encoder
            .forward(TransformerEncoderInput::new(seq))
            .narrow(1, 1, n); // [B, T, d]
        self.output.forward(h)
    }
}

impl Denoiser for Prior {
    fn denoise(&self, x_t: Tensor<3>, t: &[usize]) -> Tensor<3> {
        self.forward(x_t, t)
    }
}

/// The sinusoidal encoding of a (time or frame) position: channel `2i` is
/// `sin(p / 10000^(2i/d))`, channel `2i+1` the cosine (MDM's `PositionalEncoding`).
fn sinusoid(pos: f64, d: usize) -> impl Iterator<Item = f32> {
    (0..d).map(move |c| {
        let i = (c / 2) as f64;
        let angle = pos * (-(2.0 * i) * 10000f64.ln() / d as f64).exp();
        (if c % 2 == 0 { angle.sin() } else { angle.cos() }) as f32
    })
}

/// `rows × d` sinusoidal positions 0..rows, row-major.
fn sinusoidal_table(rows: usize, d: usize) -> Vec<f32> {
    (0..rows).flat_map(|p| sinusoid(p as f64, d)).collect()
}

/// Fills every float parameter from a seeded stream: weights `[d_in, d_out]` and the bias
/// after them ~ U(±1/√d_in); layer-norm `gamma` = 1, `beta` = 0 (left as initialised).
struct SeededInit {
    rng: ChaCha8Rng,
    path: Vec<String>,
    fan_in: usize,
}

impl SeededInit {
    fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            path: Vec::new(),
            fan_in: 1,
        }
    }
}

impl ModuleMapper for SeededInit {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let name = self.path.last().map(String::as_str).unwrap_or("");
        let dims = param.lazy_shape().dims::<D>();
        let bound = match (name, D) {
            ("weight", 2) => {
                self.fan_in = dims[0];
                1.0 / (dims[0] as f64).sqrt()
            }
            ("bias", 1) => 1.0 / (self.fan_in as f64).sqrt(),
            // Layer norms (gamma = 1, beta = 0) and anything else keep their initial values.
            _ => return param,
        };
        let count: usize = dims.iter().product();
        let values: Vec<f32> = (0..count)
            .map(|_| (self.rng.random_range(-bound..bound)) as f32)
            .collect();
        param.map(|tensor| {
            let grad = tensor.is_require_grad();
            Tensor::<D>::from_data(TensorData::new(values, dims), &tensor.device())
                .set_require_grad(grad)
        })
    }
}

#[cfg(test)]
impl PriorConfig {
    /// A tiny model for tests: 1 layer, d 16, 2 heads, ff 32, 8 frames.
    pub(crate) fn tiny() -> Self {
        PriorConfig {
            layers: 1,
            d_model: 16,
            heads: 2,
            ff: 32,
            dropout: 0.0,
            feature_dim: FEATURE_DIM,
            max_frames: 8,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Module;

    fn tiny() -> PriorConfig {
        PriorConfig::tiny()
    }

    fn values(x: Tensor<3>) -> Vec<f32> {
        x.into_data().as_slice::<f32>().unwrap().to_vec()
    }

    #[test]
    fn forward_shapes_and_seeded_parameters() {
        let device = Device::flex();
        let prior = tiny().init(&device, 7);
        let x = Tensor::<3>::from_data(
            TensorData::new(
                (0..2 * 5 * FEATURE_DIM)
                    .map(|i| ((i as f32) * 0.37).sin())
                    .collect::<Vec<f32>>(),
                [2, 5, FEATURE_DIM],
            ),
            &device,
        );
        let y = prior.forward(x.clone(), &[3, 900]);
        assert_eq!(y.dims(), [2, 5, FEATURE_DIM]);
        let y = values(y);
        assert!(y.iter().all(|v| v.is_finite()));
        // Same seed: bit-identical; another seed: different.
        let again = values(tiny().init(&device, 7).forward(x.clone(), &[3, 900]));
        assert_eq!(y, again);
        let other = values(tiny().init(&device, 8).forward(x.clone(), &[3, 900]));
        assert_ne!(y, other);
        // The timestep matters, and a shared timestep broadcasts over the batch.
        let shared = values(prior.forward(x.clone(), &[3]));
        let per_item = values(prior.forward(x, &[3, 3]));
        assert_eq!(shared, per_item);
        assert_ne!(shared, y);
    }

    #[test]
    fn configs_have_the_documented_sizes() {
        let small = PriorConfig::small();
        assert_eq!(
            (small.layers, small.d_model, small.heads, small.ff),
            (4, 256, 4, 1024)
        );
        let mdm = PriorConfig::mdm();
        assert_eq!(
            (mdm.layers, mdm.d_model, mdm.heads, mdm.ff),
            (8, 512, 4, 1024)
        );
        let mdm_params = mdm.init(&Device::flex(), 0).num_params();
        assert!(
            (17_500_000..17_700_000).contains(&mdm_params),
            "{mdm_params}"
        );
        let params = small.init(&Device::flex(), 0).num_params();
        // Encoder 4 · (4d² + 4d + 2·d·ff + d + ff + 4d) + input/output/time MLP.
        let (d, ff, f) = (256, 1024, FEATURE_DIM);
        let layer = 4 * d * d + 4 * d + 2 * d * ff + d + ff + 4 * d;
        let expected = 4 * layer + (f * d + d) + 2 * (d * d + d) + (d * f + f);
        assert_eq!(params, expected);
        let json = serde_json::to_string(&small).unwrap();
        let back: PriorConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(back, small);
        let minimal: PriorConfig =
            serde_json::from_str(r#"{"layers":1,"d_model":16,"heads":2,"ff":32}"#).unwrap();
        assert_eq!(minimal.feature_dim, FEATURE_DIM);
        assert_eq!(minimal.max_frames, 120);
    }
}
