//! The handover from degraded mode's held Mo back to the optimiser's: the mean command stays
//! continuous at the return, and converges to the optimiser's Mo within a few tenths of a
//! second rather than at the integrator's pace.
//!
//! At the return the held Mo's mean differs from the optimiser's by a step `bump` (held −
//! new). Part of it is what the velocity loop's integral gathered while the held Mo was off:
//! that part the integral gives back at once (it compensated an error the optimiser no longer
//! makes). The rest is a stale estimate, kept as an offset on every wheel's Mo that fades with
//! [`FADE_TAU_S`]: moved into the integral it stays until the speed error integrates it away,
//! and after a run of short outages over a crest it drove the rover to 1.5 Vd.

/// Time constant (s) of the fading offset: a tenth of a second keeps the torque step off the
/// wheels and gives the rover the optimiser's Mo within 0.3 s.
pub const FADE_TAU_S: f64 = 0.1;

/// The state of the handover: the degraded spell's mean Mo and the loop's integral at its
/// start, and the fading offset.
#[derive(Debug, Clone, Copy, Default)]
pub struct Handover {
    /// Mean held Mo (N·m) at the last degraded tick, while a spell lasts.
    degraded_mean: Option<f64>,
    /// The velocity loop's integral (N·m) when the spell began.
    spell_integral: f64,
    /// The offset (N·m, every wheel) that fades to zero.
    offset: f64,
}

/// What to do at this tick: move the loop's integral by `shift` and add `offset` to every
/// wheel's Mo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Takeover {
    /// Into the velocity loop's integral (N·m).
    pub shift: f64,
    /// On every wheel's Mo (N·m).
    pub offset: f64,
}

impl Handover {
    /// A degraded tick with the held Mo's mean `mean` (N·m); `integral` is the loop's now.
    pub fn degraded(&mut self, mean: f64, integral: f64) {
        if self.degraded_mean.is_none() {
            self.spell_integral = integral;
        }
        self.degraded_mean = Some(mean);
    }

    /// A tick on the optimiser's Mo of mean `mean` (N·m), the loop's integral `integral`, over
    /// `dt` s in which the driver followed (0: it did not; there is then nothing to keep
    /// continuous and the offset is dropped).
    pub fn usable(&mut self, mean: f64, integral: f64, dt: f64) -> Takeover {
        let bump = self.degraded_mean.take().map(|before| before - mean);
        if !self.fade(dt) {
            return Takeover {
                shift: 0.0,
                offset: 0.0,
            };
        }
        let mut shift = 0.0;
        if let Some(bump) = bump.filter(|b| b.is_finite()) {
            // The integral gives back what it gathered during the spell, as far as the step
            // covers it (same direction, no further).
            let undo = self.spell_integral - integral;
            shift = if undo * bump > 0.0 {
                bump.abs().min(undo.abs()).copysign(bump)
            } else {
                0.0
            };
            self.offset += bump - shift;
        }
        Takeover {
            shift,
            offset: self.offset,
        }
    }

    /// The offset to add while degraded (it goes on fading; `dt` as in [`Self::usable`]).
    pub fn degraded_offset(&mut self, dt: f64) -> f64 {
        self.fade(dt);
        self.offset
    }

    /// Fades the offset over `dt` s; returns false (the offset dropped) when the driver did not
    /// follow (`dt` 0 or not finite).
    fn fade(&mut self, dt: f64) -> bool {
        if dt <= 0.0 || !dt.is_finite() {
            self.offset = 0.0;
            return false;
        }
        self.offset *= (-dt / FADE_TAU_S).exp();
        true
    }

    /// A hold: the rover is braked and the command resumes from zero; nothing to hand over.
    pub fn hold(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_spell_fades_the_stale_step_and_keeps_the_integral() {
        let mut h = Handover::default();
        h.degraded(0.5, 0.03);
        // The integral did not move during the spell: nothing for it to give back.
        let t = h.usable(0.2, 0.03, 0.01);
        assert_eq!(t.shift, 0.0);
        // Continuous: new Mo + offset = 0.2 + 0.3.
        assert!((t.offset - 0.3).abs() < 1e-12, "{t:?}");
        let mut off = t.offset;
        for _ in 0..30 {
            off = h.usable(0.2, 0.03, 0.01).offset;
        }
        assert!(off < 0.3 * 0.05, "after 0.3 s: {off}");
    }

    #[test]
    fn the_integral_gives_back_what_it_gathered_during_the_spell() {
        let mut h = Handover::default();
        // The held Mo was 0.2 too low: the integral gathered 0.15 meanwhile.
        h.degraded(0.3, 0.0);
        h.degraded(0.3, 0.15);
        let t = h.usable(0.5, 0.15, 0.01);
        assert!((t.shift + 0.15).abs() < 1e-12, "{t:?}");
        // The remaining 0.05 of the step fades.
        assert!((t.offset + 0.05).abs() < 1e-12, "{t:?}");
        // Gathered in the other direction than the step: all of it fades.
        let mut h = Handover::default();
        h.degraded(0.3, 0.0);
        let t = h.usable(0.5, -0.1, 0.01);
        assert_eq!(t.shift, 0.0);
        assert!(t.offset < -0.18, "{t:?}");
    }

    #[test]
    fn nothing_is_handed_over_to_a_driver_that_does_not_follow_or_after_a_hold() {
        let mut h = Handover::default();
        h.degraded(0.5, 0.0);
        assert_eq!(
            h.usable(0.2, 0.0, 0.0),
            Takeover {
                shift: 0.0,
                offset: 0.0
            }
        );
        h.degraded(0.5, 0.0);
        h.hold();
        assert_eq!(h.usable(0.2, 0.0, 0.01).offset, 0.0);
    }
}
