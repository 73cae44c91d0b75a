//! `mochi assets prior-data`: the motion prior's training clips, converted once from the CMU
//! expmap archive into the project's tree (`assets/prior-data/`) so that
//! `mochi prior train --config configs/prior-small.toml` works on a fresh clone without
//! `../shared`.
//!
//! Every clip of the archive goes through the same reader as the archive source of the dataset
//! ([`read_clips`] + [`to_prior_rate`]: 38-joint skeleton → 22 joints, grounded, checked, cubic
//! resampling to 20 fps) and is written as `(T, 22, 3)` f32 `.npy` at 20 fps; `clips.toml`
//! lists them with their archive names (so the held-out split by name is the same) and names
//! the clips that failed with their reason. Read back as a clip list, the 20 fps clips are
//! resampled 20 → 20 fps, which returns the same samples.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::io::cmu::flat_name;
use crate::io::{DataError, write_atomic};
use crate::model::clip_source::{PRIOR_FPS, list_source, read_clips, to_prior_rate};

/// Converts every clip of the CMU `archive` (with `skeleton_cmu38.json` beside it) into `out`;
/// returns the written files (the list last).
pub fn convert_prior_data(archive: &Path, out: &Path) -> Result<Vec<PathBuf>, DataError> {
    let refs = list_source(archive)?;
    std::fs::create_dir_all(out).map_err(|e| DataError::io(out, e))?;
    let mut list = String::from(
        "# The motion prior's training clips: every clip of the CMU expmap archive\n\
         # (cmu_mocap_expmap.tar.gz), converted to (T, 22, 3) joints at 20 fps by\n\
         # `mochi assets prior-data` (src/assets_prior.rs).\n\
         # The data used in this project was obtained from mocap.cs.cmu.edu. The database was\n\
         # created with funding from NSF EIA-0196217. \"This dataset of motions is free for all uses.\"\n\n",
    );
    let _ = writeln!(list, "fps = {PRIOR_FPS:.1}\n");
    let mut written = Vec::new();
    let mut skipped = Vec::new();
    for (name, clip) in read_clips(&refs) {
        let person = match clip.and_then(|c| to_prior_rate(&c).map(|p| (c.source, p))) {
            Ok(p) => p,
            Err(e) => {
                skipped.push(format!("# skipped `{name}`: {e}"));
                continue;
            }
        };
        let (source, person) = person;
        let file = format!("{}.npy", flat_name(&name));
        let data: Vec<f32> = person.joints.iter().flat_map(|v| v.to_array()).collect();
        let path = out.join(&file);
        crate::io::npy::write_npy_f32(&path, &[person.frames(), person.num_joints, 3], &data)?;
        written.push(path);
        let _ = writeln!(
            list,
            "[[clip]]\nname = {name:?}\nfile = {file:?}\nsource = {source:?}\n"
        );
    }
    for s in skipped {
        let _ = writeln!(list, "{s}");
    }
    let path = out.join("clips.toml");
    write_atomic(&path, list.as_bytes())?;
    written.push(path);
    Ok(written)
}
