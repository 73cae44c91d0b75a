//! `mochi cache stats | verify | gc`: what the on-disk cache holds, which entries fail their
//! digest, and removing leftovers, corrupt and (optionally) old entries.

use std::path::Path;

use anyhow::Context;
use clap::Subcommand;

use crate::cache::Store;

/// The `cache` subcommands.
#[derive(Subcommand, Debug)]
pub enum CacheCommand {
    /// Entries and bytes per step.
    Stats,
    /// Check every entry's payload digest.
    Verify {
        /// Remove the entries that fail.
        #[arg(long)]
        fix: bool,
    },
    /// Remove leftovers of interrupted writes, corrupt entries and, optionally, old entries.
    Gc {
        /// Also remove entries older than this many days.
        #[arg(long)]
        older_than_days: Option<u64>,
    },
}

/// Run a `cache` subcommand on the cache folder `root`.
pub fn run(cmd: CacheCommand, root: &Path) -> anyhow::Result<()> {
    if !root.exists() {
        anyhow::bail!("the cache folder `{}` does not exist", root.display());
    }
    if !root.is_dir() {
        anyhow::bail!("`{}` is a file, not a cache folder", root.display());
    }
    let store = Store::new(root);
    let entries = store.entries()?;
    match cmd {
        CacheCommand::Stats => {
            let mut per: std::collections::BTreeMap<String, (usize, u64)> = Default::default();
            for (step, dir) in &entries {
                let size = dir_size(dir);
                let e = per.entry(step.clone()).or_default();
                e.0 += 1;
                e.1 += size;
            }
            println!("{:<14} {:>8} {:>12}", "step", "entries", "bytes");
            for (step, (n, bytes)) in &per {
                println!("{step:<14} {n:>8} {bytes:>12}");
            }
            let total: u64 = per.values().map(|v| v.1).sum();
            println!("{:<14} {:>8} {:>12}", "total", entries.len(), total);
        }
        CacheCommand::Verify { fix } => {
            let mut bad = 0;
            for (step, dir) in &entries {
                if let Err(why) = Store::verify_dir(dir) {
                    bad += 1;
                    println!("corrupt  {step} {}: {why}", dir.display());
                    if fix {
                        std::fs::remove_dir_all(dir)
                            .with_context(|| format!("removing `{}`", dir.display()))?;
                    }
                }
            }
            println!(
                "{} entries, {bad} corrupt{}",
                entries.len(),
                if fix && bad > 0 { " (removed)" } else { "" }
            );
            if bad > 0 && !fix {
                return Err(anyhow::anyhow!(
                    "{bad} corrupt entries (run `mochi cache verify --fix` or just re-run: they are recomputed)"
                ));
            }
        }
        CacheCommand::Gc { older_than_days } => {
            let mut removed = 0usize;
            for path in store.leftovers()? {
                Store::remove_leftover(&path)?;
                removed += 1;
            }
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            for (_, dir) in &entries {
                let corrupt = Store::verify_dir(dir).is_err();
                let old = older_than_days.is_some_and(|days| {
                    Store::created(dir).is_some_and(|c| now.saturating_sub(c) > days * 86_400)
                });
                if corrupt || old {
                    std::fs::remove_dir_all(dir)
                        .with_context(|| format!("removing `{}`", dir.display()))?;
                    removed += 1;
                }
            }
            println!("removed {removed} folders");
        }
    }
    Ok(())
}

fn dir_size(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .map(|it| {
            it.filter_map(Result::ok)
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.len())
                .sum()
        })
        .unwrap_or(0)
}
