//! Running a plan: keys, cache lookups, parallel execution, exports and the execution log.
//!
//! Nodes run level by level (a node's level is one more than its deepest dependency); the nodes
//! of a level run in parallel on the rayon pool and are collected in plan order, so nothing that
//! is written depends on the thread count.

use super::ctx::{Ctx, bar_style};
use super::plan::{Node, Plan};
use super::report::{EngineError, ExecLog, NodeEvent, RunOptions, RunReport, Status};
use super::step::{AnyValue, FileInput, Inputs, StepError};
use crate::cache::{Change, Digest, KeyParts, Lookup, Store};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget};
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

type NodeResult = Result<(Done, NodeEvent), EngineError>;

struct Done {
    value: Option<AnyValue>,
    digest: Option<Digest>,
}

/// Run a plan.
pub fn run(plan: &Plan, opts: &RunOptions) -> Result<RunReport, EngineError> {
    match opts.jobs {
        Some(jobs) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(jobs.max(1))
                .build()
                .map_err(|e| EngineError::Pool {
                    jobs,
                    message: e.to_string(),
                })?;
            pool.install(|| run_inner(plan, opts))
        }
        None => run_inner(plan, opts),
    }
}

fn levels(plan: &Plan) -> Vec<Vec<usize>> {
    let mut level = vec![0usize; plan.nodes.len()];
    for (i, n) in plan.nodes.iter().enumerate() {
        level[i] = n
            .deps
            .values()
            .flatten()
            .map(|u| level[*u] + 1)
            .max()
            .unwrap_or(0);
    }
    let depth = level.iter().copied().max().map_or(0, |m| m + 1);
    let mut out = vec![Vec::new(); depth];
    for (i, l) in level.iter().enumerate() {
        out[*l].push(i);
    }
    out
}

fn run_inner(plan: &Plan, opts: &RunOptions) -> Result<RunReport, EngineError> {
    let start = Instant::now();
    let store = Store::new(&opts.cache_dir);
    let multi = (opts.progress && std::io::stderr().is_terminal())
        .then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
    let overall = match &multi {
        Some(mp) => {
            let pb = mp.add(ProgressBar::new(plan.nodes.len() as u64));
            pb.set_style(bar_style());
            pb.set_message(format!("{}: nodes", plan.config.name));
            pb
        }
        None => ProgressBar::hidden(),
    };
    let file_digests: Mutex<HashMap<PathBuf, Digest>> = Mutex::new(HashMap::new());
    let mut done: Vec<Option<Done>> = (0..plan.nodes.len()).map(|_| None).collect();
    let mut events: Vec<Option<NodeEvent>> = vec![None; plan.nodes.len()];

    for level in levels(plan) {
        // Nodes of a level with the same key (sweep variants whose inputs converge to equal
        // bytes) run once: the first in plan order runs, the others wait for a second pass
        // and hit its cache entry.
        // Each node's key is computed once, here, and handed to `run_node`.
        let keyed: Vec<(usize, Result<Keyed, EngineError>)> = level
            .par_iter()
            .map(|&i| (i, key_parts(plan, i, &done, &file_digests)))
            .collect();
        let mut seen = std::collections::HashSet::new();
        let (mut first, mut later) = (Vec::new(), Vec::new());
        for (i, k) in keyed {
            let key = k
                .as_ref()
                .ok()
                .filter(|k| !k.upstream_unknown)
                .map(|k| k.parts.digest());
            if key.is_none_or(|key| seen.insert(key)) {
                first.push((i, k));
            } else {
                later.push((i, k));
            }
        }
        let mut results: Vec<(usize, NodeResult)> = Vec::with_capacity(level.len());
        for pass in [first, later] {
            results.extend(
                pass.into_par_iter()
                    .map(|(i, k)| {
                        let r = k.and_then(|k| {
                            run_node(plan, i, k, &done, &store, opts, multi.as_ref())
                        });
                        overall.inc(1);
                        (i, r)
                    })
                    .collect::<Vec<_>>(),
            );
        }
        results.sort_by_key(|(i, _)| *i);
        let mut first_err = None;
        for (i, r) in results {
            match r {
                Ok((d, ev)) => {
                    done[i] = Some(d);
                    events[i] = Some(ev);
                }
                Err(e) => {
                    events[i] = Some(NodeEvent {
                        node: plan.nodes[i].name.clone(),
                        step: plan.nodes[i].step.name().to_string(),
                        status: Status::Failed,
                        reasons: vec![],
                        key: None,
                        output: None,
                        seconds: 0.0,
                    });
                    first_err.get_or_insert(e);
                }
            }
        }
        if let Some(e) = first_err {
            overall.finish_and_clear();
            let log = collect_log(plan, events);
            return Err(match e {
                EngineError::Step { node, source, .. } => EngineError::Step {
                    node,
                    source,
                    log: Box::new(log),
                },
                other => other,
            });
        }
    }
    overall.finish_and_clear();
    let log = collect_log(plan, events);
    let exported = if opts.dry_run {
        Vec::new()
    } else {
        export(plan, &done, &opts.out_dir)?
    };
    Ok(RunReport {
        log,
        exported,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn collect_log(plan: &Plan, events: Vec<Option<NodeEvent>>) -> ExecLog {
    ExecLog {
        events: events
            .into_iter()
            .enumerate()
            .map(|(i, e)| {
                e.unwrap_or_else(|| NodeEvent {
                    node: plan.nodes[i].name.clone(),
                    step: plan.nodes[i].step.name().to_string(),
                    status: Status::Skipped,
                    reasons: vec![],
                    key: None,
                    output: None,
                    seconds: 0.0,
                })
            })
            .collect(),
    }
}

fn digest_file(
    cache: &Mutex<HashMap<PathBuf, Digest>>,
    node: &Node,
    label: &str,
    path: &Path,
) -> Result<Digest, EngineError> {
    if let Some(d) = cache.lock().ok().and_then(|m| m.get(path).copied()) {
        return Ok(d);
    }
    let d = Digest::of_file(path).map_err(|source| EngineError::File {
        node: node.name.clone(),
        label: label.to_string(),
        path: path.to_path_buf(),
        source,
    })?;
    if let Ok(mut m) = cache.lock() {
        m.insert(path.to_path_buf(), d);
    }
    Ok(d)
}

#[allow(clippy::too_many_arguments)]
/// A node's key parts, its files, and whether an upstream digest is unknown (dry run).
struct Keyed {
    parts: KeyParts,
    files: BTreeMap<String, FileInput>,
    upstream_unknown: bool,
}

/// The key parts of node `i` (its upstream nodes done).
fn key_parts(
    plan: &Plan,
    i: usize,
    done: &[Option<Done>],
    file_digests: &Mutex<HashMap<PathBuf, Digest>>,
) -> Result<Keyed, EngineError> {
    let node = &plan.nodes[i];
    let step = &node.step;
    let fail = |source: StepError| EngineError::Step {
        node: node.name.clone(),
        source,
        log: Box::default(),
    };
    // Files: the connected ones, then those the step discovers from them.
    let mut files: BTreeMap<String, FileInput> = BTreeMap::new();
    for (slot, path) in &node.files {
        let digest = digest_file(file_digests, node, slot, path)?;
        files.insert(
            slot.clone(),
            FileInput {
                path: path.clone(),
                digest,
            },
        );
    }
    let mut file_parts: Vec<(String, Digest)> =
        files.iter().map(|(k, f)| (k.clone(), f.digest)).collect();
    for (label, path) in step.extra_files(&node.params, &files).map_err(fail)? {
        let d = digest_file(file_digests, node, &label, &path)?;
        file_parts.push((label, d));
    }
    for (label, bytes) in step.embedded() {
        file_parts.push((format!("embedded:{label}"), Digest::of(bytes)));
    }

    // Upstream digests; in a dry run they may be unknown.
    let mut inputs: Vec<(String, Vec<Digest>)> = Vec::new();
    let mut upstream_unknown = false;
    for (slot, ups) in &node.deps {
        let mut ds = Vec::new();
        for u in ups {
            match done[*u].as_ref().and_then(|d| d.digest) {
                Some(d) => ds.push(d),
                None => upstream_unknown = true,
            }
        }
        inputs.push((slot.clone(), ds));
    }
    let parts = KeyParts {
        step: step.name().to_string(),
        version: step.version(),
        params: node.params.canonical.clone(),
        inputs,
        files: file_parts,
        seed: step.uses_seed().then_some(node.seed),
        // No step uses the tensor backend; the key part stays (absent) so cache keys are stable.
        backend: None,
    };
    Ok(Keyed {
        parts,
        files,
        upstream_unknown,
    })
}

fn run_node(
    plan: &Plan,
    i: usize,
    keyed: Keyed,
    done: &[Option<Done>],
    store: &Store,
    opts: &RunOptions,
    multi: Option<&MultiProgress>,
) -> Result<(Done, NodeEvent), EngineError> {
    let t0 = Instant::now();
    let node = &plan.nodes[i];
    let step = &node.step;
    let identity = format!("{}/{}", plan.config.name, node.name);
    let fail = |source: StepError| EngineError::Step {
        node: node.name.clone(),
        source,
        log: Box::default(),
    };

    let Keyed {
        parts,
        files,
        upstream_unknown,
    } = keyed;
    let event = |status, reasons, key, output| NodeEvent {
        node: node.name.clone(),
        step: step.name().to_string(),
        status,
        reasons,
        key,
        output,
        seconds: t0.elapsed().as_secs_f64(),
    };
    if upstream_unknown {
        let ev = event(
            Status::WouldRun,
            vec![Change::Input {
                slot: "(upstream would run)".into(),
            }],
            None,
            None,
        );
        return Ok((
            Done {
                value: None,
                digest: None,
            },
            ev,
        ));
    }
    let key = parts.digest();
    let forced = opts
        .force
        .iter()
        .any(|f| f == &node.step_id || f == step.name());
    let mut reasons = Vec::new();
    if forced {
        reasons.push(Change::Forced);
    } else {
        match store.get(step.name(), &key) {
            Lookup::Hit(entry) => {
                if opts.dry_run {
                    let ev = event(Status::WouldHit, vec![], Some(key), Some(entry.digest));
                    return Ok((
                        Done {
                            value: None,
                            digest: Some(entry.digest),
                        },
                        ev,
                    ));
                }
                match step.decode(&entry.bytes) {
                    Ok(value) => {
                        if store.last_parts(&identity).as_ref() != Some(&parts) {
                            let _ = store.set_last_parts(&identity, &parts);
                        }
                        let ev = event(Status::Hit, vec![], Some(key), Some(entry.digest));
                        return Ok((
                            Done {
                                value: Some(value),
                                digest: Some(entry.digest),
                            },
                            ev,
                        ));
                    }
                    Err(why) => {
                        tracing::warn!(node = %node.name, "cache entry does not decode, recomputing: {why}");
                        reasons.push(Change::EntryCorrupt(format!("does not decode: {why}")));
                    }
                }
            }
            Lookup::Missing => {}
            Lookup::Corrupt(why) => {
                tracing::warn!(node = %node.name, "corrupt cache entry, recomputing: {why}");
                reasons.push(Change::EntryCorrupt(why));
            }
        }
        match store.last_parts(&identity) {
            None => reasons.push(Change::New),
            Some(old) => {
                let diff = parts.diff(&old);
                if diff.is_empty() {
                    if reasons.is_empty() {
                        reasons.push(Change::EntryMissing);
                    }
                } else {
                    reasons.extend(diff);
                }
            }
        }
    }
    if opts.dry_run {
        let ev = event(Status::WouldRun, reasons, Some(key), None);
        return Ok((
            Done {
                value: None,
                digest: None,
            },
            ev,
        ));
    }

    // Run.
    let values: BTreeMap<String, Vec<(String, AnyValue)>> = node
        .deps
        .iter()
        .map(|(slot, ups)| {
            let vs = ups
                .iter()
                .filter_map(|u| {
                    done[*u]
                        .as_ref()
                        .and_then(|d| d.value.clone())
                        .map(|v| (plan.nodes[*u].name.clone(), v))
                })
                .collect();
            (slot.clone(), vs)
        })
        .collect();
    let ctx = Ctx {
        node: &node.name,
        seed: node.seed,
        progress: multi,
    };
    let (value, bytes) = step
        .run(
            &ctx,
            &node.params,
            &Inputs {
                files: &files,
                values: &values,
            },
        )
        .map_err(fail)?;
    let digest = Digest::of(&bytes);
    if let Err(e) = store.put(&parts, &key, &bytes) {
        tracing::warn!(node = %node.name, "could not store the output in the cache: {e}");
    }
    if let Err(e) = store.set_last_parts(&identity, &parts) {
        tracing::warn!(node = %node.name, "could not record the key: {e}");
    }
    tracing::debug!(node = %node.name, seconds = t0.elapsed().as_secs_f64(), "ran");
    let ev = event(Status::Ran, reasons, Some(key), Some(digest));
    Ok((
        Done {
            value: Some(value),
            digest: Some(digest),
        },
        ev,
    ))
}

fn export(plan: &Plan, done: &[Option<Done>], out_dir: &Path) -> Result<Vec<PathBuf>, EngineError> {
    let mut written = Vec::new();
    for (i, node) in plan.nodes.iter().enumerate() {
        let Some(folder) = plan.config.outputs.get(&node.step_id) else {
            continue;
        };
        let Some(value) = done[i].as_ref().and_then(|d| d.value.clone()) else {
            continue;
        };
        // `"."` (or `a/./b`) names the out folder itself: drop the `.` components, which
        // `create_dir_all` cannot create in a folder that does not exist yet.
        let mut dir = out_dir.to_path_buf();
        for c in Path::new(folder).components() {
            if c != std::path::Component::CurDir {
                dir.push(c);
            }
        }
        let variant = node.variant_dir();
        if !variant.is_empty() {
            dir = dir.join(variant);
        }
        let err = |source: StepError| EngineError::Export {
            node: node.name.clone(),
            dir: dir.clone(),
            source,
        };
        std::fs::create_dir_all(&dir).map_err(|e| err(StepError::internal(e)))?;
        for f in node.step.export(&value, &dir).map_err(err)? {
            written.push(f.strip_prefix(out_dir).map(Path::to_path_buf).unwrap_or(f));
        }
    }
    written.sort();
    Ok(written)
}
