//! What every process of the stack shares: the node and its per-run configuration, ports opened
//! with one set of service settings, event-driven waiting for inputs, a fixed-rate metronome,
//! termination by SIGINT/SIGTERM, and clean-up of a run's shared-memory resources.
//!
//! A process main loop reads the same way everywhere:
//!
//! ```no_run
//! # fn main() -> Result<(), rover_runtime::RuntimeError> {
//! use rover_runtime::{Wake, Runtime};
//! let rt = Runtime::new("rover", "estimator")?;
//! let mut input = rt.input::<shm_types::Sensors>(&shm_types::SENSORS)?;
//! let output = rt.output::<shm_types::State>(&shm_types::STATE)?;
//! while !rover_runtime::terminating() {
//!     let Wake::Input = input.wait(std::time::Duration::from_millis(100))? else { continue };
//!     while let Some(sample) = input.take()? {
//!         // compute, then output.publish(&state)?
//!         # let _ = (sample, &output);
//!     }
//! }
//! # Ok(()) }
//! ```

mod clock;
mod degraded;
mod error;
mod futex;
pub mod heartbeat;
mod ipc;
mod process;
mod resources;
mod service;
mod signals;

pub use clock::{Metronome, monotonic_ns};
pub use error::{IpcSource, RuntimeError};
pub use heartbeat::{HEARTBEAT_ENV, Heartbeat};
pub use ipc::{HISTORY, Input, Output, Payload, Runtime, Wake};
pub use process::{
    RESUME_TICK_ENV, allowed_cpus, die_with_parent, first_tick, incarnation, pin_to_cpus,
    processes_naming,
};
pub use resources::{alive_nodes, cleanup_dead_nodes, cleanup_run, iceoryx_config, run_files};
pub use signals::{install_termination_handler, request_termination, terminating};
