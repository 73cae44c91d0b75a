//! Expansion of a validated pipeline into a DAG of nodes.
//!
//! Each step becomes one node per distinct assignment of the sweep axes it depends on: the axes
//! that target its own params or files, plus those of its single-value inputs. A gathering
//! (`many`) slot collects every variant of the steps it names that agrees with the gatherer's own
//! assignment, without inheriting their axes.

use super::step::{DynStep, ParsedParams, Registry, SlotKind};
use crate::config::{ConfigError, InputRef, PipelineConfig, Sweep, SweepMode, SweepTarget};
use petgraph::graph::{DiGraph, NodeIndex};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::sync::Arc;

/// The planned run: nodes in a topological order.
pub struct Plan {
    /// The pipeline it came from.
    pub config: PipelineConfig,
    /// Nodes, every dependency before its dependants.
    pub nodes: Vec<Node>,
    /// The DAG over node indices (edges upstream → downstream).
    pub graph: DiGraph<usize, ()>,
}

/// One node.
pub struct Node {
    /// Display name: the step id, with the sweep assignment in brackets when swept.
    pub name: String,
    /// The step id in the pipeline.
    pub step_id: String,
    /// The step implementation.
    pub step: Arc<dyn DynStep>,
    /// The sweep assignment `(axis, value text)` in axis order.
    pub assignment: Vec<(String, String)>,
    /// Validated parameters.
    pub params: ParsedParams,
    /// File slots → paths.
    pub files: BTreeMap<String, PathBuf>,
    /// Value slots → upstream node indices (one for value slots, any number for gathering ones).
    pub deps: BTreeMap<String, Vec<usize>>,
    /// The derived seed.
    pub seed: u64,
}

impl Node {
    /// The folder name of this node's variant under an output folder (empty when not swept).
    pub fn variant_dir(&self) -> String {
        self.assignment
            .iter()
            .map(|(k, v)| format!("{k}={}", sanitize(v)))
            .collect::<Vec<_>>()
            .join(",")
    }
}

fn sanitize(v: &str) -> String {
    let base = std::path::Path::new(v)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|_| v.contains('/'))
        .unwrap_or_else(|| v.to_string());
    base.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A sweep assignment: axis index → value index.
type Assignment = BTreeMap<usize, usize>;

/// Build the plan of a pipeline against the registered steps.
pub fn plan(config: PipelineConfig, registry: &Registry) -> Result<Plan, ConfigError> {
    let file = config.file.clone();
    let err = |key: String, msg: String| ConfigError::invalid(&file, key, msg);

    // Resolve step kinds and check slots.
    let mut kinds: BTreeMap<&str, Arc<dyn DynStep>> = BTreeMap::new();
    for (id, s) in &config.steps {
        let step = registry.get(&s.kind).ok_or_else(|| {
            err(
                format!("steps.{id}.step"),
                format!(
                    "unknown step `{}`; known steps: {}",
                    s.kind,
                    registry.names().join(", ")
                ),
            )
        })?;
        let slots = step.slots();
        for name in s.inputs.keys() {
            if !slots.iter().any(|sl| sl.name == name) {
                return Err(err(
                    format!("steps.{id}.inputs.{name}"),
                    format!(
                        "step `{}` has no input `{name}`; its inputs: {}",
                        s.kind,
                        slots.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
                    ),
                ));
            }
        }
        for slot in &slots {
            let key = format!("steps.{id}.inputs.{}", slot.name);
            match (s.inputs.get(slot.name), &slot.kind) {
                (None, _) if slot.required => {
                    return Err(err(key, format!("step `{}` needs this input", s.kind)));
                }
                (None, _) => {}
                (Some(InputRef::File(_)), SlotKind::File) => {}
                (Some(InputRef::File(_)), _) => {
                    return Err(err(key, "takes a step's output, not a file".into()));
                }
                (Some(InputRef::Steps(_)), SlotKind::File) => {
                    return Err(err(key, "takes a file (`files.NAME`), not a step".into()));
                }
                (Some(InputRef::Steps(ups)), SlotKind::Value { type_id, type_name })
                | (Some(InputRef::Steps(ups)), SlotKind::Many { type_id, type_name }) => {
                    if matches!(slot.kind, SlotKind::Value { .. }) && ups.len() != 1 {
                        return Err(err(key, "takes exactly one step".into()));
                    }
                    for u in ups {
                        let up = registry
                            .get(&config.steps[u].kind)
                            .ok_or_else(|| err(format!("steps.{u}.step"), "unknown step".into()))?;
                        let (tid, tname) = up.output_type();
                        if tid != *type_id {
                            return Err(err(
                                key,
                                format!("expects `{type_name}` but step `{u}` produces `{tname}`"),
                            ));
                        }
                    }
                }
            }
        }
        kinds.insert(id, step.clone());
    }

    // Topological order of steps (Kahn, ties by id for determinism).
    let order = topo_steps(&config);

    // Sweep axes of each step.
    let mut axes: BTreeMap<&str, BTreeSet<usize>> = BTreeMap::new();
    for id in &order {
        let s = &config.steps[*id];
        let mut set = BTreeSet::new();
        for (ai, sw) in config.sweeps.iter().enumerate() {
            let hit = match &sw.target {
                SweepTarget::Param { step, .. } => step == id,
                SweepTarget::File(f) => s.inputs.values().any(|r| r == &InputRef::File(f.clone())),
                SweepTarget::Seed => kinds[id].uses_seed(),
            };
            if hit {
                set.insert(ai);
            }
        }
        let slots = kinds[id].slots();
        for slot in slots {
            if let (SlotKind::Value { .. }, Some(InputRef::Steps(ups))) =
                (&slot.kind, s.inputs.get(slot.name))
            {
                for u in ups {
                    set.extend(axes[u.as_str()].iter().copied());
                }
            }
        }
        axes.insert(id, set);
    }

    // Global combinations of axis value indices.
    let combos = combinations(&config);

    let mut nodes: Vec<Node> = Vec::new();
    // Per step: (assignment axis → value index, node index) of each of its nodes.
    let mut by_step: BTreeMap<&str, Vec<(Assignment, usize)>> = BTreeMap::new();
    for id in &order {
        let s = &config.steps[*id];
        let step = kinds[id].clone();
        let my_axes = &axes[id];
        // Names: the values of the step's own axes; where two of its variants would share a name
        // (a zipped axis repeating a value, e.g. one layout for six ablations), every axis of the
        // variant, so node names stay unique.
        let short = |combo: &Vec<usize>| -> Vec<(usize, usize)> {
            my_axes.iter().map(|a| (*a, combo[*a])).collect()
        };
        let full_names = {
            let mut projections: BTreeSet<Vec<(usize, usize)>> = BTreeSet::new();
            let mut names: BTreeSet<String> = BTreeSet::new();
            combos
                .iter()
                .filter(|c| projections.insert(short(c)))
                .any(|c| !names.insert(variant_name(id, &config.sweeps, &short(c))))
        };
        let mut seen: BTreeSet<Vec<(usize, usize)>> = BTreeSet::new();
        for combo in &combos {
            let proj: Vec<(usize, usize)> = my_axes.iter().map(|a| (*a, combo[*a])).collect();
            if !seen.insert(proj.clone()) {
                continue;
            }
            let assign: BTreeMap<usize, usize> = proj.iter().copied().collect();
            // Params and files with this assignment applied.
            let mut params = s.params.clone();
            let mut files: BTreeMap<String, PathBuf> = BTreeMap::new();
            for (slot, r) in &s.inputs {
                if let InputRef::File(f) = r {
                    files.insert(slot.clone(), config.files[f].clone());
                }
            }
            let mut seed_base = config.seed;
            for (a, vi) in &assign {
                let sw = &config.sweeps[*a];
                let v = &sw.values[*vi];
                match &sw.target {
                    SweepTarget::Param { step: sid, path } if sid == id => {
                        set_path(&mut params, path, v.clone())
                            .map_err(|m| err(format!("sweep[{a}].target"), m))?;
                    }
                    SweepTarget::File(f) => {
                        for (slot, r) in &s.inputs {
                            if r == &InputRef::File(f.clone()) {
                                files.insert(slot.clone(), PathBuf::from(value_text(v)));
                            }
                        }
                    }
                    SweepTarget::Seed => seed_base = v.as_integer().unwrap_or(0) as u64,
                    _ => {}
                }
            }
            let assignment: Vec<(String, String)> = assign
                .iter()
                .map(|(a, vi)| {
                    (
                        config.sweeps[*a].name.clone(),
                        value_text(&config.sweeps[*a].values[*vi]),
                    )
                })
                .collect();
            let name = if full_names {
                let all: Vec<(usize, usize)> =
                    (0..config.sweeps.len()).map(|a| (a, combo[a])).collect();
                variant_name(id, &config.sweeps, &all)
            } else {
                variant_name(id, &config.sweeps, &proj)
            };
            let parsed = step.parse_params(toml::Value::Table(params)).map_err(|e| {
                let at = if assignment.is_empty() {
                    String::new()
                } else {
                    format!(" (in sweep variant `{name}`)")
                };
                err(
                    join_key(&format!("steps.{id}.params"), &e.path),
                    format!("{}{at}", e.message),
                )
            })?;
            // Dependencies.
            let mut deps: BTreeMap<String, Vec<usize>> = BTreeMap::new();
            for slot in step.slots() {
                let Some(InputRef::Steps(ups)) = s.inputs.get(slot.name) else {
                    continue;
                };
                let mut list = Vec::new();
                for u in ups {
                    for (uassign, ui) in &by_step[u.as_str()] {
                        let agrees = uassign
                            .iter()
                            .all(|(a, v)| assign.get(a).is_none_or(|mine| mine == v));
                        if agrees {
                            list.push(*ui);
                        }
                    }
                }
                deps.insert(slot.name.to_string(), list);
            }
            let seed_key = assignment
                .iter()
                .zip(assign.keys())
                .filter(|(_, a)| config.sweeps[**a].target != SweepTarget::Seed)
                .map(|((k, v), a)| match config.sweeps[*a].target {
                    SweepTarget::File(_) => format!("{k}={}", seed_file_name(v)),
                    _ => format!("{k}={v}"),
                })
                .collect::<Vec<_>>()
                .join(",");
            let seed = derive_seed(seed_base, id, &seed_key);
            by_step.entry(id).or_default().push((assign, nodes.len()));
            nodes.push(Node {
                name,
                step_id: id.to_string(),
                step: step.clone(),
                assignment,
                params: parsed,
                files,
                deps,
                seed,
            });
        }
    }
    let mut graph = DiGraph::new();
    let idx: Vec<NodeIndex> = (0..nodes.len()).map(|i| graph.add_node(i)).collect();
    for (i, n) in nodes.iter().enumerate() {
        for ups in n.deps.values() {
            for u in ups {
                graph.add_edge(idx[*u], idx[i], ());
            }
        }
    }
    Ok(Plan {
        config,
        nodes,
        graph,
    })
}

fn join_key(prefix: &str, path: &str) -> String {
    if path.is_empty() || path == "." {
        prefix.to_string()
    } else {
        format!("{prefix}.{path}")
    }
}

/// What a swept file contributes to the seed: its file name, so that spelling the path
/// another way (absolute, through another folder) keeps every seed — and so every key — as it
/// was. (Two files of one sweep with the same name share their seeds; their keys still differ
/// by the files' digests.)
fn seed_file_name(path: &str) -> String {
    std::path::Path::new(path)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.to_string())
}

/// The seed of a node: blake3 of the base seed, step id and non-seed sweep assignment (a swept
/// file by its file name).
pub fn derive_seed(base: u64, step_id: &str, assignment: &str) -> u64 {
    let mut e = crate::cache::canon::Encoder::new();
    e.str("mochi-seed").u64(base).str(step_id).str(assignment);
    let d = crate::cache::Digest::of(&e.finish());
    let mut b = [0u8; 8];
    b.copy_from_slice(&d.0[..8]);
    u64::from_le_bytes(b)
}

fn set_path(t: &mut toml::Table, path: &[String], v: toml::Value) -> Result<(), String> {
    let (last, head) = path.split_last().ok_or("empty key path")?;
    let mut cur = t;
    for k in head {
        let entry = cur
            .entry(k.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{k}` is not a table"))?;
    }
    cur.insert(last.clone(), v);
    Ok(())
}

/// Steps ordered by depth (longest path from a source), ties by id: deterministic and
/// topological (the config has no cycles).
fn topo_steps(config: &PipelineConfig) -> Vec<&str> {
    fn depth<'a>(
        id: &'a str,
        config: &'a PipelineConfig,
        memo: &mut BTreeMap<&'a str, usize>,
    ) -> usize {
        if let Some(d) = memo.get(id) {
            return *d;
        }
        let d = config.steps[id]
            .inputs
            .values()
            .filter_map(|r| match r {
                InputRef::Steps(v) => Some(v),
                InputRef::File(_) => None,
            })
            .flatten()
            .map(|u| depth(u, config, memo) + 1)
            .max()
            .unwrap_or(0);
        memo.insert(id, d);
        d
    }
    let mut memo = BTreeMap::new();
    let mut ids: Vec<(usize, &str)> = config
        .steps
        .keys()
        .map(|k| (depth(k, config, &mut memo), k.as_str()))
        .collect();
    ids.sort();
    ids.into_iter().map(|(_, k)| k).collect()
}

/// `id[axis=value,…]` for the (axis, value index) pairs, or `id` alone without any.
fn variant_name(id: &str, sweeps: &[Sweep], pairs: &[(usize, usize)]) -> String {
    if pairs.is_empty() {
        return id.to_string();
    }
    let inner: Vec<String> = pairs
        .iter()
        .map(|&(a, vi)| {
            let sw = &sweeps[a];
            format!("{}={}", sw.name, sanitize(&value_text(&sw.values[vi])))
        })
        .collect();
    format!("{id}[{}]", inner.join(","))
}

fn combinations(config: &PipelineConfig) -> Vec<Vec<usize>> {
    let lens: Vec<usize> = config.sweeps.iter().map(|s| s.values.len()).collect();
    if lens.is_empty() {
        return vec![vec![]];
    }
    match config.sweep_mode {
        SweepMode::Zip => (0..lens[0]).map(|i| vec![i; lens.len()]).collect(),
        SweepMode::Product => {
            let mut out = vec![vec![]];
            for len in lens {
                out = out
                    .into_iter()
                    .flat_map(|c: Vec<usize>| {
                        (0..len).map(move |i| {
                            let mut c = c.clone();
                            c.push(i);
                            c
                        })
                    })
                    .collect();
            }
            out
        }
    }
}
