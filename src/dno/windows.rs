//! Long sequences as overlapping windows (SPEC §6: 6-s windows with blended seams), and the
//! frame-rate conversion in and out of the prior's 20 fps.
//!
//! A window of `W` feature frames is made from `W + 1` joint frames and recovers `W` joint frames
//! (frame `t` of the window approximates input frame `start + t`). A sequence is first padded by
//! holding its last frame to at least `max(T + 1, W + 1)` frames, so that every real frame is
//! covered; windows start every `W − overlap` frames and the last one ends at the end.

use crate::geom::interp::{resample_dvec3, sample_cubic};
use glam::{DVec3, Vec3};

use super::objectives::J;

/// The start frames of the windows over `padded` joint frames (`padded ≥ window + 1`).
pub fn starts(padded: usize, window: usize, overlap: usize) -> Vec<usize> {
    let last = padded.saturating_sub(window + 1);
    let stride = window.saturating_sub(overlap).max(1);
    let mut out: Vec<usize> = (0..=last).step_by(stride).collect();
    if out.last() != Some(&last) {
        out.push(last);
    }
    out
}

/// The blend weight of frame `t` (0-based inside a window of `window` frames): a ramp over the
/// first and last `overlap` frames, always > 0.
pub fn blend_weight(t: usize, window: usize, overlap: usize) -> f32 {
    let ramp = (overlap + 1) as f32;
    let up = (t + 1) as f32 / ramp;
    let down = (window - t) as f32 / ramp;
    up.min(down).min(1.0)
}

/// `joints` (`T × 22`) held at the last frame to `frames` frames.
pub fn hold_pad(joints: &[Vec3], frames: usize) -> Vec<Vec3> {
    let mut out = joints.to_vec();
    let last = joints.len().checked_sub(J).map(|s| joints[s..].to_vec());
    if let Some(last) = last {
        while out.len() < frames * J {
            out.extend_from_slice(&last);
        }
    }
    out
}

/// Blend per-window joints (`starts[i]`, each `window × 22`) into `frames × 22`.
pub fn blend(
    windows: &[(usize, Vec<Vec3>)],
    frames: usize,
    window: usize,
    overlap: usize,
) -> Vec<Vec3> {
    let mut sum = vec![Vec3::ZERO; frames * J];
    let mut weight = vec![0.0f32; frames];
    for (start, joints) in windows {
        for t in 0..window {
            let f = start + t;
            if f >= frames {
                break;
            }
            let w = blend_weight(t, window, overlap);
            weight[f] += w;
            for j in 0..J {
                sum[f * J + j] += w * joints[t * J + j];
            }
        }
    }
    for f in 0..frames {
        if weight[f] > 0.0 {
            for j in 0..J {
                sum[f * J + j] /= weight[f];
            }
        }
    }
    sum
}

/// Per-joint Catmull-Rom resampling of `T × J` positions from `fps_in` to `fps_out`
/// ([`crate::geom::interp::resampled_len`] frames out).
pub fn resample(joints: &[Vec3], joints_per_frame: usize, fps_in: f64, fps_out: f64) -> Vec<Vec3> {
    let t = joints.len() / joints_per_frame.max(1);
    let mut out: Vec<Vec3> = Vec::new();
    for j in 0..joints_per_frame {
        let track: Vec<DVec3> = (0..t)
            .map(|f| joints[f * joints_per_frame + j].as_dvec3())
            .collect();
        let r = resample_dvec3(&track, fps_in, fps_out);
        if out.is_empty() {
            out = vec![Vec3::ZERO; r.len() * joints_per_frame];
        }
        for (f, p) in r.iter().enumerate() {
            out[f * joints_per_frame + j] = p.as_vec3();
        }
    }
    out
}

/// `series` (`T_s × J` at `fps_series`) sampled at exactly `frames` frames of `fps_out`
/// (frame `k` at time `k / fps_out`, clamped to the series' end).
pub fn sample_frames(
    series: &[Vec3],
    joints_per_frame: usize,
    fps_series: f64,
    frames: usize,
    fps_out: f64,
) -> Vec<Vec3> {
    let t = series.len() / joints_per_frame.max(1);
    let mut out = vec![Vec3::ZERO; frames * joints_per_frame];
    for j in 0..joints_per_frame {
        let track: Vec<DVec3> = (0..t)
            .map(|f| series[f * joints_per_frame + j].as_dvec3())
            .collect();
        for k in 0..frames {
            let s = k as f64 * fps_series / fps_out;
            if let Some(p) = sample_cubic(&track, s) {
                out[k * joints_per_frame + j] = p.as_vec3();
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_cover_every_frame_and_end_at_the_end() {
        for padded in [121, 122, 200, 241, 300, 1000] {
            let s = starts(padded, 120, 20);
            assert_eq!(s[0], 0);
            assert_eq!(*s.last().unwrap() + 121, padded);
            for w in s.windows(2) {
                assert!(w[1] > w[0] && w[1] - w[0] <= 100, "{s:?}");
            }
        }
    }

    #[test]
    fn blending_constant_windows_gives_the_constant() {
        let frames = 250;
        let s = starts(frames + 1, 120, 30);
        let windows: Vec<(usize, Vec<Vec3>)> = s
            .iter()
            .map(|&st| (st, vec![Vec3::splat(2.5); 120 * J]))
            .collect();
        let out = blend(&windows, frames, 120, 30);
        assert!(out.iter().all(|p| (*p - Vec3::splat(2.5)).length() < 1e-5));
    }

    #[test]
    fn blend_weights_ramp_and_stay_positive() {
        assert!((blend_weight(0, 120, 9) - 0.1).abs() < 1e-6);
        assert_eq!(blend_weight(60, 120, 9), 1.0);
        assert!((blend_weight(119, 120, 9) - 0.1).abs() < 1e-6);
        assert!((0..120).all(|t| blend_weight(t, 120, 30) > 0.0));
    }

    #[test]
    fn resampling_out_and_back_keeps_a_smooth_track() {
        // 3 s of a joint moving on a parabola at 30 fps → 20 fps → 30 fps.
        let frames = 91;
        let joints: Vec<Vec3> = (0..frames)
            .map(|f| {
                let t = f as f32 / 30.0;
                Vec3::new(t, 0.5 * t * t, 1.0)
            })
            .collect();
        let at20 = resample(&joints, 1, 30.0, 20.0);
        assert_eq!(at20.len(), 61);
        let back = sample_frames(&at20, 1, 20.0, frames, 30.0);
        for (a, b) in joints.iter().zip(&back) {
            assert!((*a - *b).length() < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn hold_pad_repeats_the_last_frame() {
        let joints: Vec<Vec3> = (0..2 * J).map(|i| Vec3::splat(i as f32)).collect();
        let out = hold_pad(&joints, 4);
        assert_eq!(out.len(), 4 * J);
        assert_eq!(&out[3 * J..], &joints[J..]);
    }
}
