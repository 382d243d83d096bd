//! `rover`: the one binary of the stack. `rover launch` runs a whole scenario (simulator, control
//! processes, recorder) from `launch.toml`; `rover run <process>` is one of those processes;
//! the other subcommands are offline tools.

mod cmd;
mod launcher;
mod proc;

use clap::{Parser, Subcommand};

/// Rough-terrain wheel torque control (Lamon & Siegwart) as a multi-process shared-memory stack.
///
/// Start with `rover launch` (runs ./launch.toml: simulator + control stack + recorder, prints a
/// summary), or `rover launch --set controller.mode=speed` to try the speed-control baseline.
#[derive(Parser, Debug)]
#[command(name = "rover", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a scenario: spawn every enabled process, supervise, stop, print the summary.
    ///
    /// Exit status: 0 the run finished and its trace holds all of it; 3 it finished but the
    /// trace lacks ticks (a recorder outage) or cannot be read; 1 it did not finish, or an error.
    Launch(launcher::LaunchCmd),
    /// Run one process of the stack (the launcher does this for you).
    Run(proc::RunCmd),
    /// Run the same scenario once per controller mode and compare slip side by side.
    Compare(cmd::compare::CompareArgs),
    /// Run an experiment file's every terrain, friction, mode and replicate as whole stacks and
    /// compare each mode with torque control pair by pair, e.g.
    /// `rover campaign campaigns/quick.toml --out runs/quick`.
    Campaign(cmd::campaign::CampaignArgs),
    /// Render the configured terrain to a PNG (`--preview PATH.png`) or write it as a terrain
    /// file that runs the same (`--export FILE.csv`).
    Terrain(cmd::terrain::TerrainArgs),
    /// Solve the quasi-static torque optimisation for one state file (`--state STATE.json`).
    Solve(cmd::solve::SolveArgs),
    /// Solve many seeded random states and report required friction and solve times per solver.
    Sweep(cmd::sweep::SweepArgs),
    /// Check the quasi-static model against the physics on seeded poses at rest (normal forces
    /// within 5% of the weight, drift below 1 mm in 2 s).
    ValidateModel(cmd::validate::ValidateArgs),
    /// Measure the whole stack's speed against the simulator alone, in the same run (traces in
    /// runs/bench/).
    Bench(cmd::bench::BenchArgs),
    /// Summarise recorded traces: tick continuity, optimiser µ and solve time, slip, latency;
    /// as text, `--json`, CSV per topic (`--csv DIR`) or the paper's figures (`--plot DIR`).
    Report(cmd::report::ReportArgs),
    /// Inject seeded faults (kills, stops, double kills) into whole stacks and check the safety
    /// invariants from their traces, e.g. `rover chaos --runs 10 --faults 300 --seed 1`.
    Chaos(cmd::chaos::ChaosArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let verbose_default = matches!(cli.command, Command::Run(_));
    let filter = tracing_subscriber::EnvFilter::try_from_env("ROVER_LOG").unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(if verbose_default { "warn" } else { "info" })
    });
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colours only for a person at a terminal: the children's logs are files.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let result = match cli.command {
        Command::Launch(c) => launcher::run(&c),
        Command::Run(c) => proc::run(&c),
        Command::Compare(c) => cmd::compare::run(&c),
        Command::Campaign(c) => cmd::campaign::run(&c),
        Command::Terrain(c) => cmd::terrain::run(&c),
        Command::Solve(c) => cmd::solve::run(&c),
        Command::Sweep(c) => cmd::sweep::run(&c),
        Command::Bench(c) => cmd::bench::run(&c),
        Command::Report(c) => cmd::report::run(&c),
        Command::Chaos(c) => cmd::chaos::run(&c),
        Command::ValidateModel(c) => cmd::validate::run(&c),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            match e.downcast_ref::<launcher::IncompleteTrace>() {
                Some(_) => std::process::ExitCode::from(launcher::IncompleteTrace::EXIT_CODE),
                None => std::process::ExitCode::FAILURE,
            }
        }
    }
}

/// An error and its causes on one line, `context: error: cause`, as `{:#}` prints it but for a
/// cause that the message before it already states (an error that both quotes its OS error and
/// returns it as its source): that one is said once.
fn error_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut previous = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if text.is_empty() || (!previous.is_empty() && previous.contains(&text)) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
        previous = text;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::error_text;

    /// An error that quotes its cause in its message and also returns it as its source.
    #[derive(Debug)]
    struct Quoting(std::io::Error);

    impl std::fmt::Display for Quoting {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "cannot read x.toml: {}", self.0)
        }
    }

    impl std::error::Error for Quoting {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    fn not_found() -> std::io::Error {
        std::io::Error::from(std::io::ErrorKind::NotFound)
    }

    #[test]
    fn a_cause_the_message_already_states_is_printed_once() {
        let e = anyhow::Error::new(Quoting(not_found())).context("loading x.toml");
        let text = error_text(&e);
        assert_eq!(
            text,
            format!("loading x.toml: cannot read x.toml: {}", not_found())
        );
        assert_eq!(text.matches(&not_found().to_string()).count(), 1, "{text}");
    }

    #[test]
    fn causes_the_message_does_not_state_are_all_printed() {
        let e = anyhow::Error::new(not_found())
            .context("reading x.toml")
            .context("loading the launch description");
        assert_eq!(
            error_text(&e),
            format!(
                "loading the launch description: reading x.toml: {}",
                not_found()
            )
        );
    }
}
