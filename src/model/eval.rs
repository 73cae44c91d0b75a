//! Quality of a trained prior (`mochi prior eval`): unconditional DDIM samples of the prior and
//! of a randomly initialised model of the same config, against held-out CMU windows.
//!
//! Every motion is recovered to joints with [`recover_from_ric`] (canonical frame, floor y = 0)
//! from its denormalised features, at 20 fps. Columns:
//!
//! - **FS**: foot skate (OMOMO, [`foot_skate`]); **skate ratio** ([`skating_ratio`]);
//! - **jitter** (DNO, [`jitter`], m/s³);
//! - **bone std**: std over time of each bone's length (kinematic-chain bones), mean over bones
//!   and motions, cm — a rigid skeleton has 0, the data itself ≈ 0 (features from joints);
//! - **bone err**: mean over bones of |mean length − mean length in the training windows|, cm;
//! - **vel TV**: total-variation distance between the histograms of joint speeds (0.25 m/s bins
//!   up to 6 m/s plus an overflow bin) of the set and of the training windows, in `[0, 1]`;
//! - **round-trip MPJPE**: DDIM-invert a held-out window (same number of steps) and regenerate
//!   it; MPJPE in cm between the regenerated and the original joints (global, canonical frame).
//!   Not defined for the data row.
//!
//! The reference for bone err and vel TV is a deterministic subset (every k-th, at most 256) of
//! the training windows.

use burn::tensor::{Device, Tensor, TensorData};
use glam::Vec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::dataset::{Dataset, Split, Window};
use super::prior::{FEATURE_DIM, Prior};
use super::schedule::{CosineSchedule, ddim_invert, ddim_sample};
use crate::features::{Normalizer, recover_from_ric};
use crate::metrics::motion::{foot_skate, jitter, skating_ratio};
use crate::metrics::pose::mpjpe_cm;
use crate::metrics::table::Table;
use crate::scene::{NUM_BODY_JOINTS, Person};

/// The frame rate of everything here.
const FPS: f64 = 20.0;
/// Width of a speed-histogram bin, m/s.
const SPEED_BIN: f64 = 0.25;
/// Bins below the overflow bin.
const SPEED_BINS: usize = 24;

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Unconditional samples per model.
    pub samples: usize,
    /// Frames per sample (120 = 6 s).
    pub frames: usize,
    /// DDIM steps for sampling and inversion.
    pub ddim_steps: usize,
    /// Held-out windows for the round trip (the longest first).
    pub round_trips: usize,
    /// Seed of the sample noise (and of the random model: `seed + 1`).
    pub seed: u64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            samples: 8,
            frames: 120,
            ddim_steps: 50,
            round_trips: 8,
            seed: 0,
        }
    }
}

/// The table and the recovered motions (for a contact sheet).
pub struct EvalResult {
    /// One row per set (see the module docs).
    pub table: Table,
    /// The joint-speed histograms (fractions per 0.25 m/s bin, the last bin open-ended), one
    /// row per set: the training reference, the prior's samples, the held-out windows, the
    /// random model's samples.
    pub histograms: Table,
    /// The prior's samples as joints `(frames, 22, 3)`.
    pub samples: Vec<Person>,
    /// The held-out windows as joints.
    pub held_out: Vec<Person>,
}

/// Normalised features `(T, 263)` → a person at 20 fps (denormalised, recovered).
pub fn features_to_person(name: &str, normalised: &[f32], stats: &Normalizer) -> Person {
    let mut f = normalised.to_vec();
    // Widths were checked when the stats were loaded; a mismatch leaves the values as they are.
    let _ = stats.denormalise(&mut f);
    let frames = f.len() / FEATURE_DIM;
    Person {
        name: name.to_string(),
        num_joints: NUM_BODY_JOINTS,
        joints: recover_from_ric(&f, frames),
        rotations: None,
    }
}

fn normals(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n)
        .map(|_| super::schedule::standard_normal(rng))
        .collect()
}

/// `count` unconditional samples of `frames` frames from `model` (one batch).
pub fn sample(
    model: &Prior,
    stats: &Normalizer,
    opts: &EvalOptions,
    device: &Device,
) -> Vec<Person> {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let shape = [opts.samples, opts.frames, FEATURE_DIM];
    let z = Tensor::<3>::from_data(
        TensorData::new(normals(shape.iter().product(), &mut rng), shape),
        device,
    );
    let x = ddim_sample(model, &CosineSchedule::default(), z, opts.ddim_steps);
    let values = x.into_data().try_into_vec::<f32>().unwrap_or_default();
    values
        .chunks_exact(opts.frames * FEATURE_DIM)
        .enumerate()
        .map(|(i, c)| features_to_person(&format!("sample {i}"), c, stats))
        .collect()
}

/// The action group of a clip: its list's `group`, else the CMU category of its name
/// (`train/walking_extra/walking_3` → `walking`).
pub fn action_group(clip: &super::dataset::ClipInfo) -> String {
    if let Some(g) = &clip.group {
        return g.clone();
    }
    let mut parts = clip.name.split('/');
    let category = match (parts.next(), parts.next()) {
        (Some(_), Some(c)) => c,
        (Some(only), None) => only,
        _ => "other",
    };
    category.trim_end_matches("_extra").to_string()
}

/// Per held-out window: invert, regenerate; the mean MPJPE (cm) against the windows' joints
/// and the regenerated motions.
fn round_trips(
    model: &Prior,
    data: &Dataset,
    windows: &[Window],
    stats: &Normalizer,
    steps: usize,
    device: &Device,
) -> (Option<f64>, Vec<Person>) {
    let schedule = CosineSchedule::default();
    let mut errors = Vec::new();
    let mut regenerated = Vec::new();
    for w in windows {
        let f = data.window_features(w);
        let x0 =
            Tensor::<3>::from_data(TensorData::new(f.to_vec(), [1, w.len, FEATURE_DIM]), device);
        let z = ddim_invert(model, &schedule, x0, steps);
        let back = ddim_sample(model, &schedule, z, steps);
        let back = back.into_data().try_into_vec::<f32>().unwrap_or_default();
        let a = features_to_person("regenerated", &back, stats);
        let b = features_to_person("window", f, stats);
        errors.extend(mpjpe_cm(&a, &b).ok());
        regenerated.push(a);
    }
    let mean = (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64);
    (mean, regenerated)
}

/// Per action group of the held-out clips ([`action_group`]): its windows' own row and the
/// row of their round trips through `prior` (the regenerated motions' FS, jitter, bones, speeds
/// and the round-trip MPJPE), at most `per_group` windows each (the longest first).
#[allow(clippy::too_many_arguments)]
pub fn group_table(
    prior: &Prior,
    label: &str,
    stats: &Normalizer,
    data: &Dataset,
    steps: usize,
    per_group: usize,
    device: &Device,
) -> Table {
    let reference = training_reference(data);
    let mut groups: std::collections::BTreeMap<String, Vec<Window>> = Default::default();
    for w in data.split_windows(Split::HeldOut) {
        groups
            .entry(action_group(&data.clips[w.clip]))
            .or_default()
            .push(w);
    }
    let mut table = Table::new(
        format!(
            "Per action group: held-out windows and their round trips through {label} (DDIM {steps} steps, at most {per_group} windows per group)"
        ),
        columns(),
    );
    for (group, mut windows) in groups {
        windows.sort_by_key(|w| (std::cmp::Reverse(w.len), w.clip, w.start));
        windows.truncate(per_group);
        let originals: Vec<Person> = windows
            .iter()
            .map(|w| features_to_person("held-out", data.window_features(w), &data.stats))
            .collect();
        let (mpjpe, regenerated) = round_trips(prior, data, &windows, stats, steps, device);
        table.push_row(
            vec![
                ("group".into(), group.clone()),
                (
                    "set".into(),
                    format!("held-out windows ({})", windows.len()),
                ),
            ],
            row(&set_stats(&originals), &reference, None),
        );
        table.push_row(
            vec![
                ("group".into(), group),
                ("set".into(), format!("{label} round trips")),
            ],
            row(&set_stats(&regenerated), &reference, mpjpe),
        );
    }
    table
}

/// Summary numbers of a set of motions.
struct SetStats {
    mean_bone: Vec<f64>,
    bone_std_cm: f64,
    speed_hist: Vec<f64>,
    fs: f64,
    skate: f64,
    jitter: f64,
}

fn set_stats(motions: &[Person]) -> SetStats {
    let bones: Vec<(usize, usize)> = crate::scene::body_bones().collect();
    let mut sum = vec![0.0; bones.len()];
    let mut count = 0usize;
    let mut std_sum = 0.0;
    let mut hist = vec![0.0; SPEED_BINS + 1];
    for m in motions {
        let t = m.frames();
        for (k, &(a, b)) in bones.iter().enumerate() {
            let l: Vec<f64> = (0..t)
                .map(|i| f64::from(m.joint(i, a).distance(m.joint(i, b))))
                .collect();
            let mean = l.iter().sum::<f64>() / t.max(1) as f64;
            let var = l.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / t.max(1) as f64;
            std_sum += var.sqrt();
            sum[k] += l.iter().sum::<f64>();
        }
        count += t;
        for i in 1..t {
            for j in 0..NUM_BODY_JOINTS {
                let v = f64::from(m.joint(i, j).distance(m.joint(i - 1, j))) * FPS;
                let bin = ((v / SPEED_BIN) as usize).min(SPEED_BINS);
                hist[bin] += 1.0;
            }
        }
    }
    let total: f64 = hist.iter().sum::<f64>().max(1.0);
    hist.iter_mut().for_each(|h| *h /= total);
    let n = motions.len().max(1) as f64;
    SetStats {
        mean_bone: sum.iter().map(|s| s / count.max(1) as f64).collect(),
        bone_std_cm: 100.0 * std_sum / (n * bones.len() as f64),
        speed_hist: hist,
        fs: motions.iter().map(|m| foot_skate(m, FPS)).sum::<f64>() / n,
        skate: motions.iter().map(|m| skating_ratio(m, FPS)).sum::<f64>() / n,
        jitter: motions.iter().map(|m| jitter(m, FPS)).sum::<f64>() / n,
    }
}

/// The statistics of the reference set: every k-th training window (at most 256).
fn training_reference(data: &Dataset) -> SetStats {
    let train = data.split_windows(Split::Train);
    let every = train.len().div_ceil(256).max(1);
    let reference: Vec<Person> = train
        .iter()
        .step_by(every)
        .map(|w| features_to_person("train", data.window_features(w), &data.stats))
        .collect();
    set_stats(&reference)
}

/// The table columns.
pub fn columns() -> Vec<String> {
    [
        "FS",
        "skate ratio",
        "jitter (m/s³)",
        "bone std (cm)",
        "bone err (cm)",
        "vel TV",
        "round-trip MPJPE (cm)",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn row(set: &SetStats, reference: &SetStats, mpjpe: Option<f64>) -> Vec<Option<f64>> {
    let bone_err = 100.0
        * set
            .mean_bone
            .iter()
            .zip(&reference.mean_bone)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>()
        / set.mean_bone.len().max(1) as f64;
    let tv = 0.5
        * set
            .speed_hist
            .iter()
            .zip(&reference.speed_hist)
            .map(|(a, b)| (a - b).abs())
            .sum::<f64>();
    vec![
        Some(set.fs),
        Some(set.skate),
        Some(set.jitter),
        Some(set.bone_std_cm),
        Some(bone_err),
        Some(tv),
        mpjpe,
    ]
}

/// Evaluate `prior` (labelled `label`) against the held-out windows of `data` and a random
/// model of the same config; `stats` are the prior's normalisation statistics.
pub fn evaluate(
    prior: &Prior,
    random: &Prior,
    label: &str,
    stats: &Normalizer,
    data: &Dataset,
    opts: &EvalOptions,
    device: &Device,
) -> EvalResult {
    let reference = training_reference(data);
    let mut held = data.split_windows(Split::HeldOut);
    let held_out: Vec<Person> = held
        .iter()
        .map(|w| features_to_person("held-out", data.window_features(w), &data.stats))
        .collect();
    // Round trips on the longest held-out windows (stable order: length, then position).
    held.sort_by_key(|w| (std::cmp::Reverse(w.len), w.clip, w.start));
    held.truncate(opts.round_trips);
    let mut table = Table::new(
        format!(
            "Motion prior quality: {} unconditional {}-frame samples (DDIM {} steps, seed {}) \
             vs {} held-out CMU windows",
            opts.samples,
            opts.frames,
            opts.ddim_steps,
            opts.seed,
            held_out.len()
        ),
        columns(),
    );
    let mut histograms = Table::new(
        format!("Joint speeds (fraction per {SPEED_BIN} m/s bin, 20 fps)"),
        (0..=SPEED_BINS)
            .map(|b| {
                let lo = b as f64 * SPEED_BIN;
                if b == SPEED_BINS {
                    format!(">={lo:.2}")
                } else {
                    format!("{lo:.2}-{:.2}", lo + SPEED_BIN)
                }
            })
            .collect(),
    );
    let hist_row = |t: &mut Table, name: &str, s: &SetStats| {
        t.push_row(
            vec![("set".into(), name.to_string())],
            s.speed_hist.iter().map(|v| Some(*v)).collect(),
        )
    };
    hist_row(&mut histograms, "training windows (reference)", &reference);
    let samples = sample(prior, stats, opts, device);
    let mpjpe = round_trips(prior, data, &held, stats, opts.ddim_steps, device).0;
    let prior_stats = set_stats(&samples);
    table.push_row(
        vec![("set".into(), label.to_string())],
        row(&prior_stats, &reference, mpjpe),
    );
    hist_row(&mut histograms, label, &prior_stats);
    let held_stats = set_stats(&held_out);
    table.push_row(
        vec![("set".into(), "held-out CMU windows".into())],
        row(&held_stats, &reference, None),
    );
    hist_row(&mut histograms, "held-out CMU windows", &held_stats);
    let random_samples = sample(random, stats, opts, device);
    let mpjpe = round_trips(random, data, &held, stats, opts.ddim_steps, device).0;
    let random_stats = set_stats(&random_samples);
    table.push_row(
        vec![("set".into(), "random init".into())],
        row(&random_stats, &reference, mpjpe),
    );
    hist_row(&mut histograms, "random init", &random_stats);
    EvalResult {
        table,
        histograms,
        samples,
        held_out,
    }
}

/// Motions as one-person scenes for [`crate::plot::render_contact_sheet`] (no object).
pub fn as_scenes(motions: &[Person]) -> Vec<crate::scene::Scene> {
    motions
        .iter()
        .map(|p| crate::scene::Scene {
            fps: FPS,
            persons: vec![p.clone()],
            object: crate::scene::ObjectTrack {
                poses: vec![crate::scene::Pose::IDENTITY; p.frames()],
            },
            mesh: crate::scene::Mesh {
                vertices: Vec::new(),
                faces: Vec::new(),
            },
            repaired_frames: Vec::new(),
        })
        .collect()
}

/// Joints of a motion that stays put, for tests: `(frames, 22, 3)` copies of `pose`.
pub fn still(pose: &[Vec3], frames: usize) -> Person {
    Person {
        name: "still".into(),
        num_joints: NUM_BODY_JOINTS,
        joints: (0..frames).flat_map(|_| pose.iter().copied()).collect(),
        rotations: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dataset::{DatasetParams, build_dataset};
    use crate::model::prior::PriorConfig;
    use std::path::Path;

    #[test]
    fn set_statistics_of_known_motions() {
        // A rigid T-pose-like skeleton from the fixtures, held still: no bone change, no speed.
        let list = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cmu/clips.toml");
        let params = DatasetParams {
            held_out: 0.5,
            ..DatasetParams::default()
        };
        let data = build_dataset(&list, &params).unwrap();
        let w = data.windows[0];
        let walk = features_to_person("w", data.window_features(&w), &data.stats);
        let pose = walk.frame(0).to_vec();
        let s = set_stats(&[still(&pose, 30)]);
        assert!(s.bone_std_cm < 1e-9);
        assert_eq!(s.speed_hist[0], 1.0);
        assert_eq!(s.jitter, 0.0);
        // The same set against itself: no bone error, no histogram distance.
        let r = row(&s, &s, None);
        assert_eq!(r[4], Some(0.0));
        assert_eq!(r[5], Some(0.0));
        // The walk moves: speed mass above the first bin; a still pose vs a walk differs.
        let sw = set_stats(std::slice::from_ref(&walk));
        assert!(sw.speed_hist[0] < 0.9);
        let r = row(&s, &sw, None);
        assert!(r[5].unwrap() > 0.1);
        // Recovered data has rigid bones to within a few mm.
        assert!(sw.bone_std_cm < 1.0, "{}", sw.bone_std_cm);
    }

    #[test]
    fn evaluation_runs_on_a_tiny_model() {
        let list = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cmu/clips.toml");
        let params = DatasetParams {
            window: 8,
            stride: 8,
            length_step: 8,
            min_window: 8,
            mirror: false,
            held_out: 0.5,
        };
        let data = build_dataset(&list, &params).unwrap();
        let device = Device::flex();
        let a = PriorConfig::tiny().init(&device, 1);
        let b = PriorConfig::tiny().init(&device, 2);
        let opts = EvalOptions {
            samples: 2,
            frames: 8,
            ddim_steps: 4,
            round_trips: 2,
            seed: 3,
        };
        let r = evaluate(&a, &b, "tiny", &data.stats, &data, &opts, &device);
        assert_eq!(r.table.rows.len(), 3);
        // Four speed histograms, each a distribution over the 25 bins.
        assert_eq!(r.histograms.rows.len(), 4);
        for row in &r.histograms.rows {
            assert_eq!(row.values.len(), SPEED_BINS + 1);
            let total: f64 = row.values.iter().map(|v| v.unwrap_or(f64::NAN)).sum();
            assert!((total - 1.0).abs() < 1e-9, "{total}");
        }
        assert_eq!(r.samples.len(), 2);
        assert_eq!(r.samples[0].frames(), 8);
        assert!(
            r.table.rows[0]
                .values
                .iter()
                .all(|v| v.is_some_and(f64::is_finite))
        );
        assert_eq!(r.table.rows[1].values[6], None);
        // Deterministic.
        let again = evaluate(&a, &b, "tiny", &data.stats, &data, &opts, &device);
        assert_eq!(again.table.to_csv(), r.table.to_csv());
    }
}
