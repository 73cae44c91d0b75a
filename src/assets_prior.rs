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
//!
//! With a BVH folder (`--bvh`, default `../shared/data/cmu/bvh_more`) the real CMU trials of
//! [`PRIOR_BVH`] are added (box pick-ups, a sit-down): each gzipped cgspeed BVH is parsed,
//! lone one-channel spikes are replaced by the mean of their neighbours ([`despike`]), a leading
//! T-pose frame is dropped, the 31 joints are mapped to the 22 body joints ([`JointMap::cmu`],
//! CMU units × [`CMU_ASF_UNIT_M`]), the floor is levelled and the feet grounded
//! ([`level_and_ground`]), and the clip is checked and resampled to 20 fps like the others. Its
//! list entry carries the split the benchmark needs (115_04 held out, the rest trained on), its
//! action group and a `repeat` weight.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use std::io::Read as _;

use crate::io::bvh::{Bvh, parse_bvh};
use crate::io::bvh_map::JointMap;
use crate::io::cmu::{CMU_ASF_UNIT_M, flat_name, level_and_ground};
use crate::io::{DataError, write_atomic};
use crate::model::clip_source::{PRIOR_FPS, RawClip, list_source, read_clips, to_prior_rate};
use crate::scene::{NUM_BODY_JOINTS, Person};

/// The CMU BVH trials added to the prior's data: file stem, held out, action group, repeat.
/// 115_04 is held out (with the two-person 22_13/23_13, which are not prior data at all, it is
/// the benchmark's real-motion test set); the pick-ups weigh 8× their length so that a few
/// seconds of bending are not drowned by an hour of walking.
pub const PRIOR_BVH: &[(&str, bool, &str, usize)] = &[
    ("115_01", false, "pick-up", 8),
    ("115_02", false, "pick-up", 8),
    ("115_03", false, "pick-up", 8),
    ("115_04", true, "pick-up", 1),
    ("115_06", false, "pick-up", 8),
    ("115_07", false, "pick-up", 8),
    ("115_08", false, "pick-up", 8),
    ("115_09", false, "pick-up", 8),
    ("143_18", false, "sit", 8),
];

/// A rotation channel (degrees) that jumps by more than this from both neighbours, which agree
/// with each other, is a spike; position channels (CMU units, 5.6 cm) use a tenth of it.
pub const SPIKE_DEG: f32 = 20.0;
/// Leading frames that move any body joint by more than this (metres) to the next frame are a
/// calibration pose and are dropped.
pub const TPOSE_JUMP_M: f32 = 0.10;

/// Replace every lone spike of a channel (see [`SPIKE_DEG`]) by the mean of its two
/// neighbours; the number of samples replaced.
pub fn despike(bvh: &mut Bvh) -> usize {
    let kinds: Vec<bool> = bvh
        .joints
        .iter()
        .flat_map(|j| j.channels.iter().map(|c| c.is_position()))
        .collect();
    let mut fixed = 0;
    for t in 1..bvh.frames.len().saturating_sub(1) {
        for (c, &position) in kinds.iter().enumerate() {
            let thr = if position {
                SPIKE_DEG / 10.0
            } else {
                SPIKE_DEG
            };
            let (a, x, b) = (bvh.frames[t - 1][c], bvh.frames[t][c], bvh.frames[t + 1][c]);
            if (x - a).abs() > thr && (x - b).abs() > thr && (a - b).abs() < 0.5 * thr {
                bvh.frames[t][c] = 0.5 * (a + b);
                fixed += 1;
            }
        }
    }
    fixed
}

/// One gzipped cgspeed BVH → a grounded 22-joint person at its source rate.
pub fn read_prior_bvh(path: &Path, name: &str) -> Result<RawClip, DataError> {
    let file = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
    let mut text = String::new();
    flate2::read::GzDecoder::new(file)
        .take(256 << 20)
        .read_to_string(&mut text)
        .map_err(|e| DataError::io(path, e))?;
    let mut bvh = parse_bvh(&text, path)?;
    let spikes = despike(&mut bvh);
    let fps = bvh.fps();
    let mut joints = bvh.to_body_joints(&JointMap::cmu(), CMU_ASF_UNIT_M as f32)?;
    let frames = joints.len() / NUM_BODY_JOINTS;
    let jump = |t: usize| {
        (0..NUM_BODY_JOINTS)
            .map(|j| {
                joints[t * NUM_BODY_JOINTS + j].distance(joints[(t + 1) * NUM_BODY_JOINTS + j])
            })
            .fold(0.0f32, f32::max)
    };
    let lead = (0..frames.saturating_sub(1).min(3))
        .take_while(|&t| jump(t) > TPOSE_JUMP_M)
        .count();
    joints.drain(..lead * NUM_BODY_JOINTS);
    tracing::info!("{name}: {spikes} spike samples replaced, {lead} leading frames dropped");
    let mut person = Person {
        name: name.to_string(),
        num_joints: NUM_BODY_JOINTS,
        joints,
        rotations: None,
    };
    level_and_ground(&mut person, fps);
    Ok(RawClip {
        name: name.to_string(),
        source: path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default(),
        person,
        fps,
    })
}

/// Converts every clip of the CMU `archive` (with `skeleton_cmu38.json` beside it) and, with
/// `bvh_dir`, the BVH trials of [`PRIOR_BVH`] into `out`; returns the written files (the list
/// last).
pub fn convert_prior_data(
    archive: &Path,
    bvh_dir: Option<&Path>,
    out: &Path,
) -> Result<Vec<PathBuf>, DataError> {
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
    for &(stem, held_out, group, repeat) in bvh_dir.map_or(&[][..], |_| PRIOR_BVH) {
        let dir = bvh_dir.unwrap_or(Path::new("."));
        let name = format!("bvh/{stem}");
        let path = dir.join(format!("{stem}.bvh.gz"));
        let clip = read_prior_bvh(&path, &name)?;
        let person = to_prior_rate(&clip)?;
        let file = format!("bvh-{stem}.npy");
        let data: Vec<f32> = person.joints.iter().flat_map(|v| v.to_array()).collect();
        let dest = out.join(&file);
        crate::io::npy::write_npy_f32(&dest, &[person.frames(), person.num_joints, 3], &data)?;
        written.push(dest);
        let split = if held_out { "held-out" } else { "train" };
        let _ = writeln!(
            list,
            "[[clip]]\nname = {name:?}\nfile = {file:?}\nsource = \"{}\"\nsplit = \"{split}\"\n\
             group = \"{group}\"\nrepeat = {repeat}\n",
            clip.source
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
