//! `rover sweep --states N --seed S [--solver ...] [--csv PATH]`: seeded random states through
//! the solvers, with the distribution of the required friction coefficient, wins, status counts
//! and solve times (see `optimiser::sweep`). Angles are uniform and independent over
//! (degrees): contact [−30, 45] per wheel, bogie [−20, 20] per side, fork [−15, 25],
//! roll [−15, 15], pitch [−25, 25] (`optimiser::sampling::Ranges::default`).

use crate::cmd::common::LaunchArgs;
use crate::cmd::solve::SolverArg;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use optimiser::SolverKind;
use optimiser::sweep::{self, SweepOptions};
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `rover sweep`. States are sampled uniformly (degrees): contact [−30, 45],
/// bogie [−20, 20], fork [−15, 25], roll [−15, 15], pitch [−25, 25].
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Launch description (rover geometry, masses, limits) and overrides.
    #[command(flatten)]
    pub launch: LaunchArgs,
    /// Number of random states.
    #[arg(long, default_value_t = 20_000)]
    pub states: usize,
    /// Seed of the state generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Solvers to run, comma-separated or repeated (default: all four).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub solver: Vec<SolverArg>,
    /// Write one CSV line per state and solver.
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// Skip the clarabel re-solve of every state (the check of the dense exact path).
    #[arg(long)]
    pub no_check: bool,
    /// Largest per-angle step (degrees) of the warm-start tick; 0 disables the warm timing.
    #[arg(long, default_value_t = 0.5)]
    pub warm_step_deg: f64,
}

/// Runs `rover sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let cfg = args.launch.load()?;
    let mut opts = SweepOptions {
        states: args.states,
        seed: args.seed,
        check_clarabel: !args.no_check,
        warm_step_deg: args.warm_step_deg,
        ..SweepOptions::default()
    };
    if !args.solver.is_empty() {
        opts.solvers = args.solver.iter().map(|&s| SolverKind::from(s)).collect();
    }
    let mut csv = match &args.csv {
        Some(p) => {
            let f = std::fs::File::create(p)
                .with_context(|| format!("creating CSV file {}", p.display()))?;
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "{}", sweep::csv_header())
                .with_context(|| format!("writing {}", p.display()))?;
            Some(w)
        }
        None => None,
    };
    let mut csv_error: Option<std::io::Error> = None;

    let bar = ProgressBar::new(opts.states as u64);
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} states [{elapsed_precise} < {eta}]")
    {
        bar.set_style(style);
    }
    let report = sweep::run(
        &cfg,
        &opts,
        &mut |done| {
            if done % 64 == 0 || done == opts.states {
                bar.set_position(done as u64);
            }
        },
        &mut |record| {
            if let (Some(w), None) = (csv.as_mut(), csv_error.as_ref()) {
                for line in sweep::csv_rows(record) {
                    if let Err(e) = writeln!(w, "{line}") {
                        csv_error = Some(e);
                        break;
                    }
                }
            }
        },
    );
    bar.finish_and_clear();
    if let (Some(p), Some(e)) = (&args.csv, csv_error) {
        return Err(e).with_context(|| format!("writing {}", p.display()));
    }
    if let (Some(p), Some(mut w)) = (&args.csv, csv) {
        w.flush()
            .with_context(|| format!("writing {}", p.display()))?;
    }
    crate::cmd::output::print(&report.render())?;
    Ok(())
}
