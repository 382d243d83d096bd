//! The PNG plots of a campaign, written into `DIR` beside `stats.json`, each
//! [`SIZE`] pixels:
//!
//! - `fig6_trajectory.png` (the paper's Fig. 6): the ground's height along x at y = 0 and the
//!   path (x, z) of the body reference point of every mode of the `[campaign.figure]` run.
//! - `fig7_slip.png` and `fig7_rear_slip.png` (the paper's Fig. 7): the slip summed since the
//!   start along x, of all six wheels (S of equation 9) and of the rear wheel, for every mode of
//!   that run.
//! - `ratio_by_terrain.png`: per terrain ([`RunRow::terrain_key`]) and baseline, the median of
//!   S_torque / S_baseline over the terrain's valid pairs (the rule of [`super::stats`]) with a
//!   95 % interval: [`robust_stats::bootstrap_median_ci`] with each pair as its own group, or
//!   the smallest and largest ratio below two pairs. An `all terrains` column repeats
//!   `median_ratio` and `ci95` of `stats.json`. Log-scale y, a line at 1.
//! - `slip_vs_friction.png`: per mode and friction, the median S and the interquartile range of
//!   the runs that finished, over every terrain.
//!
//! Plots are drawn into an RGB buffer and encoded with `png`, the text with the DejaVu Sans
//! subset in `assets/fonts/`, so that no system font or library is needed. A plot without data
//! (no row, no valid pair, no trace) is skipped with a warning naming why; only failing to write
//! a file is an error.
//!
//! `style.rs` holds the shared drawing (font, colours, layout, legend, axes), `traces.rs`
//! reads the figure run's traces, `figures.rs` draws Figs. 6 and 7, `ratio.rs` the ratio per
//! terrain and `friction.rs` slip against friction.

pub(crate) mod figures;
mod friction;
mod ratio;
pub(crate) mod style;
#[cfg(test)]
mod tests;
pub(crate) mod traces;

use figures::*;
use friction::*;
use ratio::*;
use style::*;
use traces::*;

use super::execute;
use super::row::RunRow;
use super::spec::PlannedRun;
use super::stats::{self, Stats};
use crate::cmd::common::LaunchArgs;
use anyhow::{Context, Result, bail};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::prelude::*;
use plotters::style::text_anchor;
use serde::Deserialize;
use shm_types::{SIM_TRUTH, WHEEL_NAMES};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Width and height of every plot (px).
pub const SIZE: (u32, u32) = (1000, 600);
/// The `[campaign.figure]` run: the trace of each of its modes and the ground they drove.
#[derive(Debug)]
pub struct Figure {
    /// Which run it is, for the titles (`type1 s1, µ = 0.7, replicate 1`).
    pub label: String,
    /// (mode, trace file) of every mode, in campaign order.
    pub traces: Vec<(String, PathBuf)>,
    /// The ground, `None` when its launch description does not build it.
    pub terrain: Option<simulator::Terrain>,
}

impl Figure {
    /// The figure run of `plan` (its runs with `keep_trace`, traces under `dir`), `None` when
    /// the campaign has no `[campaign.figure]` or it matches no run.
    pub fn of_plan(plan: &[PlannedRun], launch: &LaunchArgs, dir: &Path) -> Option<Self> {
        let runs: Vec<&PlannedRun> = plan.iter().filter(|r| r.keep_trace).collect();
        let first = *runs.first()?;
        let terrain = execute::run_config(launch, first, "plot", dir)
            .and_then(|cfg| {
                simulator::Terrain::from_config(&cfg.terrain)
                    .with_context(|| format!("building the terrain of run {}", first.id))
            })
            .map_err(|e| tracing::warn!("fig6_trajectory.png is drawn without its ground: {e:#}"))
            .ok();
        Some(Self {
            label: format!(
                "{}, µ = {}, replicate {}",
                terrain_label(&first.terrain, first.seed),
                first.friction,
                first.replicate
            ),
            traces: runs
                .iter()
                .map(|r| (r.mode.as_str().to_owned(), execute::trace_path(dir, &r.id)))
                .collect(),
            terrain,
        })
    }
}

/// Writes every plot that has data into `dir` and returns the files written. `modes` are the
/// campaign's, in its order; `figure` is the run of Figs. 6 and 7.
pub fn write_plots(
    dir: &Path,
    rows: &[RunRow],
    stats: &Stats,
    modes: &[String],
    figure: Option<&Figure>,
) -> Result<Vec<PathBuf>> {
    register_font()?;
    let modes = mode_order(modes, rows);
    let mut written = Vec::new();
    match figure {
        None => tracing::warn!(
            "no [campaign.figure] run: fig6_trajectory.png and fig7_*.png are not drawn"
        ),
        Some(f) => {
            let traces = load_traces(f);
            if traces.is_empty() {
                tracing::warn!(
                    "no trace of the figure run {} reads: fig6_trajectory.png and fig7_*.png \
                     are not drawn",
                    f.label
                );
            } else {
                written.push(fig6_trajectory(dir, f, &traces, &modes)?);
                written.push(fig7_slip(dir, f, &traces, &modes, SlipOf::Total)?);
                written.push(fig7_slip(dir, f, &traces, &modes, SlipOf::Rear)?);
            }
        }
    }
    written.extend(ratio_by_terrain(dir, rows, stats, &modes)?);
    written.extend(slip_vs_friction(dir, rows, &modes)?);
    written.extend(completion_vs_friction(dir, rows, &modes)?);
    Ok(written)
}
