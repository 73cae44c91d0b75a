//! The pipeline file.
//!
//! ```toml
//! [pipeline]
//! name = "demo"              # names the node identities (for `--explain`) and the default out dir
//! seed = 0                   # one seed; every node derives its own from it
//! sweep-mode = "product"     # or "zip": how several `[[sweep]]` axes combine
//!
//! [files]                    # input files, relative to this file
//! scene = "../assets/demo/scene.toml"
//!
//! [steps.load]               # a node; `step` defaults to the table name
//! inputs = { scene = "files.scene" }
//! params = { fps = 30.0 }
//!
//! [steps.clean]
//! step = "preprocess"
//! inputs = { scene = "load" }        # an upstream step, or a list for gathering slots
//!
//! [[sweep]]                  # one axis: the target and its values
//! name = "thr"
//! target = "steps.clean.params.threshold"   # or "files.NAME" or "pipeline.seed"
//! values = [4.0, 6.0]
//!
//! [outputs]                  # which steps export files, and into which folder of the out dir
//! clean = "clean"
//! ```

use super::error::ConfigError;
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawPipeline {
    pipeline: RawHeader,
    #[serde(default)]
    files: BTreeMap<String, String>,
    #[serde(default)]
    steps: BTreeMap<String, RawStep>,
    #[serde(default)]
    sweep: Vec<RawSweep>,
    #[serde(default)]
    outputs: BTreeMap<String, String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawHeader {
    name: String,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    description: Option<String>,
    #[serde(default)]
    sweep_mode: SweepMode,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawStep {
    #[serde(default)]
    step: Option<String>,
    #[serde(default)]
    inputs: BTreeMap<String, RawInput>,
    #[serde(default)]
    params: toml::Table,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawInput {
    One(String),
    Many(Vec<String>),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawSweep {
    name: String,
    target: String,
    values: Vec<toml::Value>,
}

/// How several sweep axes combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SweepMode {
    /// Every combination (cartesian product).
    #[default]
    Product,
    /// The i-th value of every axis together; all axes have the same length.
    Zip,
}

/// What an input slot is connected to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InputRef {
    /// A file of `[files]`, by name.
    File(String),
    /// One or more upstream steps, by id.
    Steps(Vec<String>),
}

/// A validated step table.
#[derive(Clone, Debug)]
pub struct StepConfig {
    /// The step kind (registered name).
    pub kind: String,
    /// Slot → connection.
    pub inputs: BTreeMap<String, InputRef>,
    /// The raw params table (typed by the step when the plan is built).
    pub params: toml::Table,
}

/// What a sweep axis varies.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SweepTarget {
    /// A parameter of a step: step id and the key path inside `params`.
    Param {
        /// The step id.
        step: String,
        /// Key path inside the params table.
        path: Vec<String>,
    },
    /// An input file of `[files]`.
    File(String),
    /// The pipeline seed.
    Seed,
}

/// One sweep axis.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The axis name (appears in node names and output folders).
    pub name: String,
    /// What it varies.
    pub target: SweepTarget,
    /// The values; for file targets, paths resolved against the pipeline folder.
    pub values: Vec<toml::Value>,
}

/// A validated pipeline.
#[derive(Clone, Debug)]
pub struct PipelineConfig {
    /// The pipeline file.
    pub file: PathBuf,
    /// Its name.
    pub name: String,
    /// The pipeline seed.
    pub seed: u64,
    /// A free-form description (read by no step).
    pub description: Option<String>,
    /// How sweep axes combine.
    pub sweep_mode: SweepMode,
    /// Input files by name, resolved against the pipeline folder.
    pub files: BTreeMap<String, PathBuf>,
    /// Steps by id.
    pub steps: BTreeMap<String, StepConfig>,
    /// Sweep axes, in file order.
    pub sweeps: Vec<Sweep>,
    /// Step id → output folder (relative to the out dir).
    pub outputs: BTreeMap<String, String>,
}

impl PipelineConfig {
    /// Read and validate a pipeline file.
    pub fn load(path: &Path) -> Result<PipelineConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: path.to_path_buf(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Validate pipeline text as if read from `path` (relative paths resolve against its folder).
    pub fn parse(path: &Path, text: &str) -> Result<PipelineConfig, ConfigError> {
        let raw: RawPipeline = super::parse_toml(path, text)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let err = |key: String, msg: String| ConfigError::invalid(path, key, msg);

        if raw.pipeline.name.trim().is_empty() {
            return Err(err("pipeline.name".into(), "must not be empty".into()));
        }
        let mut files = BTreeMap::new();
        for (name, rel) in &raw.files {
            let p = dir.join(rel);
            if !p.is_file() {
                return Err(err(
                    format!("files.{name}"),
                    format!("file `{}` does not exist", p.display()),
                ));
            }
            files.insert(name.clone(), p);
        }
        let mut steps = BTreeMap::new();
        for (id, s) in raw.steps {
            if !valid_id(&id) {
                return Err(err(
                    format!("steps.{id}"),
                    "step ids use letters, digits, `-` and `_`".into(),
                ));
            }
            let mut inputs = BTreeMap::new();
            for (slot, r) in s.inputs {
                let key = format!("steps.{id}.inputs.{slot}");
                let r = match r {
                    RawInput::One(s) => match s.strip_prefix("files.") {
                        Some(f) => {
                            if !files.contains_key(f) {
                                return Err(err(key, format!("no file `{f}` in `[files]`")));
                            }
                            InputRef::File(f.to_string())
                        }
                        None => InputRef::Steps(vec![s]),
                    },
                    RawInput::Many(v) => InputRef::Steps(v),
                };
                inputs.insert(slot, r);
            }
            steps.insert(
                id.clone(),
                StepConfig {
                    kind: s.step.unwrap_or(id),
                    inputs,
                    params: s.params,
                },
            );
        }
        for (id, s) in &steps {
            for (slot, r) in &s.inputs {
                if let InputRef::Steps(ups) = r {
                    for u in ups {
                        if !steps.contains_key(u) {
                            return Err(err(
                                format!("steps.{id}.inputs.{slot}"),
                                format!("no step `{u}` (inputs name a step id or `files.NAME`)"),
                            ));
                        }
                    }
                }
            }
        }
        check_cycles(path, &steps)?;

        let mut sweeps = Vec::new();
        let mut names = BTreeSet::new();
        for (i, s) in raw.sweep.into_iter().enumerate() {
            let key = format!("sweep[{i}]");
            if !names.insert(s.name.clone()) || !valid_id(&s.name) {
                return Err(err(
                    format!("{key}.name"),
                    format!("sweep name `{}` is repeated or not a plain id", s.name),
                ));
            }
            if s.values.is_empty() {
                return Err(err(format!("{key}.values"), "must not be empty".into()));
            }
            let target = parse_target(&s.target).ok_or_else(|| {
                err(
                    format!("{key}.target"),
                    format!(
                        "`{}` is not `steps.ID.params.KEY`, `files.NAME` or `pipeline.seed`",
                        s.target
                    ),
                )
            })?;
            let mut values = s.values;
            match &target {
                SweepTarget::Param { step, .. } => {
                    if !steps.contains_key(step) {
                        return Err(err(format!("{key}.target"), format!("no step `{step}`")));
                    }
                }
                SweepTarget::File(f) => {
                    if !files.contains_key(f) {
                        return Err(err(format!("{key}.target"), format!("no file `{f}`")));
                    }
                    for (j, v) in values.iter_mut().enumerate() {
                        let Some(rel) = v.as_str() else {
                            return Err(err(
                                format!("{key}.values[{j}]"),
                                "file sweeps take paths (strings)".into(),
                            ));
                        };
                        let p = dir.join(rel);
                        if !p.is_file() {
                            return Err(err(
                                format!("{key}.values[{j}]"),
                                format!("file `{}` does not exist", p.display()),
                            ));
                        }
                        *v = toml::Value::String(p.to_string_lossy().into_owned());
                    }
                }
                SweepTarget::Seed => {
                    for (j, v) in values.iter().enumerate() {
                        if v.as_integer().is_none_or(|i| i < 0) {
                            return Err(err(
                                format!("{key}.values[{j}]"),
                                "seeds are non-negative integers".into(),
                            ));
                        }
                    }
                }
            }
            sweeps.push(Sweep {
                name: s.name,
                target,
                values,
            });
        }
        if raw.pipeline.sweep_mode == SweepMode::Zip
            && let Some(first) = sweeps.first()
        {
            for (i, s) in sweeps.iter().enumerate() {
                if s.values.len() != first.values.len() {
                    return Err(err(
                        format!("sweep[{i}].values"),
                        format!(
                            "`sweep-mode = \"zip\"` needs equal lengths: `{}` has {}, `{}` has {}",
                            first.name,
                            first.values.len(),
                            s.name,
                            s.values.len()
                        ),
                    ));
                }
            }
        }
        for (id, dirname) in &raw.outputs {
            if !steps.contains_key(id) {
                return Err(err(format!("outputs.{id}"), format!("no step `{id}`")));
            }
            if Path::new(dirname).is_absolute() || dirname.split('/').any(|c| c == "..") {
                return Err(err(
                    format!("outputs.{id}"),
                    "an output folder is relative to the out dir, without `..`".into(),
                ));
            }
        }
        Ok(PipelineConfig {
            file: path.to_path_buf(),
            name: raw.pipeline.name,
            seed: raw.pipeline.seed,
            description: raw.pipeline.description,
            sweep_mode: raw.pipeline.sweep_mode,
            files,
            steps,
            sweeps,
            outputs: raw.outputs,
        })
    }
}

fn valid_id(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

fn parse_target(t: &str) -> Option<SweepTarget> {
    if t == "pipeline.seed" {
        return Some(SweepTarget::Seed);
    }
    if let Some(f) = t.strip_prefix("files.") {
        return (!f.is_empty()).then(|| SweepTarget::File(f.to_string()));
    }
    let rest = t.strip_prefix("steps.")?;
    let (step, path) = rest.split_once(".params.")?;
    let path: Vec<String> = path.split('.').map(str::to_string).collect();
    if step.is_empty() || path.iter().any(String::is_empty) {
        return None;
    }
    Some(SweepTarget::Param {
        step: step.to_string(),
        path,
    })
}

fn check_cycles(file: &Path, steps: &BTreeMap<String, StepConfig>) -> Result<(), ConfigError> {
    use petgraph::graph::DiGraph;
    let mut g = DiGraph::<&str, ()>::new();
    let idx: BTreeMap<&str, _> = steps.keys().map(|k| (k.as_str(), g.add_node(k))).collect();
    for (id, s) in steps {
        for r in s.inputs.values() {
            if let InputRef::Steps(ups) = r {
                for u in ups {
                    g.add_edge(idx[u.as_str()], idx[id.as_str()], ());
                }
            }
        }
    }
    for scc in petgraph::algo::kosaraju_scc(&g) {
        let self_loop = scc.len() == 1 && g.contains_edge(scc[0], scc[0]);
        if scc.len() > 1 || self_loop {
            let mut names: Vec<&str> = scc.iter().map(|n| g[*n]).collect();
            names.sort();
            return Err(ConfigError::invalid(
                file,
                format!("steps.{}.inputs", names[0]),
                format!(
                    "the steps form a cycle: {}",
                    names
                        .iter()
                        .map(|n| format!("`{n}`"))
                        .collect::<Vec<_>>()
                        .join(" → ")
                ),
            ));
        }
    }
    Ok(())
}
