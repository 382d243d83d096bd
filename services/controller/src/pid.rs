//! A PID on a velocity error, with anti-windup and derivative on measurement.

/// PID controller for a velocity: `u = kp·e + ki·∫e dt − kd·d(measurement)/dt`, e = set-point −
/// measurement, output clamped to limits given at each step.
///
/// - **Derivative on measurement**: set-point steps do not kick the output.
/// - **Anti-windup** (conditional integration plus clamping): the integral does not grow while
///   the output is saturated in the direction the error pushes, and it always stays within the
///   output limits. Under saturation it is therefore bounded, and the output leaves saturation as
///   soon as the error changes sign. (Why not back-calculation to the saturation boundary: in the
///   torque loop the integral *is* the rolling-resistance estimate, and a transient proportional
///   spike would wipe it out.)
///
/// Used for the rover velocity loop of the paper's Fig. 5 (Vd − Vr → Mc) and for each wheel's
/// speed loop of the speed-control baseline.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityPid {
    kp: f64,
    ki: f64,
    kd: f64,
    integral: f64,
    prev_measurement: Option<f64>,
    last: PidTerms,
}

/// The terms of the last step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PidTerms {
    /// Proportional term.
    pub p: f64,
    /// Integral term (the state).
    pub i: f64,
    /// Derivative term.
    pub d: f64,
    /// Clamped output.
    pub output: f64,
    /// Whether the output (with this step's integration) would have been beyond a limit.
    pub saturated: bool,
}

fn gain(g: f64) -> f64 {
    if g.is_finite() { g } else { 0.0 }
}

impl VelocityPid {
    /// A PID with these gains (non-finite gains count as 0).
    pub fn new(kp: f64, ki: f64, kd: f64) -> Self {
        Self {
            kp: gain(kp),
            ki: gain(ki),
            kd: gain(kd),
            integral: 0.0,
            prev_measurement: None,
            last: PidTerms::default(),
        }
    }

    /// The integral term.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The terms of the last step.
    pub fn terms(&self) -> PidTerms {
        self.last
    }

    /// Clears the integral and the derivative's memory.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_measurement = None;
        self.last = PidTerms::default();
    }

    /// Moves the integral by `delta`: the bumpless transfer when the feed-forward beside the
    /// loop changes by `-delta` in one step (clamped to the limits at the next step).
    pub fn shift_integral(&mut self, delta: f64) {
        if delta.is_finite() {
            self.integral += delta;
        }
    }

    /// Forgets the last measurement (after a gap), so the next derivative is not taken across it.
    pub fn forget_measurement(&mut self) {
        self.prev_measurement = None;
    }

    /// One step. `measurement` is `None` (or non-finite) when there is none this tick: the output
    /// is then the held integral, clamped. `dt` (s) ≤ 0 or non-finite: no integration and no
    /// derivative. Limits are sorted and widened to include 0.
    pub fn update(
        &mut self,
        setpoint: f64,
        measurement: Option<f64>,
        dt: f64,
        lo: f64,
        hi: f64,
    ) -> f64 {
        let (lo, hi) = limits(lo, hi);
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let meas = measurement.filter(|m| m.is_finite());
        let (Some(meas), true) = (meas, setpoint.is_finite()) else {
            self.prev_measurement = None;
            self.integral = self.integral.clamp(lo, hi);
            self.last = PidTerms {
                p: 0.0,
                i: self.integral,
                d: 0.0,
                output: self.integral,
                saturated: false,
            };
            return self.integral;
        };
        let e = setpoint - meas;
        let p = self.kp * e;
        let d = match self.prev_measurement {
            Some(prev) if dt > 0.0 => -self.kd * (meas - prev) / dt,
            _ => 0.0,
        };
        self.prev_measurement = Some(meas);
        let mut i = self.integral + self.ki * e * dt;
        let unclamped = p + i + d;
        if (unclamped > hi && e > 0.0) || (unclamped < lo && e < 0.0) {
            // Saturated and the error pushes further into it: do not integrate.
            i = self.integral;
        }
        if !i.is_finite() {
            i = self.integral;
        }
        self.integral = i.clamp(lo, hi);
        let raw = p + self.integral + d;
        let output = if raw.is_finite() {
            raw.clamp(lo, hi)
        } else {
            self.integral
        };
        self.last = PidTerms {
            p,
            i: self.integral,
            d,
            output,
            saturated: !(lo..=hi).contains(&unclamped) || !(lo..=hi).contains(&raw),
        };
        output
    }

    /// One step on a wheel in the air: proportional only, with the gain capped at `kp_max`, and
    /// the integral cleared. The tuned gains act on a wheel carrying its share of the rover; a
    /// free wheel has only its own inertia, against which they are unstable, and needs no
    /// steady torque (the integral builds again on the ground).
    pub fn update_unloaded(
        &mut self,
        setpoint: f64,
        measurement: Option<f64>,
        kp_max: f64,
        lo: f64,
        hi: f64,
    ) -> f64 {
        let (lo, hi) = limits(lo, hi);
        self.integral = 0.0;
        self.prev_measurement = None;
        let kp = self.kp.min(gain(kp_max).max(0.0));
        let p = match measurement.filter(|m| m.is_finite()) {
            Some(m) if setpoint.is_finite() => kp * (setpoint - m),
            _ => 0.0,
        };
        let output = if p.is_finite() { p.clamp(lo, hi) } else { 0.0 };
        self.last = PidTerms {
            p,
            i: 0.0,
            d: 0.0,
            output,
            saturated: !(lo..=hi).contains(&p),
        };
        output
    }
}

/// The largest proportional gain (N·m per rad/s) of a speed loop on a free wheel of inertia
/// `inertia` (kg·m²) run every `dt` (s): a quarter of `inertia/dt`, where the discrete loop with
/// a tick of delay is critically damped (with that delay it oscillates undamped at `inertia/dt`;
/// without any, it diverges at twice that).
pub fn free_wheel_kp(inertia: f64, dt: f64) -> f64 {
    if inertia.is_finite() && dt.is_finite() && inertia > 0.0 && dt > 0.0 {
        0.25 * inertia / dt
    } else {
        0.0
    }
}

/// Sorted limits that include 0, non-finite ones replaced by ±∞ → a wide finite bound.
fn limits(lo: f64, hi: f64) -> (f64, f64) {
    let fix = |x: f64, dflt: f64| {
        if x.is_nan() {
            dflt
        } else {
            x.clamp(-1e12, 1e12)
        }
    };
    let (a, b) = (fix(lo, -1e12), fix(hi, 1e12));
    (a.min(b).min(0.0), a.max(b).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_are_exact() {
        let mut pid = VelocityPid::new(3.0, 6.0, 0.5);
        let dt = 0.01;
        let u0 = pid.update(0.1, Some(0.06), dt, -10.0, 10.0);
        let e0: f64 = 0.1 - 0.06;
        assert_eq!(
            u0,
            3.0 * e0 + 6.0 * e0 * dt,
            "no derivative on the first step"
        );
        let u1 = pid.update(0.1, Some(0.07), dt, -10.0, 10.0);
        let e1: f64 = 0.1 - 0.07;
        let i1 = 6.0 * e0 * dt + 6.0 * e1 * dt;
        let d1 = -0.5 * (0.07 - 0.06) / dt;
        assert!((u1 - (3.0 * e1 + i1 + d1)).abs() < 1e-15);
        assert_eq!(pid.terms().d, d1);
        // A set-point step does not kick the derivative.
        pid.update(0.5, Some(0.07), dt, -10.0, 10.0);
        assert_eq!(pid.terms().d, 0.0);
    }

    #[test]
    fn anti_windup_bounds_the_integral_under_saturation() {
        let mut pid = VelocityPid::new(1.0, 50.0, 0.0);
        let (lo, hi) = (-2.0, 2.0);
        // A large persistent error: the output saturates and the integral must stay bounded.
        let mut max_i: f64 = 0.0;
        for _ in 0..10_000 {
            let u = pid.update(1.0, Some(0.0), 0.01, lo, hi);
            assert!(u <= hi);
            max_i = max_i.max(pid.integral());
        }
        assert!(max_i <= hi, "integral {max_i}");
        // Integration stopped at the point where the output reached the limit.
        assert!(pid.integral() <= hi - 1.0 + 50.0 * 0.01 + 1e-12);
        assert!(pid.terms().saturated);
        // As soon as the error reverses, the output leaves saturation (no wound-up integral).
        let u = pid.update(1.0, Some(1.5), 0.01, lo, hi);
        assert!(u < hi, "{u}");
        // A saturated negative error is bounded the same way.
        for _ in 0..10_000 {
            pid.update(-1.0, Some(0.0), 0.01, lo, hi);
        }
        assert!(pid.integral() >= lo);
        assert!(pid.update(-1.0, Some(-1.8), 0.01, lo, hi) > lo);
    }

    #[test]
    fn shrinking_limits_pull_the_integral_in() {
        let mut pid = VelocityPid::new(0.0, 10.0, 0.0);
        for _ in 0..100 {
            pid.update(1.0, Some(0.0), 0.01, -5.0, 5.0);
        }
        assert!((pid.integral() - 5.0).abs() < 1e-9);
        pid.update(1.0, Some(0.0), 0.01, -5.0, 1.0);
        assert_eq!(pid.integral(), 1.0);
    }

    #[test]
    fn missing_or_bad_inputs_hold_the_integral() {
        let mut pid = VelocityPid::new(2.0, 4.0, 1.0);
        for _ in 0..10 {
            pid.update(0.2, Some(0.1), 0.01, -3.0, 3.0);
        }
        let i = pid.integral();
        for (sp, m, dt) in [
            (0.2, None, 0.01),
            (0.2, Some(f64::NAN), 0.01),
            (f64::NAN, Some(0.1), 0.01),
            (0.2, Some(f64::INFINITY), 0.01),
        ] {
            let u = pid.update(sp, m, dt, -3.0, 3.0);
            assert_eq!(u, i);
        }
        // A bad dt: proportional only, integral unchanged.
        let u = pid.update(0.2, Some(0.1), f64::NAN, -3.0, 3.0);
        assert!((u - (2.0 * 0.1 + i)).abs() < 1e-12);
        assert_eq!(pid.integral(), i);
        // Bad limits never make NaN.
        let u = pid.update(0.2, Some(0.1), 0.01, f64::NAN, f64::NAN);
        assert!(u.is_finite());
        let mut nan_gains = VelocityPid::new(f64::NAN, f64::INFINITY, f64::NAN);
        assert_eq!(nan_gains.update(1.0, Some(0.0), 0.01, -1.0, 1.0), 0.0);
    }

    #[test]
    fn a_free_wheel_loop_clears_its_integral_and_caps_its_gain() {
        let mut pid = VelocityPid::new(0.4, 13.5, 0.0);
        pid.update(1.0, Some(0.0), 0.01, -2.5, 2.5);
        assert!(pid.integral() > 0.0);
        let kp_max = free_wheel_kp(0.002, 0.01);
        assert!((kp_max - 0.05).abs() < 1e-12);
        let u = pid.update_unloaded(1.0, Some(0.5), kp_max, -2.5, 2.5);
        assert!((u - 0.5 * kp_max).abs() < 1e-12, "{u}");
        assert_eq!(pid.integral(), 0.0);
        assert_eq!(pid.update_unloaded(1.0, None, kp_max, -2.5, 2.5), 0.0);
        assert_eq!(free_wheel_kp(f64::NAN, 0.01), 0.0);
        assert_eq!(free_wheel_kp(0.002, 0.0), 0.0);
    }
}
