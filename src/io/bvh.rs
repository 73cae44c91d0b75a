//! BVH motion capture files: a hand-written parser and forward kinematics.
//!
//! Supported: `HIERARCHY` with one or more `ROOT`s, nested `JOINT`s and `End Site`s, `OFFSET`,
//! `CHANNELS` with any subset and order of `X/Y/Zposition` and `X/Y/Zrotation`; `MOTION` with
//! `Frames:` and `Frame Time:` followed by the channel values (line breaks are not significant).
//! Rotations are in degrees; a joint's local rotation is the product of its rotation channels
//! in the order listed (`Zrotation Yrotation Xrotation` → `Rz · Ry · Rx`), its local translation
//! is `OFFSET` plus its position channels. The reader applies no unit or axis conversion and no
//! ground shift: [`Bvh::to_body_joints`] scales by `unit_scale` only.

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3, Vec3};

use super::DataError;
use super::fsutil::read_text;

const FORMAT: &str = "BVH";

/// One channel of a BVH joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channel {
    /// Translation along x.
    Xposition,
    /// Translation along y.
    Yposition,
    /// Translation along z.
    Zposition,
    /// Rotation about x, degrees.
    Xrotation,
    /// Rotation about y, degrees.
    Yrotation,
    /// Rotation about z, degrees.
    Zrotation,
}

impl Channel {
    /// A translation channel (the others are rotations, in degrees).
    pub fn is_position(self) -> bool {
        matches!(
            self,
            Channel::Xposition | Channel::Yposition | Channel::Zposition
        )
    }

    fn parse(token: &str) -> Option<Channel> {
        Some(match token.to_ascii_lowercase().as_str() {
            "xposition" => Channel::Xposition,
            "yposition" => Channel::Yposition,
            "zposition" => Channel::Zposition,
            "xrotation" => Channel::Xrotation,
            "yrotation" => Channel::Yrotation,
            "zrotation" => Channel::Zrotation,
            _ => return None,
        })
    }
}

/// One joint of the BVH hierarchy.
#[derive(Clone, Debug, PartialEq)]
pub struct BvhJoint {
    /// The joint name as written in the file.
    pub name: String,
    /// Index of the parent joint (parents precede their children); `None` for a root.
    pub parent: Option<usize>,
    /// `OFFSET` from the parent, in the file's units.
    pub offset: Vec3,
    /// The channels, in file order.
    pub channels: Vec<Channel>,
    /// `OFFSET` of the joint's `End Site`, if it has one.
    pub end_site: Option<Vec3>,
}

/// A parsed BVH file.
#[derive(Clone, Debug, PartialEq)]
pub struct Bvh {
    /// The file it was read from (used in error messages).
    pub source: PathBuf,
    /// The joints in file (depth-first) order.
    pub joints: Vec<BvhJoint>,
    /// Seconds per frame (`Frame Time:`).
    pub frame_time: f64,
    /// Channel values per frame, each `num_channels()` long, in joint then channel order.
    pub frames: Vec<Vec<f32>>,
}

/// Read and parse a BVH file.
pub fn read_bvh(path: &Path) -> Result<Bvh, DataError> {
    let text = read_text(path)?;
    parse_bvh(&text, path)
}

/// Parse BVH text; `path` names the source in error messages.
pub fn parse_bvh(text: &str, path: &Path) -> Result<Bvh, DataError> {
    let mut p = Parser {
        tokens: tokenize(text),
        pos: 0,
        path,
    };
    p.keyword("HIERARCHY")?;
    let mut joints = Vec::new();
    while p.peek_is("ROOT") {
        p.pos += 1;
        p.joint(&mut joints, None, 0)?;
    }
    if joints.is_empty() {
        return Err(p.error("expected `ROOT` after `HIERARCHY`"));
    }
    p.keyword("MOTION")?;
    p.keyword("Frames:")?;
    let num_frames = p.usize_value("Frames:")?;
    p.keyword("Frame")?;
    p.keyword("Time:")?;
    let frame_time = p.f64_value("Frame Time:")?;
    if !(frame_time.is_finite() && frame_time > 0.0) {
        return Err(DataError::invalid(
            path,
            "Frame Time",
            None,
            format!("`Frame Time` must be a positive number of seconds, got {frame_time}"),
        ));
    }
    let num_channels: usize = joints.iter().map(|j: &BvhJoint| j.channels.len()).sum();
    if num_channels == 0 {
        return Err(DataError::invalid(
            path,
            "CHANNELS",
            None,
            "the hierarchy declares no channels, so there is no motion",
        ));
    }
    let values = p.tokens.len().saturating_sub(p.pos);
    let expected = num_frames.checked_mul(num_channels);
    if expected.is_none_or(|e| values < e) {
        let frame = values.checked_div(num_channels).unwrap_or(0);
        return Err(DataError::invalid(
            path,
            "MOTION",
            Some(frame),
            format!(
                "`Frames: {num_frames}` with {num_channels} channels per frame needs {} values, \
                 the file has {values}",
                num_frames.saturating_mul(num_channels)
            ),
        ));
    }
    let mut frames = Vec::with_capacity(num_frames);
    for t in 0..num_frames {
        let mut frame = Vec::with_capacity(num_channels);
        for c in 0..num_channels {
            let (line, token) = p.tokens[p.pos];
            p.pos += 1;
            let v: f32 = token.parse().map_err(|_| {
                DataError::invalid(
                    path,
                    "MOTION",
                    Some(t),
                    format!("line {line}: channel {c}: `{token}` is not a number"),
                )
            })?;
            if !v.is_finite() {
                return Err(DataError::invalid(
                    path,
                    "MOTION",
                    Some(t),
                    format!("line {line}: channel {c} is not finite (`{token}`)"),
                ));
            }
            frame.push(v);
        }
        frames.push(frame);
    }
    if p.pos < p.tokens.len() {
        let (line, token) = p.tokens[p.pos];
        return Err(DataError::invalid(
            path,
            "MOTION",
            None,
            format!("line {line}: unexpected `{token}` after the {num_frames} frames of `Frames:`"),
        ));
    }
    Ok(Bvh {
        source: path.to_path_buf(),
        joints,
        frame_time,
        frames,
    })
}

fn tokenize(text: &str) -> Vec<(usize, &str)> {
    text.lines()
        .enumerate()
        .flat_map(|(i, l)| l.split_whitespace().map(move |t| (i + 1, t)))
        .collect()
}

struct Parser<'a> {
    tokens: Vec<(usize, &'a str)>,
    pos: usize,
    path: &'a Path,
}

/// Deeper nesting than this is treated as a malformed file (and bounds the recursion).
const MAX_DEPTH: usize = 256;

impl<'a> Parser<'a> {
    fn error(&self, message: &str) -> DataError {
        let at = match self.tokens.get(self.pos) {
            Some((line, token)) => format!("line {line}, at `{token}`"),
            None => "at the end of the file".to_string(),
        };
        DataError::parse(self.path, FORMAT, format!("{at}: {message}"))
    }

    fn peek_is(&self, word: &str) -> bool {
        self.tokens
            .get(self.pos)
            .is_some_and(|(_, t)| t.eq_ignore_ascii_case(word))
    }

    fn keyword(&mut self, word: &str) -> Result<(), DataError> {
        if self.peek_is(word) {
            self.pos += 1;
            Ok(())
        } else {
            Err(self.error(&format!("expected `{word}`")))
        }
    }

    fn usize_value(&mut self, what: &str) -> Result<usize, DataError> {
        match self.tokens.get(self.pos).and_then(|(_, t)| t.parse().ok()) {
            Some(v) => {
                self.pos += 1;
                Ok(v)
            }
            None => Err(self.error(&format!("expected a count after `{what}`"))),
        }
    }

    fn f64_value(&mut self, what: &str) -> Result<f64, DataError> {
        match self.tokens.get(self.pos).and_then(|(_, t)| t.parse().ok()) {
            Some(v) => {
                self.pos += 1;
                Ok(v)
            }
            None => Err(self.error(&format!("expected a number after `{what}`"))),
        }
    }

    fn vec3(&mut self, what: &str) -> Result<Vec3, DataError> {
        let mut v = [0.0f32; 3];
        for c in &mut v {
            let x = self.f64_value(what)? as f32;
            if !x.is_finite() {
                self.pos -= 1;
                return Err(self.error(&format!("`{what}` is not finite")));
            }
            *c = x;
        }
        Ok(Vec3::from_array(v))
    }

    /// A joint after its `ROOT`/`JOINT` keyword: name, `{`, body, `}`.
    fn joint(
        &mut self,
        joints: &mut Vec<BvhJoint>,
        parent: Option<usize>,
        depth: usize,
    ) -> Result<(), DataError> {
        if depth > MAX_DEPTH {
            return Err(self.error("the hierarchy is nested too deeply"));
        }
        let mut name_parts = Vec::new();
        while let Some((_, t)) = self.tokens.get(self.pos) {
            if *t == "{" {
                break;
            }
            name_parts.push(*t);
            self.pos += 1;
        }
        if name_parts.is_empty() {
            return Err(self.error("expected a joint name"));
        }
        let name = name_parts.join(" ");
        if joints.iter().any(|j| j.name == name) {
            return Err(self.error(&format!("joint `{name}` is defined twice")));
        }
        self.keyword("{")?;
        self.keyword("OFFSET")?;
        let offset = self.vec3("OFFSET")?;
        let mut channels = Vec::new();
        if self.peek_is("CHANNELS") {
            self.pos += 1;
            let n = self.usize_value("CHANNELS")?;
            if n > 6 {
                return Err(self.error(&format!("joint `{name}` declares {n} channels (max 6)")));
            }
            for _ in 0..n {
                let token = self.tokens.get(self.pos).map(|(_, t)| *t).unwrap_or("");
                let c = Channel::parse(token)
                    .ok_or_else(|| self.error("expected a channel (`Xposition` … `Zrotation`)"))?;
                self.pos += 1;
                channels.push(c);
            }
        }
        let index = joints.len();
        joints.push(BvhJoint {
            name,
            parent,
            offset,
            channels,
            end_site: None,
        });
        loop {
            if self.peek_is("JOINT") {
                self.pos += 1;
                self.joint(joints, Some(index), depth + 1)?;
            } else if self.peek_is("End") {
                self.pos += 1;
                self.keyword("Site")?;
                self.keyword("{")?;
                self.keyword("OFFSET")?;
                let end = self.vec3("OFFSET")?;
                self.keyword("}")?;
                joints[index].end_site = Some(end);
            } else if self.peek_is("}") {
                self.pos += 1;
                return Ok(());
            } else if self.pos < self.tokens.len() {
                return Err(self.error("expected `JOINT`, `End Site` or `}`"));
            } else {
                return Err(self.error("unexpected end of the file inside the hierarchy"));
            }
        }
    }
}

impl Bvh {
    /// Number of frames.
    pub fn num_frames(&self) -> usize {
        self.frames.len()
    }

    /// Frames per second, `1 / frame_time`.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time
    }

    /// Total number of channels per frame.
    pub fn num_channels(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Global joint positions by forward kinematics, `T × joints.len()` row-major, in the
    /// file's units and axes.
    pub fn global_positions(&self) -> Vec<Vec3> {
        let n = self.joints.len();
        let mut out = Vec::with_capacity(self.frames.len() * n);
        let mut rot = vec![DQuat::IDENTITY; n];
        let mut pos = vec![DVec3::ZERO; n];
        for frame in &self.frames {
            let mut values = frame.iter();
            for (j, joint) in self.joints.iter().enumerate() {
                let mut local_t = joint.offset.as_dvec3();
                let mut local_r = DQuat::IDENTITY;
                for c in &joint.channels {
                    let v = f64::from(values.next().copied().unwrap_or(0.0));
                    match c {
                        Channel::Xposition => local_t.x += v,
                        Channel::Yposition => local_t.y += v,
                        Channel::Zposition => local_t.z += v,
                        Channel::Xrotation => local_r *= DQuat::from_rotation_x(v.to_radians()),
                        Channel::Yrotation => local_r *= DQuat::from_rotation_y(v.to_radians()),
                        Channel::Zrotation => local_r *= DQuat::from_rotation_z(v.to_radians()),
                    }
                }
                let (r, p) = match joint.parent {
                    Some(pj) => (rot[pj] * local_r, pos[pj] + rot[pj] * local_t),
                    None => (local_r, local_t),
                };
                rot[j] = r.normalize();
                pos[j] = p;
                out.push(p.as_vec3());
            }
        }
        out
    }
}
