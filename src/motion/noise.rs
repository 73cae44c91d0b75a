//! The CORE4D-Noisy corruption recipe (SPEC §9, paper §5): Gaussian-filtered uniform noise on
//! every person's root translation (15 cm std) and joint positions (2 cm std), plus optional
//! object-trajectory glitches for testing Stage 0.
//!
//! **Persons.** For person `i` with `T` frames and `J` joints:
//!
//! 1. draw `U(−1, 1)` samples for the root offset, `T × 3` (frame-major: frame 0 x, y, z, frame 1
//!    …), then for the joint offsets, `T × J × 3` (frame, joint, axis);
//! 2. filter every channel (3 root channels, `3J` joint channels) along time with a Gaussian of
//!    `σ = sigma_frames · fps / 30` frames ([`crate::motion::smooth::gaussian_filter`], scipy's
//!    `gaussian_filter1d` with reflected ends): `sigma_frames` is defined at 30 fps (SPEC §1), so
//!    the noise has the same time scale, `sigma_frames / 30` s (default 5 frames = 1/6 s), at any
//!    frame rate;
//! 3. rescale every channel so that its root-mean-square over the `T` frames is exactly the target
//!    std (`root_std`, `joint_std`). The noise is zero-mean by construction, so this is its standard
//!    deviation about zero; the sample std about the channel's own mean is slightly smaller for
//!    short sequences (the smoothed noise has a small random mean, kept as part of the noise);
//! 4. add the root offset (one smooth 3-D offset per frame) to all joints of the frame, and each
//!    joint offset to its joint. The root offset also moves `rotations.root_translation`; per-joint
//!    noise makes the local rotations stale, so they are dropped (`None`) when `joint_std > 0`.
//!
//! **Object** (all off by default; translation only unless noted): `object_jitter_std` adds white
//! `U(−√3·s, √3·s)` noise (std `s`) per frame per axis to every frame; `object_stalls`
//! stop-and-jump glitches freeze the whole pose (translation and rotation) of a random frame `s`
//! over the next `L = round(object_stall_frames · fps / 30)` frames, after which the track jumps
//! back (the frozen copies `s+1 … s+L` are corrupted, `s` and `s+L+1` stay genuine — as Stage 0
//! treats them); `object_spikes` single-frame spikes move one random frame by `object_spike_size`
//! metres in a random direction. Glitches keep 2 frames from either end and from each other and
//! are placed by rejection sampling (64 tries each): one that finds no room is skipped, and the
//! report lists the ones placed. Jitter touches every frame and is not listed.
//!
//! **Determinism.** One ChaCha20 stream per part: `ChaCha20Rng::seed_from_u64(seed)` with
//! `set_stream(i)` for person `i` and `set_stream(u64::MAX)` for the object. A person's noise thus
//! depends only on the seed, its index and its shape, never on the other persons or the object
//! options. A std of 0 draws nothing, so zero parameters return the scene unchanged (bit-identical).

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;
use serde::{Deserialize, Serialize};

use crate::graph::step::{ParamError, check_non_negative, check_range};
use crate::motion::smooth::{MAX_GAUSSIAN_SIGMA, gaussian_filter};
use crate::scene::{Person, Scene};

/// Frame rate at which `sigma_frames` and `object_stall_frames` are defined.
pub const NOISE_REFERENCE_FPS: f64 = 30.0;
/// Frames kept free of glitches at either end and between glitches.
const GLITCH_MARGIN: usize = 2;
/// Placement attempts per glitch.
const GLITCH_TRIES: usize = 64;
/// Stream of the object noise.
const OBJECT_STREAM: u64 = u64::MAX;

/// Parameters of [`add_noise`]; the defaults are the CORE4D-Noisy recipe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct NoiseParams {
    /// Std (RMS) of the smooth root-translation offset per axis, m (default 0.15).
    pub root_std: f64,
    /// Std (RMS) of the smooth per-joint offset per axis, m (default 0.02).
    pub joint_std: f64,
    /// Gaussian filter σ along time, in frames at 30 fps (scaled with the scene's rate); 0 = white
    /// noise (default 5).
    pub sigma_frames: f64,
    /// Std of white per-frame jitter on the object translation, m (default 0).
    pub object_jitter_std: f64,
    /// Number of stop-and-jump glitches of the object (default 0).
    pub object_stalls: u32,
    /// Frozen frames per stall, at 30 fps (scaled with the scene's rate; at least 1) (default 5).
    pub object_stall_frames: u32,
    /// Number of single-frame translation spikes of the object (default 0).
    pub object_spikes: u32,
    /// Displacement of a spike, m (default 0.10).
    pub object_spike_size: f64,
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self {
            root_std: 0.15,
            joint_std: 0.02,
            sigma_frames: 5.0,
            object_jitter_std: 0.0,
            object_stalls: 0,
            object_stall_frames: 5,
            object_spikes: 0,
            object_spike_size: 0.10,
        }
    }
}

impl NoiseParams {
    /// No noise at all.
    pub fn zero() -> Self {
        Self {
            root_std: 0.0,
            joint_std: 0.0,
            object_jitter_std: 0.0,
            object_stalls: 0,
            object_spikes: 0,
            ..Self::default()
        }
    }

    /// Range checks, naming the kebab-case key. [`add_noise`] treats values
    /// that fail them as 0 (noise off), so callers should check first.
    pub fn check(&self) -> Result<(), ParamError> {
        let Self {
            root_std,
            joint_std,
            sigma_frames,
            object_jitter_std,
            object_stalls: _,
            object_stall_frames: _,
            object_spikes: _,
            object_spike_size,
        } = self;
        check_non_negative("root-std", *root_std)?;
        check_non_negative("joint-std", *joint_std)?;
        check_non_negative("object-jitter-std", *object_jitter_std)?;
        check_non_negative("object-spike-size", *object_spike_size)?;
        check_range("sigma-frames", *sigma_frames, 0.0..=MAX_GAUSSIAN_SIGMA)
    }
}

/// What [`add_noise`] did to one person.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PersonNoise {
    /// Measured RMS of the applied root offset over `T × 3` values, m (0 when off).
    pub root_rms: f64,
    /// Measured RMS of the applied per-joint offsets over `T × J × 3` values, m (0 when off).
    pub joint_rms: f64,
}

/// What [`add_noise`] did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoiseReport {
    /// The seed used.
    pub seed: u64,
    /// Gaussian σ in frames at the scene's rate.
    pub sigma_frames: f64,
    /// One entry per person, in scene order.
    pub persons: Vec<PersonNoise>,
    /// Object frames frozen by stalls (sorted).
    pub stall_frames: Vec<u32>,
    /// Object frames displaced by spikes (sorted).
    pub spike_frames: Vec<u32>,
    /// All glitched object frames: stalls ∪ spikes (sorted, unique). Jitter is not listed.
    pub object_frames: Vec<u32>,
}

/// A value that passed [`NoiseParams::check`], else 0.
fn sane(v: f64) -> f64 {
    if v.is_finite() && v > 0.0 { v } else { 0.0 }
}

/// `count` channels of `t` smoothed uniform samples, drawn interleaved (sample-major), each
/// rescaled to RMS `std`. Returns `channels[c][f]`.
fn smooth_noise(
    rng: &mut ChaCha20Rng,
    t: usize,
    count: usize,
    sigma: f64,
    std: f64,
) -> Vec<Vec<f64>> {
    let mut ch = vec![Vec::with_capacity(t); count];
    for _ in 0..t {
        for c in ch.iter_mut() {
            c.push(rng.random_range(-1.0..1.0));
        }
    }
    for c in ch.iter_mut() {
        let mut f = gaussian_filter(c, sigma);
        let rms = (f.iter().map(|v| v * v).sum::<f64>() / t.max(1) as f64).sqrt();
        let k = if rms > 0.0 { std / rms } else { 0.0 };
        f.iter_mut().for_each(|v| *v *= k);
        *c = f;
    }
    ch
}

/// Noise one person (module docs) with its own stream.
fn noise_person(
    p: &mut Person,
    rng: &mut ChaCha20Rng,
    sigma: f64,
    root_std: f64,
    joint_std: f64,
) -> PersonNoise {
    let (t, j) = (p.frames(), p.num_joints);
    let mut report = PersonNoise {
        root_rms: 0.0,
        joint_rms: 0.0,
    };
    if t == 0 {
        return report;
    }
    if root_std > 0.0 {
        let root = smooth_noise(rng, t, 3, sigma, root_std);
        let mut sq = 0.0;
        for (f, frame) in p.joints.chunks_exact_mut(j.max(1)).take(t).enumerate() {
            let d = Vec3::new(root[0][f] as f32, root[1][f] as f32, root[2][f] as f32);
            sq += d.as_dvec3().length_squared();
            for x in frame {
                *x += d;
            }
            if let Some(r) = p.rotations.as_mut()
                && let Some(rt) = r.root_translation.get_mut(f)
            {
                *rt += d;
            }
        }
        report.root_rms = (sq / (3 * t) as f64).sqrt();
    }
    if joint_std > 0.0 && j > 0 {
        let noise = smooth_noise(rng, t, 3 * j, sigma, joint_std);
        let mut sq = 0.0;
        for (f, frame) in p.joints.chunks_exact_mut(j).take(t).enumerate() {
            for (x, c) in frame.iter_mut().zip(noise.chunks_exact(3)) {
                let d = Vec3::new(c[0][f] as f32, c[1][f] as f32, c[2][f] as f32);
                sq += d.as_dvec3().length_squared();
                *x += d;
            }
        }
        report.joint_rms = (sq / (3 * t * j) as f64).sqrt();
        p.rotations = None;
    }
    report
}

/// Place a glitch occupying `len` frames (its whole footprint, genuine neighbours included) in
/// `t` frames, clear of `taken` by [`GLITCH_MARGIN`]; the first occupied frame, or `None`.
fn place(rng: &mut ChaCha20Rng, t: usize, len: usize, taken: &[(usize, usize)]) -> Option<usize> {
    if t < len + 2 * GLITCH_MARGIN {
        return None;
    }
    let (lo, hi) = (GLITCH_MARGIN, t - GLITCH_MARGIN - len);
    for _ in 0..GLITCH_TRIES {
        let s = rng.random_range(lo..=hi);
        let e = s + len;
        if taken
            .iter()
            .all(|&(a, b)| e + GLITCH_MARGIN <= a || b + GLITCH_MARGIN <= s)
        {
            return Some(s);
        }
    }
    None
}

/// A uniformly random unit vector (rejection from the unit ball).
fn unit_vector(rng: &mut ChaCha20Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let l = v.length();
        if l > 1e-3 && l <= 1.0 {
            return v / l;
        }
    }
}

/// Corrupt a scene with the CORE4D-Noisy recipe (module docs), deterministically for `seed`.
/// Returns the noisy scene (same shapes; `fps`, mesh and `repaired_frames` unchanged) and what was
/// done. An invalid `fps` is treated as 30; parameters failing [`NoiseParams::check`] as 0.
pub fn add_noise(scene: &Scene, params: &NoiseParams, seed: u64) -> (Scene, NoiseReport) {
    let rate = if scene.fps.is_finite() && scene.fps > 0.0 {
        scene.fps / NOISE_REFERENCE_FPS
    } else {
        1.0
    };
    let sigma = (sane(params.sigma_frames) * rate).min(MAX_GAUSSIAN_SIGMA);
    let (root_std, joint_std) = (sane(params.root_std), sane(params.joint_std));
    let mut out = scene.clone();
    let persons = out
        .persons
        .iter_mut()
        .enumerate()
        .map(|(i, p)| {
            let mut rng = ChaCha20Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            noise_person(p, &mut rng, sigma, root_std, joint_std)
        })
        .collect();

    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    rng.set_stream(OBJECT_STREAM);
    let poses = &mut out.object.poses;
    let t = poses.len();
    let jitter = sane(params.object_jitter_std);
    if jitter > 0.0 {
        let a = jitter * 3f64.sqrt();
        for p in poses.iter_mut() {
            for axis in 0..3 {
                p.translation[axis] += rng.random_range(-a..a) as f32;
            }
        }
    }
    let mut taken: Vec<(usize, usize)> = Vec::new();
    let (mut stall_frames, mut spike_frames) = (Vec::new(), Vec::new());
    let stall_len = ((f64::from(params.object_stall_frames) * rate).round() as usize).max(1);
    for _ in 0..params.object_stalls {
        // Footprint: the genuine frame s, L frozen copies, the genuine jump frame s + L + 1.
        let Some(s) = place(&mut rng, t, stall_len + 2, &taken) else {
            continue;
        };
        taken.push((s, s + stall_len + 2));
        let held = poses[s];
        for (f, pose) in poses.iter_mut().enumerate().skip(s + 1).take(stall_len) {
            *pose = held;
            stall_frames.push(f as u32);
        }
    }
    let spike = sane(params.object_spike_size) as f32;
    for _ in 0..params.object_spikes {
        let Some(s) = place(&mut rng, t, 1, &taken) else {
            continue;
        };
        taken.push((s, s + 1));
        poses[s].translation += unit_vector(&mut rng) * spike;
        spike_frames.push(s as u32);
    }
    stall_frames.sort_unstable();
    spike_frames.sort_unstable();
    let mut object_frames: Vec<u32> = stall_frames.iter().chain(&spike_frames).copied().collect();
    object_frames.sort_unstable();
    object_frames.dedup();
    let report = NoiseReport {
        seed,
        sigma_frames: sigma,
        persons,
        stall_frames,
        spike_frames,
        object_frames,
    };
    (out, report)
}

#[cfg(test)]
#[path = "noise_tests.rs"]
mod tests;
