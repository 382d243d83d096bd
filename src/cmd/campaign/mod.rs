//! `rover campaign SPEC.toml --out DIR`: every combination of terrains, frictions, controller
//! modes and replicates of a campaign file, run as whole stacks in lockstep, `--jobs` at a time,
//! and compared pair by pair with torque control.
//!
//! Writes `DIR/runs.csv` (one row per run, [`row::RunRow`]), `DIR/stats.json`
//! ([`stats::campaign_stats`] over every terrain, then per terrain, with what each mode's runs
//! did), `DIR/tables.md` (the same as Markdown tables), `DIR/runs/<id>.json` (each run's row and launch summary, saved
//! as it ends: a re-run with the same campaign skips every run that has one) and, for the
//! `[campaign.figure]` run, each mode's trace in `DIR/traces/` (the other runs record nothing),
//! and the plots ([`plots`]): the paper's Figs. 6 and 7 for the figure run, the slip ratio per
//! terrain and the slip against friction per mode.
//! `DIR/campaign.json` holds the design it was run with; another design in the same `DIR` is
//! refused rather than mixed in.

mod execute;
pub(crate) mod plots;
pub mod row;
mod spec;
pub mod stats;
mod tables;

use crate::cmd::common::LaunchArgs;
use crate::cmd::output::outln;
use crate::launcher::write_json;
use anyhow::{Context, Result, bail};
use row::RunRow;
use serde::Serialize;
use spec::SpecFile;
use std::path::{Path, PathBuf};

/// `rover campaign SPEC.toml --out DIR [--jobs N] [--launch FILE] [--set k=v]...`
#[derive(clap::Args, Debug)]
pub struct CampaignArgs {
    /// The campaign file: `[campaign]` modes, frictions, replicates, distance_m and
    /// `[[campaign.terrain]]` entries (see docs/RESULTS.md for the one behind the results).
    #[arg(value_name = "SPEC.toml")]
    spec: PathBuf,
    /// Directory for the results (created; a re-run continues where it stopped).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Runs at the same time (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Launch description every run starts from (default: ./launch.toml).
    #[arg(long = "launch", value_name = "FILE")]
    launch: Option<PathBuf>,
    /// Override a launch key in every run, e.g. `--set controller.wheel_kp=0.3` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Controller modes to run instead of the file's `modes` (comma separated, with `torque`).
    #[arg(long, value_delimiter = ',')]
    modes: Vec<String>,
    /// Plan only: print how many runs the campaign has and how many are still to run.
    #[arg(long)]
    dry_run: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// What identifies a campaign's results: the same design and overrides continue it.
#[derive(Debug, Serialize, serde::Deserialize, PartialEq)]
struct Design {
    spec: spec::Spec,
    launch: Option<PathBuf>,
    set: Vec<String>,
}

/// Entry point of `rover campaign`.
pub fn run(args: &CampaignArgs) -> Result<()> {
    let mut file = SpecFile::load(&args.spec)?;
    if !args.modes.is_empty() {
        file.campaign.modes = args.modes.clone();
        file.check().context("--modes")?;
    }
    let base_dir = args
        .spec
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let plan = file.plan(&base_dir)?;
    let launch = LaunchArgs {
        file: None,
        launch: args.launch.clone(),
        set: args.set.clone(),
    };
    // Every run's launch description must load before anything runs.
    for run in &plan {
        execute::run_config(&launch, run, "check", &args.out)?;
    }
    let design = Design {
        spec: file.campaign.clone(),
        launch: args.launch.clone(),
        set: args.set.clone(),
    };
    let design_path = args.out.join("campaign.json");
    if let Ok(text) = std::fs::read_to_string(&design_path) {
        let old: Design = serde_json::from_str(&text)
            .with_context(|| format!("reading {}", design_path.display()))?;
        if old != design {
            bail!(
                "{} holds another campaign ({} differs in its design or --set); choose another \
                 --out or remove it",
                args.out.display(),
                design_path.display()
            );
        }
    }
    let pending: Vec<_> = plan
        .iter()
        .filter(|r| execute::saved_row(&args.out, &r.id).is_none())
        .cloned()
        .collect();
    outln!(
        "campaign {}: {} runs ({} done, {} to run) in {}",
        args.spec.display(),
        plan.len(),
        plan.len() - pending.len(),
        pending.len(),
        args.out.display()
    )?;
    if args.dry_run {
        return Ok(());
    }
    write_json(&design_path, &design)?;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let t0 = std::time::Instant::now();
    let done = execute::execute(&launch, &pending, &args.out, jobs, args.quiet)?;
    let wall = t0.elapsed().as_secs_f64();
    let rows: Vec<RunRow> = plan
        .iter()
        .filter_map(|r| execute::saved_row(&args.out, &r.id))
        .collect();
    write_csv(&args.out.join("runs.csv"), &rows)?;
    let baselines: Vec<&str> = file
        .campaign
        .modes
        .iter()
        .map(String::as_str)
        .filter(|m| *m != stats::TORQUE_MODE)
        .collect();
    let st = stats::campaign_stats(&rows, &baselines).context("computing stats.json")?;
    let full = tables::stats_file(&rows, &file.campaign.modes, &baselines, &st)
        .context("computing stats.json")?;
    write_json(&args.out.join("stats.json"), &full)?;
    let md = args.out.join("tables.md");
    std::fs::write(&md, tables::markdown(&full, &file.campaign.modes))
        .with_context(|| format!("writing {}", md.display()))?;
    let figure = plots::Figure::of_plan(&plan, &launch, &args.out);
    let pngs = plots::write_plots(&args.out, &rows, &st, &file.campaign.modes, figure.as_ref())?;
    for png in &pngs {
        outln!("wrote {}", png.display())?;
    }
    outln!(
        "ran {} runs in {:.0} s on {jobs} jobs; {} of {} runs have results",
        done.ran,
        wall,
        rows.len(),
        plan.len()
    )?;
    outln!("{}", stats_table(&st))?;
    match not_finished(&rows) {
        Some(table) => outln!("{table}")?,
        None if !rows.is_empty() => outln!("every run finished")?,
        None => {}
    }
    outln!(
        "wrote {}, {}, {}",
        args.out.join("runs.csv").display(),
        args.out.join("stats.json").display(),
        md.display()
    )?;
    for (id, e) in &done.failed {
        tracing::error!("run {id} could not run: {e}");
    }
    if done.interrupted {
        bail!("interrupted: run the same command again to continue");
    }
    if !done.failed.is_empty() {
        bail!(
            "{} runs could not run (above); run the same command again to retry them",
            done.failed.len()
        );
    }
    Ok(())
}

/// The stats for people: one line per baseline, names left and numbers right under their
/// headers.
fn stats_table(st: &stats::Stats) -> String {
    use crate::cmd::compare::{Align, layout};
    let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
    let mut table: Vec<Vec<String>> = vec![
        [
            "baseline",
            "pairs",
            "valid",
            "S_t/S_b",
            "95% CI",
            "wilcoxon p",
            "torque wins",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for (mode, b) in &st.baselines {
        table.push(vec![
            mode.clone(),
            b.n_pairs.to_string(),
            b.valid_pairs.to_string(),
            f(b.median_ratio),
            b.ci95
                .map_or("-".to_string(), |[lo, hi]| format!("[{lo:.3}, {hi:.3}]")),
            b.wilcoxon_p.map_or("-".to_string(), |p| format!("{p:.2e}")),
            format!("{} of {}", b.torque_wins, b.valid_pairs),
        ]);
    }
    layout(&table, &[Align::Left]).trim_end().to_string()
}

/// The runs of `rows` that did not finish, for people: how many, then one aligned row per run
/// (terrain, seed, friction, mode, replicate, outcome, distance), in the order of `rows`;
/// `None` when every run finished.
fn not_finished(rows: &[RunRow]) -> Option<String> {
    use crate::cmd::compare::{Align, layout};
    let unfinished: Vec<&RunRow> = rows
        .iter()
        .filter(|r| r.outcome != stats::FINISHED)
        .collect();
    if unfinished.is_empty() {
        return None;
    }
    let mut table: Vec<Vec<String>> = vec![
        [
            "terrain",
            "seed",
            "friction",
            "mode",
            "replicate",
            "outcome",
            "distance (m)",
        ]
        .map(String::from)
        .to_vec(),
    ];
    for r in &unfinished {
        table.push(vec![
            r.terrain.clone(),
            r.seed.to_string(),
            r.friction.to_string(),
            r.mode.clone(),
            r.replicate.to_string(),
            r.outcome.replace('_', " "),
            format!("{:.3}", r.distance_m),
        ]);
    }
    let (l, r) = (Align::Left, Align::Right);
    let mut s = format!(
        "{} of {} runs did not finish:\n",
        unfinished.len(),
        rows.len()
    );
    for line in layout(&table, &[l, r, r, l, r, l, r]).lines() {
        s.push_str(&format!("  {line}\n"));
    }
    Some(s.trim_end().to_string())
}

/// Writes `runs.csv`: a header naming [`RunRow`]'s fields in their order, then one row per run,
/// numbers in their shortest round-trip form. Written beside its name and renamed into place.
pub fn write_csv(path: &Path, rows: &[RunRow]) -> Result<()> {
    let tmp = path.with_extension("csv.part");
    let mut out =
        csv::Writer::from_path(&tmp).with_context(|| format!("writing {}", tmp.display()))?;
    for r in rows {
        out.serialize(r)
            .with_context(|| format!("writing {}", tmp.display()))?;
    }
    out.flush()
        .with_context(|| format!("writing {}", tmp.display()))?;
    drop(out);
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run of `mode` on `terrain` that ended with `outcome` after `distance` m.
    fn row(terrain: &str, seed: u64, mode: &str, outcome: &str, distance: f64) -> RunRow {
        RunRow {
            terrain: terrain.into(),
            seed,
            friction: 0.5,
            mode: mode.into(),
            replicate: 2,
            outcome: outcome.into(),
            total_slip_m: 0.1,
            slip_front_m: 0.0,
            slip_left_front_m: 0.0,
            slip_left_rear_m: 0.0,
            slip_right_front_m: 0.0,
            slip_right_rear_m: 0.0,
            slip_rear_m: 0.0,
            contact_slip_m: 0.1,
            distance_m: distance,
            final_x_m: distance,
            final_y_m: 0.0,
            final_z_m: 0.0,
            duration_s: 20.0,
            energy_j: 1.0,
        }
    }

    #[test]
    fn the_runs_that_did_not_finish_are_listed_as_an_aligned_table() {
        let rows = vec![
            row("type1", 1, "torque", "finished", 2.0),
            row("type1", 12, "speed-kinematic-limited", "time_limit", 0.5733),
            row("step_ramp_profile.csv", 0, "speed", "fell_off", 1.25),
            row("type1", 1, "speed", "finished", 2.0),
        ];
        let expected = [
            "2 of 4 runs did not finish:",
            "  terrain                seed  friction  mode                     replicate  outcome     distance (m)",
            "  type1                    12       0.5  speed-kinematic-limited          2  time limit         0.573",
            "  step_ramp_profile.csv     0       0.5  speed                            2  fell off           1.250",
        ]
        .join("\n");
        assert_eq!(not_finished(&rows).as_deref(), Some(expected.as_str()));
        assert_eq!(not_finished(&rows[..1]), None);
        assert_eq!(not_finished(&[]), None);
    }

    #[test]
    fn runs_csv_names_every_field_and_reads_back_as_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("runs.csv");
        let mut odd = row("terrain, \"quoted\"", 7, "speed", "time_limit", 0.1 + 0.2);
        odd.energy_j = f64::NAN;
        let rows = vec![row("type1", 1, "torque", "finished", 2.0), odd];
        write_csv(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.starts_with(
                "terrain,seed,friction,mode,replicate,outcome,total_slip_m,slip_front_m,\
                 slip_left_front_m,slip_left_rear_m,slip_right_front_m,slip_right_rear_m,\
                 slip_rear_m,contact_slip_m,distance_m,final_x_m,final_y_m,final_z_m,\
                 duration_s,energy_j\n"
            ),
            "{text}"
        );
        let back: Vec<RunRow> = csv::Reader::from_path(&path)
            .unwrap()
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(back[0], rows[0]);
        assert_eq!(back[1].terrain, rows[1].terrain);
        assert_eq!(back[1].distance_m, 0.1 + 0.2, "shortest round-trip form");
        assert!(back[1].energy_j.is_nan());
        assert!(!path.with_extension("csv.part").exists());
    }

    #[test]
    fn the_stats_table_aligns_every_number_under_its_header() {
        let mut rows = Vec::new();
        for seed in 1..=6 {
            rows.push(row("type1", seed, "torque", "finished", 2.0));
            let mut b = row("type1", seed, "speed-kinematic-limited", "finished", 2.0);
            b.total_slip_m = 0.1 + 0.01 * seed as f64;
            rows.push(b);
        }
        let st = stats::campaign_stats(&rows, &["speed-kinematic-limited"]).unwrap();
        let table = stats_table(&st);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 2, "{table}");
        assert!(lines[0].starts_with("baseline"), "{table}");
        assert!(lines[1].starts_with("speed-kinematic-limited"), "{table}");
        // The last column is right-aligned: its values end where its header does.
        assert_eq!(
            lines[0].chars().count(),
            lines[1].chars().count(),
            "{table}"
        );
        assert!(lines[1].ends_with("6 of 6"), "{table}");
    }
}
