//! The step abstraction: a typed computation with a stable name, a hand-bumped version, typed
//! parameters, named input slots and a typed output.
//!
//! Steps are written against [`Step`] and registered in a [`Registry`], which erases their types
//! so the engine can plan and run any mix of them.

use super::ctx::Ctx;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::any::{Any, TypeId};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::cache::Digest;

/// A value flowing between nodes.
pub type AnyValue = Arc<dyn Any + Send + Sync>;

/// Whether a step failed because of its input or because of a defect.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailureKind {
    /// The user's data or configuration is at fault.
    BadInput,
    /// Something went wrong that the user cannot fix by changing the input.
    Internal,
}

/// An error returned by a step.
#[derive(Debug, thiserror::Error)]
#[error("{source}")]
pub struct StepError {
    /// The kind of failure (decides the exit code).
    pub kind: FailureKind,
    /// The cause.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

impl StepError {
    /// A failure caused by the input.
    pub fn bad_input(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        StepError {
            kind: FailureKind::BadInput,
            source: e.into(),
        }
    }

    /// An internal failure.
    pub fn internal(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        StepError {
            kind: FailureKind::Internal,
            source: e.into(),
        }
    }
}

/// What an input slot accepts.
#[derive(Clone, Debug)]
pub enum SlotKind {
    /// A file named in the pipeline's `[files]`; its content digest enters the key.
    File,
    /// The output of one upstream step, of the given type.
    Value {
        /// The Rust type id of the expected output.
        type_id: TypeId,
        /// Its name, for messages.
        type_name: &'static str,
    },
    /// The outputs of any number of upstream nodes (every variant of each step named), gathered
    /// in plan order. The gathering node does not inherit the sweeps of what it gathers.
    Many {
        /// The Rust type id of the expected outputs.
        type_id: TypeId,
        /// Its name, for messages.
        type_name: &'static str,
    },
}

/// One named input of a step.
#[derive(Clone, Debug)]
pub struct Slot {
    /// The slot name used in the pipeline's `inputs` table.
    pub name: &'static str,
    /// What it accepts.
    pub kind: SlotKind,
    /// Whether the pipeline must connect it.
    pub required: bool,
}

impl Slot {
    /// A required file slot.
    pub fn file(name: &'static str) -> Self {
        Slot {
            name,
            kind: SlotKind::File,
            required: true,
        }
    }

    /// A required slot taking one upstream output of type `T`.
    pub fn value<T: 'static>(name: &'static str) -> Self {
        Slot {
            name,
            kind: SlotKind::Value {
                type_id: TypeId::of::<T>(),
                type_name: std::any::type_name::<T>(),
            },
            required: true,
        }
    }

    /// A slot gathering many upstream outputs of type `T`.
    pub fn many<T: 'static>(name: &'static str) -> Self {
        Slot {
            name,
            kind: SlotKind::Many {
                type_id: TypeId::of::<T>(),
                type_name: std::any::type_name::<T>(),
            },
            required: true,
        }
    }

    /// This slot, optional.
    pub fn optional(mut self) -> Self {
        self.required = false;
        self
    }
}

/// A file input as the step sees it.
#[derive(Clone, Debug)]
pub struct FileInput {
    /// The path (resolved against the pipeline's folder).
    pub path: PathBuf,
    /// The content digest.
    pub digest: Digest,
}

/// The inputs of one node run.
pub struct Inputs<'a> {
    pub(crate) files: &'a BTreeMap<String, FileInput>,
    pub(crate) values: &'a BTreeMap<String, Vec<(String, AnyValue)>>,
}

impl Inputs<'_> {
    /// The file connected to `slot`.
    pub fn file(&self, slot: &str) -> Result<&FileInput, StepError> {
        self.files
            .get(slot)
            .ok_or_else(|| StepError::internal(format!("input file `{slot}` is not connected")))
    }

    /// The file connected to optional `slot`, if any.
    pub fn optional_file(&self, slot: &str) -> Option<&FileInput> {
        self.files.get(slot)
    }

    /// The single upstream value connected to `slot`.
    pub fn value<T: Any + Send + Sync>(&self, slot: &str) -> Result<&T, StepError> {
        self.optional::<T>(slot)?
            .ok_or_else(|| StepError::internal(format!("input `{slot}` is not connected")))
    }

    /// The upstream value connected to `slot`, if any.
    pub fn optional<T: Any + Send + Sync>(&self, slot: &str) -> Result<Option<&T>, StepError> {
        match self.values.get(slot).and_then(|v| v.first()) {
            None => Ok(None),
            Some((_, v)) => v.downcast_ref::<T>().map(Some).ok_or_else(|| {
                StepError::internal(format!(
                    "input `{slot}` is not a `{}`",
                    std::any::type_name::<T>()
                ))
            }),
        }
    }

    /// Every upstream value gathered by `slot`, with the upstream node names, in plan order.
    pub fn many<T: Any + Send + Sync>(&self, slot: &str) -> Result<Vec<(&str, &T)>, StepError> {
        let Some(items) = self.values.get(slot) else {
            return Ok(Vec::new());
        };
        items
            .iter()
            .map(|(node, v)| {
                v.downcast_ref::<T>()
                    .map(|t| (node.as_str(), t))
                    .ok_or_else(|| StepError::internal(format!("input `{slot}` has a wrong type")))
            })
            .collect()
    }
}

/// A pipeline step.
///
/// Implementations are unit structs; everything a run depends on comes in through `params`,
/// `inputs` and the [`Ctx`] (seed, progress).
pub trait Step: Send + Sync + 'static {
    /// Stable name, used in pipelines and as the cache folder.
    const NAME: &'static str;
    /// Bump by hand whenever the algorithm changes its output for the same inputs.
    const VERSION: u32;
    /// Whether the step draws random numbers (the derived seed then enters the key).
    const USES_SEED: bool = false;
    /// Typed parameters; deserialised from the pipeline with unknown keys rejected.
    type Params: Serialize + DeserializeOwned + Send + Sync + 'static;
    /// The typed output, stored in the cache with bincode.
    type Output: Serialize + DeserializeOwned + Send + Sync + 'static;

    /// The input slots.
    fn slots() -> Vec<Slot>;

    /// Cross-field validation of parameters (see [`check_non_negative`] and its siblings).
    fn validate(_params: &Self::Params) -> Result<(), ParamError> {
        Ok(())
    }

    /// Further files the step will read, found from its file inputs (e.g. the parts a manifest
    /// names), as `(label, path)`; labels must not be absolute paths. Their digests enter the key.
    fn extra_files(
        _params: &Self::Params,
        _files: &BTreeMap<String, FileInput>,
    ) -> Result<Vec<(String, PathBuf)>, StepError> {
        Ok(Vec::new())
    }

    /// Data compiled into the binary that the step reads (e.g. a built-in model), as
    /// `(label, bytes)`; their digests enter the key like files, so editing such data re-runs
    /// exactly the steps that read it. Labels must be distinct from the file slots.
    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        Vec::new()
    }

    /// Compute the output.
    fn run(ctx: &Ctx, params: &Self::Params, inputs: &Inputs) -> Result<Self::Output, StepError>;

    /// Write the output as user-facing files under `dir`; returns the files written.
    fn export(_output: &Self::Output, _dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        Ok(Vec::new())
    }
}

/// Validated parameters: their canonical JSON form and the typed value.
#[derive(Clone)]
pub struct ParsedParams {
    /// The canonical JSON form (defaults filled), hashed into the key.
    pub canonical: serde_json::Value,
    /// The typed value.
    pub typed: AnyValue,
}

/// A parameter error: key path within the params table and message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{path}`: {message}")]
pub struct ParamError {
    /// Dotted key path inside the step's `params`.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

impl ParamError {
    /// An error at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }

    /// The same error one table further in: the path becomes `prefix.path`.
    pub fn under(self, prefix: &str) -> Self {
        Self {
            path: format!("{prefix}.{}", self.path),
            ..self
        }
    }
}

/// `Ok` when `value` is finite, else an error at `key`.
pub fn check_finite(key: &str, value: impl ParamValue) -> Result<(), ParamError> {
    check(key, value, |v| v.is_finite(), "must be finite")
}

/// `Ok` when `value` is finite and ≥ 0, else an error at `key`.
pub fn check_non_negative(key: &str, value: impl ParamValue) -> Result<(), ParamError> {
    check(
        key,
        value,
        |v| v.is_finite() && v >= 0.0,
        "must be finite and ≥ 0",
    )
}

/// `Ok` when `value` is finite and > 0, else an error at `key`.
pub fn check_positive(key: &str, value: impl ParamValue) -> Result<(), ParamError> {
    check(
        key,
        value,
        |v| v.is_finite() && v > 0.0,
        "must be finite and > 0",
    )
}

/// `Ok` when `value` is finite and in `range` (written as in Rust, e.g. `0.0..=1.0`), else an
/// error at `key` naming the range in interval notation.
pub fn check_range(
    key: &str,
    value: impl ParamValue,
    range: impl std::ops::RangeBounds<f64>,
) -> Result<(), ParamError> {
    use std::ops::Bound;
    let lo = match range.start_bound() {
        Bound::Included(a) => format!("[{a}"),
        Bound::Excluded(a) => format!("({a}"),
        Bound::Unbounded => "(-∞".to_string(),
    };
    let hi = match range.end_bound() {
        Bound::Included(b) => format!("{b}]"),
        Bound::Excluded(b) => format!("{b})"),
        Bound::Unbounded => "∞)".to_string(),
    };
    let message = format!("must be in {lo}, {hi}");
    check(
        key,
        value,
        |v| v.is_finite() && range.contains(&v),
        &message,
    )
}

/// `Ok` when the count `value` is in `range`, else an error at `key`.
pub fn check_count(
    key: &str,
    value: usize,
    range: std::ops::RangeInclusive<usize>,
) -> Result<(), ParamError> {
    if range.contains(&value) {
        Ok(())
    } else if *range.end() == usize::MAX {
        Err(ParamError::new(
            key,
            format!("{value} must be at least {}", range.start()),
        ))
    } else {
        Err(ParamError::new(
            key,
            format!("{value} must be in {}..={}", range.start(), range.end()),
        ))
    }
}

/// A number a parameter check reads (`f32` or `f64`; shown as written in messages).
pub trait ParamValue: Into<f64> + Copy + std::fmt::Display {}
impl<T: Into<f64> + Copy + std::fmt::Display> ParamValue for T {}

fn check(
    key: &str,
    value: impl ParamValue,
    ok: impl Fn(f64) -> bool,
    message: &str,
) -> Result<(), ParamError> {
    if ok(value.into()) {
        Ok(())
    } else {
        Err(ParamError::new(key, format!("{value} {message}")))
    }
}

/// A type-erased step.
pub trait DynStep: Send + Sync {
    /// [`Step::NAME`].
    fn name(&self) -> &'static str;
    /// [`Step::VERSION`].
    fn version(&self) -> u32;
    /// [`Step::USES_SEED`].
    fn uses_seed(&self) -> bool;
    /// [`Step::slots`].
    fn slots(&self) -> Vec<Slot>;
    /// The output type id and name.
    fn output_type(&self) -> (TypeId, &'static str);
    /// Deserialise and validate parameters.
    fn parse_params(&self, value: toml::Value) -> Result<ParsedParams, ParamError>;
    /// [`Step::extra_files`].
    fn extra_files(
        &self,
        params: &ParsedParams,
        files: &BTreeMap<String, FileInput>,
    ) -> Result<Vec<(String, PathBuf)>, StepError>;
    /// [`Step::embedded`].
    fn embedded(&self) -> Vec<(&'static str, &'static [u8])>;
    /// Run and encode: `(value, bytes)`.
    fn run(
        &self,
        ctx: &Ctx,
        params: &ParsedParams,
        inputs: &Inputs,
    ) -> Result<(AnyValue, Vec<u8>), StepError>;
    /// Decode cached bytes.
    fn decode(&self, bytes: &[u8]) -> Result<AnyValue, String>;
    /// [`Step::export`].
    fn export(&self, value: &AnyValue, dir: &Path) -> Result<Vec<PathBuf>, StepError>;
}

struct Typed<S>(std::marker::PhantomData<S>);

fn bincode_config() -> impl bincode::config::Config {
    bincode::config::standard()
        .with_little_endian()
        .with_fixed_int_encoding()
}

/// Encode a value the way the cache stores outputs.
pub fn encode<T: Serialize>(value: &T) -> Result<Vec<u8>, String> {
    bincode::serde::encode_to_vec(value, bincode_config()).map_err(|e| e.to_string())
}

/// Decode a value the way the cache stores outputs; trailing bytes are an error.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    let (v, used) = bincode::serde::decode_from_slice::<T, _>(bytes, bincode_config())
        .map_err(|e| e.to_string())?;
    if used != bytes.len() {
        return Err(format!("{} trailing bytes", bytes.len() - used));
    }
    Ok(v)
}

impl<S: Step> DynStep for Typed<S> {
    fn name(&self) -> &'static str {
        S::NAME
    }
    fn version(&self) -> u32 {
        S::VERSION
    }
    fn uses_seed(&self) -> bool {
        S::USES_SEED
    }
    fn slots(&self) -> Vec<Slot> {
        S::slots()
    }
    fn output_type(&self) -> (TypeId, &'static str) {
        (
            TypeId::of::<S::Output>(),
            std::any::type_name::<S::Output>(),
        )
    }
    fn parse_params(&self, value: toml::Value) -> Result<ParsedParams, ParamError> {
        let typed: S::Params = serde_path_to_error::deserialize(value).map_err(|e| ParamError {
            path: e.path().to_string(),
            message: e.inner().to_string(),
        })?;
        S::validate(&typed)?;
        let canonical = serde_json::to_value(&typed).map_err(|e| ParamError {
            path: ".".into(),
            message: format!("parameters cannot be encoded: {e}"),
        })?;
        Ok(ParsedParams {
            canonical,
            typed: Arc::new(typed),
        })
    }
    fn extra_files(
        &self,
        params: &ParsedParams,
        files: &BTreeMap<String, FileInput>,
    ) -> Result<Vec<(String, PathBuf)>, StepError> {
        S::extra_files(typed_params::<S>(params)?, files)
    }
    fn embedded(&self) -> Vec<(&'static str, &'static [u8])> {
        S::embedded()
    }
    fn run(
        &self,
        ctx: &Ctx,
        params: &ParsedParams,
        inputs: &Inputs,
    ) -> Result<(AnyValue, Vec<u8>), StepError> {
        let out = S::run(ctx, typed_params::<S>(params)?, inputs)?;
        let bytes = encode(&out).map_err(StepError::internal)?;
        Ok((Arc::new(out), bytes))
    }
    fn decode(&self, bytes: &[u8]) -> Result<AnyValue, String> {
        decode::<S::Output>(bytes).map(|v| Arc::new(v) as AnyValue)
    }
    fn export(&self, value: &AnyValue, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let out = value
            .downcast_ref::<S::Output>()
            .ok_or_else(|| StepError::internal("output of a wrong type"))?;
        S::export(out, dir)
    }
}

fn typed_params<S: Step>(p: &ParsedParams) -> Result<&S::Params, StepError> {
    p.typed
        .downcast_ref::<S::Params>()
        .ok_or_else(|| StepError::internal("params of a wrong type"))
}

/// The steps a pipeline may name.
#[derive(Default, Clone)]
pub struct Registry {
    steps: BTreeMap<&'static str, Arc<dyn DynStep>>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Register a step.
    pub fn with<S: Step>(mut self) -> Self {
        self.steps
            .insert(S::NAME, Arc::new(Typed::<S>(std::marker::PhantomData)));
        self
    }

    /// Look up a step by name.
    pub fn get(&self, name: &str) -> Option<&Arc<dyn DynStep>> {
        self.steps.get(name)
    }

    /// Every registered name, sorted.
    pub fn names(&self) -> Vec<&'static str> {
        self.steps.keys().copied().collect()
    }
}
