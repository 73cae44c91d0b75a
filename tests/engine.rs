//! Execution-log tests of the engine with toy steps: exactly which nodes re-run after an edit.

use mochi::cache::{Change, Store};
use mochi::config::PipelineConfig;
use mochi::graph::step::{ParamError, check_count};
use mochi::graph::{self, Ctx, Inputs, Registry, RunOptions, Slot, Status, Step, StepError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Reads a text file.
struct Read;
#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct ReadParams {
    #[serde(default)]
    upper: bool,
}
impl Step for Read {
    const NAME: &'static str = "read";
    const VERSION: u32 = 1;
    type Params = ReadParams;
    type Output = String;
    fn slots() -> Vec<Slot> {
        vec![Slot::file("src")]
    }
    fn run(_: &Ctx, p: &ReadParams, inputs: &Inputs) -> Result<String, StepError> {
        let s = std::fs::read_to_string(&inputs.file("src")?.path).map_err(StepError::bad_input)?;
        Ok(if p.upper { s.to_uppercase() } else { s })
    }
}

/// Length of a text times a factor; `E > 0` declares the embedded table `TABLES[E]` (read by
/// nothing, like a built-in model whose edit must still re-run the step).
struct Len<const V: u32, const E: usize = 0>;
const TABLES: [&[u8]; 3] = [
    b"",
    b"built-in table, first edition",
    b"built-in table, second",
];
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct LenParams {
    #[serde(default = "one")]
    factor: u64,
}
fn one() -> u64 {
    1
}
impl<const V: u32, const E: usize> Step for Len<V, E> {
    const NAME: &'static str = "len";
    const VERSION: u32 = V;
    type Params = LenParams;
    type Output = u64;
    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        if E == 0 {
            Vec::new()
        } else {
            vec![("table", TABLES[E])]
        }
    }
    fn slots() -> Vec<Slot> {
        vec![Slot::value::<String>("text")]
    }
    fn validate(p: &LenParams) -> Result<(), ParamError> {
        check_count("factor", p.factor as usize, 1..=usize::MAX)
    }
    fn run(_: &Ctx, p: &LenParams, inputs: &Inputs) -> Result<u64, StepError> {
        Ok(inputs.value::<String>("text")?.len() as u64 * p.factor)
    }
    fn export(out: &u64, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let f = dir.join("len.txt");
        std::fs::write(&f, format!("{out}\n")).map_err(StepError::internal)?;
        Ok(vec![f])
    }
}

/// Sum of many numbers.
struct Sum;
#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct NoParams {}
impl Step for Sum {
    const NAME: &'static str = "sum";
    const VERSION: u32 = 1;
    type Params = NoParams;
    type Output = Vec<(String, u64)>;
    fn slots() -> Vec<Slot> {
        vec![Slot::many::<u64>("parts")]
    }
    fn run(_: &Ctx, _: &NoParams, inputs: &Inputs) -> Result<Self::Output, StepError> {
        let parts = inputs.many::<u64>("parts")?;
        let mut v: Vec<(String, u64)> = parts.iter().map(|(n, x)| (n.to_string(), **x)).collect();
        v.push(("total".into(), parts.iter().map(|(_, x)| **x).sum()));
        Ok(v)
    }
    fn export(out: &Self::Output, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let f = dir.join("sum.txt");
        let text: String = out.iter().map(|(n, x)| format!("{n} {x}\n")).collect();
        std::fs::write(&f, text).map_err(StepError::internal)?;
        Ok(vec![f])
    }
}

/// Draws a number from its seed.
struct Noise;
impl Step for Noise {
    const NAME: &'static str = "noise";
    const VERSION: u32 = 1;
    const USES_SEED: bool = true;
    type Params = NoParams;
    type Output = u64;
    fn slots() -> Vec<Slot> {
        vec![Slot::value::<u64>("base").optional()]
    }
    fn run(ctx: &Ctx, _: &NoParams, inputs: &Inputs) -> Result<u64, StepError> {
        Ok(ctx.seed % 1000 + inputs.optional::<u64>("base")?.copied().unwrap_or(0))
    }
}

fn registry() -> Registry {
    Registry::new()
        .with::<Read>()
        .with::<Len<1>>()
        .with::<Sum>()
        .with::<Noise>()
}

struct Fixture {
    dir: tempfile::TempDir,
}

const PIPELINE: &str = r#"
[pipeline]
name = "toy"
seed = 3
description = "two files, lengths, a sum"

[files]
a = "a.txt"
b = "b.txt"

[steps.read-a]
step = "read"
inputs = { src = "files.a" }

[steps.read-b]
step = "read"
inputs = { src = "files.b" }

[steps.len-a]
step = "len"
inputs = { text = "read-a" }

[steps.len-b]
step = "len"
inputs = { text = "read-b" }
params = { factor = 2 }

[steps.sum]
inputs = { parts = ["len-a", "len-b"] }

[outputs]
sum = "sum"
len-a = "len-a"
"#;

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.txt"), "hello").unwrap();
        std::fs::write(dir.path().join("b.txt"), "world!").unwrap();
        std::fs::write(dir.path().join("unrelated.txt"), "x").unwrap();
        std::fs::write(dir.path().join("pipe.toml"), PIPELINE).unwrap();
        Fixture { dir }
    }
    fn path(&self, f: &str) -> PathBuf {
        self.dir.path().join(f)
    }
    fn opts(&self) -> RunOptions {
        RunOptions::new(self.path("cache"), self.path("out"))
    }
    fn run_with(&self, reg: &Registry, opts: &RunOptions) -> graph::RunReport {
        let cfg = PipelineConfig::load(&self.path("pipe.toml")).unwrap();
        let plan = graph::plan(cfg, reg).unwrap();
        graph::run(&plan, opts).unwrap()
    }
    fn run(&self) -> graph::RunReport {
        self.run_with(&registry(), &self.opts())
    }
    fn edit_pipeline(&self, from: &str, to: &str) {
        let p = self.path("pipe.toml");
        let s = std::fs::read_to_string(&p).unwrap();
        assert!(s.contains(from), "{from}");
        std::fs::write(&p, s.replacen(from, to, 1)).unwrap();
    }
}

const ALL: [&str; 5] = ["read-a", "read-b", "len-a", "len-b", "sum"];

#[test]
fn first_run_runs_everything_second_hits_everything() {
    let fx = Fixture::new();
    let r = fx.run();
    assert_eq!(r.log.ran(), ALL);
    assert!(r.log.events.iter().all(|e| e.reasons == vec![Change::New]));
    let r = fx.run();
    assert_eq!(r.log.hits(), ALL);
    assert!(r.log.ran().is_empty());
    let sum = std::fs::read_to_string(fx.path("out/sum/sum.txt")).unwrap();
    assert_eq!(sum, "len-a 5\nlen-b 12\ntotal 17\n");
}

#[test]
fn editing_a_file_reruns_only_its_readers_and_dependants() {
    let fx = Fixture::new();
    fx.run();
    std::fs::write(fx.path("b.txt"), "a longer text").unwrap();
    let r = fx.run();
    assert_eq!(r.log.ran(), ["read-b", "len-b", "sum"]);
    assert_eq!(r.log.hits(), ["read-a", "len-a"]);
    let ev = &r.log.events[1];
    assert_eq!(
        ev.reasons,
        vec![Change::File {
            label: "src".into(),
            what: "content changed"
        }]
    );
    assert_eq!(
        r.log.events[3].reasons,
        vec![Change::Input {
            slot: "text".into()
        }]
    );
}

#[test]
fn red_herrings_rerun_nothing() {
    let fx = Fixture::new();
    fx.run();
    // An unrelated file, the description, an output folder and the seed (no step reading the
    // seed is in this pipeline) are read by no step.
    std::fs::write(fx.path("unrelated.txt"), "changed").unwrap();
    fx.edit_pipeline("two files, lengths, a sum", "edited");
    fx.edit_pipeline("sum = \"sum\"", "sum = \"totals\"");
    fx.edit_pipeline("seed = 3", "seed = 4");
    // Reordering keys inside a table changes nothing either.
    fx.edit_pipeline(
        "step = \"len\"\ninputs = { text = \"read-b\" }",
        "inputs = { text = \"read-b\" }\nstep = \"len\"",
    );
    let r = fx.run();
    assert!(r.log.ran().is_empty(), "{:?}", r.log.ran());
    assert!(fx.path("out/totals/sum.txt").is_file());
}

#[test]
fn a_param_change_reruns_that_step_and_dependants_and_explains_why() {
    let fx = Fixture::new();
    fx.run();
    fx.edit_pipeline("params = { factor = 2 }", "params = { factor = 3 }");
    let r = fx.run();
    assert_eq!(r.log.ran(), ["len-b", "sum"]);
    let ev = r.log.events.iter().find(|e| e.node == "len-b").unwrap();
    assert_eq!(ev.reasons[0].to_string(), "param `factor` 2 → 3");
}

#[test]
fn a_version_bump_reruns_that_step_and_its_dependants() {
    let fx = Fixture::new();
    fx.run();
    let bumped = registry().with::<Len<2>>();
    let r = fx.run_with(&bumped, &fx.opts());
    assert_eq!(r.log.ran(), ["len-a", "len-b"]);
    // Equal outputs: `sum` keys on them and stays cached (early cutoff).
    assert_eq!(r.log.hits(), ["read-a", "read-b", "sum"]);
    assert_eq!(
        r.log.events[2].reasons,
        vec![Change::Version { old: 1, new: 2 }]
    );
}

#[test]
fn editing_embedded_data_reruns_exactly_the_steps_that_declare_it() {
    let fx = Fixture::new();
    let first = registry().with::<Len<1, 1>>();
    let r = fx.run_with(&first, &fx.opts());
    assert_eq!(r.log.ran(), ALL);
    let r = fx.run_with(&first, &fx.opts());
    assert!(r.log.ran().is_empty());
    // The compiled-in table changes (a new build): only its readers re-run, and say why.
    let second = registry().with::<Len<1, 2>>();
    let r = fx.run_with(&second, &fx.opts());
    assert_eq!(r.log.ran(), ["len-a", "len-b"]);
    assert_eq!(r.log.hits(), ["read-a", "read-b", "sum"]);
    assert_eq!(
        r.log.events[2].reasons,
        vec![Change::File {
            label: "embedded:table".into(),
            what: "content changed"
        }]
    );
    // Dropping the declaration is a change too.
    let r = fx.run();
    assert_eq!(r.log.ran(), ["len-a", "len-b"]);
    assert_eq!(
        r.log.events[2].reasons,
        vec![Change::File {
            label: "embedded:table".into(),
            what: "no longer read"
        }]
    );
}

#[test]
fn unchanged_output_bytes_stop_propagation() {
    let fx = Fixture::new();
    fx.run();
    // Same length, different text: `read-a` and `len-a` re-run, `sum` does not.
    std::fs::write(fx.path("a.txt"), "HELLO").unwrap();
    let r = fx.run();
    assert_eq!(r.log.ran(), ["read-a", "len-a"]);
    assert_eq!(r.log.hits(), ["read-b", "len-b", "sum"]);
}

#[test]
fn force_reruns_the_named_step() {
    let fx = Fixture::new();
    fx.run();
    let mut opts = fx.opts();
    opts.force = vec!["len-a".into()];
    let r = fx.run_with(&registry(), &opts);
    assert_eq!(r.log.ran(), ["len-a"]);
    assert_eq!(r.log.events[2].reasons, vec![Change::Forced]);
}

#[test]
fn dry_run_reports_without_running() {
    let fx = Fixture::new();
    fx.run();
    std::fs::write(fx.path("a.txt"), "changed!").unwrap();
    let mut opts = fx.opts();
    opts.dry_run = true;
    let r = fx.run_with(&registry(), &opts);
    assert_eq!(
        r.log.with_status(Status::WouldRun),
        ["read-a", "len-a", "sum"]
    );
    assert_eq!(r.log.with_status(Status::WouldHit), ["read-b", "len-b"]);
    // Nothing was stored: a real run still runs them.
    assert_eq!(fx.run().log.ran(), ["read-a", "len-a", "sum"]);
}

fn corrupt_entry(fx: &Fixture, step: &str, damage: impl Fn(&Path)) {
    let store = Store::new(fx.path("cache"));
    let (_, dir) = store
        .entries()
        .unwrap()
        .into_iter()
        .find(|(s, _)| s == step)
        .unwrap();
    damage(&dir.join("output.bin"));
}

#[test]
fn truncated_and_garbled_entries_are_recomputed() {
    for (what, damage) in [
        (
            "truncated",
            Box::new(|p: &Path| {
                let b = std::fs::read(p).unwrap();
                std::fs::write(p, &b[..b.len() / 2]).unwrap();
            }) as Box<dyn Fn(&Path)>,
        ),
        (
            "garbled",
            Box::new(|p: &Path| {
                let mut b = std::fs::read(p).unwrap();
                b[0] ^= 0xff;
                std::fs::write(p, b).unwrap();
            }),
        ),
    ] {
        let fx = Fixture::new();
        let first = fx.run();
        corrupt_entry(&fx, "sum", damage);
        let r = fx.run();
        assert_eq!(r.log.ran(), ["sum"], "{what}");
        assert!(
            matches!(&r.log.events[4].reasons[0], Change::EntryCorrupt(why) if why.contains(what)),
            "{what}: {:?}",
            r.log.events[4].reasons
        );
        assert_eq!(r.log.events[4].output, first.log.events[4].output);
        // Repaired: the next run hits.
        assert_eq!(fx.run().log.hits().len(), 5);
    }
}

fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn one_and_two_threads_give_identical_outputs_and_concurrent_runs_share_a_cache() {
    let fx = Fixture::new();
    let mut o1 = fx.opts();
    o1.jobs = Some(1);
    o1.out_dir = fx.path("out1");
    o1.cache_dir = fx.path("cache1");
    let mut o2 = fx.opts();
    o2.jobs = Some(2);
    o2.out_dir = fx.path("out2");
    o2.cache_dir = fx.path("cache2");
    fx.run_with(&registry(), &o1);
    fx.run_with(&registry(), &o2);
    assert_eq!(tree(&fx.path("out1")), tree(&fx.path("out2")));

    // Two runs at once on one fresh cache.
    let reports: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..2)
            .map(|k| {
                let mut o = fx.opts();
                o.out_dir = fx.path(&format!("cc{k}"));
                let fx = &fx;
                s.spawn(move || fx.run_with(&registry(), &o))
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(reports.len(), 2);
    assert_eq!(tree(&fx.path("cc0")), tree(&fx.path("cc1")));
    assert_eq!(tree(&fx.path("cc0")), tree(&fx.path("out1")));
    let store = Store::new(fx.path("cache"));
    assert!(store.leftovers().unwrap().is_empty());
    for (_, dir) in store.entries().unwrap() {
        Store::verify_dir(&dir).unwrap();
    }
}

const SWEEP: &str = r#"
[pipeline]
name = "sweep"
seed = 9

[files]
a = "a.txt"

[steps.read]
inputs = { src = "files.a" }

[steps.len]
inputs = { text = "read" }

[steps.noise]
inputs = { base = "len" }

[steps.sum]
inputs = { parts = "noise" }

[[sweep]]
name = "f"
target = "steps.len.params.factor"
values = [1, 2]

[[sweep]]
name = "src"
target = "files.a"
values = ["a.txt", "b.txt"]

[[sweep]]
name = "seed"
target = "pipeline.seed"
values = [1, 2]

[outputs]
len = "len"
"#;

#[test]
fn sweeps_expand_into_nodes_and_gathering_collects_them() {
    let fx = Fixture::new();
    std::fs::write(fx.path("pipe.toml"), SWEEP).unwrap();
    let r = fx.run();
    let names: Vec<&str> = r.log.events.iter().map(|e| e.node.as_str()).collect();
    assert_eq!(
        names,
        [
            "read[src=a]",
            "read[src=b]",
            "len[f=1,src=a]",
            "len[f=1,src=b]",
            "len[f=2,src=a]",
            "len[f=2,src=b]",
            "noise[f=1,src=a,seed=1]",
            "noise[f=1,src=a,seed=2]",
            "noise[f=1,src=b,seed=1]",
            "noise[f=1,src=b,seed=2]",
            "noise[f=2,src=a,seed=1]",
            "noise[f=2,src=a,seed=2]",
            "noise[f=2,src=b,seed=1]",
            "noise[f=2,src=b,seed=2]",
            "sum",
        ]
    );
    assert!(fx.path("out/len/f=2,src=b/len.txt").is_file());
    assert_eq!(
        std::fs::read_to_string(fx.path("out/len/f=2,src=b/len.txt")).unwrap(),
        "12\n"
    );
    // Changing one sweep value re-runs only its variants and the gatherer.
    fx.edit_pipeline(
        "values = [1, 2]\n\n[[sweep]]\nname = \"src\"",
        "values = [1, 3]\n\n[[sweep]]\nname = \"src\"",
    );
    let r = fx.run();
    assert_eq!(
        r.log.ran(),
        [
            "len[f=3,src=a]",
            "len[f=3,src=b]",
            "noise[f=3,src=a,seed=1]",
            "noise[f=3,src=a,seed=2]",
            "noise[f=3,src=b,seed=1]",
            "noise[f=3,src=b,seed=2]",
            "sum",
        ]
    );
}

#[test]
fn seeds_are_derived_per_node_and_stable() {
    let a = graph::plan::derive_seed(1, "noise", "f=1");
    assert_eq!(a, graph::plan::derive_seed(1, "noise", "f=1"));
    assert_ne!(a, graph::plan::derive_seed(2, "noise", "f=1"));
    assert_ne!(a, graph::plan::derive_seed(1, "noise", "f=2"));
    assert_ne!(a, graph::plan::derive_seed(1, "other", "f=1"));
}

#[test]
fn a_swept_file_path_spelled_another_way_keeps_the_seeds() {
    let fx = Fixture::new();
    let seeds = |text: &str| -> Vec<(String, u64)> {
        std::fs::write(fx.path("pipe.toml"), text).unwrap();
        let cfg = PipelineConfig::load(&fx.path("pipe.toml")).unwrap();
        let plan = graph::plan(cfg, &registry()).unwrap();
        plan.nodes
            .iter()
            .map(|n| (n.name.clone(), n.seed))
            .collect()
    };
    let relative = seeds(SWEEP);
    let dir = fx.dir.path().display().to_string();
    let absolute = SWEEP.replace(
        r#"values = ["a.txt", "b.txt"]"#,
        &format!(r#"values = ["{dir}/a.txt", "{dir}/./b.txt"]"#),
    );
    assert_ne!(absolute, SWEEP);
    assert_eq!(seeds(&absolute), relative);
    // Another file is another seed (of the nodes that see it, here the noise nodes).
    let other = SWEEP.replace(r#"["a.txt", "b.txt"]"#, r#"["a.txt", "unrelated.txt"]"#);
    let only = |v: &[(String, u64)]| -> Vec<u64> { v.iter().map(|n| n.1).collect() };
    let (before, after) = (only(&relative), only(&seeds(&other)));
    let differ = before.iter().zip(&after).filter(|(a, b)| a != b).count();
    assert!(
        differ > 0 && differ < before.len(),
        "{differ} of {}",
        before.len()
    );
}

/// Invalid pipelines: each error names the file and the key path.
#[test]
fn invalid_configs_name_file_and_key() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "unknown top-level key",
            "[pipeline]\nname = \"x\"\nbogus = 1\n",
            "`pipeline.bogus`: unknown field `bogus`",
        ),
        (
            "unknown step key",
            "[pipeline]\nname = \"x\"\n[steps.read]\nparms = {}\n",
            "`steps.read.parms`: unknown field `parms`",
        ),
        (
            "wrong type",
            "[pipeline]\nname = \"x\"\nseed = \"seven\"\n",
            "`pipeline.seed`: invalid type: string \"seven\"",
        ),
        (
            "missing file",
            "[pipeline]\nname = \"x\"\n[files]\na = \"nope.txt\"\n",
            "`files.a`: file",
        ),
        (
            "unknown input file",
            "[pipeline]\nname = \"x\"\n[steps.read]\ninputs = { src = \"files.zz\" }\n",
            "`steps.read.inputs.src`: no file `zz`",
        ),
        (
            "unknown upstream",
            "[pipeline]\nname = \"x\"\n[steps.len]\ninputs = { text = \"nothing\" }\n",
            "`steps.len.inputs.text`: no step `nothing`",
        ),
        (
            "cycle",
            "[pipeline]\nname = \"x\"\n[steps.p]\nstep = \"len\"\ninputs = { text = \"q\" }\n[steps.q]\nstep = \"len\"\ninputs = { text = \"p\" }\n",
            "the steps form a cycle: `p` → `q`",
        ),
        (
            "unknown step kind",
            "[pipeline]\nname = \"x\"\n[steps.foo]\n",
            "`steps.foo.step`: unknown step `foo`",
        ),
        (
            "unknown param",
            "[pipeline]\nname = \"x\"\n[files]\na = \"a.txt\"\n[steps.read]\ninputs = { src = \"files.a\" }\nparams = { uper = true }\n",
            "`steps.read.params.uper`: unknown field `uper`",
        ),
        (
            "param wrong type",
            "[pipeline]\nname = \"x\"\n[files]\na = \"a.txt\"\n[steps.read]\ninputs = { src = \"files.a\" }\n[steps.len]\ninputs = { text = \"read\" }\nparams = { factor = \"two\" }\n",
            "`steps.len.params.factor`: invalid type",
        ),
        (
            "param validation",
            "[pipeline]\nname = \"x\"\n[files]\na = \"a.txt\"\n[steps.read]\ninputs = { src = \"files.a\" }\n[steps.len]\ninputs = { text = \"read\" }\nparams = { factor = 0 }\n",
            "`steps.len.params.factor`: 0 must be at least 1",
        ),
        (
            "missing input",
            "[pipeline]\nname = \"x\"\n[steps.len]\n",
            "`steps.len.inputs.text`: step `len` needs this input",
        ),
        (
            "unknown slot",
            "[pipeline]\nname = \"x\"\n[files]\na = \"a.txt\"\n[steps.read]\ninputs = { src = \"files.a\", extra = \"files.a\" }\n",
            "`steps.read.inputs.extra`: step `read` has no input `extra`",
        ),
        (
            "type mismatch",
            "[pipeline]\nname = \"x\"\n[steps.noise]\n[steps.len]\ninputs = { text = \"noise\" }\n",
            "`steps.len.inputs.text`: expects `alloc::string::String` but step `noise` produces `u64`",
        ),
        (
            "bad sweep target",
            "[pipeline]\nname = \"x\"\n[[sweep]]\nname = \"s\"\ntarget = \"steps.len.factor\"\nvalues = [1]\n",
            "`sweep[0].target`: `steps.len.factor` is not",
        ),
        (
            "zip lengths",
            "[pipeline]\nname = \"x\"\nsweep-mode = \"zip\"\n[steps.noise]\n[[sweep]]\nname = \"s\"\ntarget = \"pipeline.seed\"\nvalues = [1, 2]\n[[sweep]]\nname = \"t\"\ntarget = \"pipeline.seed\"\nvalues = [1]\n",
            "`sweep[1].values`: `sweep-mode = \"zip\"` needs equal lengths",
        ),
        ("toml syntax", "[pipeline\nname = 1\n", "invalid TOML"),
    ];
    let fx = Fixture::new();
    for (what, text, expected) in cases {
        let path = fx.path("bad.toml");
        std::fs::write(&path, text).unwrap();
        let err = PipelineConfig::load(&path).and_then(|c| graph::plan(c, &registry()).map(|_| ()));
        let msg = match err {
            Ok(()) => panic!("{what}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(msg.contains("bad.toml"), "{what}: no file in `{msg}`");
        assert!(msg.contains(expected), "{what}: `{msg}` lacks `{expected}`");
    }
}

#[test]
fn sweep_variants_with_equal_keys_run_once_and_the_others_hit() {
    let fx = Fixture::new();
    // Two files with the same bytes: `read` and `len` of both variants have equal keys;
    // `noise` reads its node seed, which differs per variant.
    std::fs::write(fx.path("b.txt"), "hello").unwrap();
    std::fs::write(fx.path("pipe.toml"), SWEEP).unwrap();
    fx.edit_pipeline(
        "values = [1, 2]\n\n[[sweep]]\nname = \"src\"",
        "values = [1]\n\n[[sweep]]\nname = \"src\"",
    );
    let r = fx.run();
    assert_eq!(
        r.log.ran(),
        [
            "read[src=a]",
            "len[f=1,src=a]",
            "noise[f=1,src=a,seed=1]",
            "noise[f=1,src=a,seed=2]",
            "noise[f=1,src=b,seed=1]",
            "noise[f=1,src=b,seed=2]",
            "sum",
        ]
    );
    assert_eq!(r.log.hits(), ["read[src=b]", "len[f=1,src=b]"]);
    // Both variants are exported, with the same bytes.
    assert_eq!(
        std::fs::read(fx.path("out/len/f=1,src=a/len.txt")).unwrap(),
        std::fs::read(fx.path("out/len/f=1,src=b/len.txt")).unwrap()
    );
}

/// A zipped axis that repeats a value (one source for two factors, as the ablation pipeline
/// pairs one layout with six ablations): the steps that see only that axis get a variant per
/// zip position, named by every axis of the variant, so no two nodes share a name; a step
/// whose own axes already tell its variants apart keeps its short name.
#[test]
fn zipped_variants_that_repeat_a_value_get_unique_names() {
    let fx = Fixture::new();
    let zip = SWEEP
        .replace("seed = 9\n", "seed = 9\nsweep-mode = \"zip\"\n")
        .replace(
            "values = [\"a.txt\", \"b.txt\"]",
            "values = [\"a.txt\", \"a.txt\"]",
        );
    std::fs::write(fx.path("pipe.toml"), zip).unwrap();
    let r = fx.run();
    let mut names: Vec<&str> = r.log.events.iter().map(|e| e.node.as_str()).collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "len[f=1,src=a]",
            "len[f=2,src=a]",
            "noise[f=1,src=a,seed=1]",
            "noise[f=2,src=a,seed=2]",
            "read[f=1,src=a,seed=1]",
            "read[f=2,src=a,seed=2]",
            "sum",
        ]
    );
    // The two `read` variants have one key: computed once, the other a hit.
    assert_eq!(r.log.hits().len(), 1, "{:?}", r.log.hits());
}
