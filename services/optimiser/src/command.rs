//! The library side of `rover solve`: read a state file, solve, build the report. The CLI
//! front-end only parses arguments and prints.
//!
//! ```no_run
//! let cfg = rover_config::LaunchConfig::default();
//! let report = optimiser::command::solve_file(
//!     &cfg,
//!     std::path::Path::new("state.json"),
//!     optimiser::SolverKind::Exact,
//! )?;
//! println!("{}", report.to_json());
//! # Ok::<(), optimiser::command::SolveFileError>(())
//! ```

use crate::model::{ModelError, RoverState};
use crate::optimiser::Optimiser;
use crate::report::SolveReport;
use crate::state_file::{self, StateFileError};
use rover_config::{LaunchConfig, SolverKind};
use shm_types::SolveStatus;
use std::path::Path;
use std::time::Instant;

/// Why `rover solve` could not produce an answer. Every variant names the file; state and
/// model errors name the field.
#[derive(Debug, thiserror::Error)]
pub enum SolveFileError {
    /// The file could not be read.
    #[error("cannot read state file {file}: {source}")]
    Read {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a valid state.
    #[error("state file {file}: {reason}")]
    State {
        /// The file.
        file: String,
        /// What is wrong.
        reason: StateFileError,
    },
    /// The state is out of range or the model is degenerate for it.
    #[error("state file {file}: {reason}")]
    Model {
        /// The file.
        file: String,
        /// The model error.
        reason: ModelError,
    },
}

/// Reads and solves a state file with the rover of `cfg`.
pub fn solve_file(
    cfg: &LaunchConfig,
    path: &Path,
    kind: SolverKind,
) -> Result<SolveReport, SolveFileError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| SolveFileError::Read {
        file: file.clone(),
        source,
    })?;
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
