//! `rover solve --state STATE.json [--solver equal|paper|exact|exact3d] [--json]`: the optimal
//! wheel torques for one rover state (see `optimiser::state_file` for the file format and
//! `optimiser::report` for the output).

use crate::cmd::common::LaunchArgs;
use crate::cmd::output::{self, outln};
use optimiser::SolverKind;
use std::path::PathBuf;

/// A torque solver, as named on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverArg {
    /// Equal torques on every wheel.
    #[value(name = "equal")]
    Equal,
    /// The paper's chain: equal → phase-one LP → fixed point → gradient.
    #[value(name = "paper")]
    Paper,
    /// Certified global optimum of max |T|/N (LPs).
    #[value(name = "exact")]
    Exact,
    /// As exact with ‖(T, L)‖/N for the front and rear wheels (second-order cones).
    #[value(name = "exact3d")]
    Exact3d,
}

impl From<SolverArg> for SolverKind {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Equal => SolverKind::Equal,
            SolverArg::Paper => SolverKind::Paper,
            SolverArg::Exact => SolverKind::Exact,
            SolverArg::Exact3d => SolverKind::Exact3d,
        }
    }
}

/// Arguments of `rover solve`.
#[derive(clap::Args, Debug)]
pub struct SolveArgs {
    /// Launch description (rover geometry, masses, limits) and overrides.
    #[command(flatten)]
    pub launch: LaunchArgs,
    /// State file: {"contact_angles_deg": [6, wheel order], "bogie_deg": [left, right],
    /// "fork_deg": x, "roll_deg": x, "pitch_deg": x}, angles relative to the body.
    #[arg(long, value_name = "STATE.json")]
    pub state: PathBuf,
    /// Solver.
    #[arg(long, value_enum, default_value = "exact")]
    pub solver: SolverArg,
    /// Print JSON (with the model M, R) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `rover solve`. A bad state file (missing field, NaN, out-of-range angle) or a degenerate
/// geometry is an error naming the file and the field.
pub fn run(args: &SolveArgs) -> anyhow::Result<()> {
    let cfg = args.launch.load()?;
    let report = optimiser::command::solve_file(&cfg, &args.state, args.solver.into())?;
    if args.json {
        outln!("{}", report.to_json())?;
    } else {
        output::print(&report.to_text())?;
    }
    Ok(())
}
