//! `dno`: Stage 2 for one person (SPEC §6, paper §3.3) — diffusion noise optimisation of the
//! body through the motion prior. A pipeline has one `dno` node per person, chained: person k's
//! node reads the refined motions of persons 0..k−1 through `previous`, and sees the inputs of
//! the later persons in the scene.
//!
//! - Inputs: `scene` — the Stage 0-cleaned [`Scene`]; `contacts` (optional) — [`ContactPhases`];
//!   `grasps` (optional) — the Stage 1 [`Grasps`] (wrist targets in the object frame);
//!   `previous` (optional) — the previous `dno` node's [`RefinedPersons`]; `sdf` (optional) — the
//!   object's [`SdfGrid`] for `col-object`; `prior` + `stats` (optional files) — a user prior's
//!   `.mpw` weights and `stats.json` (default: the committed prior, embedded).
//! - Output: [`RefinedPersons`]: the previous persons and this node's [`RefinedPerson`] (refined
//!   `T × 22` joints at the scene's rate, per-window per-step objective records, notes). With
//!   `skip-missing = true` a person index the scene lacks passes the previous persons through.
//! - Params: [`DnoParams`] (`person`, `mode` = `prior` | `direct`, window 120 / overlap 20,
//!   K = 10, 500 Adam steps at 5e-2, warm-up 50, cosine decay, …, one `{ weight, on }` per term).
//! - Key parts: params, upstream digests, the prior (embedded or files), derived seed,
//!   `VERSION`.
//! - Export: `joints.npy` (`T × 22`, f32), `loss.csv` (per step, mean over windows),
//!   `loss_windows.csv` (every window and step), `loss.png`, `summary.json`.
//!
//! Versions: 1 — first version.

use crate::dno::optimise::StepLog;
use crate::dno::{
    DnoParams, PersonJob, PriorParts, RefinedPerson, RefinedPersons, load_prior, refine_person,
};
use crate::geom::sdf::SdfGrid;
use crate::graph::step::ParamError;
use crate::graph::{Ctx, Inputs, Slot, Step, StepError};
use crate::grasp::Grasps;
use crate::scene::Scene;
use crate::scene::phases::ContactPhases;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The `dno` step.
pub struct Dno;

impl Step for Dno {
    const NAME: &'static str = "dno";
    const VERSION: u32 = 1;
    const USES_SEED: bool = true;
    type Params = DnoParams;
    type Output = RefinedPersons;

    fn slots() -> Vec<Slot> {
        vec![
            Slot::value::<Scene>("scene"),
            Slot::value::<ContactPhases>("contacts").optional(),
            Slot::value::<Grasps>("grasps").optional(),
            Slot::value::<RefinedPersons>("previous").optional(),
            Slot::value::<SdfGrid>("sdf").optional(),
            Slot::file("prior").optional(),
            Slot::file("stats").optional(),
        ]
    }

    fn embedded() -> Vec<(&'static str, &'static [u8])> {
        vec![
            ("prior/prior.mpw", crate::dno::DEFAULT_WEIGHTS),
            ("prior/stats.json", crate::dno::DEFAULT_STATS.as_bytes()),
        ]
    }

    fn validate(p: &DnoParams) -> Result<(), ParamError> {
        p.check()
    }

    fn run(ctx: &Ctx, p: &DnoParams, inputs: &Inputs) -> Result<RefinedPersons, StepError> {
        let scene = inputs.value::<Scene>("scene")?;
        let mut out = inputs
            .optional::<RefinedPersons>("previous")?
            .cloned()
            .unwrap_or_default();
        if p.skip_missing && p.person >= scene.persons.len() {
            out.notes.push(format!(
                "{}: the scene has {} persons, no person {} to refine",
                ctx.node,
                scene.persons.len(),
                p.person
            ));
            out.last_is_new = false;
            return Ok(out);
        }
        let previous: Vec<&RefinedPerson> = out.persons.iter().collect();
        let prior = match p.effective().mode {
            crate::dno::Mode::Prior => Some(prior_of(inputs)?),
            crate::dno::Mode::Direct => None,
        };
        let job = PersonJob {
            scene,
            phases: inputs.optional::<ContactPhases>("contacts")?,
            grasps: inputs.optional::<Grasps>("grasps")?,
            previous: &previous,
            sdf: inputs.optional::<SdfGrid>("sdf")?,
            prior: prior.as_ref(),
        };
        let frames = scene.persons.get(p.person).map_or(0, |x| x.frames());
        let frames = crate::motion::resample::resample_len(frames, scene.fps, p.fps);
        let windows =
            crate::dno::windows::starts((frames + 1).max(p.window + 1), p.window, p.overlap).len();
        let bar = ctx.progress((windows * p.steps) as u64, &format!("person {}", p.person));
        let tick = || bar.inc(1);
        let refined = refine_person(&job, p, ctx.seed, &tick).map_err(StepError::bad_input);
        bar.finish_and_clear();
        out.persons.retain(|r| r.person != p.person);
        out.persons.push(refined?);
        out.last_is_new = true;
        Ok(out)
    }

    fn export(all: &RefinedPersons, dir: &Path) -> Result<Vec<PathBuf>, StepError> {
        let mut out = Vec::new();
        let Some(r) = all.persons.last().filter(|_| all.last_is_new) else {
            let path = dir.join("skipped.json");
            let json = serde_json::to_string_pretty(&all.notes).map_err(StepError::internal)?;
            crate::io::fsutil::write_atomic(&path, format!("{json}\n").as_bytes())
                .map_err(StepError::internal)?;
            return Ok(vec![path]);
        };
        let path = dir.join("joints.npy");
        let flat: Vec<f32> = r.joints.iter().flat_map(|v| v.to_array()).collect();
        crate::io::npy::write_npy_f32(&path, &[r.frames, 22, 3], &flat)
            .map_err(StepError::internal)?;
        out.push(path);
        let write = |name: &str, text: &str, out: &mut Vec<PathBuf>| -> Result<(), StepError> {
            let path = dir.join(name);
            crate::io::fsutil::write_atomic(&path, text.as_bytes()).map_err(StepError::internal)?;
            out.push(path);
            Ok(())
        };
        write("loss.csv", &mean_csv(r), &mut out)?;
        write("loss_windows.csv", &windows_csv(r), &mut out)?;
        let summary = serde_json::json!({
            "person": r.person,
            "name": r.name,
            "frames": r.frames,
            "prior_frames": r.prior_frames,
            "contact_frames": r.contact_frames,
            "windows": r.windows.iter().map(|w| w.start).collect::<Vec<_>>(),
            "final": r.windows.iter().filter_map(|w| w.steps.last().map(|s| s.terms)).collect::<Vec<_>>(),
            "notes": r.notes,
            "chain_notes": all.notes,
        });
        let json = serde_json::to_string_pretty(&summary).map_err(StepError::internal)?;
        write("summary.json", &format!("{json}\n"), &mut out)?;
        let png = dir.join("loss.png");
        crate::model::loss_plot::write_loss_plot_titled(
            &dir.join("loss.csv"),
            &png,
            &format!("DNO objective of {} (log scale)", r.name),
        )
        .map_err(StepError::internal)?;
        out.push(png);
        Ok(out)
    }
}

/// The prior of the `prior`/`stats` files, or the committed one.
fn prior_of(inputs: &Inputs) -> Result<PriorParts, StepError> {
    match (inputs.optional_file("prior"), inputs.optional_file("stats")) {
        (None, None) => crate::dno::default_prior().map_err(StepError::internal),
        (Some(w), Some(s)) => {
            let bytes = std::fs::read(&w.path).map_err(|e| {
                StepError::bad_input(format!("reading `{}`: {e}", w.path.display()))
            })?;
            let stats = std::fs::read_to_string(&s.path).map_err(|e| {
                StepError::bad_input(format!("reading `{}`: {e}", s.path.display()))
            })?;
            load_prior(&bytes, &w.path, &stats, &s.path).map_err(StepError::bad_input)
        }
        _ => Err(StepError::bad_input(
            "a user prior needs both the `prior` (.mpw) and the `stats` (stats.json) inputs",
        )),
    }
}

fn header() -> String {
    let mut h = String::from("step,lr,decorrelation");
    for n in crate::dno::objectives::Terms::NAMES {
        let _ = write!(h, ",{n}");
    }
    h
}

fn row(s: &StepLog) -> String {
    let mut r = format!("{},{},{}", s.step, s.lr, s.decorrelation);
    for v in s.terms.values() {
        let _ = write!(r, ",{v}");
    }
    r
}

/// `step,total,…`: the total first (the plot reads column 2), then every column, mean over
/// windows.
fn mean_csv(r: &RefinedPerson) -> String {
    let mut out = String::from("step,total,lr,decorrelation");
    for n in crate::dno::objectives::Terms::NAMES {
        let _ = write!(out, ",{n}");
    }
    out.push('\n');
    let steps = r.windows.iter().map(|w| w.steps.len()).min().unwrap_or(0);
    let k = r.windows.len().max(1) as f64;
    for i in 0..steps {
        let mean =
            |f: &dyn Fn(&StepLog) -> f64| r.windows.iter().map(|w| f(&w.steps[i])).sum::<f64>() / k;
        let first = &r.windows[0].steps[i];
        let _ = write!(
            out,
            "{},{},{},{}",
            first.step,
            mean(&|s| s.terms.total),
            first.lr,
            mean(&|s| s.decorrelation)
        );
        for c in 0..crate::dno::objectives::Terms::NAMES.len() {
            let _ = write!(out, ",{}", mean(&|s| s.terms.values()[c]));
        }
        out.push('\n');
    }
    out
}

fn windows_csv(r: &RefinedPerson) -> String {
    let mut out = format!("window,{}\n", header());
    for w in &r.windows {
        for s in &w.steps {
            let _ = writeln!(out, "{},{}", w.start, row(s));
        }
    }
    out
}
