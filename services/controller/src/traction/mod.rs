//! The `traction` mode's parts: the paper's optimal torques and velocity loop, made to keep
//! going where a wheel slips. Each part is its own module and its own launch key
//! (`controller.traction_*`), so that an ablation can measure it; with every key off the mode
//! commands exactly what torque mode does ([`Traction`]).

mod drive;
mod friction;
mod heading;
mod recovery;
mod rolling;
mod slowdown;
mod speed;
mod spin;

pub use drive::{Traction, TractionInput, TractionParams};
pub use friction::FrictionEstimate;
pub use heading::{HeadingHold, world_yaw_rate};
pub use recovery::{Recovery, RecoveryParams, RecoveryPhase};
pub use rolling::RollingMap;
pub use slowdown::{Slowdown, demand_ratio};
pub use speed::{SpeedEstimate, low_slip_speed};
pub use spin::{SpinLimiter, SpinState, slip_ratio};
