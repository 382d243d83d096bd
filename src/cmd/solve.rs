//! `rover solve --state STATE.json [--solver equal|paper|exact|exact3d] [--json]`: reads one
//! rover state (format in `optimiser::state_file`), solves it and prints the torques and the model.

use crate::cmd::common::LaunchArgs;
use crate::cmd::output::{self, fixed, outln};
use optimiser::paper::{PaperFinish, PaperStart};
use optimiser::state_file::{self, StateFileError};
use optimiser::{
    EQUATION_NAMES, Engine, ModelError, ModelMatrices, Optimiser, RoverModel, RoverState, Solution,
    SolverKind, UNKNOWN_NAMES, status_name,
};
use rover_config::LaunchConfig;
use serde::Serialize;
use shm_types::{SolveStatus, WHEELS, Wheel};
use std::fmt::{self, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    let report = solve_file(&cfg, &args.state, args.solver.into())?;
    if args.json {
        outln!("{}", report.to_json())?;
    } else {
        output::print(&report.to_text())?;
    }
    Ok(())
}

/// Why `rover solve` could not produce an answer. Every variant names the file; state and
/// model errors name the field.
#[derive(Debug)]
pub enum SolveFileError {
    /// The file could not be read.
    Read {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a valid state.
    State {
        /// The file.
        file: String,
        /// What is wrong.
        reason: StateFileError,
    },
    /// The state is out of range or the model is degenerate for it.
    Model {
        /// The file.
        file: String,
        /// The model error.
        reason: ModelError,
    },
}

impl fmt::Display for SolveFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read { file, source } => write!(f, "cannot read state file {file}: {source}"),
            Self::State { file, reason } => write!(f, "state file {file}: {reason}"),
            Self::Model { file, reason } => write!(f, "state file {file}: {reason}"),
        }
    }
}

impl std::error::Error for SolveFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Read { source, .. } => Some(source),
            Self::State { .. } | Self::Model { .. } => None,
        }
    }
}

/// Reads and solves a state file with the rover of `cfg`.
pub fn solve_file(
    cfg: &LaunchConfig,
    path: &Path,
    kind: SolverKind,
) -> Result<SolveReport, SolveFileError> {
    let file = path.display().to_string();
    let text = rover_config::input::read_text(path, rover_config::input::MAX_TEXT_BYTES).map_err(
        |source| SolveFileError::Read {
            file: file.clone(),
            source,
        },
    )?;
    let state = state_file::parse(&text).map_err(|reason| SolveFileError::State {
        file: file.clone(),
        reason,
    })?;
    solve_state(cfg, &state, kind).map_err(|reason| SolveFileError::Model { file, reason })
}

/// Solves one state. The reported time is that of a cold solve (model building included),
/// measured after one untimed run so that first-call effects are excluded.
pub fn solve_state(
    cfg: &LaunchConfig,
    state: &RoverState,
    kind: SolverKind,
) -> Result<SolveReport, ModelError> {
    let mut opt = Optimiser::new(&cfg.rover, &cfg.model, kind);
    let model = opt.model().clone();
    model.validate(state)?;
    let _ = opt.solve(state);
    opt.reset();
    let t0 = Instant::now();
    let sol = opt.solve(state);
    let us = t0.elapsed().as_secs_f64() * 1e6;
    if let (SolveStatus::BadInput | SolveStatus::Degenerate, Some(e)) = (sol.status, sol.error) {
        return Err(e);
    }
    let mm = match opt.last_model() {
        Some(mm) => mm.clone(),
        None => model.build(state)?,
    };
    Ok(SolveReport::new(&model, &mm, &sol, us))
}

/// Motor and contact limits.
#[derive(Debug, Clone, Serialize)]
pub struct Limits {
    /// |M_i| ≤ this (N·m).
    pub torque_max_nm: f64,
    /// N_i ≥ this (N).
    pub normal_min_n: f64,
}

/// The model as printed.
#[derive(Debug, Clone, Serialize)]
pub struct ModelJson {
    /// Unknown names, `U` order.
    pub unknowns: Vec<&'static str>,
    /// Equation names, row order.
    pub equations: Vec<&'static str>,
    /// `M`, 15 rows of 20.
    pub m: Vec<Vec<f64>>,
    /// `R`, 15.
    pub r: Vec<f64>,
}

/// The paper chain's branches.
#[derive(Debug, Clone, Serialize)]
pub struct PaperJson {
    /// `equal` or `phase_one`.
    pub start: &'static str,
    /// `fixed_point` or `gradient`.
    pub finish: &'static str,
    /// Fixed-point steps.
    pub fixed_point_steps: u32,
    /// Gradient steps.
    pub gradient_steps: u32,
}

/// The `rover solve --json` object.
///
/// The JSON object has the fields `solver`, `status`, `mu` (achieved max ratio), `lower_bound`,
/// `torques_nm` (6), `normal_n` (6), `traction_n` (6), `lateral_n` (front, rear), `solve_us`,
/// `limits` {`torque_max_nm`, `normal_min_n`} and `model` {`unknowns` (20), `m` (15 rows of
/// 20), `r` (15)}, so the printed model can be re-solved with another solver; plus `mu_3d`,
/// `iterations`, `pivots`, `engine`, `residual` (relative, of `M U = R`), `equations` (row
/// names) and, for the paper chain, `paper` {`start`, `finish`, steps}. Non-finite numbers
/// (a ratio with N ≤ 0) are written as `null`.
#[derive(Debug, Clone, Serialize)]
pub struct SolveReport {
    /// `equal`, `paper`, `exact` or `exact3d`.
    pub solver: &'static str,
    /// Status, snake_case.
    pub status: &'static str,
    /// Achieved objective (null when infinite).
    pub mu: Option<f64>,
    /// Certified lower bound (null when infinite).
    pub lower_bound: Option<f64>,
    /// Max friction demand including the lateral forces of the front and rear wheels.
    pub mu_3d: Option<f64>,
    /// Motor torques (N·m).
    pub torques_nm: [f64; WHEELS],
    /// Normal forces (N).
    pub normal_n: [f64; WHEELS],
    /// Traction forces (N).
    pub traction_n: [f64; WHEELS],
    /// Lateral forces, front and rear (N).
    pub lateral_n: [f64; 2],
    /// Wall-clock time of one cold solve, model building included (µs).
    pub solve_us: f64,
    /// Limits.
    pub limits: Limits,
    /// LPs (exact) or steps (paper).
    pub iterations: u32,
    /// Pivots / interior-point iterations.
    pub pivots: u32,
    /// `dense`, `clarabel`, `paper` or `none`.
    pub engine: &'static str,
    /// Relative residual of the model equations at the answer.
    pub residual: Option<f64>,
    /// Paper chain branches.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper: Option<PaperJson>,
    /// The model.
    pub model: ModelJson,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Engine name.
fn engine_name(e: Engine) -> &'static str {
    match e {
        Engine::None => "none",
        Engine::Dense => "dense",
        Engine::Clarabel => "clarabel",
        Engine::Paper => "paper",
    }
}

impl SolveReport {
    /// Builds the report from a solution and the model it was solved on.
    pub fn new(model: &RoverModel, mm: &ModelMatrices, sol: &Solution, solve_us: f64) -> Self {
        let forces = sol.forces();
        Self {
            solver: sol.solver.as_str(),
            status: status_name(sol.status),
            mu: finite(sol.mu),
            lower_bound: finite(sol.lower_bound),
            mu_3d: finite(forces.mu_3d()),
            torques_nm: sol.torques,
            normal_n: sol.normal,
            traction_n: sol.traction,
            lateral_n: sol.lateral,
            solve_us,
            limits: Limits {
                torque_max_nm: model.torque_max(),
                normal_min_n: model.normal_min(),
            },
            iterations: sol.iterations,
            pivots: sol.pivots,
            engine: engine_name(sol.engine),
            residual: finite(mm.residual(&sol.unknowns())),
            paper: sol.paper.map(|t| PaperJson {
                start: match t.start {
                    PaperStart::Equal => "equal",
                    PaperStart::PhaseOne => "phase_one",
                },
                finish: match t.finish {
                    PaperFinish::FixedPoint => "fixed_point",
                    PaperFinish::Gradient => "gradient",
                },
                fixed_point_steps: t.fixed_point_steps,
                gradient_steps: t.gradient_steps,
            }),
            model: ModelJson {
                unknowns: UNKNOWN_NAMES.to_vec(),
                equations: EQUATION_NAMES.to_vec(),
                m: mm.m.iter().map(|r| r.to_vec()).collect(),
                r: mm.r.to_vec(),
            },
        }
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// A human-readable summary.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let num = |v: Option<f64>| v.map_or("inf".to_string(), |x| format!("{x:.6}"));
        let _ = writeln!(
            s,
            "solver {}  status {}  mu {}  lower bound {}  (with lateral: {})",
            self.solver,
            self.status,
            num(self.mu),
            num(self.lower_bound),
            num(self.mu_3d)
        );
        let _ = writeln!(
            s,
            "{:<12} {:>10} {:>10} {:>10} {:>10} {:>8}",
            "wheel", "M (N·m)", "N (N)", "T (N)", "L (N)", "|T|/N"
        );
        for w in Wheel::ALL {
            let i = w.index();
            let l = match w {
                Wheel::Front => format!("{:>10}", fixed(self.lateral_n[0], 4)),
                Wheel::Rear => format!("{:>10}", fixed(self.lateral_n[1], 4)),
                _ => format!("{:>10}", "-"),
            };
            let r = if self.normal_n[i] > 0.0 {
                format!(
                    "{:>8}",
                    fixed(self.traction_n[i].abs() / self.normal_n[i], 4)
                )
            } else {
                format!("{:>8}", "inf")
            };
            let _ = writeln!(
                s,
                "{:<12} {:>10} {:>10} {:>10} {} {}",
                w.name(),
                fixed(self.torques_nm[i], 4),
                fixed(self.normal_n[i], 4),
                fixed(self.traction_n[i], 4),
                l,
                r
            );
        }
        let _ = writeln!(
            s,
            "limits |M| <= {} N·m, N >= {} N; {} iterations ({} pivots, {}); residual {}; {:.1} µs",
            self.limits.torque_max_nm,
            self.limits.normal_min_n,
            self.iterations,
            self.pivots,
            self.engine,
            self.residual.map_or("n/a".into(), |r| format!("{r:.1e}")),
            self.solve_us
        );
        if let Some(p) = &self.paper {
            let _ = writeln!(
                s,
                "paper chain: start {}, finished in {} ({} fixed-point, {} gradient steps)",
                p.start, p.finish, p.fixed_point_steps, p.gradient_steps
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rover_config::Rover;

    const GOOD: &str = r#"{"contact_angles_deg": [0, 0, 0, 0, 0, 0], "bogie_deg": [0, 0],
    "fork_deg": 0, "roll_deg": 0, "pitch_deg": 10}"#;

    /// A state file of a test, in a directory of its own that is removed when it is dropped
    /// (with the `TempDir`, which is held for that alone).
    struct Written(#[allow(dead_code)] tempfile::TempDir, PathBuf);

    impl std::ops::Deref for Written {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.1
        }
    }

    fn write(name: &str, text: &str) -> Written {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        Written(dir, p)
    }

    #[test]
    fn a_degenerate_geometry_names_the_file_and_the_forces() {
        let cfg = LaunchConfig {
            rover: Rover {
                bogie_wheel_spacing_m: 1e-12,
                ..Rover::default()
            },
            ..LaunchConfig::default()
        };
        let p = write("degenerate.json", GOOD);
        let err = solve_file(&cfg, &p, SolverKind::Exact).expect_err("degenerate");
        let msg = err.to_string();
        assert!(
            msg.contains("degenerate.json") && msg.contains("N_left_front"),
            "{msg}"
        );
    }

    #[test]
    fn state_files_with_errors_name_file_and_field() {
        let cfg = LaunchConfig::default();
        let cases = [
            (
                "missing.json",
                GOOD.replace(r#""fork_deg": 0,"#, ""),
                "fork_deg",
            ),
            (
                "nan.json",
                GOOD.replace(r#""roll_deg": 0"#, r#""roll_deg": NaN"#),
                "roll_deg",
            ),
            (
                "range.json",
                GOOD.replace("[0, 0, 0, 0, 0, 0]", "[0, 0, 0, 0, 0, 120]"),
                "contact_angles_deg[5] (rear)",
            ),
            (
                "type.json",
                GOOD.replace(r#""bogie_deg": [0, 0]"#, r#""bogie_deg": [0, "x"]"#),
                "bogie_deg[1] (right)",
            ),
            ("short.json", GOOD.replace("[0, 0]", "[0]"), "bogie_deg"),
            (
                "pitch.json",
                GOOD.replace(r#""pitch_deg": 10"#, r#""pitch_deg": 75"#),
                "pitch_deg",
            ),
        ];
        for (name, text, field) in cases {
            let p = write(name, &text);
            let err = solve_file(&cfg, &p, SolverKind::Exact).expect_err(name);
            let msg = err.to_string();
            assert!(msg.contains(name) && msg.contains(field), "{name}: {msg}");
            assert!(matches!(
                err,
                SolveFileError::State { .. } | SolveFileError::Model { .. }
            ));
        }
        let broken = write("broken.json", "{\"fork_deg\": ");
        let msg = solve_file(&cfg, &broken, SolverKind::Exact)
            .expect_err("syntax")
            .to_string();
        assert!(msg.contains("broken.json") && msg.contains("JSON"), "{msg}");
        let none = std::env::temp_dir().join("rover-solve-no-such-state.json");
        let msg = solve_file(&cfg, &none, SolverKind::Exact)
            .expect_err("missing file")
            .to_string();
        assert!(msg.contains("rover-solve-no-such-state.json"), "{msg}");
    }

    #[test]
    fn a_good_file_solves_with_the_model_in_the_json() {
        let cfg = LaunchConfig::default();
        let good = write("good.json", GOOD);
        let report = solve_file(&cfg, &good, SolverKind::Exact).expect("solves");
        let v: serde_json::Value = serde_json::from_str(&report.to_json()).expect("json");
        assert_eq!(v["status"], "optimal");
        assert_eq!(v["model"]["unknowns"].as_array().map(Vec::len), Some(20));
        assert_eq!(v["model"]["m"].as_array().map(Vec::len), Some(15));
        assert_eq!(v["model"]["m"][0].as_array().map(Vec::len), Some(20));
        assert_eq!(v["model"]["r"].as_array().map(Vec::len), Some(15));
        assert_eq!(v["model"]["unknowns"][12], "L_front");
        assert_eq!(v["lateral_n"].as_array().map(Vec::len), Some(2));
        assert!((v["mu"].as_f64().unwrap() - 10f64.to_radians().tan()).abs() < 1e-9);
        assert!(v["limits"]["torque_max_nm"].as_f64().is_some());
    }
}
