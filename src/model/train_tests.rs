use super::*;
use crate::model::dataset::{DatasetParams, build_dataset};
use crate::model::prior::PriorConfig;
use burn::tensor::Device;

/// The committed CMU fixtures as 8-frame windows for the tiny model.
fn tiny_data() -> Dataset {
    let list = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cmu/clips.toml");
    let params = DatasetParams {
        window: 8,
        stride: 8,
        length_step: 8,
        min_window: 8,
        mirror: true,
        held_out: 0.0,
    };
    build_dataset(&list, &params).unwrap()
}

fn tiny_config(steps: usize) -> TrainConfig {
    TrainConfig {
        model: PriorConfig::tiny(),
        source: PathBuf::from("assets/cmu/clips.toml"),
        dataset: DatasetParams::default(),
        train: TrainParams {
            batch: 3,
            lr: 1e-3,
            warmup: 2,
            steps,
            checkpoint_every: 100,
            seed: 11,
            ..TrainParams::default()
        },
    }
}

fn options(out: &Path, resume: bool, stop_at: Option<usize>) -> TrainOptions {
    TrainOptions {
        out: out.to_path_buf(),
        resume,
        stop_at,
        progress: false,
    }
}

fn bytes(path: PathBuf) -> Vec<u8> {
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn losses(out: &Path) -> Vec<String> {
    std::fs::read_to_string(out.join("loss.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(","))
        .collect()
}

#[test]
fn resume_continues_bit_identically_and_runs_are_deterministic() {
    for backend in ["flex", "fast"] {
        resume_is_bit_identical(backend);
    }
}

fn resume_is_bit_identical(backend: &str) {
    let data = tiny_data();
    let mut config = tiny_config(4);
    config.train.backend = backend.into();
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("c"),
    );
    let full = train(&config, &data, &options(&a, false, None)).unwrap();
    assert_eq!(full.steps, 4);
    // 2 steps, then resume to 4.
    let half = train(&config, &data, &options(&b, false, Some(2))).unwrap();
    assert_eq!(half.steps, 2);
    assert_ne!(
        bytes(a.join("checkpoint/model.mpw")),
        bytes(b.join("checkpoint/model.mpw"))
    );
    let resumed = train(&config, &data, &options(&b, true, None)).unwrap();
    assert_eq!(resumed.steps, 4);
    for f in ["checkpoint/model.mpw", "checkpoint/ema.mpw", "prior.mpw"] {
        assert_eq!(bytes(a.join(f)), bytes(b.join(f)), "{f}");
    }
    assert_eq!(losses(&a), losses(&b));
    assert_eq!(losses(&a).len(), 4);
    // The same seed again: the same bytes.
    train(&config, &data, &options(&c, false, None)).unwrap();
    assert_eq!(bytes(a.join("prior.mpw")), bytes(c.join("prior.mpw")));
    // The released weights load and carry the config.
    let (loaded, _) = weights::load(&a.join("prior.mpw"), &Device::flex()).unwrap();
    assert_eq!(loaded, PriorConfig::tiny());
}

#[test]
fn resume_refuses_another_data_set() {
    let data = tiny_data();
    let config = tiny_config(2);
    let dir = tempfile::tempdir().unwrap();
    train(&config, &data, &options(dir.path(), false, Some(1))).unwrap();
    let mut other = data.clone();
    other.data_hash = "0".repeat(64);
    let err = train(&config, &other, &options(dir.path(), true, None))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cannot resume") && err.contains("data"),
        "{err}"
    );
}

#[test]
fn the_loss_falls_on_the_fixture_clips() {
    for backend in ["flex", "fast"] {
        loss_falls(backend);
    }
}

fn loss_falls(backend: &str) {
    let data = tiny_data();
    let mut config = tiny_config(60);
    config.train.backend = backend.into();
    config.train.batch = 8;
    config.train.lr = 3e-3;
    config.train.warmup = 5;
    let dir = tempfile::tempdir().unwrap();
    train(&config, &data, &options(dir.path(), false, None)).unwrap();
    let l: Vec<f64> = losses(dir.path())
        .iter()
        .map(|r| r.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    let first: f64 = l[..10].iter().sum::<f64>() / 10.0;
    let last: f64 = l[50..].iter().sum::<f64>() / 10.0;
    assert!(last < 0.8 * first, "{backend}: loss {first:.4} → {last:.4}");
}

#[test]
fn learning_rate_warms_up_then_decays_to_the_floor() {
    let p = TrainParams {
        lr: 1e-3,
        warmup: 10,
        steps: 110,
        lr_final: 0.1,
        ..TrainParams::default()
    };
    assert!((p.lr_at(0) - 1e-4).abs() < 1e-12);
    assert!((p.lr_at(9) - 1e-3).abs() < 1e-12);
    assert!((p.lr_at(10) - 1e-3).abs() < 1e-12);
    // Half-way through the cosine: the mean of peak and floor.
    assert!((p.lr_at(60) - 0.55e-3).abs() < 1e-12);
    assert!((p.lr_at(110) - 1e-4).abs() < 1e-12);
    assert!((p.lr_at(500) - 1e-4).abs() < 1e-12);
}

#[test]
fn batches_are_one_length_and_noised_by_the_schedule() {
    let data = tiny_data();
    let groups = length_groups(&data);
    let schedule = CosineSchedule::default();
    let (x0, xt, ts, len) = draw_batch(&data, &groups, &schedule, 4, 5, 7);
    assert_eq!(len, 8);
    assert_eq!(x0.len(), 4 * 8 * FEATURE_DIM);
    assert_eq!(ts.len(), 4);
    // Same (seed, step): the same batch; another step: another.
    assert_eq!(draw_batch(&data, &groups, &schedule, 4, 5, 7).1, xt);
    assert_ne!(draw_batch(&data, &groups, &schedule, 4, 5, 8).1, xt);
    // x_t − √ᾱ x₀ is noise of variance 1 − ᾱ per item (2104 values each).
    let n = 8 * FEATURE_DIM;
    for (i, &t) in ts.iter().enumerate() {
        let a = schedule.alpha_bar(Some(t));
        let var: f64 = (0..n)
            .map(|k| {
                let e = xt[i * n + k] as f64 - a.sqrt() * x0[i * n + k] as f64;
                e * e
            })
            .sum::<f64>()
            / n as f64;
        assert!((var / (1.0 - a) - 1.0).abs() < 0.15, "t {t}: {var}");
    }
}
