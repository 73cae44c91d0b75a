//! Every pipeline in `pipelines/` loads and plans; every config in `configs/` loads and
//! validates.

use std::path::Path;

fn toml_files(dir: &str) -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut v: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_pipeline_loads_and_plans() {
    let files = toml_files("pipelines");
    assert!(files.iter().any(|p| p.ends_with("demo.toml")));
    for f in files {
        let plan = mochi::steps::load_plan(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(!plan.nodes.is_empty(), "{}", f.display());
    }
}

#[test]
fn every_config_loads_and_validates() {
    use mochi::model::train_config::TrainConfig;
    let files = toml_files("configs");
    assert!(files.iter().any(|p| p.ends_with("prior-small.toml")));
    assert!(files.iter().any(|p| p.ends_with("prior-mdm.toml")));
    for f in &files {
        let cfg = TrainConfig::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(
            cfg.dataset.window <= cfg.model.max_frames,
            "{}",
            f.display()
        );
        // A fresh clone has only this tree: the data must lie inside the project, and be listed.
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .canonicalize()
            .unwrap();
        let source = cfg.source.canonicalize().unwrap_or_else(|e| {
            panic!("{}: data source {}: {e}", f.display(), cfg.source.display())
        });
        assert!(
            source.starts_with(&root),
            "{}: {}",
            f.display(),
            source.display()
        );
        let refs = mochi::model::clip_source::list_source(&source).unwrap();
        assert!(refs.len() >= 90, "{}: {} clips", f.display(), refs.len());
    }
    let small_path = files
        .iter()
        .find(|p| p.ends_with("prior-small.toml"))
        .unwrap();
    let small = TrainConfig::load(small_path).unwrap();
    assert_eq!(small.model, mochi::model::PriorConfig::small());
}

#[test]
fn bad_training_configs_name_the_file_and_key() {
    use mochi::model::train_config::TrainConfig;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    let cases = [
        ("[data]\nsource = \"x\"\n[train]\nbatchsize = 3\n", "train"),
        ("[data]\nsource = \"x\"\n[train]\nlr = -1.0\n", "train.lr"),
        (
            "[model]\npreset = \"huge\"\n[data]\nsource = \"x\"\n",
            "model.preset",
        ),
        (
            "[model]\nheads = 3\n[data]\nsource = \"x\"\n",
            "model.heads",
        ),
        (
            "[data]\nsource = \"x\"\n[dataset]\nwindow = 200\n",
            "dataset.window",
        ),
        (
            "[data]\nsource = \"x\"\n[train]\nbackend = \"cuda\"\n",
            "train.backend",
        ),
    ];
    for (text, key) in cases {
        std::fs::write(&path, text).unwrap();
        let err = TrainConfig::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("bad.toml") && err.contains(key),
            "{text}: {err}"
        );
    }
}
