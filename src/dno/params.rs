//! The parameters of Stage 2 (SPEC §6 defaults; every value a pipeline param, kebab-case).

use super::objectives::{Shape, Weights};
use crate::graph::step::{
    ParamError, check_count, check_non_negative, check_positive, check_range,
};
use serde::{Deserialize, Serialize};

/// What `z` is optimised through.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// DNO: `z` through the K-step DDIM chain of the prior (the method).
    #[default]
    Prior,
    /// The ablation "w/o prior": the same objectives optimised directly on the joints.
    Direct,
}

/// Where `z` starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// The DDIM inversion of the input (SPEC §6).
    #[default]
    Inversion,
    /// Standard normal noise (the node's seed).
    Random,
}

/// The ablations of paper Table 4, as one switch (so that one sweep axis runs them all).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ablation {
    /// The full method.
    #[default]
    Full,
    /// Without Stage 1 and `L_contact` (the grasp targets are not used).
    NoStage1,
    /// Without `L_pose` (`L_body`, `L_foot`, `L_fs`).
    NoPose,
    /// Without `L_IG`.
    NoIg,
    /// Without `L_col`.
    NoCol,
    /// Without the prior: the same objectives optimised directly on the joints.
    NoPrior,
}

/// One objective: its weight and whether it is on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct Term {
    /// Weight.
    pub weight: f32,
    /// On or off (off = weight 0).
    #[serde(default = "on")]
    pub on: bool,
}

fn on() -> bool {
    true
}

impl Term {
    const fn new(weight: f32) -> Self {
        Term { weight, on: true }
    }

    /// The weight in use (0 when off).
    pub fn value(&self) -> f32 {
        if self.on { self.weight } else { 0.0 }
    }
}

/// Parameters of the `dno` step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct DnoParams {
    /// The person this node refines (index in the scene).
    pub person: usize,
    /// A `person` the scene does not have passes the earlier persons through with a note
    /// instead of failing (for sweeps over scenes with different numbers of persons).
    pub skip_missing: bool,
    /// [`Mode::Prior`] (DNO) or [`Mode::Direct`] (ablation).
    pub mode: Mode,
    /// Where `z` starts. Default [`Init::Random`], not SPEC's inversion: the committed prior
    /// (1000 training steps) is not the identity at t = 0, so its inversion returns a latent with
    /// a std of ~35 and, standardised, no better than noise; on the benchmark's side-by-side box
    /// scene (lr 0.2, 500 steps) random gave MPJPE 21.6 cm against the inversion's 26.9 cm.
    /// Switch back once a prior inverts (issue 15).
    pub init: Init,
    /// An ablation applied on top of the other params ([`DnoParams::effective`]).
    pub ablation: Ablation,
    /// Frame rate of the prior (20).
    pub fps: f64,
    /// Feature frames per window (120 = 6 s).
    pub window: usize,
    /// Frames shared by consecutive windows (blended).
    pub overlap: usize,
    /// DDIM steps of the chain (K = 10).
    pub ddim_steps: usize,
    /// Optimisation steps (500).
    pub steps: usize,
    /// Adam learning rate (SPEC 5e-2; 0.2 by default: with the committed prior 5e-2 stops at
    /// MPJPE 32 cm after 500 steps, 0.2 reaches 21.6 cm on the same scene; on the joints in
    /// `direct` mode: `direct-lr`).
    pub lr: f32,
    /// Learning rate of `direct` mode (m).
    pub direct_lr: f32,
    /// Linear warm-up steps (50).
    pub warmup: usize,
    /// Std of the perturbation added to `z` each step, times the learning-rate fraction (1e-4).
    pub perturb: f32,
    /// Weight of the noise decorrelation regulariser (1000).
    pub decorrelate: f32,
    /// Per-sample gradient normalisation.
    pub normalise_gradient: bool,
    /// Std of the jitter σ added to the input joints in `L_body`, each step (0.01 m).
    pub sigma: f32,
    /// Input wrist farther than this from its grasp target switches `L_body` to root-relative (m).
    pub root_relative_distance: f32,
    /// `δ` of `L_foot` (m).
    pub foot_height: f32,
    /// `τ` of `L_fs` (m/s).
    pub fs_speed: f32,
    /// Fraction of the steps after which the late terms (`fs`, `col`, `col-object`) switch on.
    pub late_start: f32,
    /// `L_body`.
    pub body: Term,
    /// `L_foot`.
    pub foot: Term,
    /// `L_fs` (late).
    pub fs: Term,
    /// `L_contact`.
    pub contact: Term,
    /// `L_IG` direction part.
    pub ig_dir: Term,
    /// `L_IG` velocity part.
    pub ig_vel: Term,
    /// `L_col` between persons (late; off for the first person).
    pub col: Term,
    /// `L_col` against the object SDF (late; needs the `sdf` input).
    pub col_object: Term,
    /// `L_em` (2e-4: at 2e-6 the result's jitter was 1321 m/s³ against the noisy input's 189;
    /// at 2e-4 it is 185, for MPJPE 30.3 instead of 21.6 cm — the committed prior cannot give
    /// both, see the README's Stage 2 section).
    pub em: Term,
}

impl Default for DnoParams {
    fn default() -> Self {
        DnoParams {
            person: 0,
            skip_missing: false,
            mode: Mode::Prior,
            init: Init::Random,
            ablation: Ablation::Full,
            fps: 20.0,
            window: 120,
            overlap: 20,
            ddim_steps: 10,
            steps: 500,
            lr: 0.2,
            direct_lr: 2e-3,
            warmup: 50,
            perturb: 1e-4,
            decorrelate: 1000.0,
            normalise_gradient: true,
            sigma: 0.01,
            root_relative_distance: 0.15,
            foot_height: 0.05,
            fs_speed: 0.2,
            late_start: 0.5,
            body: Term::new(1.0),
            foot: Term::new(0.1),
            fs: Term::new(0.05),
            contact: Term::new(5.0),
            ig_dir: Term::new(0.02),
            ig_vel: Term::new(1.0),
            col: Term::new(10.0),
            col_object: Term {
                weight: 10.0,
                on: false,
            },
            em: Term::new(2e-4),
        }
    }
}

impl DnoParams {
    /// Cross-field checks, naming the key path.
    pub fn check(&self) -> Result<(), ParamError> {
        check_positive("fps", self.fps)?;
        check_count("window", self.window, 8..=usize::MAX)?;
        check_count("overlap", self.overlap, 0..=self.window.saturating_sub(1))?;
        check_count("ddim-steps", self.ddim_steps, 1..=usize::MAX)?;
        check_count("warmup", self.warmup, 0..=self.steps)?;
        check_non_negative("lr", self.lr)?;
        check_non_negative("direct-lr", self.direct_lr)?;
        check_non_negative("perturb", self.perturb)?;
        check_non_negative("decorrelate", self.decorrelate)?;
        check_non_negative("sigma", self.sigma)?;
        check_non_negative("root-relative-distance", self.root_relative_distance)?;
        check_non_negative("foot-height", self.foot_height)?;
        check_non_negative("fs-speed", self.fs_speed)?;
        check_range("late-start", self.late_start, 0.0..=1.0)?;
        for (k, t) in self.terms() {
            check_non_negative("weight", t.weight).map_err(|e| e.under(k))?;
        }
        Ok(())
    }

    /// These params with the ablation applied.
    pub fn effective(&self) -> DnoParams {
        let mut p = self.clone();
        match self.ablation {
            Ablation::Full => {}
            Ablation::NoStage1 => p.contact.on = false,
            Ablation::NoPose => {
                p.body.on = false;
                p.foot.on = false;
                p.fs.on = false;
            }
            Ablation::NoIg => {
                p.ig_dir.on = false;
                p.ig_vel.on = false;
            }
            Ablation::NoCol => {
                p.col.on = false;
                p.col_object.on = false;
            }
            Ablation::NoPrior => p.mode = Mode::Direct,
        }
        p
    }

    /// The terms with their param names.
    pub fn terms(&self) -> [(&'static str, Term); 9] {
        [
            ("body", self.body),
            ("foot", self.foot),
            ("fs", self.fs),
            ("contact", self.contact),
            ("ig-dir", self.ig_dir),
            ("ig-vel", self.ig_vel),
            ("col", self.col),
            ("col-object", self.col_object),
            ("em", self.em),
        ]
    }

    /// The weights at optimisation step `step`: the late terms are 0 before `late-start`.
    pub fn weights_at(&self, step: usize) -> Weights {
        let late = step as f32 >= self.late_start * self.steps as f32;
        let gate = |t: Term| if late { t.value() } else { 0.0 };
        Weights {
            body: self.body.value(),
            foot: self.foot.value(),
            fs: gate(self.fs),
            contact: self.contact.value(),
            ig_dir: self.ig_dir.value(),
            ig_vel: self.ig_vel.value(),
            col: gate(self.col),
            col_object: gate(self.col_object),
            em: self.em.value(),
        }
    }

    /// The constants of the terms at the prior's frame rate.
    pub fn shape(&self) -> Shape {
        Shape {
            fps: self.fps as f32,
            foot_height: self.foot_height,
            fs_speed: self.fs_speed,
        }
    }
}
