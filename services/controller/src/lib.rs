//! Wheel controllers: the paper's torque control (section V, Fig. 5), the speed-control
//! baseline (per-wheel speed PIDs, optionally with a reconstruction of FIDO's wheel velocity
//! synchronisation) and the stack's own traction mode.
//!
//! A pure library: no IPC, no clock. The process wrapper calls [`Controller::update`] once per
//! tick with the latest state and optimiser sample (and, for the speed modes, feeds each
//! `rover/sensors` sample to [`Controller::observe_sensors`] first).
//!
//! ```
//! # let cfg = rover_config::LaunchConfig::default();
//! # let state = estimator_free_state();
//! # fn estimator_free_state() -> shm_types::State {
//! #     shm_types::State { header: Default::default(), contact_angle_rad: [0.0; 6],
//! #         contact_source: [shm_types::ContactSource::Nominal; 6], bogie_rad: [0.0; 2],
//! #         fork_rad: 0.0, roll_rad: 0.0, pitch_rad: 0.0, speed_mps: 0.0,
//! #         valid: shm_types::sensor_valid::ALL, rejected_wheels: 0,
//! #         status: shm_types::EstimateStatus::Valid, ..Default::default() }
//! # }
//! let mut ctl = controller::Controller::new(&cfg);
//! let mut cmd = shm_types::WheelCmd::default();
//! ctl.update(&state, None, 0, cfg.stack.control_dt(), &mut cmd);
//! // no optimiser sample yet: the gravity share on every wheel, equal distribution, flagged
//! assert_eq!(cmd.status, shm_types::CommandStatus::Degraded);
//! ```
//!
//! Torque mode: `Mc = PID(Vd − Vr)` ([`VelocityPid`]), `Mw_i = (N_i/N_m)·Mc` ([`distribute`],
//! equation (7)), command `Mo + Mw` saturated at `rover.torque_max_nm` and slew-limited at
//! `controller.slew_nm_per_s`. Vd ramps from the measured speed at `controller.accel_mps2`
//! whenever driving starts or resumes after a hold, in every mode. Without a fresh, usable
//! optimiser sample (older than `controller.stale_ticks`, or `Degenerate`/`BadInput`), status
//! `Degraded`: the last usable sample's Mo and normal forces, their mean moved with the gravity
//! share `m·g·sin(pitch)·R/6` of the current pitch (before any sample: that share on every
//! wheel, Mc split equally); at the optimiser's return the command is continuous: the velocity loop's
//! integral gives back what it gathered during the outage, and the rest of the step fades
//! over a tenth of a second (`handover`). Without a valid, fresh state (the
//! estimator's `Initialising` included): zero torque, status `Hold`, and the motor driver
//! holds the rover in its safe state. A wheel whose tactile array reads nothing
//! ([`airborne_wheels`]) gets no torque; its share of Mc goes to the others.
//!
//! Traction mode ([`traction`]): torque mode's command with a slip-aware speed estimate,
//! per-wheel spin caps, online µ̂, a feasibility slow-down, heading hold and recovery, each
//! switched by its own `controller.traction_*` key; with all of them off it is torque mode's
//! command.
//!
//! Freshness everywhere ([`is_fresh`]): a sample of tick t is fresh at tick now when
//! `t ≤ now` and `now − t < max_age`.

mod controller;
mod distribute;
mod handover;
mod joint_rates;
mod pid;
mod sync;
pub mod traction;

pub use controller::{Controller, airborne_wheels};
pub use distribute::{distribute, normals_usable};
pub use joint_rates::JointRates;
pub use pid::{PidTerms, VelocityPid, free_wheel_kp};
pub use sync::{SyncOutput, SyncParams, VelocitySync};
