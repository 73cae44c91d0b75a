//! Stage 2 as a pipeline on the demo's composed, noisy two-person scene with tiny settings
//! (2-step DDIM chain, a few DNO steps, tiny grasp batches): the chained `dno` nodes, `bodies`,
//! `assemble` and the hand metrics; which nodes re-run after an edit; what the outputs hold.

use std::path::PathBuf;

use mochi::config::PipelineConfig;
use mochi::graph::{self, RunOptions};

const PIPELINE: &str = r#"
[pipeline]
name = "stage2"
seed = 3

[files]
clip-a = "ASSETS/cmu/train-walking_extra-walking_18.npy"
clip-b = "ASSETS/cmu/train-walking_extra-walking_31.npy"
mesh = "ASSETS/objects/box_medium.ply"

[steps.compose]
inputs = { clip-a = "files.clip-a", clip-b = "files.clip-b", mesh = "files.mesh" }
params = { layout = "side-by-side" }

[steps.noise]
inputs = { truth = "compose" }

[steps.contacts]
inputs = { scene = "noise" }

[steps.object-mesh]
inputs = { scene = "noise" }

[steps.sdf]
inputs = { object = "object-mesh" }
params = { grid = { voxel = 0.016, refine = 2 } }

[steps.grasp]
inputs = { scene = "noise", contacts = "contacts", sdf = "sdf" }
params = { frames = 2, perturbations = 2, steps = 40, samples = 300, polish = 1, refine = { steps = 5 } }

[steps.dno-a]
step = "dno"
inputs = { scene = "noise", contacts = "contacts", grasps = "grasp" }
params = { person = 0, steps = 3, warmup = 1, ddim-steps = 2 }

[steps.dno-b]
step = "dno"
inputs = { scene = "noise", contacts = "contacts", grasps = "grasp", previous = "dno-a" }
params = { person = 1, steps = 3, warmup = 1, ddim-steps = 2 }

[steps.mochi]
step = "bodies"
inputs = { scene = "noise", refined = "dno-b" }

[steps.assemble]
inputs = { bodies = "mochi", contacts = "contacts", grasps = "grasp", sdf = "sdf" }

[steps.hand-metrics]
inputs = { scene = "noise", grasps = ["grasp"], assembled = ["assemble"] }
params = { samples = 300 }

[steps.evaluate]
inputs = { truth = "compose", methods = ["noise", "mochi"] }

[outputs]
dno-a = "dno-a"
dno-b = "dno-b"
mochi = "bodies"
assemble = "mochi"
hand-metrics = "hand-metrics"
evaluate = "metrics"
"#;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sorted(mut v: Vec<&str>) -> Vec<&str> {
    v.sort();
    v
}

fn json(path: PathBuf) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

#[test]
fn stage2_pipeline_runs_and_reruns_exactly_what_an_edit_touches() {
    let dir = tempfile::tempdir().unwrap();
    let text = PIPELINE.replace("ASSETS", &root().join("assets").display().to_string());
    let pipe = dir.path().join("pipe.toml");
    std::fs::write(&pipe, &text).unwrap();
    let out = dir.path().join("out");
    let opts = RunOptions::new(dir.path().join("cache"), out.clone());
    let registry = mochi::steps::registry();
    let run = || {
        let cfg = PipelineConfig::load(&pipe).unwrap();
        let plan = graph::plan(cfg, &registry).unwrap();
        graph::run(&plan, &opts).unwrap()
    };
    let r = run();
    assert_eq!(r.log.ran().len(), 12, "{:?}", r.log.ran());

    // Outputs: a refined body per person, per-step loss records, the 52-joint scene with hands,
    // one miss row per contact frame and hand, and one hand-metrics row per source.
    let (shape, joints) = mochi::io::npy::read_npy_f32(&out.join("dno-b/joints.npy")).unwrap();
    assert_eq!(&shape[1..], &[22, 3]);
    assert!(joints.iter().all(|v| v.is_finite()));
    let loss = std::fs::read_to_string(out.join("dno-a/loss.csv")).unwrap();
    assert_eq!(loss.lines().count(), 1 + 3 + 1, "{loss}");
    assert!(out.join("dno-a/loss.png").exists());
    let scene = std::fs::read_to_string(out.join("mochi/scene.toml")).unwrap();
    assert!(scene.contains("[[person]]"), "{scene}");
    let (shape, _) = mochi::io::npy::read_npy_f32(&out.join("mochi/scene_a_joints.npy")).unwrap();
    assert_eq!(&shape[1..], &[52, 3]);
    let (shape, hands) = mochi::io::npy::read_npy_f32(&out.join("mochi/hands_0.npy")).unwrap();
    assert_eq!(&shape[1..], &[2, 51]);
    assert!(hands.iter().all(|v| v.is_finite()));
    assert!(out.join("mochi/scene.glb").exists());
    let misses = std::fs::read_to_string(out.join("mochi/misses.csv")).unwrap();
    assert!(misses.lines().count() > 1, "{misses}");
    let table = json(out.join("hand-metrics/hand_metrics.json"));
    let methods: Vec<&str> = table["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["label"]["method"].as_str().unwrap())
        .collect();
    assert_eq!(methods, ["grasp", "assemble"]);
    let metrics = std::fs::read_to_string(out.join("metrics/evaluation.md")).unwrap();
    assert!(metrics.contains("| mochi |"), "{metrics}");

    // A second run hits everything.
    assert!(run().log.ran().is_empty());

    // A weight of the second person re-runs its node and what reads it, not the first person.
    std::fs::write(
        &pipe,
        text.replace(
            "params = { person = 1, steps = 3, warmup = 1, ddim-steps = 2 }",
            "params = { person = 1, steps = 3, warmup = 1, ddim-steps = 2, em = { weight = 1e-4 } }",
        ),
    )
    .unwrap();
    let after_b = ["assemble", "dno-b", "evaluate", "hand-metrics", "mochi"];
    assert_eq!(sorted(run().log.ran()), after_b);

    // A weight of the first person re-runs both persons (b sees a's refined motion).
    let text_b = std::fs::read_to_string(&pipe).unwrap();
    std::fs::write(
        &pipe,
        text_b.replace(
            "params = { person = 0, steps = 3, warmup = 1, ddim-steps = 2 }",
            "params = { person = 0, steps = 3, warmup = 1, ddim-steps = 2, contact = { weight = 2.0 } }",
        ),
    )
    .unwrap();
    let mut after_a = after_b.to_vec();
    after_a.push("dno-a");
    assert_eq!(sorted(run().log.ran()), sorted(after_a));
}
