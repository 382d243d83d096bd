//! The state estimator: the paper's state vector s (contact angles, link angles, roll and pitch)
//! plus the rover speed Vr, from validated sensor readings.
//!
//! A pure library: no IPC, no clock (time comes in as `Sensors::dt_s`). The process wrapper
//! calls [`Estimator::update`] once per `rover/sensors` sample.
//!
//! ```
//! # let cfg = rover_config::LaunchConfig::default();
//! # let sensors = shm_types::Sensors {
//! #     accel_mps2: [0.0, 0.0, 9.81],
//! #     dt_s: 0.01,
//! #     valid: shm_types::sensor_valid::ALL,
//! #     ..Default::default()
//! # };
//! let mut est = estimator::Estimator::new(&cfg);
//! let mut state = shm_types::State::default();
//! est.update(&sensors, &mut state);
//! assert!(state.speed_mps.is_finite());
//! ```
//!
//! - **Contact angles** ([`contact_angle`]): the weighted circular mean of the tactile sensor
//!   angles in the wheel's carrier frame, plus the carrier angle (bogie of that side, fork, or
//!   none for the rear wheel). Against the sensor noise (`sensors.tactile_noise`, σ): readings
//!   are reduced by a floor of 2σ, so sixteen unloaded sensors' noise neither counts as load nor
//!   pulls the mean; only sensors within 90° of the contact count ([`robust_contact_vector`]);
//!   and the load-weighted direction is remembered with a 10 ms time constant, so a lightly
//!   loaded wheel's noisy reading moves its angle little while a heavily loaded wheel follows a
//!   new contact more than half of the way in one tick and within 1° in five (at 100 Hz).
//!   A wheel whose floored reading sum is below `estimator.contact_threshold` touches nothing:
//!   its previous angle is held (`ContactSource::Held`), as for an invalid array; 0 before any
//!   reading (`Nominal`).
//! - **Roll and pitch** ([`AttitudeFilter`]): complementary filter, time constant
//!   `estimator.attitude_tau_s`, centripetal acceleration removed, accelerometer ignored while it
//!   reads far from 1 g.
//! - **Speed Vr** ([`odometry_consensus`], [`SpeedFilter`]): each wheel's rolling kinematics
//!   gives a body speed ([`Geometry::body_speed`]); wheels in the air, and wheels far from the
//!   filter's prediction ([`gate`]), are set aside; a median/MAD vote rejects slipping wheels
//!   among the rest (`State::rejected_wheels` counts both); the vote is low-passed with
//!   `estimator.speed_tau_s` around the IMU's forward acceleration. The speed is that of the
//!   body frame's origin along body x.
//! - **Readiness** ([`readiness`]): the state is flagged `Initialising` until
//!   `estimator.settle_samples` consecutive steady samples (after the start, a restart of the
//!   estimator or of its input, or a gap), then `Valid`, with the attitude and speed started
//!   from those samples; nothing drives on an `Initialising` state.
//!
//! Accuracy against the simulator's ground truth (2 m runs, default noise, type-1 seeds 1–5
//! and two type-2 terrains, all three controller modes): contact angle RMS 0.3–1.0°, roll
//! RMS below 0.2°, pitch RMS below 0.5°, speed RMS below 0.007 m/s.

mod attitude;
mod contact;
mod estimator;
mod inputs;
mod kinematics;
pub mod readiness;
mod speed;
#[cfg(test)]
mod testutil;

pub use attitude::{ACCEL_GATE, AttitudeFilter, accel_attitude, euler_rates};
pub use contact::{
    contact_angle, robust_contact_angle, robust_contact_vector, sensor_angle, tactile_load,
};
pub use estimator::Estimator;
pub use kinematics::{Carrier, Geometry, Motion, WheelMount};
pub use speed::{Consensus, SPEED_LIMIT_MPS, SpeedFilter, gate, odometry_consensus};
