//! Node keys, cargo-fingerprint style.
//!
//! A node's key is blake3 over the canonical encoding ([`super::canon`]) of its [`KeyParts`]:
//!
//! | part | hashed | why |
//! |---|---|---|
//! | key schema ([`KEY_SCHEMA`]) | yes | a change of this encoding invalidates every key |
//! | step name | yes | two steps never share entries |
//! | step `VERSION` | yes | bumped by hand when a step's algorithm changes |
//! | params (validated, defaults filled) | yes | canonical: keys sorted, floats as bits |
//! | upstream output digests, by input slot | yes | early cutoff: equal bytes keep dependants valid |
//! | content digests of files read, by label | yes | labels are slot names or relative paths, never absolute |
//! | derived seed | only for steps that use randomness | a seed no step reads re-runs nothing |
//! | backend + precision | reserved: no step uses the tensor backend yet, so always absent | keeps the encoding (and every key) stable for a step that will |
//! | node name, pipeline name, paths, mtimes, thread count | no | identity, not content |
//!
//! [`KeyParts`] are also stored, readable, beside each entry and as the node's last record, so a
//! miss can be explained by [`KeyParts::diff`].

use super::canon::Encoder;
use super::digest::Digest;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;

/// Version of the key encoding. Bump it when [`KeyParts::digest`] changes.
pub const KEY_SCHEMA: u64 = 1;

/// Everything a node's output depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyParts {
    /// The step name (kind), e.g. `preprocess`.
    pub step: String,
    /// The step's hand-bumped version.
    pub version: u32,
    /// The validated parameters as a JSON value.
    pub params: Value,
    /// Upstream output digests, `(slot, digests)`, sorted by slot; a slot gathering several
    /// upstream nodes lists their digests in plan order.
    pub inputs: Vec<(String, Vec<Digest>)>,
    /// Content digests of the files read, `(label, digest)`, sorted by label.
    pub files: Vec<(String, Digest)>,
    /// The derived seed, for steps that use one.
    pub seed: Option<u64>,
    /// Backend and precision, for a step that uses the tensor backend (none does yet: `None`).
    pub backend: Option<String>,
}

impl KeyParts {
    /// The node key: blake3 over the canonical encoding of every part.
    pub fn digest(&self) -> Digest {
        let KeyParts {
            step,
            version,
            params,
            inputs,
            files,
            seed,
            backend,
        } = self;
        let mut e = Encoder::new();
        e.str("mochi-node-key").u64(KEY_SCHEMA);
        e.str(step).u64(u64::from(*version));
        e.value(params);
        let mut inputs: Vec<&(String, Vec<Digest>)> = inputs.iter().collect();
        inputs.sort_by(|a, b| a.0.cmp(&b.0));
        e.list(inputs.len());
        for (slot, digests) in inputs {
            e.str(slot).list(digests.len());
            for d in digests {
                e.bytes32(&d.0);
            }
        }
        let mut files: Vec<&(String, Digest)> = files.iter().collect();
        files.sort_by(|a, b| a.0.cmp(&b.0));
        e.list(files.len());
        for (label, d) in files {
            e.str(label).bytes32(&d.0);
        }
        e.option(seed.is_some());
        if let Some(s) = seed {
            e.u64(*s);
        }
        e.option(backend.is_some());
        if let Some(b) = backend {
            e.str(b);
        }
        Digest::of(&e.finish())
    }

    /// Why `self` (the new parts) differs from `old`: one [`Change`] per differing part.
    pub fn diff(&self, old: &KeyParts) -> Vec<Change> {
        let mut out = Vec::new();
        if self.step != old.step {
            out.push(Change::Step {
                old: old.step.clone(),
                new: self.step.clone(),
            });
        }
        if self.version != old.version {
            out.push(Change::Version {
                old: old.version,
                new: self.version,
            });
        }
        diff_values("", &old.params, &self.params, &mut out);
        for (slot, new) in &self.inputs {
            match old.inputs.iter().find(|(s, _)| s == slot) {
                Some((_, prev)) if prev == new => {}
                _ => out.push(Change::Input { slot: slot.clone() }),
            }
        }
        for (slot, _) in &old.inputs {
            if !self.inputs.iter().any(|(s, _)| s == slot) {
                out.push(Change::Input { slot: slot.clone() });
            }
        }
        for (label, new) in &self.files {
            match old.files.iter().find(|(l, _)| l == label) {
                Some((_, prev)) if prev == new => {}
                Some(_) => out.push(Change::File {
                    label: label.clone(),
                    what: "content changed",
                }),
                None => out.push(Change::File {
                    label: label.clone(),
                    what: "newly read",
                }),
            }
        }
        for (label, _) in &old.files {
            if !self.files.iter().any(|(l, _)| l == label) {
                out.push(Change::File {
                    label: label.clone(),
                    what: "no longer read",
                });
            }
        }
        if self.seed != old.seed {
            out.push(Change::Seed {
                old: old.seed,
                new: self.seed,
            });
        }
        if self.backend != old.backend {
            out.push(Change::Backend {
                old: old.backend.clone(),
                new: self.backend.clone(),
            });
        }
        out
    }
}

fn diff_values(path: &str, old: &Value, new: &Value, out: &mut Vec<Change>) {
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (a.get(k), b.get(k)) {
                    (Some(x), Some(y)) => diff_values(&p, x, y, out),
                    (x, y) => out.push(Change::Param {
                        path: p,
                        old: x.map(Value::to_string).unwrap_or_else(|| "(absent)".into()),
                        new: y.map(Value::to_string).unwrap_or_else(|| "(absent)".into()),
                    }),
                }
            }
        }
        (a, b) if a != b => out.push(Change::Param {
            path: if path.is_empty() {
                "(params)".into()
            } else {
                path.into()
            },
            old: a.to_string(),
            new: b.to_string(),
        }),
        _ => {}
    }
}

/// One reason a node's key changed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Change {
    /// The node has no earlier record.
    New,
    /// The node was forced with `--force`.
    Forced,
    /// The cache entry was missing although the key is unchanged (deleted or never finished).
    EntryMissing,
    /// The cache entry existed but was unreadable; the reason.
    EntryCorrupt(String),
    /// The step kind changed.
    Step {
        /// Previous step name.
        old: String,
        /// New step name.
        new: String,
    },
    /// The step's `VERSION` was bumped.
    Version {
        /// Previous version.
        old: u32,
        /// New version.
        new: u32,
    },
    /// A parameter changed (dotted path, JSON text of the values).
    Param {
        /// Dotted parameter path.
        path: String,
        /// Previous value.
        old: String,
        /// New value.
        new: String,
    },
    /// An upstream output changed.
    Input {
        /// The input slot.
        slot: String,
    },
    /// A file read changed.
    File {
        /// The file's label.
        label: String,
        /// What happened to it.
        what: &'static str,
    },
    /// The derived seed changed.
    Seed {
        /// Previous seed.
        old: Option<u64>,
        /// New seed.
        new: Option<u64>,
    },
    /// The backend changed.
    Backend {
        /// Previous backend.
        old: Option<String>,
        /// New backend.
        new: Option<String>,
    },
}

impl fmt::Display for Change {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Change::New => write!(f, "no earlier run of this node"),
            Change::Forced => write!(f, "forced with `--force`"),
            Change::EntryMissing => write!(f, "key unchanged but the cache entry is missing"),
            Change::EntryCorrupt(why) => write!(f, "cache entry unreadable ({why})"),
            Change::Step { old, new } => write!(f, "step `{old}` → `{new}`"),
            Change::Version { old, new } => write!(f, "step VERSION {old} → {new}"),
            Change::Param { path, old, new } => write!(f, "param `{path}` {old} → {new}"),
            Change::Input { slot } => write!(f, "upstream output `{slot}` changed"),
            Change::File { label, what } => write!(f, "file `{label}` {what}"),
            Change::Seed { old, new } => write!(f, "seed {old:?} → {new:?}"),
            Change::Backend { old, new } => write!(f, "backend {old:?} → {new:?}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use serde_json::json;

    fn sample() -> KeyParts {
        KeyParts {
            step: "preprocess".into(),
            version: 1,
            params: json!({"threshold": 6.0, "min-jerk-scale": 20.0}),
            inputs: vec![("scene".into(), vec![Digest::of(b"scene bytes")])],
            files: vec![("mesh".into(), Digest::of(b"mesh bytes"))],
            seed: Some(42),
            backend: None,
        }
    }

    /// The one hard-coded key: if this changes, every user's cache is invalidated, so bump
    /// [`KEY_SCHEMA`] deliberately and update the hex.
    #[test]
    fn golden_key() {
        assert_eq!(
            sample().digest().to_hex(),
            "9f1e9e15e7e8974ffb531abe66a6de74cb813e0ad71483aa3d69aa7a7a2722cd"
        );
    }

    #[test]
    fn every_part_changes_the_key() {
        let base = sample();
        let k = base.digest();
        let mut variants = Vec::new();
        let mut v = base.clone();
        v.step = "load".into();
        variants.push(v);
        let mut v = base.clone();
        v.version = 2;
        variants.push(v);
        let mut v = base.clone();
        v.params = json!({"threshold": 6.5, "min-jerk-scale": 20.0});
        variants.push(v);
        let mut v = base.clone();
        v.inputs[0].1[0] = Digest::of(b"other");
        variants.push(v);
        let mut v = base.clone();
        v.inputs[0].0 = "reference".into();
        variants.push(v);
        let mut v = base.clone();
        v.files[0].1 = Digest::of(b"other");
        variants.push(v);
        let mut v = base.clone();
        v.seed = Some(43);
        variants.push(v);
        let mut v = base.clone();
        v.seed = None;
        variants.push(v);
        let mut v = base.clone();
        v.backend = Some("flex-f32".into());
        variants.push(v);
        for v in variants {
            assert_ne!(v.digest(), k, "{v:?}");
            assert!(!v.diff(&base).is_empty());
        }
        assert!(base.diff(&base).is_empty());
    }

    #[test]
    fn diff_names_the_param() {
        let old = sample();
        let mut new = sample();
        new.params = json!({"threshold": 4.0, "min-jerk-scale": 20.0});
        assert_eq!(
            new.diff(&old),
            vec![Change::Param {
                path: "threshold".into(),
                old: "6.0".into(),
                new: "4.0".into()
            }]
        );
    }

    fn arb_params() -> impl Strategy<Value = Vec<(String, f64)>> {
        proptest::collection::btree_map("[a-z]{1,6}", -1e6f64..1e6, 1..8)
            .prop_map(|m| m.into_iter().collect())
    }

    proptest! {
        /// The key does not depend on the order in which params, inputs or files are listed.
        #[test]
        fn key_independent_of_order(params in arb_params(), rot in 0usize..8) {
            let mut a = serde_json::Map::new();
            for (k, v) in &params { a.insert(k.clone(), json!(v)); }
            let mut shuffled = params.clone();
            let n = shuffled.len();
            shuffled.rotate_left(rot % n);
            shuffled.reverse();
            let mut b = serde_json::Map::new();
            for (k, v) in &shuffled { b.insert(k.clone(), json!(v)); }
            let mut p = sample();
            p.params = Value::Object(a);
            p.files = vec![("a".into(), Digest::of(b"1")), ("b".into(), Digest::of(b"2"))];
            let mut q = p.clone();
            q.params = Value::Object(b);
            q.files.reverse();
            prop_assert_eq!(p.digest(), q.digest());
        }

        /// Changing any one parameter value changes the key.
        #[test]
        fn key_sensitive_to_every_param(params in arb_params(), which in 0usize..8, delta in 1e-3f64..10.0) {
            let mk = |ps: &[(String, f64)]| {
                let mut m = serde_json::Map::new();
                for (k, v) in ps { m.insert(k.clone(), json!(v)); }
                let mut p = sample();
                p.params = Value::Object(m);
                p.digest()
            };
            let mut changed = params.clone();
            let i = which % changed.len();
            changed[i].1 += delta;
            prop_assert_ne!(mk(&params), mk(&changed));
        }
    }
}
