//! What the launcher reads of a running stack: the latest ground truth, motor output and sensor
//! sample, and the driver's and metronome's counters summed over every incarnation.

use anyhow::Result;
use rover_runtime::{Input, Runtime};
use shm_types::{HW_MOTORS, HwMotors, SENSORS, SIM_TRUTH, Sensors, SimTruth};
use std::collections::BTreeMap;

/// Samples the watch keeps per topic between two looks: a look every 10 ms sees at most ~20
/// ticks of a lockstep run, so the last samples of a dying incarnation are never overwritten.
const BUFFER: usize = 64;

/// Cumulative counters of one producer, summed over its incarnations (each counts from zero).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tally(BTreeMap<u64, Vec<u64>>);

impl Tally {
    /// Records one sample's counters of producer incarnation `incarnation`.
    pub fn record(&mut self, incarnation: u64, counters: &[u64]) {
        let max = self
            .0
            .entry(incarnation)
            .or_insert_with(|| vec![0; counters.len()]);
        for (m, c) in max.iter_mut().zip(counters) {
            *m = (*m).max(*c);
        }
    }

    /// Counter `k` summed over every incarnation seen.
    pub fn total(&self, k: usize) -> u64 {
        self.0.values().filter_map(|v| v.get(k)).sum()
    }
}

/// The launcher's readers (no wake-ups: it looks when it chooses).
pub struct Watch {
    truth_in: Input<SimTruth>,
    motors_in: Input<HwMotors>,
    sensors_in: Input<Sensors>,
    /// Newest ground truth.
    pub truth: Option<SimTruth>,
    /// Newest motor-driver output.
    pub motors: Option<HwMotors>,
    /// Newest sensor sample.
    pub sensors: Option<Sensors>,
    /// The driver's missed deadlines (0) and safe-state entries (1).
    pub driver: Tally,
    /// The sensor metronome's skipped periods (0).
    pub metronome: Tally,
}

impl std::fmt::Debug for Watch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Watch")
            .field("driver", &self.driver)
            .finish()
    }
}

impl Watch {
    /// Subscribes the launcher's node to the topics it watches.
    pub fn new(rt: &Runtime) -> Result<Self> {
        Ok(Self {
            truth_in: rt.reader(&SIM_TRUTH, BUFFER)?,
            motors_in: rt.reader(&HW_MOTORS, BUFFER)?,
            sensors_in: rt.reader(&SENSORS, BUFFER)?,
            truth: None,
            motors: None,
            sensors: None,
            driver: Tally::default(),
            metronome: Tally::default(),
        })
    }

    /// Reads everything published since the last look.
    pub fn look(&mut self) -> Result<()> {
        while let Some(t) = self.truth_in.take()? {
            self.truth = Some(t);
        }
        while let Some(m) = self.motors_in.take()? {
            self.driver
                .record(m.header.incarnation, &[m.missed_deadlines, m.safe_entries]);
            self.motors = Some(m);
        }
        while let Some(s) = self.sensors_in.take()? {
            self.metronome
                .record(s.header.incarnation, &[u64::from(s.missed_periods)]);
            self.sensors = Some(s);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_add_up_over_incarnations() {
        let mut t = Tally::default();
        t.record(1, &[3, 1]);
        t.record(1, &[5, 1]);
        t.record(2, &[0, 0]);
        t.record(2, &[4, 2]);
        assert_eq!((t.total(0), t.total(1)), (9, 3));
        assert_eq!(t.total(7), 0);
    }
}
