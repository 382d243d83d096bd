//! The motor driver: torque saturation, slew limit and the command deadline with a latched safe
//! state. It owns safety: it needs nothing else alive to stop the rover.
//!
//! A pure library: no IPC, no clock. The process wrapper calls [`MotorDriver::update`] once per
//! actuated tick with the latest wheel command (if any) and, for the brake, the wheel rates from
//! the raw encoders ([`EncoderRates`]).
//!
//! ```
//! # let cfg = rover_config::LaunchConfig::default();
//! let mut driver = motor_driver::MotorDriver::new(&cfg);
//! let mut out = motor_driver::blank_motors();
//! driver.update(None, 0, None, cfg.stack.control_dt(), &mut out);
//! assert_eq!(out.state, shm_types::DriverState::Idle);
//! ```

mod driver;
mod rates;
mod schedule;

pub use driver::{MotorDriver, blank_motors, command_is_fresh, deadbeat_brake_gain};
pub use rates::EncoderRates;
pub use schedule::wait_for_command_ns;
