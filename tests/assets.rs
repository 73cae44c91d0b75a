//! The committed assets load and validate on a fresh clone (no open-data folder needed).

use std::path::Path;

#[test]
fn bundled_objects_are_canonical_and_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/objects");
    for name in ["stool", "table", "cracker_box", "sugar_box", "gelatin_box"] {
        let p = dir.join(format!("{name}.ply"));
        let m = mochi::io::mesh::read_mesh(&p, 1.0).unwrap();
        mochi::io::mesh::validate_mesh(&p, &m).unwrap();
        let (lo, hi) = m.bounds().unwrap();
        assert!(lo.y.abs() < 1e-6, "{name} rests on y = 0: {lo}");
        assert!(
            (lo.x + hi.x).abs() < 1e-5 && (lo.z + hi.z).abs() < 1e-5,
            "{name} centred"
        );
        assert!(hi.y > 0.02, "{name} is y-up with height {}", hi.y);
    }
}

#[test]
fn demo_scene_loads_with_its_glitches() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/demo/scene.toml");
    let s = mochi::io::read_scene(&p).unwrap();
    assert_eq!(s.persons.len(), 2);
    assert_eq!(s.fps, mochi::assets::DEMO_FPS);
    let t = mochi::assets::SPIKE_FRAME;
    let p = &s.object.poses;
    let bump = (p[t].translation - (p[t - 1].translation + p[t + 1].translation) * 0.5).length();
    assert!(bump > 0.05, "spike of {bump} m at frame {t}");
}

#[test]
fn committed_default_prior_and_its_stats_load_and_denoise() {
    use burn::tensor::{Device, Tensor, TensorData};
    let device = Device::flex();
    let (cfg, prior) = mochi::model::weights::default_prior(&device).expect("default prior");
    assert_eq!(
        (cfg.layers, cfg.d_model, cfg.heads, cfg.ff),
        (4, 256, 4, 1024)
    );
    let dir = mochi::model::weights::default_prior_path();
    let stats_path = dir.with_file_name("stats.json");
    let stats: mochi::features::Normalizer =
        serde_json::from_str(&std::fs::read_to_string(&stats_path).unwrap()).unwrap();
    stats.check().unwrap();
    // The model card names the data hash the weights were trained on.
    let card = std::fs::read_to_string(dir.with_file_name("README.md")).unwrap();
    let train: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.with_file_name("train.json")).unwrap())
            .unwrap();
    let hash = train["data_hash"].as_str().unwrap();
    assert!(
        card.contains(&hash[..16]),
        "the model card names the data hash"
    );
    let frames = 8;
    let x = Tensor::<3>::from_data(
        TensorData::new(
            (0..frames * 263)
                .map(|i| ((i as f32) * 0.37).sin())
                .collect::<Vec<f32>>(),
            [1, frames, 263],
        ),
        &device,
    );
    let out: Vec<f32> = prior
        .forward(x, &[500])
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert_eq!(out.len(), frames * 263);
    assert!(out.iter().all(|v| v.is_finite()));
}
