//! Stage 1 as a pipeline on the bundled demo scene: contacts → sdf → grasp (both inits) →
//! hands → hand-metrics, with tiny optimisation settings; asserts which steps re-run after an
//! edit and what the outputs hold.

use std::path::PathBuf;

use mochi::config::PipelineConfig;
use mochi::graph::{self, RunOptions};

const PIPELINE: &str = r#"
[pipeline]
name = "stage1"
seed = 5

[files]
scene = "SCENE"

[steps.load]
inputs = { scene = "files.scene" }

[steps.contacts]
inputs = { scene = "load" }

[steps.object-mesh]
inputs = { scene = "load" }

[steps.sdf]
inputs = { object = "object-mesh" }
params = { grid = { voxel = 0.01 } }

[steps.grasp]
inputs = { scene = "load", contacts = "contacts", sdf = "sdf" }
params = { frames = 2, perturbations = 2, steps = 60, samples = 300 }

[steps.grasp-random]
step = "grasp"
inputs = { scene = "load", contacts = "contacts", sdf = "sdf" }
params = { frames = 2, perturbations = 2, steps = 60, samples = 300, init = "random" }

[steps.hands]
inputs = { scene = "load", contacts = "contacts", grasps = "grasp", sdf = "sdf" }

[steps.hand-metrics]
inputs = { scene = "load", grasps = ["grasp", "grasp-random"] }
params = { samples = 300 }

[outputs]
grasp = "grasps"
hands = "hands"
hand-metrics = "hand-metrics"
"#;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The nodes that ran, sorted.
fn sorted_ran(r: &graph::RunReport) -> Vec<&str> {
    let mut ran = r.log.ran();
    ran.sort();
    ran
}

/// The hand-model node and every step that reads its hands (sorted).
const READERS_OF_THE_HAND: [&str; 5] = [
    "grasp",
    "grasp-random",
    "hand-metrics",
    "hand-model",
    "hands",
];

#[test]
fn stage1_pipeline_runs_caches_and_reruns_only_what_an_edit_touches() {
    let dir = tempfile::tempdir().unwrap();
    let demo = root().join("assets/demo");
    let text = PIPELINE.replace("SCENE", &demo.join("scene.toml").display().to_string());
    let pipe = dir.path().join("pipe.toml");
    std::fs::write(&pipe, &text).unwrap();
    let opts = RunOptions::new(dir.path().join("cache"), dir.path().join("out"));
    let registry = mochi::steps::registry();
    let run = || {
        let cfg = PipelineConfig::load(&pipe).unwrap();
        let plan = graph::plan(cfg, &registry).unwrap();
        graph::run(&plan, &opts).unwrap()
    };
    let all = [
        "load",
        "contacts",
        "object-mesh",
        "sdf",
        "grasp",
        "grasp-random",
        "hands",
        "hand-metrics",
    ];
    let r = run();
    let mut first = r.log.ran();
    first.sort();
    let mut expect = all.to_vec();
    expect.sort();
    assert_eq!(first, expect);

    // Outputs: every demo hand in contact has a grasp, the hands cover every frame, the table
    // has one row per grasp input with a finite coverage.
    let grasps: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/grasps/grasps.json")).unwrap(),
    )
    .unwrap();
    let n = grasps["grasps"].as_array().unwrap().len();
    assert!(n >= 2, "{n} grasps");
    let hands: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/hands/hands.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(hands.as_array().unwrap().len(), 2);
    let (shape, joints) =
        mochi::io::npy::read_npy_f32(&dir.path().join("out/hands/joints52_0.npy")).unwrap();
    assert_eq!(&shape[1..], &[52, 3]);
    assert!(joints.iter().all(|v| v.is_finite()));
    let table: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/hand-metrics/hand_metrics.json")).unwrap(),
    )
    .unwrap();
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        let cc = row["values"][0].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&cc), "cc {cc}");
        assert_eq!(row["values"][6].as_f64().unwrap() as usize, n);
    }

    // A second run hits everything; a weight change re-runs the cylinder grasp and what reads it.
    assert!(run().log.ran().is_empty());
    std::fs::write(
        &pipe,
        text.replacen(
            "params = { frames = 2, perturbations = 2, steps = 60, samples = 300 }",
            "params = { frames = 2, perturbations = 2, steps = 60, samples = 300, lambda-reg = 50.0 }",
            1,
        ),
    )
    .unwrap();
    let r = run();
    assert_eq!(sorted_ran(&r), ["grasp", "hand-metrics", "hands"]);
    assert!(r.log.hits().contains(&"grasp-random"));

    // Per-grasp rows: only the table re-runs; each pooled row is followed by its grasps, whose
    // figures it pools (drift: their mean; deepest penetration: their maximum).
    let text = std::fs::read_to_string(&pipe).unwrap();
    std::fs::write(
        &pipe,
        text.replacen(
            "params = { samples = 300 }",
            "params = { samples = 300, per-grasp = true }",
            1,
        ),
    )
    .unwrap();
    assert_eq!(run().log.ran(), ["hand-metrics"]);
    let table: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/hand-metrics/hand_metrics.json")).unwrap(),
    )
    .unwrap();
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2 * (1 + n));
    for block in rows.chunks(1 + n) {
        assert_eq!(block[0]["label"]["grasp"], "all");
        let value = |r: &serde_json::Value, c: usize| r["values"][c].as_f64().unwrap_or(0.0);
        let grasps = &block[1..];
        assert!(grasps.iter().all(|r| {
            let g = r["label"]["grasp"].as_str().unwrap();
            g.starts_with('p') && (g.contains("left") || g.contains("right"))
        }));
        let mean_drift = grasps.iter().map(|r| value(r, 5)).sum::<f64>() / n as f64;
        assert!((value(&block[0], 5) - mean_drift).abs() < 1e-3);
        let deepest = grasps.iter().map(|r| value(r, 2)).fold(0.0, f64::max);
        assert!((value(&block[0], 2) - deepest).abs() < 1e-3);
    }
}

#[test]
fn a_user_hand_model_feeds_every_stage1_step_and_an_edit_reruns_only_them() {
    let dir = tempfile::tempdir().unwrap();
    let demo = root().join("assets/demo");
    // The user's model: here a copy of the built-in asset in mochi's JSON format.
    let model = dir.path().join("my_hand.json");
    let builtin = std::fs::read_to_string(root().join("assets/hand/right_hand.json")).unwrap();
    std::fs::write(&model, &builtin).unwrap();
    let base = PIPELINE.replace("SCENE", &demo.join("scene.toml").display().to_string());
    let with_hand = base
        .replace(
            "[files]\n",
            &format!("[files]\nmodel = \"{}\"\n", model.display()),
        )
        .replace(
            "[steps.grasp]\ninputs = { scene = \"load\", contacts = \"contacts\", sdf = \"sdf\" }",
            "[steps.hand-model]\ninputs = { model = \"files.model\" }\n\n[steps.grasp]\ninputs = { scene = \"load\", contacts = \"contacts\", sdf = \"sdf\", hand = \"hand-model\" }",
        )
        .replace(
            "sdf = \"sdf\" }\nparams = { frames = 2, perturbations = 2, steps = 60, samples = 300, init",
            "sdf = \"sdf\", hand = \"hand-model\" }\nparams = { frames = 2, perturbations = 2, steps = 60, samples = 300, init",
        )
        .replace(
            "grasps = \"grasp\", sdf = \"sdf\" }",
            "grasps = \"grasp\", sdf = \"sdf\", hand = \"hand-model\" }",
        )
        .replace(
            "grasps = [\"grasp\", \"grasp-random\"] }",
            "grasps = [\"grasp\", \"grasp-random\"], hand = \"hand-model\" }",
        );
    assert_eq!(with_hand.matches("hand = \"hand-model\"").count(), 4);
    let registry = mochi::steps::registry();
    let try_run = |text: &str, name: &str| {
        let pipe = dir.path().join(format!("{name}.toml"));
        std::fs::write(&pipe, text).unwrap();
        let opts = RunOptions::new(dir.path().join("cache"), dir.path().join(name));
        let cfg = PipelineConfig::load(&pipe).unwrap();
        let plan = graph::plan(cfg, &registry).unwrap();
        graph::run(&plan, &opts)
    };
    let run = |text: &str, name: &str| try_run(text, name).unwrap();
    let plain = run(&base, "plain");
    assert!(plain.log.ran().contains(&"grasp"));
    let r = run(&with_hand, "user");
    assert_eq!(sorted_ran(&r), READERS_OF_THE_HAND);
    // The same hand gives the same grasps as the built-in default.
    let grasps = |name: &str| {
        std::fs::read_to_string(dir.path().join(name).join("grasps/grasps.json")).unwrap()
    };
    assert_eq!(grasps("plain"), grasps("user"));
    // Editing the model file re-runs the hand model and the three steps that read it.
    std::fs::write(
        &model,
        builtin.replacen("\"source\":\"", "\"source\":\"edited copy of ", 1),
    )
    .unwrap();
    assert_ne!(std::fs::read_to_string(&model).unwrap(), builtin);
    let r = run(&with_hand, "user");
    assert_eq!(sorted_ran(&r), READERS_OF_THE_HAND);
    // A format the file is not is a clear error naming the node.
    let bad = with_hand.replace(
        "[steps.hand-model]\ninputs = { model = \"files.model\" }",
        "[steps.hand-model]\ninputs = { model = \"files.model\" }\nparams = { format = \"mano\" }",
    );
    let e = format!("{:#}", try_run(&bad, "bad").unwrap_err());
    assert!(e.contains("hand-model") && e.contains("v_template"), "{e}");
}
