//! Inter-person penetration, *InterPene* (SPEC §7): the percentage of frames in which a collision
//! sphere of one person overlaps a collision sphere of another.
//!
//! Each person carries spheres centred on body joints ([`DEFAULT_SPHERES`]): the SPEC §6 `L_col`
//! spheres — collars and shoulders 5 cm, head 10 cm — plus torso spheres chosen here: pelvis and
//! spine1/2/3 10 cm each. 10 cm is about half the front-to-back depth of an adult trunk at those
//! joints, so two trunks only "overlap" once they are really inside each other; a hug or a
//! shoulder-to-shoulder carry, where bodies touch, stays clear. Two spheres overlap when the
//! distance of their centres is strictly less than the sum of their radii. Every unordered pair of
//! the `N` persons is tested; a frame counts once however many spheres overlap in it.
//!
//! Persons are `T × J` joint positions in metres (`J ≥ 18` for the default spheres); all persons
//! must have the same `T` ([`ShapeError`] otherwise). A non-finite joint never overlaps.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::pose::{ShapeError, checked_frames, require_joint};
use crate::scene::{
    HEAD, LEFT_COLLAR, LEFT_SHOULDER, PELVIS, Person, RIGHT_COLLAR, RIGHT_SHOULDER, SPINE1, SPINE2,
    SPINE3,
};

/// A collision sphere: centred on a joint, radius in metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sphere {
    /// Joint index (HumanML3D order).
    pub joint: usize,
    /// Radius, metres.
    pub radius: f32,
}

/// The default spheres: pelvis, spine1–3 (10 cm, this module's choice), collars and shoulders
/// (5 cm) and head (10 cm) (SPEC §6 `L_col`).
pub const DEFAULT_SPHERES: [Sphere; 9] = [
    Sphere {
        joint: PELVIS,
        radius: 0.10,
    },
    Sphere {
        joint: SPINE1,
        radius: 0.10,
    },
    Sphere {
        joint: SPINE2,
        radius: 0.10,
    },
    Sphere {
        joint: SPINE3,
        radius: 0.10,
    },
    Sphere {
        joint: LEFT_COLLAR,
        radius: 0.05,
    },
    Sphere {
        joint: RIGHT_COLLAR,
        radius: 0.05,
    },
    Sphere {
        joint: HEAD,
        radius: 0.10,
    },
    Sphere {
        joint: LEFT_SHOULDER,
        radius: 0.05,
    },
    Sphere {
        joint: RIGHT_SHOULDER,
        radius: 0.05,
    },
];

/// Common frame count of `persons`, checking that every person has every sphere joint.
fn common_frames(persons: &[Person], spheres: &[Sphere]) -> Result<usize, ShapeError> {
    let max_joint = spheres.iter().map(|s| s.joint).max();
    let mut frames = None;
    for p in persons {
        let t = match max_joint {
            Some(j) => require_joint(p, j, "InterPene")?,
            None => checked_frames(p)?,
        };
        match frames {
            None => frames = Some(t),
            Some(t0) if t0 != t => {
                return Err(ShapeError::Mismatch {
                    what: format!("frame counts of `{}` and `{}`", persons[0].name, p.name),
                    left: t0,
                    right: t,
                });
            }
            Some(_) => {}
        }
    }
    Ok(frames.unwrap_or(0))
}

/// Whether any sphere of `a` overlaps any sphere of `b` at frame `t`.
fn overlap(a: &Person, b: &Person, t: usize, spheres: &[Sphere]) -> bool {
    let centre = |p: &Person, s: &Sphere| -> Vec3 { p.joint(t, s.joint) };
    spheres.iter().any(|sa| {
        let ca = centre(a, sa);
        spheres
            .iter()
            .any(|sb| ca.distance(centre(b, sb)) < sa.radius + sb.radius)
    })
}

/// Per-frame collision flags, `T` long: `true` where some pair of persons overlaps.
/// Fewer than two persons: all `false`.
pub fn collision_frames(persons: &[Person], spheres: &[Sphere]) -> Result<Vec<bool>, ShapeError> {
    let t = common_frames(persons, spheres)?;
    Ok((0..t)
        .map(|f| {
            persons
                .iter()
                .enumerate()
                .any(|(i, a)| persons[i + 1..].iter().any(|b| overlap(a, b, f, spheres)))
        })
        .collect())
}

/// InterPene with custom spheres: % (0–100) of the `T` frames with a collision. NaN when
/// `T = 0`; 0 with fewer than two persons.
pub fn inter_penetration_with(persons: &[Person], spheres: &[Sphere]) -> Result<f64, ShapeError> {
    let flags = collision_frames(persons, spheres)?;
    if flags.is_empty() {
        return Ok(f64::NAN);
    }
    Ok(flags.iter().filter(|c| **c).count() as f64 / flags.len() as f64 * 100.0)
}

/// InterPene with [`DEFAULT_SPHERES`], % of frames (0–100).
pub fn inter_penetration(persons: &[Person]) -> Result<f64, ShapeError> {
    inter_penetration_with(persons, &DEFAULT_SPHERES)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::NUM_BODY_JOINTS;

    /// A person whose every joint sits at `base(t) + (0, 0.1·j, 0)`.
    fn person(name: &str, t: usize, base: impl Fn(usize) -> Vec3) -> Person {
        let j = NUM_BODY_JOINTS;
        Person {
            name: name.into(),
            num_joints: j,
            joints: (0..t * j)
                .map(|i| base(i / j) + Vec3::Y * (0.1 * (i % j) as f32))
                .collect(),
            rotations: None,
        }
    }

    #[test]
    fn apart_and_overlapping() {
        // b approaches a along x: 1 m, 0.5 m, 0.19 m (< 0.10 + 0.10), 0.5 m.
        let xs = [1.0, 0.5, 0.19, 0.5];
        let a = person("a", 4, |_| Vec3::ZERO);
        let b = person("b", 4, |t| Vec3::X * xs[t]);
        assert_eq!(
            collision_frames(&[a.clone(), b.clone()], &DEFAULT_SPHERES).unwrap(),
            vec![false, false, true, false]
        );
        assert_eq!(inter_penetration(&[a.clone(), b.clone()]).unwrap(), 25.0);
        // Only the 5 cm shoulder spheres: 0.19 m > 0.10 m, no collision.
        let shoulders = [Sphere {
            joint: 16,
            radius: 0.05,
        }];
        assert_eq!(inter_penetration_with(&[a, b], &shoulders).unwrap(), 0.0);
    }

    #[test]
    fn all_pairs_are_tested() {
        // Three persons: a and b far apart, c collides with b in frames 1 and 2 only.
        let a = person("a", 4, |_| Vec3::ZERO);
        let b = person("b", 4, |_| Vec3::X * 2.0);
        let c = person("c", 4, |t| {
            Vec3::X * if t == 1 || t == 2 { 2.1 } else { 3.0 }
        });
        assert_eq!(inter_penetration(&[a, b, c]).unwrap(), 50.0);
    }

    #[test]
    fn single_person_and_empty() {
        let a = person("a", 5, |_| Vec3::ZERO);
        assert_eq!(inter_penetration(std::slice::from_ref(&a)).unwrap(), 0.0);
        assert!(inter_penetration(&[]).unwrap().is_nan());
        let e = person("e", 0, |_| Vec3::ZERO);
        assert!(inter_penetration(&[e.clone(), e]).unwrap().is_nan());
    }

    #[test]
    fn shape_errors() {
        let a = person("a", 5, |_| Vec3::ZERO);
        let b = person("b", 6, |_| Vec3::ZERO);
        assert!(matches!(
            inter_penetration(&[a.clone(), b]),
            Err(ShapeError::Mismatch { .. })
        ));
        let small = Person {
            name: "s".into(),
            num_joints: 3,
            joints: vec![Vec3::ZERO; 15],
            rotations: None,
        };
        assert!(matches!(
            inter_penetration(&[a, small]),
            Err(ShapeError::MissingJoint { joint: 17, .. })
        ));
    }

    #[test]
    fn non_finite_joints_never_collide() {
        let a = person("a", 2, |_| Vec3::ZERO);
        let b = person("b", 2, |_| Vec3::NAN);
        assert_eq!(inter_penetration(&[a, b]).unwrap(), 0.0);
    }
}
