//! Settling of the chosen grasp (a mochi addition after SPEC §5's optimisation, on by default,
//! `settle = false` turns it off): the optimised hand often hovers a few millimetres off the
//! surface with some fingers open, because `E_dis` only pulls its 4 contact points. Settling
//! brings the rest of the hand into contact without letting it into the object:
//!
//! 0. **Push-out.** While some hand vertex is deeper than `push-depth` (1 cm; at most
//!    [`MAX_PUSHES`] times), the whole hand moves along `∇sdf` at the deepest vertex until that
//!    vertex is `tolerance` deep — a grasp that ended largely inside the object (e.g. from a
//!    noisy wrist inside it) comes out first; shallower contacts are left as optimised.
//! 1. **Palm approach.** `d` = the smallest object SDF value over the asset's palm vertices; when
//!    `touch < d < reach`, the whole hand moves by up to `d − touch` along `−∇sdf` at that
//!    vertex, as far as no hand vertex goes deeper than `tolerance` (bisection, 12 halvings).
//! 2. **Finger closing.** For each finger (index, middle, pinky, ring, thumb), its three joints
//!    flex together in increments of `flex-step` rad about their flexion axes (each joint only
//!    up to its flexion limit) while none of the finger's vertices (vertices whose largest skin
//!    weight is on one of its joints) is deeper than `tolerance`; the finger stops at the first
//!    increment that brings it within `touch` of the surface. A finger that does not touch within
//!    `max-flex` rad keeps its optimised pose (no fist in the air).
//!
//! Every value is in the object frame; the result only depends on the inputs (no randomness).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::geom::sdf::SdfGrid;
use crate::graph::step::{ParamError, check_non_negative, check_positive};
use crate::hand::{HandAsset, HandError, POSE_DIM, forward};

/// Most push-out moves (step 0).
pub const MAX_PUSHES: usize = 8;

/// Parameters of [`settle`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct SettleParams {
    /// Whether to settle at all (default true).
    pub enabled: bool,
    /// Distance that counts as touching (m, default 0.002).
    pub touch: f32,
    /// Deepest a hand vertex may go into the object (m, default 0.0015).
    pub tolerance: f32,
    /// Largest palm distance the palm approach bridges (m, default 0.04).
    pub reach: f32,
    /// Depth (m) from which a hand is pushed out of the object first (default 0.01).
    pub push_depth: f32,
    /// Flexion increment (rad, default 0.03).
    pub flex_step: f32,
    /// Most flexion added per finger joint (rad, default 1.2).
    pub max_flex: f32,
}

impl Default for SettleParams {
    fn default() -> Self {
        Self {
            enabled: true,
            touch: 0.002,
            tolerance: 0.0015,
            reach: 0.04,
            push_depth: 0.01,
            flex_step: 0.03,
            max_flex: 1.2,
        }
    }
}

impl SettleParams {
    /// An error naming the key for unusable values.
    pub fn check(&self) -> Result<(), ParamError> {
        check_non_negative("touch", self.touch)?;
        check_non_negative("tolerance", self.tolerance)?;
        check_non_negative("reach", self.reach)?;
        check_non_negative("push-depth", self.push_depth)?;
        check_non_negative("max-flex", self.max_flex)?;
        check_positive("flex-step", self.flex_step)
    }
}

/// The joint with the largest skin weight of every vertex.
fn owners(asset: &HandAsset) -> Vec<usize> {
    asset
        .weights
        .iter()
        .map(|w| {
            w.iter()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(0, |&(j, _)| j as usize)
        })
        .collect()
}

fn min_sdf<'a>(sdf: &SdfGrid, points: impl Iterator<Item = &'a Vec3>) -> f32 {
    points.map(|p| sdf.sample(*p)).fold(f32::INFINITY, f32::min)
}

/// The settled pose of `h` (see the module documentation); `h` itself when disabled.
pub fn settle(
    asset: &HandAsset,
    h: &[f32; POSE_DIM],
    sdf: &SdfGrid,
    p: &SettleParams,
) -> Result<[f32; POSE_DIM], HandError> {
    let mut h = *h;
    if !p.enabled {
        return Ok(h);
    }
    // 0. Push-out.
    for _ in 0..MAX_PUSHES {
        let posed = forward(asset, &h)?;
        let Some((d, at)) = posed
            .vertices
            .iter()
            .map(|v| (sdf.sample(*v), *v))
            .min_by(|a, b| a.0.total_cmp(&b.0))
        else {
            break;
        };
        if d >= -p.push_depth {
            break;
        }
        let n = sdf.gradient(at).normalize_or_zero();
        if n == Vec3::ZERO {
            break;
        }
        for k in 0..3 {
            h[3 + k] += n[k] * (-d - p.tolerance);
        }
        tracing::debug!(depth = -d, "settle: pushed out");
    }
    // 1. Palm approach.
    let posed = forward(asset, &h)?;
    let palm = asset
        .palm_vertices
        .iter()
        .filter_map(|&i| posed.vertices.get(i as usize))
        .map(|v| (sdf.sample(*v), *v))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    if let Some((d, at)) = palm
        && d > p.touch
        && d < p.reach
    {
        let n = sdf.gradient(at).normalize_or_zero();
        let moved = |t: f32| {
            let mut h2 = h;
            for k in 0..3 {
                h2[3 + k] -= n[k] * t;
            }
            h2
        };
        let clear = |t: f32| -> Result<bool, HandError> {
            let posed = forward(asset, &moved(t))?;
            Ok(min_sdf(sdf, posed.vertices.iter()) >= -p.tolerance)
        };
        let full = d - p.touch;
        let t = if n == Vec3::ZERO {
            0.0
        } else if clear(full)? {
            full
        } else {
            let (mut lo, mut hi) = (0.0f32, full);
            for _ in 0..12 {
                let mid = 0.5 * (lo + hi);
                if clear(mid)? {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        tracing::debug!(palm = d, moved = t, "settle: palm approach");
        h = moved(t);
    } else {
        tracing::debug!(palm = ?palm.map(|p| p.0), "settle: no palm approach");
    }
    // 2. Finger closing.
    let owner = owners(asset);
    for finger in 0..5 {
        let joints = [1 + 3 * finger, 2 + 3 * finger, 3 + 3 * finger];
        let verts: Vec<usize> = (0..owner.len())
            .filter(|&v| joints.contains(&owner[v]))
            .collect();
        let finger_min = |h: &[f32; POSE_DIM]| -> Result<f32, HandError> {
            let posed = forward(asset, h)?;
            Ok(min_sdf(sdf, verts.iter().map(|&v| &posed.vertices[v])))
        };
        if finger_min(&h)? <= p.touch {
            continue;
        }
        let start = h;
        let mut added = 0.0f32;
        let mut touched = false;
        while added + p.flex_step <= p.max_flex + 1e-6 {
            let mut h2 = h;
            let mut any = false;
            for &j in &joints {
                let Some(limit) = asset.limits.get(j - 1) else {
                    continue;
                };
                let o = 6 + 3 * (j - 1);
                let theta = [h2[o], h2[o + 1], h2[o + 2]];
                if limit.project(theta)[0] + p.flex_step > limit.upper[0] {
                    continue;
                }
                for k in 0..3 {
                    h2[o + k] += p.flex_step * limit.axes[0][k];
                }
                any = true;
            }
            if !any {
                break;
            }
            let m = finger_min(&h2)?;
            if m < -p.tolerance {
                break;
            }
            h = h2;
            added += p.flex_step;
            if m <= p.touch {
                touched = true;
                break;
            }
        }
        tracing::debug!(finger, added, touched, "settle: finger");
        if !touched {
            h = start;
        }
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::sdf::SdfParams;
    use crate::geom::shapes::centered_box;
    use crate::scene::Hand;

    /// A right hand palm down, `gap` above a 30 × 6 × 24 cm slab, fingers at the prior mean.
    fn setup(gap: f32) -> (HandAsset, SdfGrid, [f32; POSE_DIM]) {
        let asset = HandAsset::builtin(Hand::Right).unwrap();
        let slab = centered_box(Vec3::new(0.15, 0.03, 0.12));
        let sdf = SdfGrid::bake(
            &slab,
            &SdfParams {
                voxel: 0.01,
                ..SdfParams::default()
            },
        )
        .unwrap();
        let mut h = [0.0f32; POSE_DIM];
        h[6..].copy_from_slice(&asset.prior.mean);
        let posed = forward(&asset, &h).unwrap();
        let low = asset
            .palm_vertices
            .iter()
            .map(|&i| posed.vertices[i as usize].y)
            .fold(f32::INFINITY, f32::min);
        h[3] = 0.1;
        h[4] = 0.03 - low + gap;
        (asset, sdf, h)
    }

    fn deepest(asset: &HandAsset, sdf: &SdfGrid, h: &[f32; POSE_DIM]) -> f32 {
        let posed = forward(asset, h).unwrap();
        min_sdf(sdf, posed.vertices.iter())
    }

    #[test]
    fn a_hovering_hand_comes_down_to_touch_without_entering() {
        let (asset, sdf, h) = setup(0.02);
        let p = SettleParams::default();
        let s = settle(&asset, &h, &sdf, &p).unwrap();
        let d = deepest(&asset, &sdf, &s);
        assert!(d >= -p.tolerance - 5e-4, "deepest {d}");
        assert!(d <= p.touch + 1e-3, "still hovering: {d}");
        // Only the translation and the finger flexion changed; the wrist rotation did not.
        assert_eq!(&s[0..3], &h[0..3]);
        assert!(s[4] < h[4]);
    }

    #[test]
    fn a_hand_inside_the_object_is_pushed_out() {
        let (asset, sdf, h) = setup(-0.03);
        assert!(deepest(&asset, &sdf, &h) < -0.02);
        let p = SettleParams::default();
        let s = settle(&asset, &h, &sdf, &p).unwrap();
        let d = deepest(&asset, &sdf, &s);
        assert!(d >= -p.push_depth - 5e-4, "deepest {d}");
        assert!(s[4] > h[4], "moved up");
    }

    #[test]
    fn disabled_or_far_hands_are_left_alone() {
        let (asset, sdf, h) = setup(0.02);
        let off = SettleParams {
            enabled: false,
            ..SettleParams::default()
        };
        assert_eq!(settle(&asset, &h, &sdf, &off).unwrap(), h);
        let (asset, sdf, far) = setup(0.3);
        let s = settle(&asset, &far, &sdf, &SettleParams::default()).unwrap();
        assert_eq!(s, far, "30 cm off: no approach, no finger reaches");
    }

    #[test]
    fn settling_is_deterministic_and_idempotent_on_contact() {
        let (asset, sdf, h) = setup(0.01);
        let p = SettleParams::default();
        let a = settle(&asset, &h, &sdf, &p).unwrap();
        assert_eq!(a, settle(&asset, &h, &sdf, &p).unwrap());
        let b = settle(&asset, &a, &sdf, &p).unwrap();
        let moved: f32 = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum();
        assert!(moved < 0.2, "a settled hand moves again by {moved}");
    }
}
