//! The `mochi` binary on the bundled demo: cached re-runs, concurrent runs, thread counts,
//! `--explain`, the cache commands and exit codes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mochi(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mochi"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A copy of the demo pipeline in a temp dir pointing at the bundled scene.
fn demo_pipeline(dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join("pipelines/demo-stage0.toml")).unwrap();
    let scene = root().join("assets/demo/scene.toml");
    let text = text.replace("../assets/demo/scene.toml", &scene.to_string_lossy());
    let p = dir.join("demo.toml");
    std::fs::write(&p, edit(text)).unwrap();
    p
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(o: Output) -> String {
    assert!(
        o.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        stdout(&o),
        String::from_utf8_lossy(&o.stderr)
    );
    stdout(&o)
}

/// Every file under `dir` with the digest of its bytes, sorted.
fn tree(dir: &Path) -> Vec<(PathBuf, mochi::cache::Digest)> {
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
                    mochi::cache::Digest::of(&std::fs::read(&p).unwrap()),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn demo_runs_then_is_fully_cached() {
    let tmp = tempfile::tempdir().unwrap();
    let p = demo_pipeline(tmp.path(), |s| s);
    let args = [
        "run",
        p.to_str().unwrap(),
        "--cache",
        "c",
        "--out",
        "o",
        "--explain",
    ];
    let first = ok(mochi(&args, tmp.path()));
    assert!(first.contains("3 nodes, 3 ran, 0 cached"), "{first}");
    let second = ok(mochi(&args, tmp.path()));
    assert!(second.contains("3 nodes, 0 ran, 3 cached"), "{second}");
    let md = std::fs::read_to_string(tmp.path().join("o/metrics/metrics.md")).unwrap();
    assert!(md.contains("preprocess"), "{md}");
    let repaired = std::fs::read_to_string(tmp.path().join("o/clean/repaired.json")).unwrap();
    assert!(
        repaired.contains("40"),
        "the demo's spike frame is repaired: {repaired}"
    );
    assert!(tmp.path().join("o/clean/scene.toml").is_file());
}

#[test]
fn explain_names_the_changed_param_and_only_dependants_rerun() {
    let tmp = tempfile::tempdir().unwrap();
    let p = demo_pipeline(tmp.path(), |s| s);
    let args = [
        "run",
        p.to_str().unwrap(),
        "--cache",
        "c",
        "--out",
        "o",
        "--explain",
    ];
    ok(mochi(&args, tmp.path()));
    // A threshold that repairs the same frames: `preprocess` re-runs, its output bytes are
    // unchanged, so `metrics` stays cached (early cutoff).
    demo_pipeline(tmp.path(), |s| {
        s.replace("threshold = 6.0", "threshold = 5.0")
    });
    let out = ok(mochi(&args, tmp.path()));
    assert!(out.contains("cached  load"), "{out}");
    assert!(
        out.contains("ran  preprocess: param `threshold` 6.0 → 5.0"),
        "{out}"
    );
    assert!(out.contains("cached  metrics"), "{out}");
    // A threshold that repairs nothing changes the output: `metrics` re-runs.
    demo_pipeline(tmp.path(), |s| {
        s.replace("threshold = 6.0", "threshold = 1000.0")
    });
    let out = ok(mochi(&args, tmp.path()));
    assert!(
        out.contains("ran  preprocess: param `threshold` 5.0 → 1000.0"),
        "{out}"
    );
    assert!(
        out.contains("ran  metrics: upstream output `scenes` changed"),
        "{out}"
    );
}

#[test]
fn concurrent_runs_and_thread_counts_give_identical_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let p = demo_pipeline(tmp.path(), |s| s);
    let ps = p.to_str().unwrap();
    // Two processes at once on one fresh cache.
    let spawned: Vec<_> = (0..2)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_mochi"))
                .args(["run", ps, "--cache", "shared2", "--out", &format!("p{k}")])
                .current_dir(tmp.path())
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for c in spawned {
        ok(c.wait_with_output().unwrap());
    }
    assert_eq!(tree(&tmp.path().join("p0")), tree(&tmp.path().join("p1")));
    ok(mochi(
        &["run", ps, "--cache", "cj1", "--out", "j1", "--jobs", "1"],
        tmp.path(),
    ));
    ok(mochi(
        &["run", ps, "--cache", "cj2", "--out", "j2", "--jobs", "2"],
        tmp.path(),
    ));
    assert_eq!(tree(&tmp.path().join("j1")), tree(&tmp.path().join("j2")));
    assert_eq!(tree(&tmp.path().join("j1")), tree(&tmp.path().join("p0")));
    let verify = ok(mochi(
        &["cache", "verify", "--cache", "shared2"],
        tmp.path(),
    ));
    assert!(verify.contains("3 entries, 0 corrupt"), "{verify}");
}

#[test]
fn cache_verify_reports_corruption_and_gc_removes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let p = demo_pipeline(tmp.path(), |s| s);
    ok(mochi(
        &["run", p.to_str().unwrap(), "--cache", "c", "--out", "o"],
        tmp.path(),
    ));
    let store = mochi::cache::Store::new(tmp.path().join("c"));
    let (_, dir) = store.entries().unwrap().into_iter().next().unwrap();
    std::fs::write(dir.join("output.bin"), b"garbage").unwrap();
    let v = mochi(&["cache", "verify", "--cache", "c"], tmp.path());
    assert!(!v.status.success());
    assert!(stdout(&v).contains("1 corrupt"), "{}", stdout(&v));
    let stats = ok(mochi(&["cache", "stats", "--cache", "c"], tmp.path()));
    assert!(stats.contains("total"), "{stats}");
    let gc = ok(mochi(&["cache", "gc", "--cache", "c"], tmp.path()));
    assert!(gc.contains("removed 1"), "{gc}");
    assert!(
        ok(mochi(&["cache", "verify", "--cache", "c"], tmp.path()))
            .contains("2 entries, 0 corrupt")
    );
}

#[test]
fn bad_input_exits_2_and_names_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[pipeline]\nname = \"x\"\n[steps.load]\nparams = { fsp = 3 }\n",
    )
    .unwrap();
    let o = mochi(&["run", bad.to_str().unwrap()], tmp.path());
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml"), "{err}");

    // A scene whose joints file is broken: a data error, exit 2, naming the file.
    let scene_dir = tmp.path().join("scene");
    std::fs::create_dir_all(&scene_dir).unwrap();
    for e in std::fs::read_dir(root().join("assets/demo")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), scene_dir.join(e.file_name())).unwrap();
    }
    let joints = std::fs::read_dir(&scene_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with("_joints.npy"))
        .unwrap();
    std::fs::write(&joints, b"not an npy file").unwrap();
    let p = tmp.path().join("p.toml");
    std::fs::write(
        &p,
        format!(
            "[pipeline]\nname = \"x\"\n[files]\nscene = \"{}\"\n[steps.load]\ninputs = {{ scene = \"files.scene\" }}\n",
            scene_dir.join("scene.toml").display()
        ),
    )
    .unwrap();
    let o = mochi(&["run", p.to_str().unwrap(), "--cache", "c"], tmp.path());
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("_joints.npy"), "{err}");
    // The cause is said once, not once per error layer ("x: x: x").
    let line = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or_default();
    let cause = line.rsplit(": ").next().unwrap_or_default();
    assert_eq!(line.matches(cause).count(), 1, "{line}");
}

#[test]
fn bench_prints_json_with_median() {
    let tmp = tempfile::tempdir().unwrap();
    let p = demo_pipeline(tmp.path(), |s| s);
    let out = ok(mochi(
        &[
            "bench",
            "cached-run",
            "--json",
            "--runs",
            "2",
            "--pipeline",
            p.to_str().unwrap(),
        ],
        tmp.path(),
    ));
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["name"], "cached-run");
    assert_eq!(v["runs"], 2);
    assert!(v["median_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn compose_plot_and_glb_commands_write_their_files() {
    let tmp = tempfile::tempdir().unwrap();
    let clip = root().join("assets/cmu/train-walking_extra-walking_18.npy");
    let mesh = root().join("assets/objects/box_medium.ply");
    ok(mochi(
        &[
            "compose",
            "--clip-a",
            clip.to_str().unwrap(),
            "--mesh",
            mesh.to_str().unwrap(),
            "--layout",
            "front-back",
            "--out",
            "fb",
        ],
        tmp.path(),
    ));
    let contact = std::fs::read_to_string(tmp.path().join("fb/contact.json")).unwrap();
    assert!(contact.contains("\"contact\""), "{contact}");
    ok(mochi(
        &["plot", "fb/scene.toml", "--out", "s.png", "--frames", "3"],
        tmp.path(),
    ));
    let png = std::fs::read(tmp.path().join("s.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    ok(mochi(
        &["glb", "fb/scene.toml", "--out", "s.glb"],
        tmp.path(),
    ));
    let glb = std::fs::read(tmp.path().join("s.glb")).unwrap();
    assert_eq!(&glb[..4], b"glTF");
    let bad = mochi(
        &[
            "compose",
            "--clip-a",
            clip.to_str().unwrap(),
            "--mesh",
            mesh.to_str().unwrap(),
            "--layout",
            "sideways",
        ],
        tmp.path(),
    );
    assert_eq!(bad.status.code(), Some(2));
}

/// The benchmark pipeline with its heavy parts made small: a coarse SDF, tiny grasp batches and
/// two DNO steps through a 2-step chain (the figures are meaningless; the wiring is real).
fn small_benchmark(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("pipelines/benchmark.toml")).unwrap();
    let assets = root().join("assets");
    let text = text
        .replace("\"../assets", &format!("\"{}", assets.display()))
        .replace("steps = 500", "steps = 2, warmup = 1, ddim-steps = 2")
        .replace(
            "inputs = { object = \"object-mesh\" }",
            "inputs = { object = \"object-mesh\" }\nparams = { grid = { voxel = 0.016, refine = 2 } }",
        )
        .replace(
            "inputs = { scene = \"noise\", contacts = \"contacts\", sdf = \"sdf\" }",
            "inputs = { scene = \"noise\", contacts = \"contacts\", sdf = \"sdf\" }\n\
             params = { frames = 2, perturbations = 2, steps = 20, polish = 1, refine = { steps = 5 } }",
        );
    let p = dir.join("benchmark.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn benchmark_pipeline_runs_and_is_then_cached() {
    let tmp = tempfile::tempdir().unwrap();
    let p = small_benchmark(tmp.path());
    let args = ["run", p.to_str().unwrap(), "--cache", "c", "--out", "o"];
    let first = ok(mochi(&args, tmp.path()));
    // Two pairs of nodes share their keys (equal objects of two scenes): one of each runs.
    assert!(first.contains("98 nodes, 96 ran, 2 cached"), "{first}");
    let second = ok(mochi(&args, tmp.path()));
    assert!(second.contains("0 ran, 98 cached"), "{second}");
    let table = std::fs::read_to_string(tmp.path().join("o/table/table.md")).unwrap();
    // 6 scenes × (ground truth, noisy, two baselines, mochi).
    assert_eq!(
        table.lines().filter(|l| l.starts_with("| layout=")).count(),
        30,
        "{table}"
    );
    assert!(table.contains("| mochi |"), "{table}");
    let hands = std::fs::read_to_string(tmp.path().join("o/hand-table/table.md")).unwrap();
    assert!(hands.contains("| assemble |"), "{hands}");
}

#[test]
fn force_naming_no_step_is_bad_input_and_absurd_jobs_are_capped() {
    let tmp = tempfile::tempdir().unwrap();
    let p = demo_pipeline(tmp.path(), |s| s);
    let o = mochi(
        &[
            "run",
            p.to_str().unwrap(),
            "--cache",
            "c",
            "--force",
            "no-such-step",
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no-such-step"), "{err}");
    // 100 000 workers asked for: capped (with a warning), and the run completes.
    let o = mochi(
        &[
            "run",
            p.to_str().unwrap(),
            "--cache",
            "c",
            "--jobs",
            "100000",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn cache_commands_refuse_a_missing_folder_or_a_file() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("f"), b"x").unwrap();
    for cmd in ["stats", "verify", "gc"] {
        for (path, says) in [("missing", "does not exist"), ("f", "is a file")] {
            let o = mochi(&["cache", cmd, "--cache", path], tmp.path());
            assert!(!o.status.success(), "cache {cmd} --cache {path}");
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(err.contains(says) && err.contains(path), "{err}");
        }
    }
}

#[test]
fn an_output_folder_of_dot_writes_into_a_fresh_out_dir() {
    let tmp = tempfile::tempdir().unwrap();
    let p = demo_pipeline(tmp.path(), |s| {
        s.replace("preprocess = \"clean\"", "preprocess = \".\"")
    });
    assert!(
        std::fs::read_to_string(&p)
            .unwrap()
            .contains("preprocess = \".\"")
    );
    let out = ok(mochi(
        &[
            "run",
            p.to_str().unwrap(),
            "--cache",
            "c",
            "--out",
            "fresh/out",
        ],
        tmp.path(),
    ));
    assert!(out.contains("files in"), "{out}");
    assert!(tmp.path().join("fresh/out/scene.toml").is_file());
}
