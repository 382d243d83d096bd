//! The true state of a ground-truth sample, the rover's weight, and how far two states differ.

use optimiser::RoverState;
use rover_config::LaunchConfig;
use shm_types::SimTruth;
use simulator::GRAVITY;

/// The rover's weight as simulated: every link, including the fork and bogies (N).
pub(super) fn weight(cfg: &LaunchConfig) -> f64 {
    cfg.rover.total_mass() * GRAVITY
}

pub(super) fn true_state(t: &SimTruth) -> RoverState {
    RoverState {
        contact_angle: t.contact_angle_rad,
        bogie: t.bogie_rad,
        fork: t.fork_rad,
        roll: t.rpy_rad[0],
        pitch: t.rpy_rad[1],
    }
}

/// Largest |a − b| over the state fields (degrees) and that field's name.
pub(super) fn state_error(a: &RoverState, b: &RoverState) -> (f64, String) {
    a.fields()
        .iter()
        .zip(b.fields().iter())
        .map(|(x, y)| ((x.1 - y.1).abs().to_degrees(), x.0))
        .fold((0.0, String::new()), |(e, f), (d, field)| {
            if d > e {
                (d, field.to_string())
            } else {
                (e, f)
            }
        })
}
