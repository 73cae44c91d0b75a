//! What the two renderers of a scene (the animated glTF export `io::glb_scene` and the contact
//! sheet `plot`) draw alike: the person palette, the contact-marker colour, and which wrists a
//! per-person contact flag is drawn at.

use crate::scene::{Person, Scene, WRISTS};

/// Distinct person colours (sRGB), shared by the glTF export and the contact sheet. Person `i` gets
/// `PERSON_COLORS_SRGB[i % len]`.
pub const PERSON_COLORS_SRGB: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
    [23, 190, 207],
];

/// The colour of person `i` (sRGB).
pub fn person_color(i: usize) -> [u8; 3] {
    PERSON_COLORS_SRGB[i % PERSON_COLORS_SRGB.len()]
}

/// The colour of contact markers (sRGB).
pub const CONTACT_COLOR_SRGB: [u8; 3] = [220, 30, 30];

/// Which wrists (`[left, right]`) a per-person contact flag of frame `t` is drawn at: the wrist
/// nearest the object (distance to the object's bounding box, in the object frame), and the other
/// one too when it is at most 10 cm farther. Both wrists when the scene has no object mesh or
/// the frame is out of range.
pub fn contact_wrists(scene: &Scene, person: &Person, t: usize) -> [bool; 2] {
    let (Some((lo, hi)), Some(pose)) = (scene.mesh.bounds(), scene.object.poses.get(t)) else {
        return [true, true];
    };
    let mut d = [0.0f32; 2];
    for (k, &w) in WRISTS.iter().enumerate() {
        let Some(&p) = person.joints.get(t * person.num_joints + w) else {
            return [true, true];
        };
        let q = pose.inverse_transform_point(p);
        d[k] = (q - q.clamp(lo, hi)).length();
    }
    if !(d[0].is_finite() && d[1].is_finite()) {
        return [true, true];
    }
    let near = d[0].min(d[1]);
    [d[0] <= near + 0.1, d[1] <= near + 0.1]
}
