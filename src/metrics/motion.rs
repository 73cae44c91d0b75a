//! Motion-quality metrics (SPEC §7): jitter *(DNO)*, foot skate *(OMOMO)* and skating ratio
//! *(DNO / GMD)*.
//!
//! Persons are `T × num_joints` joint positions in metres, y up, ground y = 0 (SPEC §1); the foot
//! metrics need the 22 body joints (`num_joints ≥ 12`). All arithmetic is in f64. Invalid input
//! (a rate that is not finite and positive, or missing foot joints) gives NaN, which the table
//! writer shows as missing; too-short sequences give 0.

use glam::DVec3;

use crate::scene::{ANKLES, Person, TOES};

/// Height threshold `H` of the ankles for foot skate (m) *(OMOMO)*.
pub const FS_ANKLE_HEIGHT: f64 = 0.08;
/// Height threshold `H` of the toes for foot skate (m) *(OMOMO)*.
pub const FS_TOE_HEIGHT: f64 = 0.04;
/// Frame rate at which OMOMO's foot skate is defined; other rates are converted to it.
pub const FS_REFERENCE_FPS: f64 = 30.0;
/// Toe height below which a foot is on the ground for the skating ratio (m) *(GMD)*.
pub const SKATE_HEIGHT: f64 = 0.05;
/// Horizontal toe speed above which a grounded foot skates (m/s) *(GMD)*.
pub const SKATE_SPEED: f64 = 0.5;
/// Width (frames) of the centred moving average of the toe speed *(GMD)*.
pub const SKATE_WINDOW: usize = 5;

fn rate_ok(fps: f64) -> bool {
    fps.is_finite() && fps > 0.0
}

/// Trajectory of joint `j` in f64, `T` long.
fn track(p: &Person, j: usize) -> Vec<DVec3> {
    (0..p.frames()).map(|t| p.joint(t, j).as_dvec3()).collect()
}

/// Horizontal (xz) distance between two points.
fn horizontal(a: DVec3, b: DVec3) -> f64 {
    (b.x - a.x).hypot(b.z - a.z)
}

/// Jitter *(DNO)*: mean over `t = 0 … T−4` and every joint of
/// `‖x_{t+3} − 3x_{t+2} + 3x_{t+1} − x_t‖·fps³`, m/s³. 0 when `T < 4` or there are no joints.
pub fn jitter(track: &Person, fps: f64) -> f64 {
    if !rate_ok(fps) {
        return f64::NAN;
    }
    let (t, j) = (track.frames(), track.num_joints);
    if t < 4 || j == 0 {
        return 0.0;
    }
    let x = |f: usize, k: usize| track.joint(f, k).as_dvec3();
    let mut sum = 0.0;
    for f in 0..t - 3 {
        for k in 0..j {
            sum += (x(f + 3, k) - 3.0 * x(f + 2, k) + 3.0 * x(f + 1, k) - x(f, k)).length();
        }
    }
    sum / ((t - 3) * j) as f64 * fps * fps * fps
}

/// OMOMO's per-joint term: `Σ_{t=0}^{T−2} ‖xz_{t+1} − xz_t‖·(2 − 2^{h_t/H})` over the frames with
/// `h_t < H`, divided by `T`.
fn skate_term(x: &[DVec3], height: f64) -> f64 {
    let sum: f64 = x
        .windows(2)
        .filter(|w| w[0].y < height)
        .map(|w| horizontal(w[0], w[1]) * (2.0 - (w[0].y / height).exp2()))
        .sum();
    sum / x.len() as f64
}

/// Foot skate *(OMOMO)*, mm: for the ankles (joints 7, 8; `H` = 8 cm) and the toes (10, 11;
/// `H` = 4 cm), `Σ_t ‖xz_{t+1} − xz_t‖·(2 − 2^{h/H})` over the frames with `h < H`, divided by `T`,
/// × 1000, mean of the four joints.
///
/// Conventions: `h` is the height of the joint at the **first** frame of each displacement,
/// `h = y_t` (as OMOMO's `pos[:-1]`). The weight is `1` on the ground, falls to `0` as `h → H`
/// (it lies in `(0, 1]` for `h ∈ [0, H)`, and in `(1, 2)` below the ground) and is 0 for
/// `h ≥ H`. Per-frame displacements are converted to the OMOMO rate of 30 fps (× `fps / 30`), so
/// the value does not depend on the frame rate and equals OMOMO's at 30 fps. 0 when `T < 2`.
pub fn foot_skate(person: &Person, fps: f64) -> f64 {
    if !rate_ok(fps) || person.num_joints <= TOES[1] {
        return f64::NAN;
    }
    if person.frames() < 2 {
        return 0.0;
    }
    let joints = [
        (ANKLES[0], FS_ANKLE_HEIGHT),
        (TOES[0], FS_TOE_HEIGHT),
        (ANKLES[1], FS_ANKLE_HEIGHT),
        (TOES[1], FS_TOE_HEIGHT),
    ];
    let total: f64 = joints
        .iter()
        .map(|&(j, h)| skate_term(&track(person, j), h))
        .sum();
    total / 4.0 * 1000.0 * fps / FS_REFERENCE_FPS
}

/// Skating ratio *(DNO / GMD `calculate_skating_ratio`)*, in `[0, 1]`: the fraction of the `T − 1`
/// frame pairs `(t, t+1)` in which at least one toe (joints 10, 11) is below 5 cm at both `t` and
/// `t+1` and its horizontal speed `‖xz_{t+1} − xz_t‖·fps` exceeds 0.5 m/s, both on that pair and
/// as the centred 5-pair moving average (zero padded at the ends, as scipy's
/// `uniform_filter1d(mode="constant")`). At 20 fps (HumanML3D) 0.5 m/s is 2.5 cm per frame.
/// 0 when `T < 2`.
pub fn skating_ratio(person: &Person, fps: f64) -> f64 {
    if !rate_ok(fps) || person.num_joints <= TOES[1] {
        return f64::NAN;
    }
    let t = person.frames();
    if t < 2 {
        return 0.0;
    }
    let mut skating = vec![false; t - 1];
    for toe in TOES {
        let x = track(person, toe);
        let speed: Vec<f64> = x.windows(2).map(|w| horizontal(w[0], w[1]) * fps).collect();
        let half = SKATE_WINDOW / 2;
        for (i, s) in skating.iter_mut().enumerate() {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(speed.len());
            let avg = speed[lo..hi].iter().sum::<f64>() / SKATE_WINDOW as f64;
            let grounded = x[i].y < SKATE_HEIGHT && x[i + 1].y < SKATE_HEIGHT;
            *s |= grounded && speed[i] > SKATE_SPEED && avg > SKATE_SPEED;
        }
    }
    skating.iter().filter(|s| **s).count() as f64 / (t - 1) as f64
}

/// The motion metrics of one person, in the column order of the `metrics` step: jitter, foot
/// skate, skating ratio in %.
pub fn person_row(p: &Person, fps: f64) -> [f64; 3] {
    [
        jitter(p, fps),
        foot_skate(p, fps),
        100.0 * skating_ratio(p, fps),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::NUM_BODY_JOINTS;
    use glam::Vec3;

    /// A person whose joint `j` at frame `f` is `pos(f, j)`.
    fn person(t: usize, pos: impl Fn(usize, usize) -> Vec3) -> Person {
        let j = NUM_BODY_JOINTS;
        Person {
            name: "p".into(),
            num_joints: j,
            joints: (0..t * j).map(|i| pos(i / j, i % j)).collect(),
            rotations: None,
        }
    }

    #[test]
    fn static_person_is_all_zero() {
        let p = person(40, |_, j| Vec3::new(0.1 * j as f32, 0.0, 0.0));
        assert_eq!(jitter(&p, 30.0), 0.0);
        assert_eq!(foot_skate(&p, 30.0), 0.0);
        assert_eq!(skating_ratio(&p, 30.0), 0.0);
    }

    #[test]
    fn cubic_trajectory_jitter() {
        // x(s) = s³ with s = f / fps seconds: the third difference is 6 / fps³ exactly, so the
        // jitter is 6 m/s³ for every joint and frame.
        let fps = 10.0;
        let p = person(12, |f, _| Vec3::new((f as f32 / 10.0).powi(3), 0.0, 0.0));
        assert!((jitter(&p, fps) - 6.0).abs() < 1e-4, "{}", jitter(&p, fps));
        assert_eq!(jitter(&person(3, |f, _| Vec3::splat(f as f32)), fps), 0.0);
        assert!(jitter(&p, 0.0).is_nan());
    }

    #[test]
    fn foot_sliding_on_the_ground() {
        // Every joint slides along x at 0.3 m/s on the ground (y = 0), 31 frames at 30 fps:
        // 30 displacements of 0.01 m with weight 2 − 2⁰ = 1 → Σ = 0.3 m; / T = 0.3 / 31;
        // × 1000 = 9.677419… mm for each of the four joints, hence also for their mean.
        let p = person(31, |f, _| Vec3::new(0.01 * f as f32, 0.0, 0.0));
        let want = 0.3 / 31.0 * 1000.0;
        assert!(
            (foot_skate(&p, 30.0) - want).abs() < 1e-4,
            "{}",
            foot_skate(&p, 30.0)
        );
        // The same frames read at 60 fps move twice as fast (0.6 m/s): twice the skate.
        assert!((foot_skate(&p, 60.0) - 2.0 * want).abs() < 1e-3);
    }

    #[test]
    fn foot_skate_height_weight() {
        // At h = 2 cm the ankle weight is 2 − 2^{1/4}, the toe weight 2 − 2^{1/2}; 11 frames,
        // 10 displacements of 1 cm along z → per joint Σ = 0.1·w, / 11, × 1000.
        let p = person(11, |f, _| Vec3::new(0.0, 0.02, 0.01 * f as f32));
        let (wa, wt) = (2.0 - 2f64.powf(0.25), 2.0 - 2f64.sqrt());
        let want = (2.0 * wa + 2.0 * wt) / 4.0 * 0.1 / 11.0 * 1000.0;
        assert!((foot_skate(&p, 30.0) - want).abs() < 1e-4);
    }

    #[test]
    fn lifted_foot_has_no_skate() {
        let p = person(31, |f, _| Vec3::new(0.05 * f as f32, 0.081, 0.0));
        assert_eq!(foot_skate(&p, 30.0), 0.0);
        // Toes at 5 cm only: above H_toe = 4 cm and ankles above 8 cm → no skate either.
        let p = person(31, |f, j| {
            let y = if j == 7 || j == 8 { 0.09 } else { 0.05 };
            Vec3::new(0.05 * f as f32, y, 0.0)
        });
        assert_eq!(foot_skate(&p, 30.0), 0.0);
        assert_eq!(skating_ratio(&p, 30.0), 0.0);
    }

    #[test]
    fn skating_ratio_of_a_sliding_toe() {
        // 1 m/s at 20 fps = 5 cm per frame: every pair skates, even the zero-padded ends
        // (averages 0.6 and 0.8 m/s).
        let fast = person(21, |f, _| Vec3::new(0.05 * f as f32, 0.01, 0.0));
        assert_eq!(skating_ratio(&fast, 20.0), 1.0);
        // 0.6 m/s: the end averages are 0.36 and 0.48 m/s < 0.5 → pairs 0, 1, 18, 19 excluded,
        // 16 of 20 pairs skate.
        let slow = person(21, |f, _| Vec3::new(0.03 * f as f32, 0.01, 0.0));
        assert!((skating_ratio(&slow, 20.0) - 0.8).abs() < 1e-12);
        // Below 0.5 m/s: none.
        let walk = person(21, |f, _| Vec3::new(0.02 * f as f32, 0.01, 0.0));
        assert_eq!(skating_ratio(&walk, 20.0), 0.0);
    }

    #[test]
    fn too_few_joints_is_nan() {
        let p = Person {
            name: "p".into(),
            num_joints: 3,
            joints: vec![Vec3::ZERO; 30],
            rotations: None,
        };
        assert!(foot_skate(&p, 30.0).is_nan());
        assert!(skating_ratio(&p, 30.0).is_nan());
        assert_eq!(jitter(&p, 30.0), 0.0);
    }
}
