//! The hand asset: rest mesh, skinning weights, joints and derived data, in the wrist-local frame
//! documented in [`crate::hand`]. Stored as one JSON file (`assets/hand/right_hand.json`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{HandError, NUM_FINGER_JOINTS, NUM_JOINTS, PARENTS};
use crate::scene::Hand;

/// Current asset format version.
///
/// Changelog:
/// - 1: first version (MakeHuman hm08 right hand, 16 MANO-ordered joints, one JSON file).
pub const FORMAT_VERSION: u32 = 1;

/// The committed asset `assets/hand/right_hand.json`, embedded at compile time.
pub const BUILTIN_RIGHT_JSON: &str = include_str!("../../assets/hand/right_hand.json");

/// Anatomical limits of one finger joint. The rotation vector `θ_j` (3 of the 45 finger
/// components of `h`, wrist-local axes) is projected onto `axes`: component `k` is
/// `axes[k] · θ_j` and must lie in `[lower[k], upper[k]]` (radians).
/// `axes[0]` = flexion (positive curls towards the palm), `axes[1]` = abduction,
/// `axes[2]` = twist (the bone direction); the rows are orthonormal and right-handed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimit {
    pub axes: [[f32; 3]; 3],
    pub lower: [f32; 3],
    pub upper: [f32; 3],
}

impl JointLimit {
    /// Anatomical components `axes · θ`.
    pub fn project(&self, theta: [f32; 3]) -> [f32; 3] {
        let d = |a: [f32; 3]| a[0] * theta[0] + a[1] * theta[1] + a[2] * theta[2];
        [d(self.axes[0]), d(self.axes[1]), d(self.axes[2])]
    }

    /// DexGraspNet-style `E_joints` term: sum of the amounts outside `[lower, upper]`.
    pub fn violation(&self, theta: [f32; 3]) -> f32 {
        let p = self.project(theta);
        (0..3)
            .map(|k| (self.lower[k] - p[k]).max(0.0) + (p[k] - self.upper[k]).max(0.0))
            .sum()
    }
}

/// A self-penetration keypoint: a sphere rigidly attached to `joint`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keypoint {
    /// Rest position, wrist-local (m).
    pub position: [f32; 3],
    /// Radius (m): the distance to the nearest rest-mesh vertex.
    pub radius: f32,
    /// Joint (MANO order) that carries the keypoint.
    pub joint: usize,
    /// 0 = palm, 1..=5 = index, middle, pinky, ring, thumb.
    pub finger: usize,
}

/// Diagonal Gaussian prior over the 45 finger components of `h` (`E_prior = ‖(θ−μ)/σ‖²`).
/// μ is a relaxed, slightly flexed pose; σ comes from the anatomical ranges (range / 4, mapped
/// onto the wrist-local axes as the diagonal of the rotated covariance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PosePrior {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl PosePrior {
    /// `‖(θ−μ)/σ‖²` for the 45 finger components.
    pub fn energy(&self, theta: &[f32]) -> f32 {
        theta
            .iter()
            .zip(&self.mean)
            .zip(&self.std)
            .map(|((t, m), s)| ((t - m) / s).powi(2))
            .sum()
    }
}

/// The hand model. All positions are wrist-local metres (see [`crate::hand`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandAsset {
    pub format_version: u32,
    pub side: Hand,
    /// Provenance and licence note.
    pub source: String,
    /// Human-readable description of the frame.
    pub frame: String,
    /// MANO-ordered joint names (16).
    pub joint_names: Vec<String>,
    /// Parent of each joint (`None` for the wrist).
    pub parents: Vec<Option<usize>>,
    /// Rest joint positions (bone heads), wrist at the origin.
    pub joints: Vec<[f32; 3]>,
    /// Rest fingertip positions (tails of the distal bones): index, middle, pinky, ring, thumb.
    pub tips: Vec<[f32; 3]>,
    /// Rest vertices.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles (counter-clockwise seen from outside).
    pub faces: Vec<[u32; 3]>,
    /// Sparse skin weights per vertex: `(joint, weight)` pairs summing to 1.
    pub weights: Vec<Vec<(u8, f32)>>,
    /// Limits of the 15 finger joints (MANO order, joint 1..=15).
    pub limits: Vec<JointLimit>,
    /// ~100 palm-side vertex indices (proximity features).
    pub palm_vertices: Vec<u32>,
    /// ~80 contact-candidate vertex indices (finger pads and palm).
    pub contact_vertices: Vec<u32>,
    /// Self-penetration keypoints.
    pub keypoints: Vec<Keypoint>,
    /// Keypoint index pairs tested by `E_spen` (different fingers, apart at rest).
    pub keypoint_pairs: Vec<(u16, u16)>,
    /// Pose prior over the 45 finger components.
    pub prior: PosePrior,
    /// Rest local axes (rows: x, y, z) expressed in the MakeHuman body frame (metres, y up,
    /// facing +z): body position = `body_wrist_position + Σ_i local_i · body_wrist_axes[i]`.
    pub body_wrist_axes: [[f32; 3]; 3],
    /// Rest wrist position in the MakeHuman body frame (m, y up, feet near y = −0.82).
    pub body_wrist_position: [f32; 3],
}

impl HandAsset {
    /// Reads and validates a JSON asset.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, HandError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| HandError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, path)
    }

    /// Parses and validates JSON text; `path` is only used in error messages.
    pub fn from_json(text: &str, path: &Path) -> Result<Self, HandError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let asset: HandAsset = serde_path_to_error::deserialize(de).map_err(|e| {
            let field = e.path().to_string();
            HandError::invalid(path, field, e.into_inner().to_string())
        })?;
        asset.validate(path)?;
        Ok(asset)
    }

    /// Validates and writes the asset as compact JSON.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), HandError> {
        let path = path.as_ref();
        self.validate(path)?;
        let text = serde_json::to_string(self).map_err(|source| HandError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        // Atomic: write a temporary file beside the target, then rename it over.
        let io = |source| HandError::Io {
            path: path.to_path_buf(),
            source,
        };
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(io)?;
        std::io::Write::write_all(&mut tmp, text.as_bytes()).map_err(io)?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let perms = std::fs::Permissions::from_mode(0o644);
            tmp.as_file().set_permissions(perms).map_err(io)?;
        }
        tmp.persist(path).map_err(|e| io(e.error))?;
        Ok(())
    }

    /// Checks counts, index ranges, finiteness, weight sums and limit ordering.
    pub fn validate(&self, path: &Path) -> Result<(), HandError> {
        let bad = |field: &str, msg: String| Err(HandError::invalid(path, field, msg));
        if self.format_version != FORMAT_VERSION {
            return bad(
                "format_version",
                format!("{} (expected {FORMAT_VERSION})", self.format_version),
            );
        }
        if self.joint_names.len() != NUM_JOINTS {
            return bad(
                "joint_names",
                format!("{} names, expected {NUM_JOINTS}", self.joint_names.len()),
            );
        }
        if self.parents.as_slice() != PARENTS.as_slice() {
            return bad("parents", "not the MANO kinematic tree".into());
        }
        if self.joints.len() != NUM_JOINTS {
            return bad(
                "joints",
                format!("{} joints, expected {NUM_JOINTS}", self.joints.len()),
            );
        }
        if self.tips.len() != 5 {
            return bad("tips", format!("{} tips, expected 5", self.tips.len()));
        }
        let finite = |p: &[f32; 3]| p.iter().all(|x| x.is_finite());
        for (field, pts) in [
            ("joints", &self.joints),
            ("tips", &self.tips),
            ("vertices", &self.vertices),
        ] {
            if let Some(i) = pts.iter().position(|p| !finite(p)) {
                return bad(field, format!("entry {i} is not finite"));
            }
        }
        let n = self.vertices.len();
        if n == 0 || self.faces.is_empty() {
            return bad("vertices", "empty mesh".into());
        }
        if let Some(i) = self
            .faces
            .iter()
            .position(|f| f.iter().any(|&v| v as usize >= n))
        {
            return bad("faces", format!("face {i} has a vertex index >= {n}"));
        }
        if self.weights.len() != n {
            return bad(
                "weights",
                format!("{} entries for {n} vertices", self.weights.len()),
            );
        }
        for (i, w) in self.weights.iter().enumerate() {
            if w.is_empty() {
                return bad("weights", format!("vertex {i} has no weights"));
            }
            let mut sum = 0.0f32;
            for &(j, x) in w {
                if j as usize >= NUM_JOINTS || !x.is_finite() || x < 0.0 {
                    return bad("weights", format!("vertex {i}: bad pair ({j}, {x})"));
                }
                sum += x;
            }
            if (sum - 1.0).abs() > 1e-4 {
                return bad("weights", format!("vertex {i}: weights sum to {sum}"));
            }
        }
        if self.limits.len() != NUM_FINGER_JOINTS {
            return bad(
                "limits",
                format!("{} limits, expected {NUM_FINGER_JOINTS}", self.limits.len()),
            );
        }
        for (i, l) in self.limits.iter().enumerate() {
            if (0..3).any(|k| l.lower[k].partial_cmp(&l.upper[k]) != Some(std::cmp::Ordering::Less))
            {
                return bad("limits", format!("joint {}: lower must be < upper", i + 1));
            }
            if l.axes
                .iter()
                .any(|a| !finite(a) || (a[0] * a[0] + a[1] * a[1] + a[2] * a[2] - 1.0).abs() > 1e-3)
            {
                return bad(
                    "limits",
                    format!("joint {}: axes must be unit vectors", i + 1),
                );
            }
        }
        for (field, idx) in [
            ("palm_vertices", &self.palm_vertices),
            ("contact_vertices", &self.contact_vertices),
        ] {
            if let Some(&v) = idx.iter().find(|&&v| v as usize >= n) {
                return bad(field, format!("vertex index {v} >= {n}"));
            }
        }
        for (i, k) in self.keypoints.iter().enumerate() {
            if k.joint >= NUM_JOINTS
                || k.finger > 5
                || !finite(&k.position)
                || k.radius.is_nan()
                || k.radius <= 0.0
            {
                return bad("keypoints", format!("keypoint {i} is invalid"));
            }
        }
        let nk = self.keypoints.len();
        if let Some(p) = self
            .keypoint_pairs
            .iter()
            .find(|p| p.0 as usize >= nk || p.1 as usize >= nk)
        {
            return bad(
                "keypoint_pairs",
                format!("pair {p:?} out of range ({nk} keypoints)"),
            );
        }
        let dim = 3 * NUM_FINGER_JOINTS;
        if self.prior.mean.len() != dim || self.prior.std.len() != dim {
            return bad("prior", format!("mean and std must have {dim} entries"));
        }
        if self.prior.mean.iter().any(|x| !x.is_finite())
            || self
                .prior
                .std
                .iter()
                .any(|s| s.is_nan() || *s <= 0.0 || s.is_infinite())
        {
            return bad("prior", "non-finite mean or non-positive std".into());
        }
        Ok(())
    }

    /// The opposite hand: positions mirrored `x → −x`, triangle winding flipped, rotation
    /// vectors mapped `(x, y, z) → (x, −y, −z)` (so `mirror(R) = M R M`, M = diag(−1, 1, 1)).
    /// Limits keep their values (the axes map like rotation vectors), the prior std is unchanged.
    pub fn mirror_left(&self) -> HandAsset {
        let mp = |p: [f32; 3]| [-p[0], p[1], p[2]];
        let mr = |r: [f32; 3]| [r[0], -r[1], -r[2]];
        let mut out = self.clone();
        out.side = self.side.other();
        out.frame = format!("mirror (x -> -x) of: {}", self.frame);
        out.joints = self.joints.iter().map(|&p| mp(p)).collect();
        out.tips = self.tips.iter().map(|&p| mp(p)).collect();
        out.vertices = self.vertices.iter().map(|&p| mp(p)).collect();
        out.faces = self.faces.iter().map(|f| [f[0], f[2], f[1]]).collect();
        for l in &mut out.limits {
            l.axes = l.axes.map(mr);
        }
        for k in &mut out.keypoints {
            k.position = mp(k.position);
        }
        for j in 0..NUM_FINGER_JOINTS {
            out.prior.mean[3 * j + 1] = -self.prior.mean[3 * j + 1];
            out.prior.mean[3 * j + 2] = -self.prior.mean[3 * j + 2];
        }
        // Left local axes in the mirrored body: x' = -M x, y' = M y, z' = M z (right-handed).
        let a = self.body_wrist_axes;
        out.body_wrist_axes = [
            [a[0][0], -a[0][1], -a[0][2]],
            [-a[1][0], a[1][1], a[1][2]],
            [-a[2][0], a[2][1], a[2][2]],
        ];
        out.body_wrist_position = mp(self.body_wrist_position);
        out
    }

    /// The committed right-hand asset, embedded in the binary, for `side` (the left hand is
    /// mirrored on the fly).
    pub fn builtin(side: Hand) -> Result<HandAsset, HandError> {
        let right = Self::from_json(BUILTIN_RIGHT_JSON, Path::new("<builtin>/right_hand.json"))?;
        Ok(match side {
            Hand::Right => right,
            Hand::Left => right.mirror_left(),
        })
    }

    /// The committed right-hand asset path, relative to the crate root.
    pub fn default_path() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hand/right_hand.json")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn right() -> HandAsset {
        HandAsset::load(HandAsset::default_path()).unwrap()
    }

    #[test]
    fn committed_asset_is_small_and_complete() {
        let size = std::fs::metadata(HandAsset::default_path()).unwrap().len();
        assert!(size < 400_000, "{size} bytes");
        let a = right();
        assert_eq!(a.side, Hand::Right);
        assert!(a.vertices.len() > 500 && a.faces.len() > 1000);
        assert_eq!(a.palm_vertices.len(), 100);
        assert_eq!(a.contact_vertices.len(), 80);
        assert!((20..=30).contains(&a.keypoints.len()));
        assert!(!a.keypoint_pairs.is_empty());
        assert_eq!(a.joints[0], [0.0; 3]);
        // Fingers extend along −x; the thumb is on the +z side; palm vertices face −y.
        assert!(a.joints[4][0] < -0.05 && a.joints[13][2] > 0.0 && a.joints[1][2] > a.joints[7][2]);
        // Every finger joint carries some vertices.
        for j in 0..NUM_JOINTS as u8 {
            assert!(
                a.weights
                    .iter()
                    .any(|w| w.iter().any(|p| p.0 == j && p.1 > 0.5)),
                "joint {j}"
            );
        }
        assert!(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assets/hand/CREDITS.md")
                .exists()
        );
    }

    #[test]
    fn joint_limits_are_present_ordered_and_orthonormal() {
        let a = right();
        assert_eq!(a.limits.len(), NUM_FINGER_JOINTS);
        for l in &a.limits {
            for k in 0..3 {
                assert!(l.lower[k] < l.upper[k]);
            }
            assert!(l.upper[0] >= 0.9, "flexion range");
            let v = l.axes.map(glam::Vec3::from_array);
            assert!((v[0].cross(v[1]).dot(v[2]) - 1.0).abs() < 1e-4);
            assert!(v[0].dot(v[1]).abs() < 1e-4 && v[0].dot(v[2]).abs() < 1e-4);
        }
        // The prior mean lies inside the limits and σ is positive.
        for (j, l) in a.limits.iter().enumerate() {
            let m = &a.prior.mean[3 * j..3 * j + 3];
            assert!(l.violation([m[0], m[1], m[2]]) < 1e-6);
        }
        assert!(a.prior.energy(&a.prior.mean) == 0.0);
    }

    #[test]
    fn builtin_matches_the_committed_file() {
        assert_eq!(HandAsset::builtin(Hand::Right).unwrap(), right());
        assert_eq!(
            HandAsset::builtin(Hand::Left).unwrap(),
            right().mirror_left()
        );
    }

    #[test]
    fn save_load_round_trip() {
        let a = right();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("h.json");
        a.save(&p).unwrap();
        assert_eq!(HandAsset::load(&p).unwrap(), a);
    }

    #[test]
    fn validation_names_the_field() {
        let a = right();
        let p = Path::new("x.json");
        let mut b = a.clone();
        b.weights[3][0].1 += 0.5;
        let e = b.validate(p).unwrap_err().to_string();
        assert!(
            e.contains("x.json") && e.contains("weights") && e.contains("vertex 3"),
            "{e}"
        );
        let mut b = a.clone();
        b.faces[0][1] = b.vertices.len() as u32;
        assert!(b.validate(p).unwrap_err().to_string().contains("faces"));
        let mut b = a.clone();
        b.limits[2].lower[0] = b.limits[2].upper[0];
        assert!(b.validate(p).unwrap_err().to_string().contains("limits"));
        let mut b = a.clone();
        b.contact_vertices.push(u32::MAX);
        assert!(
            b.validate(p)
                .unwrap_err()
                .to_string()
                .contains("contact_vertices")
        );
        let e = HandAsset::from_json("{\"format_version\": 1}", p).unwrap_err();
        assert!(e.to_string().contains("x.json"), "{e}");
        assert!(HandAsset::load("/nonexistent/hand.json").is_err());
    }

    #[test]
    fn mirroring_twice_is_the_identity() {
        let a = right();
        let l = a.mirror_left();
        assert_eq!(l.side, Hand::Left);
        l.validate(Path::new("left")).unwrap();
        assert!(l.joints[4][0] > 0.05);
        let b = l.mirror_left();
        assert_eq!(b.vertices, a.vertices);
        assert_eq!(b.faces, a.faces);
        assert_eq!(b.limits, a.limits);
        assert_eq!(b.prior, a.prior);
        assert_eq!(b.keypoints, a.keypoints);
        assert_eq!(b.body_wrist_axes, a.body_wrist_axes);
        // The left body-frame axes still form a right-handed frame.
        let v = l.body_wrist_axes.map(glam::Vec3::from_array);
        assert!((v[0].cross(v[1]).dot(v[2]) - 1.0).abs() < 1e-4);
    }
}
