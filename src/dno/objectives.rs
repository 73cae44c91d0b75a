//! The Stage 2 objectives (SPEC §6, paper §3.3) on one window of world-frame joints and their
//! exact gradients with respect to those joints.
//!
//! Every term is a mean over the window's frames of the paper's per-frame sum (`L = (1/T) Σ_t
//! l_t`); the overall scale does not matter to the optimiser (the gradient is normalised), the
//! weights set the balance. A weight of 0 switches a term off.
//!
//! | term | per frame |
//! |---|---|
//! | `body` | `Σ_j ‖q̂_j − (q_j + σ_j)‖²`, root-relative (`j ≥ 1`, both sides minus the root) in frames flagged by [`Targets::root_relative`] |
//! | `foot` | `Σ_f max(0, −ŷ_f) + max(0, min_f ŷ_f − δ)` |
//! | `fs` | `Σ_f ‖v_f‖` over foot joints slower than `τ` (m/s) |
//! | `contact` | `Σ_{hands with a target} ‖q̂_wrist − target‖²` |
//! | `ig` | `λ_dir · mean_e arccos(ê·e/‖ê‖‖e‖) + λ_vel · mean_e ‖Δê − Δe‖²` over self and cross edges |
//! | `col` | `Σ_{sphere pairs} max(0, r_a + r_b − ‖p_a − p_b‖)²` against the earlier persons |
//! | `col_object` | `Σ_spheres max(0, r − sdf(p))²` against the object |
//! | `em` | `Σ_j w_j ‖a_j‖²`, `a` the central second difference (m/s²) |

use crate::geom::sdf::SdfGrid;
use crate::scene::{
    HEAD, LEFT_ANKLE, LEFT_COLLAR, LEFT_FOOT, LEFT_HIP, LEFT_KNEE, LEFT_SHOULDER, NECK,
    NUM_BODY_JOINTS, Pose, RIGHT_ANKLE, RIGHT_COLLAR, RIGHT_FOOT, RIGHT_HIP, RIGHT_KNEE,
    RIGHT_SHOULDER, WRISTS,
};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Joints per body.
pub const J: usize = NUM_BODY_JOINTS;
/// Foot joints: left ankle, left toe, right ankle, right toe.
pub const FEET: [usize; 4] = [LEFT_ANKLE, LEFT_FOOT, RIGHT_ANKLE, RIGHT_FOOT];
/// Self edges of the interaction graph connect these joints pairwise: hips, knees, shoulders.
pub const SELF_EDGE_JOINTS: [usize; 6] = [
    LEFT_HIP,
    RIGHT_HIP,
    LEFT_KNEE,
    RIGHT_KNEE,
    LEFT_SHOULDER,
    RIGHT_SHOULDER,
];
/// Cross edges connect these joints of two persons: hips, shoulders, neck, head.
pub const CROSS_EDGE_JOINTS: [usize; 6] = [
    LEFT_HIP,
    RIGHT_HIP,
    LEFT_SHOULDER,
    RIGHT_SHOULDER,
    NECK,
    HEAD,
];
/// Person–person collision spheres: collars and shoulders 5 cm, head 10 cm.
pub const PERSON_SPHERES: [(usize, f32); 5] = [
    (LEFT_COLLAR, 0.05),
    (RIGHT_COLLAR, 0.05),
    (LEFT_SHOULDER, 0.05),
    (RIGHT_SHOULDER, 0.05),
    (HEAD, 0.10),
];
/// Person–object collision spheres: head 10 cm, knees 6 cm, shoulders 4 cm.
pub const OBJECT_SPHERES: [(usize, f32); 5] = [
    (HEAD, 0.10),
    (LEFT_KNEE, 0.06),
    (RIGHT_KNEE, 0.06),
    (LEFT_SHOULDER, 0.04),
    (RIGHT_SHOULDER, 0.04),
];

/// Depth of each joint in the kinematic tree (pelvis 0), for the energy weights.
const DEPTH: [u8; J] = [
    0, 1, 1, 1, 2, 2, 2, 3, 3, 3, 4, 4, 4, 4, 4, 5, 5, 5, 6, 6, 7, 7,
];

/// Energy weight of joint `j`: `1 / (1 + depth)`, falling from the pelvis to the end effectors.
pub fn energy_weight(j: usize) -> f32 {
    1.0 / (1.0 + f32::from(DEPTH[j]))
}

/// The weights of the terms at one optimisation step (0 = off).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// `L_body`.
    pub body: f32,
    /// `L_foot`.
    pub foot: f32,
    /// `L_fs`.
    pub fs: f32,
    /// `L_contact`.
    pub contact: f32,
    /// `λ_dir` of `L_IG`.
    pub ig_dir: f32,
    /// `λ_vel` of `L_IG`.
    pub ig_vel: f32,
    /// `L_col` (persons).
    pub col: f32,
    /// `L_col` (object).
    pub col_object: f32,
    /// `L_em`.
    pub em: f32,
}

/// Constants of the terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Shape {
    /// Frames per second of the window.
    pub fps: f32,
    /// `δ` of `L_foot` (m).
    pub foot_height: f32,
    /// `τ` of `L_fs` (m/s).
    pub fs_speed: f32,
}

/// Another person as the objectives see it (fixed during this person's optimisation).
#[derive(Clone, Debug, Default)]
pub struct Other {
    /// Its current joints (refined for earlier persons, the input for later ones), `T × 22`.
    pub joints: Vec<Vec3>,
    /// Its input joints, `T × 22` (the reference of the cross edges).
    pub input: Vec<Vec3>,
    /// Whether the collision term applies (earlier persons only).
    pub collide: bool,
}

/// What one window's objectives compare against. All arrays are `T × 22` or `T` long.
#[derive(Clone, Debug, Default)]
pub struct Targets<'a> {
    /// Frames.
    pub frames: usize,
    /// Input joints (world).
    pub input: Vec<Vec3>,
    /// Per frame, frames where `L_body` is root-relative.
    pub root_relative: Vec<bool>,
    /// Per frame and hand `[left, right]`, the wrist target (world) during contact.
    pub contact: Vec<[Option<Vec3>; 2]>,
    /// The other persons.
    pub others: Vec<Other>,
    /// The object's SDF and per-frame pose, for `col_object`.
    pub object: Option<(&'a SdfGrid, Vec<Pose>)>,
}

/// The values of the terms (unweighted) and the weighted total.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Terms {
    /// `L_body`.
    pub body: f64,
    /// `L_foot`.
    pub foot: f64,
    /// `L_fs`.
    pub fs: f64,
    /// `L_contact`.
    pub contact: f64,
    /// `L_IG` direction part.
    pub ig_dir: f64,
    /// `L_IG` velocity part.
    pub ig_vel: f64,
    /// `L_col` (persons).
    pub col: f64,
    /// `L_col` (object).
    pub col_object: f64,
    /// `L_em`.
    pub em: f64,
    /// `Σ weight · term`.
    pub total: f64,
}

impl Terms {
    /// The names of the fields, in [`Terms::values`] order (CSV columns).
    pub const NAMES: [&'static str; 10] = [
        "body",
        "foot",
        "fs",
        "contact",
        "ig_dir",
        "ig_vel",
        "col",
        "col_object",
        "em",
        "total",
    ];

    /// The fields in [`Terms::NAMES`] order.
    pub fn values(&self) -> [f64; 10] {
        [
            self.body,
            self.foot,
            self.fs,
            self.contact,
            self.ig_dir,
            self.ig_vel,
            self.col,
            self.col_object,
            self.em,
            self.total,
        ]
    }
}

/// The terms of `q` (`T × 22`, world) and, added into `grad` (`T × 22`, zeroed by the caller),
/// the gradient of the weighted total. `sigma` (`T × 22`) is the input jitter of `L_body`.
pub fn evaluate(
    q: &[Vec3],
    t: &Targets,
    w: &Weights,
    shape: &Shape,
    sigma: &[Vec3],
    grad: &mut [Vec3],
) -> Terms {
    let n = t.frames;
    assert_eq!(q.len(), n * J, "joints");
    assert_eq!(grad.len(), n * J, "gradient");
    let scale = 1.0 / n.max(1) as f32;
    let mut terms = Terms::default();
    if w.body != 0.0 {
        terms.body = body(q, t, sigma, w.body * scale, grad) * f64::from(scale);
    }
    if w.foot != 0.0 {
        terms.foot = foot(q, n, shape.foot_height, w.foot * scale, grad) * f64::from(scale);
    }
    if w.fs != 0.0 {
        terms.fs = foot_skate(q, n, shape, w.fs * scale, grad) * f64::from(scale);
    }
    if w.contact != 0.0 {
        terms.contact = contact(q, t, w.contact * scale, grad) * f64::from(scale);
    }
    if w.ig_dir != 0.0 || w.ig_vel != 0.0 {
        let (d, v) = interaction_graph(q, t, w.ig_dir * scale, w.ig_vel * scale, grad);
        terms.ig_dir = d * f64::from(scale);
        terms.ig_vel = v * f64::from(scale);
    }
    if w.col != 0.0 {
        terms.col = person_collision(q, t, w.col * scale, grad) * f64::from(scale);
    }
    if w.col_object != 0.0 {
        terms.col_object = object_collision(q, t, w.col_object * scale, grad) * f64::from(scale);
    }
    if w.em != 0.0 {
        terms.em = energy(q, n, shape.fps, w.em * scale, grad) * f64::from(scale);
    }
    terms.total = f64::from(w.body) * terms.body
        + f64::from(w.foot) * terms.foot
        + f64::from(w.fs) * terms.fs
        + f64::from(w.contact) * terms.contact
        + f64::from(w.ig_dir) * terms.ig_dir
        + f64::from(w.ig_vel) * terms.ig_vel
        + f64::from(w.col) * terms.col
        + f64::from(w.col_object) * terms.col_object
        + f64::from(w.em) * terms.em;
    terms
}

fn body(q: &[Vec3], t: &Targets, sigma: &[Vec3], w: f32, grad: &mut [Vec3]) -> f64 {
    let mut sum = 0.0f64;
    for f in 0..t.frames {
        let o = f * J;
        let target = |j: usize| t.input[o + j] + sigma[o + j];
        if t.root_relative.get(f).copied().unwrap_or(false) {
            let (r_hat, r) = (q[o], target(0));
            for j in 1..J {
                let d = (q[o + j] - r_hat) - (target(j) - r);
                sum += f64::from(d.length_squared());
                grad[o + j] += 2.0 * w * d;
                grad[o] -= 2.0 * w * d;
            }
        } else {
            for j in 0..J {
                let d = q[o + j] - target(j);
                sum += f64::from(d.length_squared());
                grad[o + j] += 2.0 * w * d;
            }
        }
    }
    sum
}

fn foot(q: &[Vec3], n: usize, delta: f32, w: f32, grad: &mut [Vec3]) -> f64 {
    let mut sum = 0.0f64;
    for f in 0..n {
        let o = f * J;
        let mut low = (0usize, f32::INFINITY);
        for &j in &FEET {
            let y = q[o + j].y;
            if y < 0.0 {
                sum -= f64::from(y);
                grad[o + j].y -= w;
            }
            if y < low.1 {
                low = (j, y);
            }
        }
        if low.1 > delta {
            sum += f64::from(low.1 - delta);
            grad[o + low.0].y += w;
        }
    }
    sum
}

fn foot_skate(q: &[Vec3], n: usize, shape: &Shape, w: f32, grad: &mut [Vec3]) -> f64 {
    let mut sum = 0.0f64;
    for f in 0..n.saturating_sub(1) {
        for &j in &FEET {
            let v = (q[(f + 1) * J + j] - q[f * J + j]) * shape.fps;
            let speed = v.length();
            if speed < shape.fs_speed && speed > 1e-9 {
                sum += f64::from(speed);
                let g = w * shape.fps * v / speed;
                grad[(f + 1) * J + j] += g;
                grad[f * J + j] -= g;
            }
        }
    }
    sum
}

fn contact(q: &[Vec3], t: &Targets, w: f32, grad: &mut [Vec3]) -> f64 {
    let mut sum = 0.0f64;
    for (f, targets) in t.contact.iter().enumerate().take(t.frames) {
        for (hand, target) in targets.iter().enumerate() {
            if let Some(p) = target {
                let i = f * J + WRISTS[hand];
                let d = q[i] - *p;
                sum += f64::from(d.length_squared());
                grad[i] += 2.0 * w * d;
            }
        }
    }
    sum
}

/// One end of an interaction-graph edge: a joint of this person or of another.
#[derive(Clone, Copy)]
enum End {
    Me(usize),
    Other(usize, usize),
}

fn edges(t: &Targets) -> Vec<(End, End)> {
    let mut out = Vec::new();
    for (a, &ja) in SELF_EDGE_JOINTS.iter().enumerate() {
        for &jb in &SELF_EDGE_JOINTS[a + 1..] {
            out.push((End::Me(ja), End::Me(jb)));
        }
    }
    for (p, _) in t.others.iter().enumerate() {
        for &ja in &CROSS_EDGE_JOINTS {
            for &jb in &CROSS_EDGE_JOINTS {
                out.push((End::Me(ja), End::Other(p, jb)));
            }
        }
    }
    out
}

fn interaction_graph(
    q: &[Vec3],
    t: &Targets,
    w_dir: f32,
    w_vel: f32,
    grad: &mut [Vec3],
) -> (f64, f64) {
    let edges = edges(t);
    if edges.is_empty() {
        return (0.0, 0.0);
    }
    let inv = 1.0 / edges.len() as f32;
    let at = |end: End, f: usize, current: bool| -> Vec3 {
        match end {
            End::Me(j) => {
                if current {
                    q[f * J + j]
                } else {
                    t.input[f * J + j]
                }
            }
            End::Other(p, j) => {
                let o = &t.others[p];
                if current {
                    o.joints[f * J + j]
                } else {
                    o.input[f * J + j]
                }
            }
        }
    };
    // The gradient of an edge vector ê = b − a feeds +b, −a (only this person's ends).
    let push = |end: End, f: usize, g: Vec3, grad: &mut [Vec3]| {
        if let End::Me(j) = end {
            grad[f * J + j] += g;
        }
    };
    let (mut dir, mut vel) = (0.0f64, 0.0f64);
    for &(a, b) in &edges {
        for f in 0..t.frames {
            let e_hat = at(b, f, true) - at(a, f, true);
            let e = at(b, f, false) - at(a, f, false);
            if w_dir != 0.0 {
                let (lh, l) = (e_hat.length(), e.length());
                if lh > 1e-6 && l > 1e-6 {
                    let (u_hat, u) = (e_hat / lh, e / l);
                    let c = u_hat.dot(u).clamp(-1.0 + 1e-6, 1.0 - 1e-6);
                    dir += f64::from(c.acos());
                    // d arccos(c)/dê = −1/√(1−c²) · (u − c û)/‖ê‖.
                    let g = (-w_dir * inv / (1.0 - c * c).sqrt()) * (u - c * u_hat) / lh;
                    push(b, f, g, grad);
                    push(a, f, -g, grad);
                }
            }
            if w_vel != 0.0 && f + 1 < t.frames {
                let e_hat1 = at(b, f + 1, true) - at(a, f + 1, true);
                let e1 = at(b, f + 1, false) - at(a, f + 1, false);
                let d = (e_hat1 - e_hat) - (e1 - e);
                vel += f64::from(d.length_squared());
                let g = 2.0 * w_vel * inv * d;
                push(b, f + 1, g, grad);
                push(a, f + 1, -g, grad);
                push(b, f, -g, grad);
                push(a, f, g, grad);
            }
        }
    }
    (dir / edges.len() as f64, vel / edges.len() as f64)
}

fn person_collision(q: &[Vec3], t: &Targets, w: f32, grad: &mut [Vec3]) -> f64 {
    let mut sum = 0.0f64;
    for other in t.others.iter().filter(|o| o.collide) {
        for f in 0..t.frames {
            for &(ja, ra) in &PERSON_SPHERES {
                for &(jb, rb) in &PERSON_SPHERES {
                    let d = q[f * J + ja] - other.joints[f * J + jb];
                    let dist = d.length();
                    let pen = ra + rb - dist;
                    if pen > 0.0 && dist > 1e-9 {
                        sum += f64::from(pen * pen);
                        grad[f * J + ja] -= 2.0 * w * pen * d / dist;
                    }
                }
            }
        }
    }
    sum
}

fn object_collision(q: &[Vec3], t: &Targets, w: f32, grad: &mut [Vec3]) -> f64 {
    let Some((sdf, poses)) = &t.object else {
        return 0.0;
    };
    let mut sum = 0.0f64;
    for (f, pose) in poses.iter().enumerate().take(t.frames) {
        for &(j, r) in &OBJECT_SPHERES {
            let local = pose.inverse_transform_point(q[f * J + j]);
            let (d, g) = sdf.sample_with_gradient(local);
            let pen = r - d;
            if pen > 0.0 {
                sum += f64::from(pen * pen);
                // d/dq (r − sdf(R⁻¹(q − t)))² = −2 pen · R ∇sdf.
                grad[f * J + j] -= 2.0 * w * pen * (pose.rotation * g);
            }
        }
    }
    sum
}

fn energy(q: &[Vec3], n: usize, fps: f32, w: f32, grad: &mut [Vec3]) -> f64 {
    let mut sum = 0.0f64;
    let k = fps * fps;
    for f in 1..n.saturating_sub(1) {
        for j in 0..J {
            let wj = energy_weight(j);
            let a = (q[(f + 1) * J + j] - 2.0 * q[f * J + j] + q[(f - 1) * J + j]) * k;
            sum += f64::from(wj * a.length_squared());
            let g = 2.0 * w * wj * k * a;
            grad[(f + 1) * J + j] += g;
            grad[(f - 1) * J + j] += g;
            grad[f * J + j] -= 2.0 * g;
        }
    }
    sum
}
