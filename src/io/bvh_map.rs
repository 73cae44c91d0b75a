//! The map from a BVH skeleton to the 22 HumanML3D body joints (`scene::JOINT_NAMES`).
//!
//! Each body joint is one BVH joint or a blend `(1 − t)·a + t·b` of two. In a manifest it is a
//! TOML table keyed by the 22 names, all required, no others:
//!
//! ```toml
//! [person.bvh-map]
//! pelvis = "Hips"
//! spine1 = { a = "Hips", b = "Chest", t = 0.6 }
//! # … the other 20 joints
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use glam::Vec3;
use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::DataError;
use super::bvh::Bvh;
use crate::scene::{JOINT_NAMES, NUM_BODY_JOINTS, joint_index};

/// Where one body joint comes from.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum JointSource {
    /// The position of one BVH joint.
    Joint(String),
    /// `(1 − t)·a + t·b` of two BVH joints, `t` in `[0, 1]`.
    Blend {
        /// First BVH joint.
        a: String,
        /// Second BVH joint.
        b: String,
        /// Blend weight of `b`.
        t: f32,
    },
}

impl JointSource {
    fn joint(name: &str) -> Self {
        JointSource::Joint(name.to_string())
    }

    fn blend(a: &str, b: &str, t: f32) -> Self {
        JointSource::Blend {
            a: a.to_string(),
            b: b.to_string(),
            t,
        }
    }
}

impl<'de> Deserialize<'de> for JointSource {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(SourceVisitor)
    }
}

struct SourceVisitor;

impl<'de> Visitor<'de> for SourceVisitor {
    type Value = JointSource;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a BVH joint name or a table `{ a = \"…\", b = \"…\", t = 0.5 }`")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<JointSource, E> {
        if v.is_empty() {
            return Err(E::custom("the BVH joint name is empty"));
        }
        Ok(JointSource::joint(v))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<JointSource, A::Error> {
        const FIELDS: &[&str] = &["a", "b", "t"];
        let (mut a, mut b, mut t): (Option<String>, Option<String>, Option<f64>) =
            (None, None, None);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "a" => a = Some(map.next_value()?),
                "b" => b = Some(map.next_value()?),
                "t" => t = Some(map.next_value()?),
                _ => return Err(de::Error::unknown_field(&key, FIELDS)),
            }
        }
        let a = a.ok_or_else(|| de::Error::missing_field("a"))?;
        let b = b.ok_or_else(|| de::Error::missing_field("b"))?;
        let t = t.ok_or_else(|| de::Error::missing_field("t"))?;
        if !(0.0..=1.0).contains(&t) {
            return Err(de::Error::custom(format!(
                "blend weight `t` = {t} must lie within 0 and 1"
            )));
        }
        Ok(JointSource::Blend { a, b, t: t as f32 })
    }
}

/// The source of each of the 22 body joints, in `JOINT_NAMES` order.
#[derive(Clone, Debug, PartialEq)]
pub struct JointMap {
    sources: Vec<JointSource>,
}

impl JointMap {
    /// The map for the CMU mocap BVH skeleton (`Hips`, `LHipJoint`, `LeftHip`, … `RThumb`).
    ///
    /// The spine joints are placed along `Hips → Chest → Chest2` at the fractions of the
    /// pelvis-to-neck height that SMPL's `spine1/2/3` have (≈ 0.22, 0.48, 0.58); the collars
    /// halfway between `LeftCollar` (which sits on `Chest2`) and `LeftShoulder`; the toes are
    /// `LeftToe`. No two of the 22 joints coincide.
    pub fn cmu() -> Self {
        use JointSource as S;
        let entries = [
            ("pelvis", S::joint("Hips")),
            ("left_hip", S::joint("LeftHip")),
            ("right_hip", S::joint("RightHip")),
            ("spine1", S::blend("Hips", "Chest", 0.6)),
            ("left_knee", S::joint("LeftKnee")),
            ("right_knee", S::joint("RightKnee")),
            ("spine2", S::blend("Chest", "Chest2", 0.35)),
            ("left_ankle", S::joint("LeftAnkle")),
            ("right_ankle", S::joint("RightAnkle")),
            ("spine3", S::blend("Chest", "Chest2", 0.65)),
            ("left_foot", S::joint("LeftToe")),
            ("right_foot", S::joint("RightToe")),
            ("neck", S::joint("Neck")),
            ("left_collar", S::blend("LeftCollar", "LeftShoulder", 0.5)),
            (
                "right_collar",
                S::blend("RightCollar", "RightShoulder", 0.5),
            ),
            ("head", S::joint("Head")),
            ("left_shoulder", S::joint("LeftShoulder")),
            ("right_shoulder", S::joint("RightShoulder")),
            ("left_elbow", S::joint("LeftElbow")),
            ("right_elbow", S::joint("RightElbow")),
            ("left_wrist", S::joint("LeftWrist")),
            ("right_wrist", S::joint("RightWrist")),
        ];
        JointMap {
            sources: entries.into_iter().map(|(_, s)| s).collect(),
        }
    }

    /// A map from `(body joint name, source)` entries: all 22 names exactly once, no others.
    pub fn from_entries(
        entries: impl IntoIterator<Item = (String, JointSource)>,
    ) -> Result<Self, String> {
        let mut slots: Vec<Option<JointSource>> = vec![None; NUM_BODY_JOINTS];
        for (name, source) in entries {
            let j = joint_index(&name).ok_or_else(|| {
                format!(
                    "unknown body joint `{name}`; the map's keys are the 22 HumanML3D joints \
                     (`pelvis`, `left_hip`, … `right_wrist`)"
                )
            })?;
            if slots[j].replace(source).is_some() {
                return Err(format!("body joint `{name}` is mapped twice"));
            }
        }
        let missing: Vec<String> = JOINT_NAMES
            .iter()
            .zip(&slots)
            .filter(|(_, s)| s.is_none())
            .map(|(n, _)| format!("`{n}`"))
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "the map lacks {}; all 22 body joints must be mapped",
                missing.join(", ")
            ));
        }
        Ok(JointMap {
            sources: slots.into_iter().flatten().collect(),
        })
    }

    /// The sources in `JOINT_NAMES` order.
    pub fn sources(&self) -> &[JointSource] {
        &self.sources
    }

    /// Resolve the names against `bvh`: per body joint `(a, b, t)` joint indices and weight.
    pub(crate) fn resolve(
        &self,
        bvh: &Bvh,
        err_path: &Path,
        field_prefix: &str,
    ) -> Result<Vec<(usize, usize, f32)>, DataError> {
        let lookup = |joint: usize, name: &str| {
            bvh.joint_index(name).ok_or_else(|| {
                let names: Vec<String> =
                    bvh.joints.iter().map(|j| format!("`{}`", j.name)).collect();
                DataError::invalid(
                    err_path,
                    format!("{field_prefix}.{}", JOINT_NAMES[joint]),
                    None,
                    format!(
                        "BVH joint `{name}` is not in `{}`; its joints are {} (set `bvh-map`)",
                        bvh.source.display(),
                        names.join(", ")
                    ),
                )
            })
        };
        self.sources
            .iter()
            .enumerate()
            .map(|(j, source)| match source {
                JointSource::Joint(name) => lookup(j, name).map(|i| (i, i, 0.0)),
                JointSource::Blend { a, b, t } => {
                    if !(0.0..=1.0).contains(t) {
                        return Err(DataError::invalid(
                            err_path,
                            format!("{field_prefix}.{}", JOINT_NAMES[j]),
                            None,
                            format!("blend weight `t` = {t} must lie within 0 and 1"),
                        ));
                    }
                    Ok((lookup(j, a)?, lookup(j, b)?, *t))
                }
            })
            .collect()
    }
}

/// The body joints of a parsed BVH through a [`JointMap`].
impl Bvh {
    /// The 22 body joints in HumanML3D order (`scene::JOINT_NAMES`), `T × 22` row-major,
    /// positions multiplied by `unit_scale` (e.g. 0.01 for a BVH in centimetres). Errors name
    /// the map entry whose BVH joint is missing.
    pub fn to_body_joints(&self, map: &JointMap, unit_scale: f32) -> Result<Vec<Vec3>, DataError> {
        self.to_body_joints_reporting(map, unit_scale, &self.source, "bvh-map")
    }

    /// [`Bvh::to_body_joints`] with errors reported on `err_path` under the key `field_prefix`
    /// (the manifest reader points them at the manifest's `bvh-map` table).
    pub(crate) fn to_body_joints_reporting(
        &self,
        map: &JointMap,
        unit_scale: f32,
        err_path: &Path,
        field_prefix: &str,
    ) -> Result<Vec<Vec3>, DataError> {
        if !(unit_scale.is_finite() && unit_scale > 0.0) {
            return Err(DataError::invalid(
                err_path,
                "bvh-scale",
                None,
                format!("`bvh-scale` must be a positive number, got {unit_scale}"),
            ));
        }
        let resolved = map.resolve(self, err_path, field_prefix)?;
        let n = self.joints.len();
        let global = self.global_positions();
        let mut out = Vec::with_capacity(self.frames.len() * resolved.len());
        for frame in global.chunks_exact(n) {
            for &(a, b, t) in &resolved {
                out.push(frame[a].lerp(frame[b], t) * unit_scale);
            }
        }
        Ok(out)
    }
}

impl Default for JointMap {
    fn default() -> Self {
        JointMap::cmu()
    }
}

impl Serialize for JointMap {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.sources.len()))?;
        for (name, source) in JOINT_NAMES.iter().zip(&self.sources) {
            map.serialize_entry(name, source)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for JointMap {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let entries = BTreeMap::<String, JointSource>::deserialize(deserializer)?;
        JointMap::from_entries(entries).map_err(de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CMU map as inline TOML lines, one per joint.
    fn full_table() -> String {
        JOINT_NAMES
            .iter()
            .zip(JointMap::cmu().sources())
            .map(|(n, s)| match s {
                JointSource::Joint(j) => format!("{n} = \"{j}\"\n"),
                JointSource::Blend { a, b, t } => {
                    format!("{n} = {{ a = \"{a}\", b = \"{b}\", t = {t} }}\n")
                }
            })
            .collect()
    }

    #[test]
    fn cmu_map_serialises_and_parses_back() {
        let text = toml::to_string(&JointMap::cmu()).expect("serialise");
        let back: JointMap = toml::from_str(&text).expect("parse");
        assert_eq!(back, JointMap::cmu());
    }

    #[test]
    fn cmu_map_round_trips_through_toml() {
        let text = full_table();
        assert!(text.contains("pelvis = \"Hips\""), "{text}");
        let back: JointMap = toml::from_str(&text).expect("parse");
        assert_eq!(back, JointMap::cmu());
    }

    #[test]
    fn missing_and_unknown_joints_are_named() {
        let text = full_table().replace("pelvis = \"Hips\"\n", "");
        let err = toml::from_str::<JointMap>(&text).expect_err("missing pelvis");
        assert!(err.to_string().contains("`pelvis`"), "{err}");
        let text = full_table() + "tail = \"Hips\"\n";
        let err = toml::from_str::<JointMap>(&text).expect_err("unknown tail");
        assert!(err.to_string().contains("`tail`"), "{err}");
    }

    #[test]
    fn blend_tables_are_checked() {
        let base = full_table().replace("pelvis = \"Hips\"\n", "");
        let bad_key = format!("{base}pelvis = {{ a = \"Hips\", b = \"Chest\", c = 0.5 }}\n");
        let err = toml::from_str::<JointMap>(&bad_key).expect_err("unknown c");
        assert!(err.to_string().contains("`c`"), "{err}");
        let bad_t = format!("{base}pelvis = {{ a = \"Hips\", b = \"Chest\", t = 2 }}\n");
        let err = toml::from_str::<JointMap>(&bad_t).expect_err("t out of range");
        assert!(err.to_string().contains("`t`"), "{err}");
        let int_t = format!("{base}pelvis = {{ a = \"Hips\", b = \"Chest\", t = 1 }}\n");
        let map = toml::from_str::<JointMap>(&int_t).expect("integer t");
        assert_eq!(map.sources()[0], JointSource::blend("Hips", "Chest", 1.0));
    }
}
