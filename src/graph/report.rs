//! What a run takes and gives back: its options, the per-node statuses and execution log, its
//! errors and the report of a successful run.

use super::step::{FailureKind, StepError};
use crate::cache::{Change, Digest};
use serde::Serialize;
use std::path::PathBuf;

/// Options of one run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The cache root.
    pub cache_dir: PathBuf,
    /// Where exported outputs go.
    pub out_dir: PathBuf,
    /// Worker threads (`None`: rayon's default).
    pub jobs: Option<usize>,
    /// Step ids or kinds whose nodes re-run even when cached.
    pub force: Vec<String>,
    /// Plan and look up only; run and write nothing.
    pub dry_run: bool,
    /// Draw progress bars (on stderr, and only on a terminal).
    pub progress: bool,
}

impl RunOptions {
    /// Defaults: the given cache and out dirs, no forcing, progress off.
    pub fn new(cache_dir: impl Into<PathBuf>, out_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            cache_dir: cache_dir.into(),
            out_dir: out_dir.into(),
            jobs: None,
            force: Vec::new(),
            dry_run: false,
            progress: false,
        }
    }
}

/// What happened to one node.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Its output came from the cache.
    Hit,
    /// It ran.
    Ran,
    /// Dry run: it would come from the cache.
    WouldHit,
    /// Dry run: it would run.
    WouldRun,
    /// It was not run because an upstream node failed.
    Skipped,
    /// It failed.
    Failed,
}

/// One line of the execution log.
#[derive(Clone, Debug, Serialize)]
pub struct NodeEvent {
    /// The node name.
    pub node: String,
    /// The step kind.
    pub step: String,
    /// What happened.
    pub status: Status,
    /// Why it ran (empty for hits).
    #[serde(serialize_with = "ser_changes")]
    pub reasons: Vec<Change>,
    /// The node key, when known.
    pub key: Option<Digest>,
    /// The output digest, when known.
    pub output: Option<Digest>,
    /// Wall time of the run or lookup, seconds (not part of any output).
    pub seconds: f64,
}

fn ser_changes<S: serde::Serializer>(v: &[Change], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(ToString::to_string))
}

/// The execution log of a run, in plan order.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ExecLog {
    /// One event per node.
    pub events: Vec<NodeEvent>,
}

impl ExecLog {
    /// Names of the nodes with `status`, in plan order.
    pub fn with_status(&self, status: Status) -> Vec<&str> {
        self.events
            .iter()
            .filter(|e| e.status == status)
            .map(|e| e.node.as_str())
            .collect()
    }

    /// Names of the nodes that ran.
    pub fn ran(&self) -> Vec<&str> {
        self.with_status(Status::Ran)
    }

    /// Names of the nodes served from the cache.
    pub fn hits(&self) -> Vec<&str> {
        self.with_status(Status::Hit)
    }
}

/// An error of a run.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// A node failed.
    #[error("step `{node}` failed: {source}")]
    Step {
        /// The node name.
        node: String,
        /// The step's error.
        #[source]
        source: StepError,
        /// The log up to the failure.
        log: Box<ExecLog>,
    },
    /// A file input could not be read.
    #[error("node `{node}`: cannot read input `{label}` at `{path}`: {source}")]
    File {
        /// The node name.
        node: String,
        /// The input label.
        label: String,
        /// The path.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Exporting an output failed.
    #[error("writing the outputs of `{node}` to `{dir}` failed: {source}")]
    Export {
        /// The node name.
        node: String,
        /// The folder.
        dir: PathBuf,
        /// The step's error.
        #[source]
        source: StepError,
    },
    /// The worker pool could not be built.
    #[error("cannot start {jobs} worker threads: {message}")]
    Pool {
        /// Threads asked for.
        jobs: usize,
        /// The reason.
        message: String,
    },
}

impl EngineError {
    /// Whether the user's input is at fault.
    pub fn is_bad_input(&self) -> bool {
        match self {
            EngineError::Step { source, .. } => source.kind == FailureKind::BadInput,
            EngineError::File { .. } => true,
            EngineError::Export { .. } | EngineError::Pool { .. } => false,
        }
    }
}

/// The result of a successful run.
#[derive(Debug)]
pub struct RunReport {
    /// The execution log.
    pub log: ExecLog,
    /// Files written under the out dir, relative to it, sorted.
    pub exported: Vec<PathBuf>,
    /// Wall time of the whole run, seconds.
    pub seconds: f64,
}
