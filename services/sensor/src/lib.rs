//! Raw device readings ([`HwSensors`]) to validated SI readings ([`Sensors`]).
//!
//! A pure library: no IPC, no clock. The process wrapper calls
//! [`SensorConverter::convert`] once per raw sample with the time since the previous one.
//!
//! ```
//! # let cfg = rover_config::LaunchConfig::default();
//! # let raw = shm_types::HwSensors::default();
//! let mut conv = sensor::SensorConverter::new(&cfg);
//! let mut out = shm_types::Sensors::default();
//! conv.convert(&raw, cfg.stack.control_dt(), &mut out);
//! // the wrapper then stamps `out.header.stamp_ns`, `incarnation` and `missed_periods`
//! assert!(out.wheel_rate_rad_s.iter().all(|w| w.is_finite()));
//! ```
//!
//! Validation policy, per channel (one [`sensor_valid`] bit each):
//! - a reading that is out of range, saturated, implausible or not finite clears the bit and the
//!   channel's value is *held* from its last good sample (0 before any), so NaN never leaves this
//!   crate;
//! - wheel rates come from encoder count differences over the time since the last measured
//!   sample; the first sample, a sample with an unusable `dt` and a repeated tick clear the
//!   encoder bits (no rate can be measured) and hold the rates (a repeated tick's time still
//!   counts towards the next rate);
//! - `dt_s` is the `dt` given (0 when not finite or not positive);
//! - a tick that goes backwards means the hardware side restarted: the converter starts afresh.
//!
//! [`sensor_valid`]: shm_types::sensor_valid

mod convert;
mod timebase;
mod units;

pub use convert::SensorConverter;
pub use timebase::{PassedOver, hw_periods};
pub use units::{
    ACCEL_MAX_MPS2, GYRO_MAX_RAD_S, MAX_WHEEL_RATE_RAD_S, angle_from_counts, angle_to_counts,
    encoder_rad_per_count, tactile_fraction,
};
