//! What a running step gets from the engine besides params and inputs: its derived seed and
//! progress bars.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// The per-node context.
pub struct Ctx<'a> {
    /// The node's display name, e.g. `preprocess[threshold=4]`.
    pub node: &'a str,
    /// The seed derived for this node from the pipeline seed and the node identity.
    pub seed: u64,
    pub(crate) progress: Option<&'a MultiProgress>,
}

impl Ctx<'_> {
    /// A context for calling a step outside the engine (tests, benchmarks).
    pub fn detached(node: &str, seed: u64) -> Ctx<'_> {
        Ctx {
            node,
            seed,
            progress: None,
        }
    }

    /// A progress bar of `len` units for long work; hidden when progress is not drawn.
    pub fn progress(&self, len: u64, what: &str) -> ProgressBar {
        match self.progress {
            Some(mp) => {
                let pb = mp.add(ProgressBar::new(len));
                pb.set_style(bar_style());
                pb.set_message(format!("{} {what}", self.node));
                pb
            }
            None => ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden()),
        }
    }
}

pub(crate) fn bar_style() -> ProgressStyle {
    ProgressStyle::with_template("{bar:30} {pos}/{len} {elapsed_precise} {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
}
