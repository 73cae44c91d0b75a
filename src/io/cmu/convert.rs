//! `mochi assets cmu`: the named clips of the archive as `(T, 22, 3)` f32 `.npy` files at a
//! chosen frame rate, with the index `clips.toml` and `CREDITS.md`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::archive::{flat_name, read_raw_clips};
use super::floor::{GROUND_CLEARANCE_M, GROUND_PERCENTILE};
use super::skeleton::{CmuSkeleton, clip_to_person_grounded};
use super::{CMU_CREDIT, CMU_CSV_FPS, CMU_TERMS};
use crate::geom::interp::resample_positions;
use crate::io::DataError;
use crate::io::fsutil::write_atomic;
use crate::io::validate::validate_person;
use crate::scene::{JOINT_NAMES, NUM_BODY_JOINTS, Person};

#[derive(Serialize)]
struct ClipIndex {
    credit: &'static str,
    terms: &'static str,
    source_archive: String,
    skeleton: String,
    source_fps: f64,
    fps: f64,
    joints: String,
    units: &'static str,
    ground: String,
    clip: Vec<ClipEntry>,
}

#[derive(Serialize)]
struct ClipEntry {
    name: String,
    file: String,
    source: String,
    source_frames: usize,
    frames: usize,
    fps: f64,
    duration_s: f64,
    floor_tilt_deg: f64,
    ground_shift_m: f64,
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Convert the named clips: each to `<out_dir>/<flat_name>.npy` ([`flat_name`]), a `(T, 22, 3)`
/// f32 array resampled from [`CMU_CSV_FPS`] to `fps_out` (cubic, per joint), plus the index
/// `clips.toml` and `CREDITS.md`. Every clip is validated ([`clip_to_person`], then
/// [`validate_person`] at the source rate and after resampling) before anything is written; if
/// any fails, the error lists each failing clip with its reason and frame (a CSV frame, 0-based)
/// and no file is written. Returns the written files, clips first.
pub fn convert_clips(
    tar_gz: &Path,
    skeleton_json: &Path,
    names: &[&str],
    out_dir: &Path,
    fps_out: f64,
) -> Result<Vec<PathBuf>, DataError> {
    if !(fps_out.is_finite() && fps_out > 0.0) {
        return Err(DataError::invalid(
            out_dir,
            "fps_out",
            None,
            format!("the output frame rate {fps_out} must be finite and positive"),
        ));
    }
    let mut seen: HashMap<String, &str> = HashMap::new();
    for name in names {
        if let Some(other) = seen.insert(flat_name(name), name)
            && other != *name
        {
            return Err(DataError::invalid(
                out_dir,
                "clips",
                None,
                format!("clips `{other}` and `{name}` map to the same file name"),
            ));
        }
    }
    let skeleton = CmuSkeleton::from_json(skeleton_json)?;
    let mut unique: Vec<&str> = Vec::new();
    for n in names {
        if !unique.contains(n) {
            unique.push(n);
        }
    }
    let clips = read_raw_clips(tar_gz, &unique)?;
    let mut converted = Vec::new();
    let mut failures = Vec::new();
    let mut first_frame = None;
    for clip in &clips {
        let source = tar_gz.join(&clip.entry);
        let result = clip_to_person_grounded(&clip.name, &clip.rows, &skeleton)
            .map_err(|e| rename_path(e, &source))
            .and_then(|(person, grounding)| {
                // At the source rate first, so that a frame in the error is a CSV frame.
                validate_person(&source, "joints", &person)?;
                let person = Person {
                    name: person.name.clone(),
                    num_joints: person.num_joints,
                    joints: resample_positions(
                        &person.joints,
                        person.frames(),
                        person.num_joints,
                        CMU_CSV_FPS,
                        fps_out,
                    ),
                    rotations: None,
                };
                validate_person(&source, &format!("joints at {fps_out} fps"), &person)?;
                Ok((person, grounding))
            });
        match result {
            Ok(ok) => converted.push((clip, ok)),
            Err(e) => {
                if first_frame.is_none()
                    && let DataError::Invalid { frame, .. } = &e
                {
                    first_frame = *frame;
                }
                failures.push(format!("`{}`: {e}", clip.name));
            }
        }
    }
    if !failures.is_empty() {
        return Err(DataError::invalid(
            tar_gz,
            "clips",
            first_frame,
            format!(
                "{} of {} clips failed validation, nothing written: {}",
                failures.len(),
                clips.len(),
                failures.join("; ")
            ),
        ));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| DataError::io(out_dir, e))?;
    let mut written = Vec::new();
    let mut entries = Vec::new();
    for (clip, (person, grounding)) in &converted {
        let file = format!("{}.npy", flat_name(&clip.name));
        let path = out_dir.join(&file);
        let frames = person.frames();
        let data: Vec<f32> = person.joints.iter().flat_map(|p| p.to_array()).collect();
        crate::io::write_npy_f32(&path, &[frames, NUM_BODY_JOINTS, 3], &data)?;
        written.push(path);
        entries.push(ClipEntry {
            name: clip.name.clone(),
            file,
            source: clip.entry.clone(),
            source_frames: clip.rows.len(),
            frames,
            fps: fps_out,
            duration_s: round3((frames.saturating_sub(1)) as f64 / fps_out),
            floor_tilt_deg: round3(f64::from(grounding.tilt_deg)),
            ground_shift_m: round3(f64::from(grounding.shift_m)),
        });
    }
    let index = ClipIndex {
        credit: CMU_CREDIT,
        terms: CMU_TERMS,
        source_archive: file_name(tar_gz),
        skeleton: file_name(skeleton_json),
        source_fps: CMU_CSV_FPS,
        fps: fps_out,
        joints: format!("(T, 22, 3) f32, {}", JOINT_NAMES.join(", ")),
        units: "metres, right-handed, y up, ground y = 0, facing as captured",
        ground: format!(
            "floor levelled, then the {}th percentile of the lower toe height at {} m",
            (GROUND_PERCENTILE * 100.0).round(),
            GROUND_CLEARANCE_M
        ),
        clip: entries,
    };
    let text = toml::to_string(&index).map_err(|e| {
        DataError::invalid(out_dir.join("clips.toml"), "index", None, e.to_string())
    })?;
    let index_path = out_dir.join("clips.toml");
    write_atomic(
        &index_path,
        format!(
            "# CMU motion-capture clips converted by mochi (src/io/cmu.rs).\n# {CMU_CREDIT}\n\n\
             {text}"
        )
        .as_bytes(),
    )?;
    written.push(index_path);
    let credits_path = out_dir.join("CREDITS.md");
    write_atomic(
        &credits_path,
        credits_text(tar_gz, converted.len()).as_bytes(),
    )?;
    written.push(credits_path);
    Ok(written)
}

fn credits_text(tar_gz: &Path, count: usize) -> String {
    format!(
        "# CMU motion capture\n\n\
         {count} clips converted by mochi (`src/io/cmu.rs`) from `{}`: the exponential-map CSV \
         set of the CMU Graphics Lab Motion Capture Database as repackaged by \
         github.com/chaneyddtt/Convolutional-Sequence-to-Sequence-Model-for-Human-Dynamics \
         (repository MIT licence). Forward kinematics on its 38-joint skeleton, mapped to the 22 \
         SMPL/HumanML3D body joint positions (no SMPL model or data is used), metres, y up, \
         resampled from {CMU_CSV_FPS} fps; see `clips.toml`.\n\n\
         {CMU_CREDIT}\n\n\
         CMU terms: \"{CMU_TERMS}\"\n",
        file_name(tar_gz)
    )
}

/// `e` with its file replaced by `path` (the clip name becomes the archive member).
fn rename_path(e: DataError, path: &Path) -> DataError {
    match e {
        DataError::Invalid {
            field,
            frame,
            message,
            ..
        } => DataError::Invalid {
            path: path.to_path_buf(),
            field,
            frame,
            message,
        },
        other => other,
    }
}
