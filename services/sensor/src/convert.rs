//! The stateful converter: units, validation, held values and wheel rates.

use crate::units::{
    ACCEL_MAX_MPS2, GYRO_MAX_RAD_S, MAX_WHEEL_RATE_RAD_S, angle_from_counts, encoder_rad_per_count,
    tactile_fraction,
};
use rover_config::LaunchConfig;
use shm_types::{Header, HwSensors, Sensors, TACTILE_SENSORS, WHEELS, Wheel, sensor_valid};

/// Extra range (rad) beyond the mechanical link limits before an angle reading is implausible.
const LINK_MARGIN_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Consecutive rejected encoder differences after which the count is taken as the new baseline
/// (an encoder that jumped for good, e.g. a counter reset, instead of a one-sample glitch).
const REBASE_AFTER: u32 = 3;

/// Per-wheel encoder tracking.
#[derive(Debug, Clone, Copy, Default)]
struct Encoder {
    /// Count the next difference is taken against, and the time elapsed since it.
    baseline: Option<i64>,
    since_baseline_s: f64,
    /// Counts subtracted from the raw count to get the reported angle (changes only on rebase).
    offset: i64,
    rejections: u32,
    rate: f64,
    angle: f64,
}

/// Converts raw device samples to SI, validates them and holds the last good value of every
/// channel. One per sensor process; call [`convert`](Self::convert) once per raw sample.
#[derive(Debug, Clone)]
pub struct SensorConverter {
    cfg: rover_config::Sensors,
    bogie_limit_rad: f64,
    fork_limits_rad: [f64; 2],
    last_tick: Option<u64>,
    encoders: [Encoder; WHEELS],
    bogie: [f64; 2],
    fork: f64,
    accel: [f64; 3],
    gyro: [f64; 3],
    tactile: [[f32; TACTILE_SENSORS]; WHEELS],
}

impl SensorConverter {
    /// A converter for the launch file's sensors (`[sensors]`) and link limits (`[rover]`).
    pub fn new(cfg: &LaunchConfig) -> Self {
        let r = &cfg.rover;
        Self {
            cfg: cfg.sensors.clone(),
            bogie_limit_rad: r.bogie_limit_deg.to_radians() + LINK_MARGIN_RAD,
            fork_limits_rad: [
                r.fork_limits_deg[0].to_radians() - LINK_MARGIN_RAD,
                r.fork_limits_deg[1].to_radians() + LINK_MARGIN_RAD,
            ],
            last_tick: None,
            encoders: [Encoder::default(); WHEELS],
            bogie: [0.0; 2],
            fork: 0.0,
            accel: [0.0; 3],
            gyro: [0.0; 3],
            tactile: [[0.0; TACTILE_SENSORS]; WHEELS],
        }
    }

    /// Forgets every held value and baseline, as after construction.
    pub fn reset(&mut self) {
        let cfg = self.cfg.clone();
        let (b, f) = (self.bogie_limit_rad, self.fork_limits_rad);
        *self = Self {
            cfg,
            bogie_limit_rad: b,
            fork_limits_rad: f,
            last_tick: None,
            encoders: [Encoder::default(); WHEELS],
            bogie: [0.0; 2],
            fork: 0.0,
            accel: [0.0; 3],
            gyro: [0.0; 3],
            tactile: [[0.0; TACTILE_SENSORS]; WHEELS],
        };
    }

    /// Converts one raw sample. `dt` is the time (s) since the previous call (for lockstep: ticks
    /// elapsed × control period; in real time the hardware's periods, [`crate::hw_periods`]).
    /// The same raw sample may be given again (real time, hardware slower than the metronome):
    /// it measures no wheel rate (encoder bits cleared, rates held), and its `dt` counts towards
    /// the next rate (on the hardware's time base it is 0: the next sample's periods span the
    /// gap).
    ///
    /// Writes every field of `out`: the header's tick, stamp and incarnation are copied from
    /// `raw` and `origin_ns` is the raw sample's origin (or its stamp when it has none); the
    /// wrapper then sets its own `header.stamp_ns`, `header.incarnation` and `missed_periods`.
    pub fn convert(&mut self, raw: &HwSensors, dt: f64, out: &mut Sensors) {
        let tick = raw.header.tick;
        if self.last_tick.is_some_and(|t| tick < t) {
            self.reset();
        }
        let repeated = self.last_tick == Some(tick);
        self.last_tick = Some(tick);
        let dt_ok = dt.is_finite() && dt > 0.0;
        let elapsed = if dt_ok { dt } else { 0.0 };
        let measure = dt_ok && !repeated;
        let mut valid = 0u32;

        let scale = encoder_rad_per_count(self.cfg.encoder_cpr);
        for w in Wheel::ALL {
            let i = w.index();
            if self.encoder(i, raw.encoder_counts[i], elapsed, measure, scale) {
                valid |= sensor_valid::encoder(i);
            }
            out.wheel_angle_rad[i] = self.encoders[i].angle;
            out.wheel_rate_rad_s[i] = self.encoders[i].rate;
        }

        let bits = self.cfg.angle_bits;
        let mut bogie_ok = true;
        for side in 0..2 {
            match angle_from_counts(raw.bogie_counts[side], bits) {
                Some(a) if a.abs() <= self.bogie_limit_rad => self.bogie[side] = a,
                _ => bogie_ok = false,
            }
        }
        if bogie_ok {
            valid |= sensor_valid::BOGIE;
        }
        match angle_from_counts(raw.fork_counts, bits) {
            Some(a) if a >= self.fork_limits_rad[0] && a <= self.fork_limits_rad[1] => {
                self.fork = a;
                valid |= sensor_valid::FORK;
            }
            _ => {}
        }

        if let Some(a) = vector(raw.accel_counts, self.cfg.accel_lsb, ACCEL_MAX_MPS2) {
            self.accel = a;
            valid |= sensor_valid::ACCEL;
        }
        if let Some(g) = vector(raw.gyro_counts, self.cfg.gyro_lsb, GYRO_MAX_RAD_S) {
            self.gyro = g;
            valid |= sensor_valid::GYRO;
        }

        for w in Wheel::ALL {
            let i = w.index();
            let mut arr = [0.0f32; TACTILE_SENSORS];
            let ok = raw.tactile_counts[i]
                .iter()
                .zip(arr.iter_mut())
                .all(|(&c, v)| match tactile_fraction(c, self.cfg.tactile_bits) {
                    Some(f) => {
                        *v = f;
                        true
                    }
                    None => false,
                });
            if ok {
                self.tactile[i] = arr;
                valid |= sensor_valid::tactile(i);
            }
        }

        out.header = Header {
            tick,
            stamp_ns: raw.header.stamp_ns,
            origin_ns: if raw.header.origin_ns != 0 {
                raw.header.origin_ns
            } else {
                raw.header.stamp_ns
            },
            incarnation: raw.header.incarnation,
        };
        out.bogie_rad = self.bogie;
        out.fork_rad = self.fork;
        out.accel_mps2 = self.accel;
        out.gyro_rad_s = self.gyro;
        out.tactile = self.tactile;
        out.dt_s = if dt_ok { dt } else { 0.0 };
        out.valid = valid;
        out.missed_periods = 0;
        out.amplifier_override = raw.amplifier_override;
        out.reserved = 0;
    }

    /// Updates one encoder: `elapsed` (s, 0 when unknown) is added to the time since its last
    /// measurement; a rate is measured only when `measure` (a new sample with a usable `dt`).
    /// Returns whether the wheel's rate was measured this sample.
    fn encoder(&mut self, i: usize, count: i64, elapsed: f64, measure: bool, scale: f64) -> bool {
        let e = &mut self.encoders[i];
        let Some(base) = e.baseline else {
            // First sample: its angle is known, its rate is not.
            e.baseline = Some(count);
            e.since_baseline_s = 0.0;
            e.offset = 0;
            e.angle = count as f64 * scale;
            return false;
        };
        e.since_baseline_s += elapsed;
        if !measure || e.since_baseline_s <= 0.0 {
            return false;
        }
        let diff = count.wrapping_sub(base);
        let rate = diff as f64 * scale / e.since_baseline_s;
        if rate.is_finite() && rate.abs() <= MAX_WHEEL_RATE_RAD_S {
            e.rate = rate;
            e.angle = count.wrapping_sub(e.offset) as f64 * scale;
            e.baseline = Some(count);
            e.since_baseline_s = 0.0;
            e.rejections = 0;
            return true;
        }
        e.rejections += 1;
        if e.rejections >= REBASE_AFTER {
            // The counter jumped for good: continue the angle from where the held rate says the
            // wheel is, and take differences from the new count on.
            let advanced = (e.rate * e.since_baseline_s / scale).round() as i64;
            e.offset = e
                .offset
                .wrapping_add(diff)
                .wrapping_sub(advanced.clamp(-(1 << 40), 1 << 40));
            e.angle = count.wrapping_sub(e.offset) as f64 * scale;
            e.baseline = Some(count);
            e.since_baseline_s = 0.0;
            e.rejections = 0;
        }
        false
    }
}

/// Three axes of counts to SI, or `None` when any axis is clipped, out of range or not finite.
fn vector(counts: [i32; 3], lsb: f64, max: f64) -> Option<[f64; 3]> {
    let mut v = [0.0; 3];
    for (c, x) in counts.iter().zip(v.iter_mut()) {
        if *c == i32::MIN || *c == i32::MAX {
            return None;
        }
        *x = f64::from(*c) * lsb;
        if !x.is_finite() || x.abs() > max {
            return None;
        }
    }
    Some(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::angle_to_counts;
    use std::f64::consts::TAU;

    fn setup() -> (LaunchConfig, SensorConverter, HwSensors, Sensors) {
        let cfg = LaunchConfig::default();
        let conv = SensorConverter::new(&cfg);
        (cfg, conv, HwSensors::default(), Sensors::default())
    }

    fn all_finite(s: &Sensors) -> bool {
        s.wheel_angle_rad
            .iter()
            .chain(&s.wheel_rate_rad_s)
            .chain(&s.bogie_rad)
            .chain(&s.accel_mps2)
            .chain(&s.gyro_rad_s)
            .chain([&s.fork_rad, &s.dt_s])
            .all(|x| x.is_finite())
            && s.tactile.iter().flatten().all(|x| x.is_finite())
    }

    #[test]
    fn units_and_rates() {
        let (cfg, mut conv, mut raw, mut out) = setup();
        let dt = 0.01;
        let cpr = i64::from(cfg.sensors.encoder_cpr);
        raw.accel_counts = [100, -200, 9810];
        raw.gyro_counts = [10, -20, 30];
        raw.bogie_counts = [
            angle_to_counts(0.1, cfg.sensors.angle_bits),
            angle_to_counts(-0.2, cfg.sensors.angle_bits),
        ];
        raw.fork_counts = angle_to_counts(-0.3, cfg.sensors.angle_bits);
        raw.tactile_counts[Wheel::Rear.index()][3] = 4095;
        raw.tactile_counts[Wheel::Rear.index()][4] = 2048;
        conv.convert(&raw, dt, &mut out);
        // First sample: no rate yet, everything else good.
        assert_eq!(out.valid & 0x3f, 0);
        assert_eq!(out.valid & !0x3f, sensor_valid::ALL & !0x3f);
        assert!((out.accel_mps2[2] - 9.81).abs() < 1e-12);
        assert!((out.accel_mps2[1] + 0.2).abs() < 1e-12);
        assert!((out.gyro_rad_s[2] - 0.003).abs() < 1e-12);
        let q = TAU / f64::from(1u32 << cfg.sensors.angle_bits);
        assert!((out.bogie_rad[0] - 0.1).abs() <= q);
        assert!((out.bogie_rad[1] + 0.2).abs() <= q);
        assert!((out.fork_rad + 0.3).abs() <= q);
        assert_eq!(out.tactile[Wheel::Rear.index()][3], 1.0);
        assert!((out.tactile[Wheel::Rear.index()][4] - 2048.0 / 4095.0).abs() < 1e-7);

        // One tick later, every wheel turned by a known count.
        raw.header.tick = 1;
        for w in Wheel::ALL {
            raw.encoder_counts[w.index()] = (w.index() as i64 - 2) * cpr / 100;
        }
        conv.convert(&raw, dt, &mut out);
        assert_eq!(out.valid, sensor_valid::ALL);
        for w in Wheel::ALL {
            let i = w.index();
            let angle = raw.encoder_counts[i] as f64 * TAU / cpr as f64;
            assert!((out.wheel_angle_rad[i] - angle).abs() < 1e-12);
            assert!((out.wheel_rate_rad_s[i] - angle / dt).abs() < 1e-9);
        }
        assert_eq!(out.dt_s, dt);
        assert_eq!(out.header.tick, 1);
    }

    #[test]
    fn bad_channels_are_flagged_and_held() {
        let (cfg, mut conv, mut raw, mut out) = setup();
        raw.accel_counts = [0, 0, 9810];
        raw.gyro_counts = [5, 5, 5];
        raw.fork_counts = angle_to_counts(0.2, cfg.sensors.angle_bits);
        raw.tactile_counts[Wheel::Front.index()][0] = 1000;
        conv.convert(&raw, 0.01, &mut out);
        let good = out;

        raw.header.tick = 1;
        raw.accel_counts = [0, i32::MAX, 9810]; // clipped
        raw.gyro_counts = [5, 400_000, 5]; // 40 rad/s: beyond range
        raw.fork_counts = angle_to_counts(1.5, cfg.sensors.angle_bits); // beyond the fork limit
        raw.bogie_counts[1] = 1 << cfg.sensors.angle_bits; // not a count of this sensor
        raw.tactile_counts[Wheel::Front.index()][7] = 5000; // above full scale
        conv.convert(&raw, 0.01, &mut out);
        for bit in [
            sensor_valid::ACCEL,
            sensor_valid::GYRO,
            sensor_valid::FORK,
            sensor_valid::BOGIE,
            sensor_valid::tactile(Wheel::Front.index()),
        ] {
            assert_eq!(out.valid & bit, 0, "bit {bit:#x}");
        }
        assert_ne!(out.valid & sensor_valid::tactile(Wheel::Rear.index()), 0);
        assert_eq!(out.accel_mps2, good.accel_mps2);
        assert_eq!(out.gyro_rad_s, good.gyro_rad_s);
        assert_eq!(out.fork_rad, good.fork_rad);
        assert_eq!(out.tactile[0], good.tactile[0]);
        assert!(all_finite(&out));
    }

    #[test]
    fn bad_dt_and_repeated_ticks_hold_rates() {
        let (_, mut conv, mut raw, mut out) = setup();
        conv.convert(&raw, 0.01, &mut out);
        raw.header.tick = 1;
        raw.encoder_counts = [40; WHEELS];
        conv.convert(&raw, 0.01, &mut out);
        let rate = out.wheel_rate_rad_s;
        assert!(rate[0] > 0.0);
        for dt in [f64::NAN, f64::INFINITY, 0.0, -0.01] {
            raw.header.tick += 1;
            raw.encoder_counts = [raw.encoder_counts[0] + 40; WHEELS];
            conv.convert(&raw, dt, &mut out);
            assert_eq!(out.valid & 0x3f, 0);
            assert_eq!(out.wheel_rate_rad_s, rate);
            assert_eq!(out.dt_s, 0.0);
        }
        // The next good sample measures the rate over the whole span since the last good one.
        raw.header.tick += 1;
        raw.encoder_counts = [raw.encoder_counts[0] + 40; WHEELS];
        conv.convert(&raw, 0.05, &mut out);
        assert_eq!(out.valid & 0x3f, 0x3f);
        assert!((out.wheel_rate_rad_s[0] - rate[0] * 5.0 * 0.01 / 0.05).abs() < 1e-9);
        let rate = out.wheel_rate_rad_s;
        // A repeated tick (same sample again) measures nothing, but its time counts: the next
        // sample's rate spans both periods.
        conv.convert(&raw, 0.01, &mut out);
        assert_eq!(out.valid & 0x3f, 0);
        assert_eq!(out.wheel_rate_rad_s, rate);
        assert_eq!(out.dt_s, 0.01);
        raw.header.tick += 1;
        raw.encoder_counts = [raw.encoder_counts[0] + 80; WHEELS];
        conv.convert(&raw, 0.01, &mut out);
        assert_eq!(out.valid & 0x3f, 0x3f);
        assert!((out.wheel_rate_rad_s[0] - 80.0 * TAU / 4096.0 / 0.02).abs() < 1e-9);
        assert!(all_finite(&out));
    }

    #[test]
    fn encoder_glitch_is_rejected_and_a_jump_rebased() {
        let (cfg, mut conv, mut raw, mut out) = setup();
        let dt = 0.01;
        let step = 10i64; // counts per tick
        let scale = TAU / f64::from(cfg.sensors.encoder_cpr);
        let mut count = 0i64;
        let w = Wheel::LeftRear.index();
        conv.convert(&raw, dt, &mut out);
        for tick in 1..=3 {
            count += step;
            raw.header.tick = tick;
            raw.encoder_counts[w] = count;
            conv.convert(&raw, dt, &mut out);
        }
        let rate = out.wheel_rate_rad_s[w];
        // A one-sample spike: rejected, then the next sample is good again.
        raw.header.tick = 4;
        raw.encoder_counts[w] = count + 1_000_000;
        conv.convert(&raw, dt, &mut out);
        assert_eq!(out.valid & sensor_valid::encoder(w), 0);
        assert_eq!(out.wheel_rate_rad_s[w], rate);
        count += 2 * step;
        raw.header.tick = 5;
        raw.encoder_counts[w] = count;
        conv.convert(&raw, dt, &mut out);
        assert_ne!(out.valid & sensor_valid::encoder(w), 0);
        assert!((out.wheel_rate_rad_s[w] - rate).abs() < 1e-9);
        assert!((out.wheel_angle_rad[w] - count as f64 * scale).abs() < 1e-12);
        // A permanent jump (counter reset): rebased after a few samples, angle continuous.
        let jump = -5_000_000i64;
        for tick in 6..=12 {
            count += step;
            raw.header.tick = tick;
            raw.encoder_counts[w] = count + jump;
            conv.convert(&raw, dt, &mut out);
        }
        assert_ne!(out.valid & sensor_valid::encoder(w), 0);
        assert!((out.wheel_rate_rad_s[w] - rate).abs() < 1e-9);
        assert!((out.wheel_angle_rad[w] - count as f64 * scale).abs() < 1e-9);
    }

    #[test]
    fn restart_of_the_hardware_side_starts_afresh() {
        let (_, mut conv, mut raw, mut out) = setup();
        raw.header.tick = 10;
        raw.encoder_counts = [1000; WHEELS];
        conv.convert(&raw, 0.01, &mut out);
        raw.header.tick = 11;
        raw.encoder_counts = [1010; WHEELS];
        conv.convert(&raw, 0.01, &mut out);
        assert_eq!(out.valid & 0x3f, 0x3f);
        raw.header.tick = 0;
        raw.encoder_counts = [0; WHEELS];
        conv.convert(&raw, 0.01, &mut out);
        assert_eq!(
            out.valid & 0x3f,
            0,
            "first sample after a restart has no rate"
        );
        assert_eq!(out.wheel_rate_rad_s, [0.0; WHEELS]);
        assert_eq!(out.wheel_angle_rad, [0.0; WHEELS]);
    }

    #[test]
    fn origin_defaults_to_the_raw_stamp() {
        let (_, mut conv, mut raw, mut out) = setup();
        raw.header.stamp_ns = 77;
        conv.convert(&raw, 0.01, &mut out);
        assert_eq!(out.header.origin_ns, 77);
        raw.header.tick = 1;
        raw.header.origin_ns = 50;
        conv.convert(&raw, 0.01, &mut out);
        assert_eq!(out.header.origin_ns, 50);
    }

    #[test]
    fn extreme_raw_values_never_make_nan() {
        let (_, mut conv, mut raw, mut out) = setup();
        let extremes = [i64::MIN, i64::MAX, 0, -1, 1];
        let mut tick = 0;
        for &e in &extremes {
            for &f in &extremes {
                for dt in [0.01, f64::NAN, 1e-300, 1e300] {
                    raw.header.tick = tick;
                    tick += 1;
                    raw.encoder_counts = [e, f, e, f, e, f];
                    raw.accel_counts = [i32::MIN, i32::MAX, e as i32];
                    raw.gyro_counts = [f as i32, 0, i32::MAX];
                    raw.bogie_counts = [u32::MAX, e as u32];
                    raw.fork_counts = f as u32;
                    raw.tactile_counts = [[e as u16; TACTILE_SENSORS]; WHEELS];
                    conv.convert(&raw, dt, &mut out);
                    assert!(all_finite(&out));
                }
            }
        }
    }
}
