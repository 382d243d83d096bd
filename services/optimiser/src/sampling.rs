//! Seeded random rover states over documented angle ranges (the paper's "automatically
//! generated states, different angles for each input parameter").
//!
//! Every angle is drawn independently and uniformly from its range ([`Ranges::default`]):
//!
//! | field | range (degrees) |
//! |---|---|
//! | contact angles (each wheel) | [−30, 45] |
//! | bogie angles (each side) | [−20, 20] |
//! | fork angle | [−15, 25] |
//! | roll | [−15, 15] |
//! | pitch | [−25, 25] |
//!
//! The contact range leans forward because climbing wheels meet obstacles ahead of the axle. The
//! generator is ChaCha8 seeded with the given seed, so a seed names a state set on every machine.

use crate::model::RoverState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shm_types::WHEELS;

/// Uniform sampling ranges, in degrees ([min, max]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges {
    /// Every contact angle.
    pub contact_deg: [f64; 2],
    /// Each bogie angle.
    pub bogie_deg: [f64; 2],
    /// The fork angle.
    pub fork_deg: [f64; 2],
    /// Roll.
    pub roll_deg: [f64; 2],
    /// Pitch.
    pub pitch_deg: [f64; 2],
}

impl Default for Ranges {
    fn default() -> Self {
        Self {
            contact_deg: [-30.0, 45.0],
            bogie_deg: [-20.0, 20.0],
            fork_deg: [-15.0, 25.0],
            roll_deg: [-15.0, 15.0],
            pitch_deg: [-25.0, 25.0],
        }
    }
}

fn draw(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..=r[1]).to_radians()
    } else {
        r[0].to_radians()
    }
}

/// A seeded sampler of states.
#[derive(Debug, Clone)]
pub struct Sampler {
    rng: ChaCha8Rng,
    ranges: Ranges,
}

impl Sampler {
    /// A sampler for `seed` over `ranges`.
    pub fn new(seed: u64, ranges: Ranges) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            ranges,
        }
    }

    /// The next state.
    pub fn state(&mut self) -> RoverState {
        let r = self.ranges;
        let contact_angle: [f64; WHEELS] =
            std::array::from_fn(|_| draw(&mut self.rng, r.contact_deg));
        let bogie = [
            draw(&mut self.rng, r.bogie_deg),
            draw(&mut self.rng, r.bogie_deg),
        ];
        RoverState {
            contact_angle,
            bogie,
            fork: draw(&mut self.rng, r.fork_deg),
            roll: draw(&mut self.rng, r.roll_deg),
            pitch: draw(&mut self.rng, r.pitch_deg),
        }
    }

    /// The state one control tick later: every angle moved by a uniform step of at most
    /// `step_deg` (kept inside the sampling ranges), as a slowly moving rover sees it.
    pub fn next_tick(&mut self, s: &RoverState, step_deg: f64) -> RoverState {
        let r = self.ranges;
        let mut nudge = |v: f64, range: [f64; 2]| {
            let d = if step_deg > 0.0 {
                self.rng.random_range(-step_deg..=step_deg).to_radians()
            } else {
                0.0
            };
            (v + d).clamp(range[0].to_radians(), range[1].to_radians())
        };
        RoverState {
            contact_angle: s.contact_angle.map(|v| nudge(v, r.contact_deg)),
            bogie: s.bogie.map(|v| nudge(v, r.bogie_deg)),
            fork: nudge(s.fork, r.fork_deg),
            roll: nudge(s.roll, r.roll_deg),
            pitch: nudge(s.pitch, r.pitch_deg),
        }
    }
}

/// `n` states from `seed` over the default ranges.
pub fn states(n: usize, seed: u64) -> Vec<RoverState> {
    let mut s = Sampler::new(seed, Ranges::default());
    (0..n).map(|_| s.state()).collect()
}
