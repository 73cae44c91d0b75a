//! `mochi bench NAME`: medians of repeated runs, as a table or one JSON object.
//!
//! Later stages register their benchmarks in [`BENCHES`].

use anyhow::Context;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `mochi bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// The benchmark (`list` shows them all).
    pub name: String,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Repetitions (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// The pipeline the pipeline benchmarks use.
    #[arg(long, default_value = "pipelines/demo-stage0.toml")]
    pub pipeline: PathBuf,
}

/// The result of a benchmark.
#[derive(Debug, serde::Serialize)]
pub struct BenchResult {
    /// Benchmark name.
    pub name: String,
    /// Median seconds of one repetition.
    pub median_s: f64,
    /// Repetitions.
    pub runs: usize,
    /// Further figures.
    #[serde(flatten)]
    pub extra: BTreeMap<String, f64>,
}

type BenchFn = fn(&BenchArgs) -> anyhow::Result<BenchResult>;

/// Registered benchmarks: name, description, function.
pub const BENCHES: &[(&str, &str, BenchFn)] = &[
    (
        "cached-run",
        "a fully cached re-run of the pipeline (plan + lookups + exports), in process",
        cached_run,
    ),
    (
        "preprocess",
        "Stage 0 object-trajectory cleanup of the pipeline's first scene",
        preprocess,
    ),
    ("key", "computing 10 000 node keys", keys),
    (
        "hand",
        "hand kinematics forward + backward (exact VJP): full mesh, and 80 contact vertices + 28 keypoints",
        hand,
    ),
    (
        "prior",
        "motion prior: one forward (120 frames) and one DNO step (10-step DDIM chain, forward + backward) on the fast frozen-weight path (and on burn flex, *_burn_s), small and mdm",
        prior,
    ),
    (
        "train",
        "one prior training step (batch 32, 120 frames, small config: forward, backward, AdamW) on burn flex (burn_step_s) and on the fast engine (fast_step_s)",
        train,
    ),
    (
        "dno",
        "Stage 2 on the default prior: one DNO step (dno_step_small_s: 10-step chain, objectives, backward, Adam; 120 frames, batch 1) and one 6-s window of 500 steps with every objective on (window_s)",
        dno,
    ),
    (
        "sdf",
        "SDF bake of the 16k-triangle open YCB gelatin box and the multi-part stool (bake_s), with the sign mismatch of the field and of the fast winding number against the exact winding number on 100 000 random points, and the near-surface error p99",
        sdf,
    ),
    (
        "grasp",
        "6000 annealing steps of one hand's batch (8 frames x 8 wrist perturbations) on a box",
        grasp,
    ),
    (
        "grasp-quality",
        "grasp quality (contact distance, penetration, E_fc, inside cylinder, drift) on a box and the stool, both inits",
        grasp_quality,
    ),
];

/// Median of a sample (the mean of the middle two for an even count; NaN when empty).
pub fn median(xs: &[f64]) -> f64 {
    crate::stats::median(xs).unwrap_or(f64::NAN)
}

/// Time `f` `runs` times; the seconds of each.
pub fn time_runs(
    runs: usize,
    mut f: impl FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<Vec<f64>> {
    (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            f()?;
            Ok(t.elapsed().as_secs_f64())
        })
        .collect()
}

/// Run `mochi bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    if args.name == "list" {
        for (name, what, _) in BENCHES {
            println!("{name:<12} {what}");
        }
        return Ok(());
    }
    let (_, _, f) = BENCHES
        .iter()
        .find(|(n, _, _)| *n == args.name)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "no benchmark `{}`; known: {}",
                args.name,
                BENCHES.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
            )
        })?;
    let r = f(args)?;
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!("| benchmark | median (s) | runs |");
        println!("|---|---:|---:|");
        println!("| {} | {:.6} | {} |", r.name, r.median_s, r.runs);
        for (k, v) in &r.extra {
            println!("| {k} | {v:.6} | |");
        }
    }
    Ok(())
}

fn run_pipeline(
    pipeline: &Path,
    cache: &Path,
    out: &Path,
) -> anyhow::Result<crate::graph::RunReport> {
    let plan = crate::steps::load_plan(pipeline)?;
    let opts = crate::graph::RunOptions::new(cache, out);
    Ok(crate::graph::run(&plan, &opts)?)
}

fn cached_run(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    let tmp = tempfile::tempdir().context("creating a temporary cache")?;
    let cache = tmp.path().join("cache");
    let out = tmp.path().join("out");
    let cold = time_runs(1, || run_pipeline(&args.pipeline, &cache, &out).map(|_| ()))?;
    let warm = time_runs(args.runs, || {
        let r = run_pipeline(&args.pipeline, &cache, &out)?;
        anyhow::ensure!(
            r.log.ran().is_empty(),
            "a warm run re-ran {:?}",
            r.log.ran()
        );
        Ok(())
    })?;
    Ok(BenchResult {
        name: "cached-run".into(),
        median_s: median(&warm),
        runs: warm.len(),
        extra: BTreeMap::from([("cold_s".into(), cold[0])]),
    })
}

fn preprocess(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    let plan = crate::steps::load_plan(&args.pipeline)?;
    let node = plan
        .nodes
        .iter()
        .find(|n| n.step.name() == "load")
        .context("the pipeline has no `load` step")?;
    let path = node
        .files
        .get("scene")
        .context("`load` has no scene file")?;
    let scene = crate::io::manifest::read_scene(path)?;
    let params = crate::motion::object_clean::CleanParams::default();
    let mut repaired = 0;
    let times = time_runs(args.runs, || {
        let r = crate::motion::object_clean::clean_object_track(
            &scene.object.poses,
            scene.fps,
            &params,
        );
        repaired = r.repaired.len();
        Ok(())
    })?;
    Ok(BenchResult {
        name: "preprocess".into(),
        median_s: median(&times),
        runs: times.len(),
        extra: BTreeMap::from([
            ("frames".into(), scene.frames() as f64),
            ("repaired".into(), repaired as f64),
        ]),
    })
}

fn keys(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    use crate::cache::{Digest, KeyParts};
    let parts: Vec<KeyParts> = (0..10_000u64)
        .map(|i| KeyParts {
            step: "preprocess".into(),
            version: 1,
            params: serde_json::json!({"threshold": 6.0, "i": i}),
            inputs: vec![("scene".into(), vec![Digest::of(&i.to_le_bytes())])],
            files: vec![],
            seed: Some(i),
            backend: None,
        })
        .collect();
    let times = time_runs(args.runs, || {
        let mut acc = 0u8;
        for p in &parts {
            acc ^= p.digest().0[0];
        }
        std::hint::black_box(acc);
        Ok(())
    })?;
    Ok(BenchResult {
        name: "key".into(),
        median_s: median(&times),
        runs: times.len(),
        extra: BTreeMap::from([("per_key_us".into(), median(&times) / 1e4 * 1e6)]),
    })
}

fn hand(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    use crate::hand::asset::HandAsset;
    use crate::scene::Hand;
    let asset = HandAsset::builtin(Hand::Right)?;
    let iters = 200 * args.runs.max(1);
    let full = crate::hand::grad::bench_vjp(&asset, iters);
    let sparse = crate::hand::grad::bench_vjp_sparse(&asset, iters);
    Ok(BenchResult {
        name: "hand".into(),
        median_s: sparse,
        runs: iters,
        extra: BTreeMap::from([("full_mesh_s".into(), full), ("sparse_s".into(), sparse)]),
    })
}

fn prior(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    use crate::model::{PriorConfig, bench_prior};
    let small = bench_prior(&PriorConfig::small(), args.runs);
    let mdm = bench_prior(&PriorConfig::mdm(), args.runs.min(3));
    Ok(BenchResult {
        name: "prior".into(),
        median_s: small.dno_step_s,
        runs: args.runs.max(1),
        extra: BTreeMap::from([
            ("forward_small_s".into(), small.forward_s),
            ("dno_step_small_s".into(), small.dno_step_s),
            ("forward_mdm_s".into(), mdm.forward_s),
            ("dno_step_mdm_s".into(), mdm.dno_step_s),
            ("forward_small_burn_s".into(), small.forward_burn_s),
            ("dno_step_small_burn_s".into(), small.dno_step_burn_s),
            ("forward_mdm_burn_s".into(), mdm.forward_burn_s),
            ("dno_step_mdm_burn_s".into(), mdm.dno_step_burn_s),
        ]),
    })
}

fn sdf(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    let runs = args.runs.clamp(1, 3);
    let extra = crate::bench_sdf::figures(runs)?;
    Ok(BenchResult {
        name: "sdf".into(),
        median_s: extra.get("gelatin_box_bake_s").copied().unwrap_or(f64::NAN),
        runs,
        extra,
    })
}

fn train(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    use crate::model::{PriorConfig, bench_train};
    let t = bench_train(&PriorConfig::small(), 32, 120, args.runs);
    Ok(BenchResult {
        name: "train".into(),
        median_s: t.fast_step_s,
        runs: args.runs.max(1),
        extra: BTreeMap::from([
            ("burn_step_s".into(), t.burn_step_s),
            ("fast_step_s".into(), t.fast_step_s),
            ("speedup".into(), t.burn_step_s / t.fast_step_s),
            ("burn_loss".into(), f64::from(t.losses.0)),
            ("fast_loss".into(), f64::from(t.losses.1)),
        ]),
    })
}

fn dno(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    use crate::dno::{DnoParams, bench::bench_dno, default_prior};
    let prior = default_prior()?;
    let full = DnoParams::default();
    // `runs` short windows for the step median, then one full window.
    let short = DnoParams {
        steps: 10 * args.runs.max(1),
        warmup: 1,
        ..full.clone()
    };
    let step = bench_dno(&prior, &short)?;
    let window = bench_dno(&prior, &full)?;
    Ok(BenchResult {
        name: "dno".into(),
        median_s: window.window_s,
        runs: 1,
        extra: BTreeMap::from([
            ("dno_step_small_s".into(), step.step_s),
            ("window_s".into(), window.window_s),
            ("window_step_median_s".into(), window.step_s),
            ("window_steps".into(), window.steps as f64),
        ]),
    })
}

fn grasp(args: &BenchArgs) -> anyhow::Result<BenchResult> {
    use crate::grasp::batch::BatchConfig;
    use crate::grasp::bench::{Setup, quality, right_hand};
    let setup = Setup::boxed(8)?;
    let hand = right_hand()?;
    let batch = BatchConfig {
        frames: 8,
        ..BatchConfig::default()
    };
    let n = batch.frames * batch.perturbations;
    let steps = 6000;
    let mut last = None;
    let times = time_runs(args.runs, || {
        last = Some(setup.run(&hand, steps, &batch, 1)?);
        Ok(())
    })?;
    let g = last.context("no run")?;
    let q = quality(&g, &hand, &setup.sdf)?;
    let med = median(&times);
    Ok(BenchResult {
        name: "grasp".into(),
        median_s: med,
        runs: times.len(),
        extra: BTreeMap::from([
            ("candidates".into(), n as f64),
            ("steps".into(), steps as f64),
            ("threads".into(), rayon::current_num_threads() as f64),
            (
                "us_per_candidate_step".into(),
                med / (n * steps) as f64 * 1e6,
            ),
            ("contact_distance_m".into(), q.contact_distance as f64),
            ("penetration_m".into(), q.penetration as f64),
            ("fc".into(), q.fc as f64),
            ("inside_cylinder".into(), q.inside_cylinder as f64),
            ("drift_m".into(), q.drift as f64),
        ]),
    })
}

fn grasp_quality(_: &BenchArgs) -> anyhow::Result<BenchResult> {
    use crate::grasp::GraspInit;
    use crate::grasp::batch::{BatchConfig, InitAt};
    use crate::grasp::bench::{Setup, quality, right_hand};
    let hand = right_hand()?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut extra = BTreeMap::new();
    let t = Instant::now();
    for (name, setup) in [("box", Setup::boxed(8)?), ("stool", Setup::stool(root, 8)?)] {
        for (init, at, label) in [
            (GraspInit::Cylinder, InitAt::Upper, "cylinder"),
            (GraspInit::Cylinder, InitAt::Wrist, "cylinder_at_wrist"),
            (GraspInit::Random, InitAt::Upper, "random"),
        ] {
            let batch = BatchConfig {
                frames: 8,
                init,
                init_at: at,
                ..BatchConfig::default()
            };
            let g = setup.run(&hand, 6000, &batch, 1)?;
            let q = quality(&g, &hand, &setup.sdf)?;
            for (k, v) in [
                ("contact_distance_m", q.contact_distance),
                ("penetration_m", q.penetration),
                ("fc", q.fc),
                ("inside_cylinder", q.inside_cylinder),
                ("drift_m", q.drift),
                ("total", g.energy.total),
            ] {
                extra.insert(format!("{name}_{label}_{k}"), v as f64);
            }
        }
    }
    Ok(BenchResult {
        name: "grasp-quality".into(),
        median_s: t.elapsed().as_secs_f64(),
        runs: 1,
        extra,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn median_of_odd_and_even_samples() {
        assert_eq!(super::median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(super::median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(super::median(&[]).is_nan());
    }
}
