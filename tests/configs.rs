//! Every pipeline in `pipelines/` loads and plans. (Model configs in `configs/` join this test
//! when the first one lands.)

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
        let plan = mochi::cli::load_plan(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(!plan.nodes.is_empty(), "{}", f.display());
    }
}
