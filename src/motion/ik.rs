//! Two-bone inverse kinematics (shoulder–elbow–wrist) that keeps both bone lengths exactly.

use glam::Vec3;

/// Place the middle joint so the end joint reaches `target` (or as close as the bones allow).
///
/// `root`, `mid`, `end`: the current positions (the current `mid` decides the bend plane).
/// Returns the new `(mid, end)`; `|mid − root|` and `|end − mid|` equal their current values.
pub fn two_bone(root: Vec3, mid: Vec3, end: Vec3, target: Vec3) -> (Vec3, Vec3) {
    let l1 = (mid - root).length();
    let l2 = (end - mid).length();
    let to = target - root;
    let dist = to.length();
    if l1 < 1e-6 || l2 < 1e-6 || dist < 1e-6 {
        return (mid, end);
    }
    let u = to / dist;
    let d = dist.clamp((l1 - l2).abs() + 1e-5, l1 + l2 - 1e-5);
    // Bend direction: the current middle joint's offset from the root–target line.
    let rel = mid - root;
    let mut n = rel - u * rel.dot(u);
    if n.length_squared() < 1e-10 {
        n = u.any_orthonormal_vector();
    }
    let n = n.normalize();
    let a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
    let h = (l1 * l1 - a * a).max(0.0).sqrt();
    let new_mid = root + u * a + n * h;
    let new_end = root + u * d;
    (new_mid, new_end)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reachable_target_is_reached_and_lengths_kept() {
        let (s, e, w) = (
            Vec3::ZERO,
            Vec3::new(0.0, -0.3, 0.05),
            Vec3::new(0.0, -0.55, 0.0),
        );
        let target = Vec3::new(0.2, -0.35, 0.2);
        let (e2, w2) = two_bone(s, e, w, target);
        assert!((w2 - target).length() < 1e-4);
        assert!(((e2 - s).length() - (e - s).length()).abs() < 1e-5);
        assert!(((w2 - e2).length() - (w - e).length()).abs() < 1e-5);
        // The bend stays on the side of the original elbow (forward, +z).
        let u = target.normalize();
        let side = (e2 - u * e2.dot(u)).normalize();
        let orig = (e - u * e.dot(u)).normalize();
        assert!(side.dot(orig) > 0.0);
    }

    #[test]
    fn unreachable_target_straightens_the_arm_towards_it() {
        let (s, e, w) = (
            Vec3::ZERO,
            Vec3::new(0.0, -0.3, 0.0),
            Vec3::new(0.0, -0.6, 0.0),
        );
        let target = Vec3::new(2.0, 0.0, 0.0);
        let (e2, w2) = two_bone(s, e, w, target);
        assert!((w2 - Vec3::new(0.6, 0.0, 0.0)).length() < 1e-3);
        assert!(((e2 - s).length() - 0.3).abs() < 1e-5);
    }
}
