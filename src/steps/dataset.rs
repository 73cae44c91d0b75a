//! `dataset`: the training data of the motion prior (SPEC §3, §6) — clips converted, resampled
//! to 20 fps, left–right mirrored, HumanML3D features, normalisation stats and windows, with a
//! deterministic held-out split by clip (see [`crate::model::dataset`]).
//!
//! - Inputs: `clips` — a clip list (`.toml`: `[[clip]] file = …`, e.g. `assets/cmu/clips.toml`)
//!   or a CMU archive (`cmu_mocap_expmap.tar.gz`, with `skeleton_cmu38.json` beside it); see
//!   [`crate::model::clip_source`].
//! - Output: [`Dataset`] (normalised f32 features per clip, the window table, stats, per-clip
//!   provenance, skipped clips with reasons, data hash).
//! - Params: [`DatasetParams`] (`window` 120, `stride` 10, `length-step` 20, `min-window` 40,
//!   `mirror` true, `held-out` 0.1).
//! - Key parts: the list/archive digest, the digest of every file the list names (and the
//!   skeleton), params, `VERSION`.
//! - Export: `dataset.json` (params, fps, data hash, clips, windows, skipped), `stats.json`
//!   ([`crate::features::Normalizer`]), and per split and window length `L`
//!   `train_L.npy` / `held_out_L.npy`, `(N, L, 263)` f32 normalised windows.
//!
//! Versions: 1 — first version.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::graph::step::ParamError;
use crate::graph::{Ctx, FileInput, Inputs, Slot, Step, StepError};
use crate::model::clip_source::{list_source, source_files};
use crate::model::dataset::{Dataset, DatasetError, DatasetParams, Split, build_dataset};
use crate::model::prior::FEATURE_DIM;

/// The `dataset` step.
pub struct DatasetStep;

fn step_error(e: DatasetError) -> StepError {
    match e {
        DatasetError::Data(e) => StepError::bad_input(e),
        other => StepError::bad_input(other),
    }
}

impl Step for DatasetStep {
    const NAME: &'static str = "dataset";
    const VERSION: u32 = 1;
    type Params = DatasetParams;
    type Output = Dataset;

    fn slots() -> Vec<Slot> {
        vec![Slot::file("clips")]
    }

    fn validate(p: &DatasetParams) -> Result<(), ParamError> {
        p.validate()
    }

    fn extra_files(
        _: &DatasetParams,
        files: &BTreeMap<String, FileInput>,
    ) -> Result<Vec<(String, PathBuf)>, StepError> {
        let list = &files
            .get("clips")
            .ok_or_else(|| StepError::internal("no `clips` input"))?
            .path;
        let base = list.parent().unwrap_or(Path::new("."));
        let refs = list_source(list).map_err(StepError::bad_input)?;
        Ok(source_files(&refs)
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                let label = match p.strip_prefix(base) {
                    Ok(rel) if rel.is_relative() => rel.to_string_lossy().into_owned(),
                    _ => format!(
                        "{i}-{}",
                        p.file_name().unwrap_or_default().to_string_lossy()
                    ),
                };
                (format!("clips/{label}"), p)
            })
            .collect())
    }

    fn run(_: &Ctx, p: &DatasetParams, inputs: &Inputs) -> Result<Dataset, StepError> {
        build_dataset(&inputs.file("clips")?.path, p).map_err(step_error)
    }

    fn export(ds: &Dataset, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let mut written = Vec::new();
        let index = serde_json::json!({
            "params": ds.params,
            "fps": ds.fps,
            "data_hash": ds.data_hash,
            "clips": ds.clips,
            "windows": ds.windows,
            "skipped": ds.skipped,
        });
        let write = |name: &str, bytes: &[u8], written: &mut Vec<PathBuf>| {
            let path = dir.join(name);
            crate::io::write_atomic(&path, bytes).map_err(StepError::internal)?;
            written.push(path);
            Ok::<(), StepError>(())
        };
        let json = serde_json::to_vec_pretty(&index).map_err(StepError::internal)?;
        write("dataset.json", &json, &mut written)?;
        let stats = serde_json::to_vec_pretty(&ds.stats).map_err(StepError::internal)?;
        write("stats.json", &stats, &mut written)?;
        for (split, prefix) in [(Split::Train, "train"), (Split::HeldOut, "held_out")] {
            let windows = ds.split_windows(split);
            let lengths: BTreeSet<usize> = windows.iter().map(|w| w.len).collect();
            for len in lengths {
                let of_len: Vec<_> = windows.iter().filter(|w| w.len == len).collect();
                let data: Vec<f32> = of_len
                    .iter()
                    .flat_map(|w| ds.window_features(w).iter().copied())
                    .collect();
                let path = dir.join(format!("{prefix}_{len}.npy"));
                crate::io::write_npy_f32(&path, &[of_len.len(), len, FEATURE_DIM], &data)
                    .map_err(StepError::internal)?;
                written.push(path);
            }
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cache::Digest;

    fn inputs_for(path: &Path) -> BTreeMap<String, FileInput> {
        let mut m = BTreeMap::new();
        m.insert(
            "clips".to_string(),
            FileInput {
                path: path.to_path_buf(),
                digest: Digest::of_file(path).unwrap(),
            },
        );
        m
    }

    #[test]
    fn every_listed_file_enters_the_key_and_the_export_reads_back() {
        let list = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/cmu/clips.toml");
        let files = inputs_for(&list);
        let extra = DatasetStep::extra_files(&DatasetParams::default(), &files).unwrap();
        assert_eq!(extra.len(), 6);
        assert!(
            extra
                .iter()
                .all(|(l, p)| l.starts_with("clips/") && p.exists())
        );
        assert!(
            extra
                .iter()
                .any(|(l, _)| l == "clips/train-walking-walking_3.npy")
        );
        let params = DatasetParams {
            held_out: 0.3,
            ..DatasetParams::default()
        };
        let ds = build_dataset(&list, &params).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let written = DatasetStep::export(&ds, dir.path()).unwrap();
        assert!(written.iter().any(|p| p.ends_with("stats.json")));
        let total: usize = written
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == "npy"))
            .map(|p| crate::io::read_npy_f32(p).unwrap().0[0])
            .sum();
        assert_eq!(total, ds.windows.len());
        let index: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("dataset.json")).unwrap())
                .unwrap();
        assert_eq!(index["data_hash"], ds.data_hash.as_str());
        assert!(
            DatasetStep::validate(&DatasetParams {
                window: 1,
                ..DatasetParams::default()
            })
            .is_err_and(|e| e.path == "window")
        );
    }
}
