//! Per-wheel spin and stall detection against the rolling rate, and the torque cap of a
//! spinning wheel (traction control).
//!
//! A wheel spins when it turns faster than it would roll at the body speed, in the direction
//! its torque drives it: slip ratio `s = (ω − ω_roll)·sign(M) / max(|ω_roll|, ω_min)` above
//! `controller.traction_spin_slip` (and stalls below its negative). Its cap then drops to what
//! it was transmitting less [`ONSET_CUT`], and decays with [`CAP_DECAY_S`] while it still
//! spins: the torque it cannot put on the ground only digs it in. Once it grips again (slip below
//! half the threshold) or stalls (the ground holds it back) the cap rises at
//! `controller.traction_cap_recover_nm_per_s`. A cap never
//! falls below its floor, [`CAP_FLOOR`] of the motor's limit or what [`FLOOR_MU`] transmits on
//! the wheel's predicted load if that is less, so that no loaded wheel is switched off for good
//! and an unloaded one cannot spin at the floor; a wheel given less than [`MIN_DRIVE`] of the
//! limit does not spin by its own torque (what turns it is the terrain): it is not flagged.

use shm_types::WHEELS;

/// Fraction the cap drops below the wheel's torque when it starts to spin.
pub const ONSET_CUT: f64 = 0.1;

/// Time constant of the cap's decay while its wheel keeps spinning (s).
pub const CAP_DECAY_S: f64 = 1.0;

/// Lowest cap, as a fraction of the motor's limit.
pub const CAP_FLOOR: f64 = 0.1;

/// Friction coefficient whose torque on a wheel's load (`µ·N·R`) bounds its cap's floor.
pub const FLOOR_MU: f64 = 0.2;

/// Torque below which a wheel is not driven enough to spin, as a fraction of the motor's limit.
pub const MIN_DRIVE: f64 = 0.02;

/// Bits of [`SpinState`] masks and of `WheelCmd::spin_flags`: wheel i spins (bit i), stalls
/// (bit 8 + i), has its torque reduced by its cap (bit 16 + i).
pub const STALL_SHIFT: u32 = 8;
/// See [`STALL_SHIFT`].
pub const CAPPED_SHIFT: u32 = 16;

/// The slip ratio of a wheel turning at `omega` that would roll at `rolling` (rad/s), driven in
/// the direction of `drive` (its torque's sign), with `floor` (rad/s) the smallest rolling rate
/// it is measured against (the ratio of a rover at rest is noise).
pub fn slip_ratio(omega: f64, rolling: f64, drive: f64, floor: f64) -> f64 {
    let d = if drive < 0.0 { -1.0 } else { 1.0 };
    (omega - rolling) * d / rolling.abs().max(floor.max(1e-6))
}

/// What the detector found this tick (bit masks over the wheels).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SpinState {
    /// Wheels spinning.
    pub spinning: u32,
    /// Wheels whose spin started this tick.
    pub onset: u32,
    /// Wheels stalled (turning slower than they roll by the threshold).
    pub stalled: u32,
    /// Wheels gripping: measured, slip within half the threshold either way.
    pub gripping: u32,
}

/// Spin detection with hysteresis and the caps of the spinning wheels.
#[derive(Debug, Clone)]
pub struct SpinLimiter {
    threshold: f64,
    /// Factor (≥ 1) on the threshold and the cap floor: how far a stuck rover relaxes the limit.
    relax: f64,
    recover_nm_per_s: f64,
    torque_max: f64,
    /// Each wheel's predicted load times the radius, N·R (N·m; infinite: unknown).
    loads: [f64; WHEELS],
    caps: [f64; WHEELS],
    state: SpinState,
}

impl SpinLimiter {
    /// A detector at slip ratio `threshold` whose caps rise at `recover_nm_per_s` (N·m/s) up to
    /// `torque_max` (N·m).
    pub fn new(threshold: f64, recover_nm_per_s: f64, torque_max: f64) -> Self {
        Self {
            threshold: threshold.max(1e-3),
            relax: 1.0,
            recover_nm_per_s: recover_nm_per_s.max(0.0),
            torque_max: torque_max.max(0.0),
            loads: [f64::INFINITY; WHEELS],
            caps: [torque_max.max(0.0); WHEELS],
            state: SpinState::default(),
        }
    }

    /// Relaxes the limit by `factor` (≥ 1; 1: as configured): the slip threshold and the cap
    /// floor are multiplied by it, so that a rover that stays stuck under the limit is let to
    /// push harder.
    pub fn set_relax(&mut self, factor: f64) {
        self.relax = if factor.is_finite() {
            factor.max(1.0)
        } else {
            1.0
        };
    }

    /// Sets each wheel's predicted load times the wheel radius, N·R (N·m; not finite: unknown),
    /// which bounds its cap's floor.
    pub fn set_loads(&mut self, load_nm: &[f64; WHEELS]) {
        self.loads = load_nm.map(|l| {
            if l.is_finite() {
                l.max(0.0)
            } else {
                f64::INFINITY
            }
        });
    }

    /// One step: each wheel's slip ratio (`None`: not measured or in the air, which neither
    /// spins nor grips), the torque each wheel was given over the last period (N·m) and `dt`
    /// (s; 0: detection only, the caps stay).
    pub fn update(&mut self, ratio: &[Option<f64>; WHEELS], applied: &[f64; WHEELS], dt: f64) {
        let before = self.state.spinning;
        let threshold = self.threshold * self.relax;
        let mut s = SpinState::default();
        for i in 0..WHEELS {
            let bit = 1 << i;
            let Some(r) = ratio[i].filter(|r| r.is_finite()) else {
                // Unmeasured: a spin is held (it cannot be seen to end), nothing new starts.
                s.spinning |= before & bit;
                continue;
            };
            let was = before & bit != 0;
            let driven = applied[i].abs() >= MIN_DRIVE * self.torque_max;
            let spins = driven
                && if was {
                    r > 0.5 * threshold
                } else {
                    r > threshold
                };
            if spins {
                s.spinning |= bit;
                if !was {
                    s.onset |= bit;
                }
            } else if r < -threshold {
                s.stalled |= bit;
            }
            if r.abs() <= 0.5 * threshold {
                s.gripping |= bit;
            }
        }
        for (i, (cap, load)) in self.caps.iter_mut().zip(self.loads).enumerate() {
            let bit = 1 << i;
            let floor = (self.relax * (CAP_FLOOR * self.torque_max).min(FLOOR_MU * load))
                .min(self.torque_max);
            if s.onset & bit != 0 {
                *cap = cap.min(applied[i].abs() * (1.0 - ONSET_CUT));
            } else if s.spinning & bit != 0 {
                *cap *= (-dt / CAP_DECAY_S).exp();
            } else if (s.gripping | s.stalled) & bit != 0 {
                // A stalled wheel turns slower than it rolls: the ground holds it back, and a
                // wheel against an obstacle is the one that needs its torque back.
                *cap = (*cap + self.recover_nm_per_s * dt).min(self.torque_max);
            }
            *cap = cap.max(floor);
        }
        self.state = s;
    }

    /// What the last [`update`](Self::update) found.
    pub fn state(&self) -> SpinState {
        self.state
    }

    /// The caps (N·m).
    pub fn caps(&self) -> [f64; WHEELS] {
        self.caps
    }

    /// `target` with each wheel's torque within its cap, and the mask of the wheels it
    /// reduced.
    pub fn limit(&self, target: &[f64; WHEELS]) -> ([f64; WHEELS], u32) {
        let mut capped = 0;
        let out = std::array::from_fn(|i| {
            let t = target[i];
            if t.abs() > self.caps[i] {
                capped |= 1 << i;
                t.signum() * self.caps[i]
            } else {
                t
            }
        });
        (out, capped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wheel_at_three_times_its_rolling_rate_is_capped_until_it_grips() {
        let mut l = SpinLimiter::new(0.3, 1.0, 3.0);
        let roll = 1.33;
        let applied = [2.5; WHEELS];
        let mut ratio = [Some(slip_ratio(roll, roll, 1.0, 0.5)); WHEELS];
        ratio[2] = Some(slip_ratio(3.0 * roll, roll, 1.0, 0.5));
        assert!((ratio[2].unwrap() - 2.0).abs() < 1e-12);
        l.update(&ratio, &applied, 0.01);
        let s = l.state();
        assert_eq!(s.spinning, 1 << 2);
        assert_eq!(s.onset, 1 << 2);
        assert_eq!(s.gripping, 0b11_1111 & !(1 << 2));
        let (out, capped) = l.limit(&[2.5; WHEELS]);
        assert_eq!(capped, 1 << 2);
        assert!((out[2] - 2.5 * (1.0 - ONSET_CUT)).abs() < 1e-12, "{out:?}");
        assert_eq!(out[0], 2.5);
        // While it keeps spinning the cap decays: after 0.5 s to e^-0.5 of its onset value,
        // and never below its floor.
        for _ in 0..50 {
            l.update(&ratio, &out, 0.01);
        }
        let cap = l.caps()[2];
        let want = 2.5 * (1.0 - ONSET_CUT) * (-0.5f64 / CAP_DECAY_S).exp();
        assert!((cap - want).abs() < 1e-6 * want.max(1.0), "{cap} vs {want}");
        let mut floored = l.clone();
        for _ in 0..1000 {
            floored.update(&ratio, &out, 0.01);
        }
        assert_eq!(floored.caps()[2], CAP_FLOOR * 3.0);
        // Relaxed threefold (a stuck rover), the floor is three times higher and a slip of 0.6
        // is no spin.
        floored.set_relax(3.0);
        floored.update(&ratio, &out, 0.01);
        assert!((floored.caps()[2] - 3.0 * CAP_FLOOR * 3.0).abs() < 1e-12);
        let mut fresh = SpinLimiter::new(0.3, 1.0, 3.0);
        fresh.set_relax(3.0);
        fresh.update(&[Some(0.6); WHEELS], &applied, 0.01);
        assert_eq!(fresh.state().spinning, 0);
        // A nearly unloaded wheel (2 N on R = 0.075 m) floors at what µ = 0.2 transmits there.
        let mut light = l.clone();
        light.set_relax(1.0);
        light.set_loads(&[2.0 * 0.075; WHEELS]);
        for _ in 0..1000 {
            light.update(&ratio, &out, 0.01);
        }
        assert!((light.caps()[2] - FLOOR_MU * 2.0 * 0.075).abs() < 1e-12);
        // Slip falls to 0.2: within the hysteresis it still spins; at 0.1 it grips and the cap
        // rises at 1 N·m/s.
        ratio[2] = Some(0.2);
        l.update(&ratio, &out, 0.01);
        assert_eq!(l.state().spinning, 1 << 2);
        let cap = l.caps()[2];
        ratio[2] = Some(0.1);
        l.update(&ratio, &out, 0.5);
        assert_eq!(l.state().spinning, 0);
        assert!((l.caps()[2] - (cap + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn a_capped_wheel_that_stalls_gets_its_torque_back() {
        let mut l = SpinLimiter::new(0.3, 1.0, 3.0);
        let mut ratio = [Some(0.0); WHEELS];
        ratio[0] = Some(2.0);
        l.update(&ratio, &[2.0; WHEELS], 0.01);
        let cap = l.caps()[0];
        assert!((cap - 2.0 * (1.0 - ONSET_CUT)).abs() < 1e-12);
        // Against an obstacle: turning at a tenth of its rolling rate, it rises as a gripping
        // wheel's does.
        ratio[0] = Some(slip_ratio(0.1, 1.0, 1.0, 0.5));
        for _ in 0..50 {
            l.update(&ratio, &[cap; WHEELS], 0.01);
        }
        assert_eq!(l.state().stalled, 1);
        assert!((l.caps()[0] - (cap + 0.5)).abs() < 1e-12, "{:?}", l.caps());
    }

    #[test]
    fn a_slow_wheel_is_a_stall_and_backwards_spin_counts_too() {
        let mut l = SpinLimiter::new(0.3, 1.0, 3.0);
        let mut ratio = [Some(0.0); WHEELS];
        // Driven backwards at −3 rad/s where it would roll at −1: it spins.
        ratio[0] = Some(slip_ratio(-3.0, -1.0, -1.0, 0.5));
        // Driven forwards but turning at a third of its rolling rate: stalled.
        ratio[1] = Some(slip_ratio(0.33, 1.0, 1.0, 0.5));
        ratio[5] = None;
        l.update(&ratio, &[0.5; WHEELS], 0.01);
        let s = l.state();
        assert_eq!(s.spinning, 1);
        assert_eq!(s.stalled, 1 << 1);
        assert_eq!(
            s.gripping & (1 << 5),
            0,
            "an unmeasured wheel does not grip"
        );
        // A rover at rest: the floor keeps encoder noise from reading as spin.
        assert!(slip_ratio(0.05, 0.0, 1.0, 0.5) < 0.3);
        // A wheel without torque that the terrain turns fast does not spin.
        let mut applied = [0.5; WHEELS];
        applied[3] = 0.0;
        ratio[3] = Some(5.0);
        l.update(&ratio, &applied, 0.01);
        assert_eq!(l.state().spinning & (1 << 3), 0);
    }
}
