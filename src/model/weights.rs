//! A [`Prior`]'s parameters in one compact file (`.mpw`, "mochi prior weights").
//!
//! An own format rather than `burn::record`/`burn-store`: the bytes must be deterministic (the
//! file's digest enters cache keys), self-describing with the [`PriorConfig`] inside, readable
//! without burn by the fast inference path, and checked parameter by parameter with errors
//! that name the parameter. burn's records carry random `ParamId`s and a generic layout.
//!
//! Layout (little endian):
//!
//! ```text
//! b"MOCHIPRW" | u32 format version (1) | u8 dtype (0 = f32, 1 = f16)
//! u32 config-JSON length | config JSON (PriorConfig, serde_json)
//! u32 parameter count | per parameter, in Module::visit order:
//!     u16 name length | name (dotted module path, e.g. `encoder.layers.0.mha.query.weight`)
//!     u8 rank | rank × u32 dims | product(dims) values of dtype, row-major
//! ```
//!
//! Parameters are the float parameters of the module in visit order (`Linear` weights are
//! `[d_in, d_out]`). Loading builds the model from the stored config and replaces every
//! parameter; parameter `i` gets the [`ParamId`] `i`, so optimizer states keyed by id survive a
//! save/load (see [`crate::model::train`]).

use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::tensor::{Device, Tensor, TensorData, f16};
use thiserror::Error;

use super::prior::{Prior, PriorConfig};

/// The file magic.
pub const MAGIC: &[u8; 8] = b"MOCHIPRW";
/// The current format version.
pub const FORMAT_VERSION: u32 = 1;
/// The committed default prior (trained by `mochi prior train`, see `assets/prior/README.md`).
pub const DEFAULT_PRIOR_PATH: &str = "assets/prior/prior.mpw";

/// The stored precision of the values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// 32-bit floats (checkpoints: exact).
    F32,
    /// 16-bit floats, round-to-nearest (released weights: half the size).
    F16,
}

/// Errors reading or writing weights.
#[derive(Debug, Error)]
pub enum WeightsError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bytes are not a weights file of this version.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A parameter does not fit the model that the config builds.
    #[error("{path}: parameter `{name}`: {message}")]
    Parameter {
        /// The file.
        path: PathBuf,
        /// The parameter's dotted name.
        name: String,
        /// What is wrong (e.g. the two shapes).
        message: String,
    },
}

/// One named parameter as host values.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedParam {
    /// Dotted module path.
    pub name: String,
    /// Shape.
    pub dims: Vec<usize>,
    /// Row-major values.
    pub values: Vec<f32>,
}

/// Every float parameter of `prior`, in visit order, copied to the host.
pub fn parameters(prior: &Prior) -> Vec<NamedParam> {
    struct Collect {
        path: Vec<String>,
        out: Vec<NamedParam>,
    }
    impl ModuleVisitor for Collect {
        fn enter_module(&mut self, name: &str, _: &str) {
            self.path.push(name.to_string());
        }
        fn exit_module(&mut self, _: &str, _: &str) {
            self.path.pop();
        }
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let t = param.val();
            let dims = t.dims().to_vec();
            let values = t
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .unwrap_or_default();
            self.out.push(NamedParam {
                name: self.path.join("."),
                dims,
                values,
            });
        }
    }
    let mut c = Collect {
        path: Vec::new(),
        out: Vec::new(),
    };
    prior.visit(&mut c);
    c.out
}

/// Encode a config and its parameters (see the module docs for the layout).
pub fn encode(config: &PriorConfig, params: &[NamedParam], dtype: Dtype) -> Vec<u8> {
    let mut b = Vec::with_capacity(64 + params.iter().map(|p| p.values.len() * 4).sum::<usize>());
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    b.push(match dtype {
        Dtype::F32 => 0,
        Dtype::F16 => 1,
    });
    let json = serde_json::to_vec(config).unwrap_or_default();
    b.extend_from_slice(&(json.len() as u32).to_le_bytes());
    b.extend_from_slice(&json);
    b.extend_from_slice(&(params.len() as u32).to_le_bytes());
    for p in params {
        b.extend_from_slice(&(p.name.len() as u16).to_le_bytes());
        b.extend_from_slice(p.name.as_bytes());
        b.push(p.dims.len() as u8);
        for &d in &p.dims {
            b.extend_from_slice(&(d as u32).to_le_bytes());
        }
        match dtype {
            Dtype::F32 => p
                .values
                .iter()
                .for_each(|v| b.extend_from_slice(&v.to_le_bytes())),
            Dtype::F16 => p
                .values
                .iter()
                .for_each(|v| b.extend_from_slice(&f16::from_f32(*v).to_le_bytes())),
        }
    }
    b
}

/// A little-endian reader over the file bytes with errors naming the file.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl Reader<'_> {
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8], WeightsError> {
        if self.bytes.len() - self.pos < n {
            return Err(WeightsError::Format {
                path: self.path.to_path_buf(),
                message: format!("truncated at byte {} reading {what}", self.pos),
            });
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, WeightsError> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
}

/// Decode weights bytes (`path` only names the source in errors): the config, the stored
/// precision and the parameters (values widened to f32).
pub fn decode(
    bytes: &[u8],
    path: &Path,
) -> Result<(PriorConfig, Dtype, Vec<NamedParam>), WeightsError> {
    let format = |message: String| WeightsError::Format {
        path: path.to_path_buf(),
        message,
    };
    let mut r = Reader {
        bytes,
        pos: 0,
        path,
    };
    if r.take(8, "the magic")? != MAGIC {
        return Err(format("not a mochi prior weights file (bad magic)".into()));
    }
    let version = r.u32("the format version")?;
    if version != FORMAT_VERSION {
        return Err(format(format!(
            "format version {version}, this build reads {FORMAT_VERSION}"
        )));
    }
    let dtype = match r.take(1, "the dtype")?[0] {
        0 => Dtype::F32,
        1 => Dtype::F16,
        other => return Err(format(format!("unknown dtype code {other}"))),
    };
    let n = r.u32("the config length")? as usize;
    let config: PriorConfig = serde_json::from_slice(r.take(n, "the config")?)
        .map_err(|e| format(format!("config: {e}")))?;
    let count = r.u32("the parameter count")? as usize;
    let mut params = Vec::with_capacity(count.min(4096));
    for i in 0..count {
        let len = {
            let s = r.take(2, "a parameter name length")?;
            u16::from_le_bytes([s[0], s[1]]) as usize
        };
        let name = String::from_utf8(r.take(len, "a parameter name")?.to_vec())
            .map_err(|_| format(format!("parameter {i}: name is not UTF-8")))?;
        let rank = r.take(1, "a rank")?[0] as usize;
        let mut dims = Vec::with_capacity(rank);
        for _ in 0..rank {
            dims.push(r.u32("a dimension")? as usize);
        }
        let numel: usize = dims.iter().product();
        let values = match dtype {
            Dtype::F32 => r
                .take(numel * 4, &name)?
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            Dtype::F16 => r
                .take(numel * 2, &name)?
                .chunks_exact(2)
                .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
        };
        params.push(NamedParam { name, dims, values });
    }
    if r.pos != bytes.len() {
        return Err(format(format!(
            "{} trailing bytes after the parameters",
            bytes.len() - r.pos
        )));
    }
    Ok((config, dtype, params))
}

/// Build the model of `config` on `device` with exactly `params` (names, order and shapes must
/// match; parameter `i` gets `ParamId` `i`). `path` names the source in errors.
pub fn build(
    config: &PriorConfig,
    params: &[NamedParam],
    device: &Device,
    path: &Path,
) -> Result<Prior, WeightsError> {
    struct Replace<'a> {
        params: &'a [NamedParam],
        index: usize,
        path: Vec<String>,
        error: Option<(String, String)>,
    }
    impl ModuleMapper for Replace<'_> {
        fn enter_module(&mut self, name: &str, _: &str) {
            self.path.push(name.to_string());
        }
        fn exit_module(&mut self, _: &str, _: &str) {
            self.path.pop();
        }
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let name = self.path.join(".");
            let i = self.index;
            self.index += 1;
            if self.error.is_some() {
                return param;
            }
            let dims = param.lazy_shape().dims::<D>().to_vec();
            let Some(stored) = self.params.get(i) else {
                self.error = Some((name, "missing from the file".into()));
                return param;
            };
            if stored.name != name {
                self.error = Some((name, format!("the file has `{}` in its place", stored.name)));
                return param;
            }
            if stored.dims != dims {
                self.error = Some((
                    name,
                    format!(
                        "shape {:?} in the file, the model has {:?}",
                        stored.dims, dims
                    ),
                ));
                return param;
            }
            let (_, tensor, _) = param.consume();
            let grad = tensor.is_require_grad();
            let value = Tensor::<D>::from_data(
                TensorData::new(stored.values.clone(), dims),
                &tensor.device(),
            )
            .set_require_grad(grad);
            Param::initialized(ParamId::from(i as u64), value)
        }
    }
    let model = config.init(device, 0);
    let mut m = Replace {
        params,
        index: 0,
        path: Vec::new(),
        error: None,
    };
    let model = model.map(&mut m);
    if let Some((name, message)) = m.error {
        return Err(WeightsError::Parameter {
            path: path.to_path_buf(),
            name,
            message,
        });
    }
    if m.index != params.len() {
        return Err(WeightsError::Parameter {
            path: path.to_path_buf(),
            name: params[m.index.min(params.len() - 1)].name.clone(),
            message: format!(
                "the file has {} parameters, the model {}",
                params.len(),
                m.index
            ),
        });
    }
    Ok(model)
}

/// `prior` with parameter `i` (visit order) given `ParamId` `i`, values unchanged.
pub fn with_index_ids(prior: Prior) -> Prior {
    struct Ids(u64);
    impl ModuleMapper for Ids {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (_, tensor, _) = param.consume();
            let id = ParamId::from(self.0);
            self.0 += 1;
            Param::initialized(id, tensor)
        }
    }
    prior.map(&mut Ids(0))
}

/// Write `prior` with `config` to `path` atomically.
pub fn save(
    prior: &Prior,
    config: &PriorConfig,
    path: &Path,
    dtype: Dtype,
) -> Result<(), WeightsError> {
    save_params(config, &parameters(prior), path, dtype)
}

/// Write host parameters with `config` to `path` atomically.
pub fn save_params(
    config: &PriorConfig,
    params: &[NamedParam],
    path: &Path,
    dtype: Dtype,
) -> Result<(), WeightsError> {
    crate::io::fsutil::write_atomic(path, &encode(config, params, dtype)).map_err(|e| {
        WeightsError::Format {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })
}

/// Read a weights file: its config and the model on `device`.
pub fn load(path: &Path, device: &Device) -> Result<(PriorConfig, Prior), WeightsError> {
    let bytes = std::fs::read(path).map_err(|source| WeightsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let (config, _, params) = decode(&bytes, path)?;
    let prior = build(&config, &params, device, path)?;
    Ok((config, prior))
}

/// The committed default prior ([`DEFAULT_PRIOR_PATH`], relative to the crate root) on
/// `device`.
pub fn default_prior(device: &Device) -> Result<(PriorConfig, Prior), WeightsError> {
    load(&default_prior_path(), device)
}

/// The absolute path of the committed default prior.
pub fn default_prior_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(DEFAULT_PRIOR_PATH)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::prior::FEATURE_DIM;

    fn input(device: &Device) -> Tensor<3> {
        Tensor::from_data(
            TensorData::new(
                (0..3 * FEATURE_DIM)
                    .map(|i| (i as f32 * 0.11).cos())
                    .collect::<Vec<f32>>(),
                [1, 3, FEATURE_DIM],
            ),
            device,
        )
    }

    #[test]
    fn round_trip_f32_is_exact_and_deterministic() {
        let device = Device::flex();
        let config = PriorConfig::tiny();
        let prior = config.init(&device, 3);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.mpw");
        save(&prior, &config, &path, Dtype::F32).unwrap();
        let (back_config, back) = load(&path, &device).unwrap();
        assert_eq!(back_config, config);
        assert_eq!(parameters(&back), parameters(&prior));
        let y0 = prior.forward(input(&device), &[5]).into_data();
        let y1 = back.forward(input(&device), &[5]).into_data();
        assert_eq!(y0, y1);
        // Deterministic bytes: the same parameters encode identically; another seed differs.
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes, encode(&config, &parameters(&back), Dtype::F32));
        assert_ne!(
            bytes,
            encode(&config, &parameters(&config.init(&device, 4)), Dtype::F32)
        );
        // Parameter names are the module paths, in visit order, with index ids on load.
        let names: Vec<String> = parameters(&prior).into_iter().map(|p| p.name).collect();
        assert_eq!(names[0], "input.weight");
        assert!(
            names
                .iter()
                .any(|n| n == "encoder.layers.0.mha.query.weight")
        );
    }

    #[test]
    fn f16_halves_the_size_within_half_precision() {
        let device = Device::flex();
        let config = PriorConfig::tiny();
        let prior = config.init(&device, 3);
        let f32_bytes = encode(&config, &parameters(&prior), Dtype::F32);
        let f16_bytes = encode(&config, &parameters(&prior), Dtype::F16);
        let values: usize = parameters(&prior).iter().map(|p| p.values.len()).sum();
        assert_eq!(f32_bytes.len() - f16_bytes.len(), 2 * values);
        let (_, dtype, back) = decode(&f16_bytes, Path::new("mem")).unwrap();
        assert_eq!(dtype, Dtype::F16);
        for (a, b) in parameters(&prior).iter().zip(&back) {
            for (x, y) in a.values.iter().zip(&b.values) {
                // f16 has an 11-bit significand: relative rounding error ≤ 2⁻¹¹.
                assert!((x - y).abs() <= x.abs() * 4.9e-4 + 6e-8, "{x} vs {y}");
            }
        }
    }

    #[test]
    fn errors_name_the_parameter_and_the_problem() {
        let device = Device::flex();
        let config = PriorConfig::tiny();
        let mut params = parameters(&config.init(&device, 3));
        let path = Path::new("bad.mpw");
        // A wrong shape names the parameter and both shapes.
        params[1].dims = vec![7];
        params[1].values.truncate(7);
        let err = build(&config, &params, &device, path)
            .unwrap_err()
            .to_string();
        assert!(err.contains("`input.bias`") && err.contains("[7]"), "{err}");
        // A config with a different width: the first parameter already mismatches.
        let wide = PriorConfig {
            d_model: 32,
            ..config.clone()
        };
        let good = parameters(&config.init(&device, 3));
        let err = build(&wide, &good, &device, path).unwrap_err().to_string();
        assert!(
            err.contains("input.weight") && err.contains("shape"),
            "{err}"
        );
        // Truncated and foreign bytes.
        let bytes = encode(&config, &good, Dtype::F32);
        let err = decode(&bytes[..bytes.len() - 3], path)
            .unwrap_err()
            .to_string();
        assert!(err.contains("truncated"), "{err}");
        let err = decode(b"PK\x03\x04 not weights", path)
            .unwrap_err()
            .to_string();
        assert!(err.contains("magic"), "{err}");
        // Too few parameters.
        let err = build(&config, &good[..good.len() - 1], &device, path)
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing"), "{err}");
    }
}
