//! Checking the `header.tick` sequence of a topic: one message per tick, none missing.

use std::collections::BTreeMap;
use std::ops::RangeInclusive;

/// Tick statistics of one topic (see [`crate::Trace::check_ticks`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TickReport {
    /// Messages examined.
    pub count: usize,
    /// Lowest tick.
    pub first: Option<u64>,
    /// Highest tick.
    pub last: Option<u64>,
    /// Ranges of ticks between `first` and `last` with no message, in order.
    pub gaps: Vec<RangeInclusive<u64>>,
    /// Total ticks in `gaps`.
    pub missing: u64,
    /// Ticks with more than one message, in order.
    pub duplicates: Vec<u64>,
    /// Messages whose tick is lower than the previous message's.
    pub out_of_order: usize,
    /// Messages without a `header.tick`.
    pub without_tick: usize,
}

impl TickReport {
    /// Builds the report from the ticks of consecutive messages (`None`: no tick).
    pub fn from_ticks(ticks: impl IntoIterator<Item = Option<u64>>) -> Self {
        let mut report = Self::default();
        let mut seen: BTreeMap<u64, usize> = BTreeMap::new();
        let mut previous = None;
        for tick in ticks {
            report.count += 1;
            let Some(tick) = tick else {
                report.without_tick += 1;
                continue;
            };
            if previous.is_some_and(|p| tick < p) {
                report.out_of_order += 1;
            }
            previous = Some(tick);
            *seen.entry(tick).or_default() += 1;
        }
        report.first = seen.keys().next().copied();
        report.last = seen.keys().next_back().copied();
        let mut before: Option<u64> = None;
        for (&tick, &n) in &seen {
            if let Some(b) = before
                && tick > b + 1
            {
                report.gaps.push(b + 1..=tick - 1);
                report.missing += tick - b - 1;
            }
            if n > 1 {
                report.duplicates.push(tick);
            }
            before = Some(tick);
        }
        report
    }

    /// Ticks of `expected` with no message: the gaps, and what is missing before `first` and
    /// after `last` (a lost head or tail), for a topic published at every tick of `expected`.
    pub fn missing_in(&self, expected: RangeInclusive<u64>) -> u64 {
        let (lo, hi) = (*expected.start(), *expected.end());
        if lo > hi {
            return 0;
        }
        let (Some(first), Some(last)) = (self.first, self.last) else {
            return hi - lo + 1;
        };
        let inside: u64 = self
            .gaps
            .iter()
            .map(|g| {
                let (a, b) = ((*g.start()).max(lo), (*g.end()).min(hi));
                if a <= b { b - a + 1 } else { 0 }
            })
            .sum();
        let head = first.min(hi.saturating_add(1)).saturating_sub(lo);
        let tail = hi.saturating_sub(last.max(lo.saturating_sub(1)));
        inside + head + tail
    }

    /// Every tick from `first` to `last` exactly once, in order, each message with a tick.
    pub fn is_contiguous(&self) -> bool {
        self.gaps.is_empty()
            && self.duplicates.is_empty()
            && self.out_of_order == 0
            && self.without_tick == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contiguous_sequence() {
        let r = TickReport::from_ticks((5..10).map(Some));
        assert_eq!((r.count, r.first, r.last), (5, Some(5), Some(9)));
        assert!(r.is_contiguous(), "{r:?}");
    }

    #[test]
    fn gaps_duplicates_and_disorder() {
        let r = TickReport::from_ticks([0, 1, 4, 4, 3, 8, 9].map(Some).into_iter().chain([None]));
        assert_eq!(r.count, 8);
        assert_eq!((r.first, r.last), (Some(0), Some(9)));
        assert_eq!(r.gaps, vec![2..=2, 5..=7]);
        assert_eq!(r.missing, 4);
        assert_eq!(r.duplicates, vec![4]);
        assert_eq!(r.out_of_order, 1);
        assert_eq!(r.without_tick, 1);
        assert!(!r.is_contiguous());
    }

    #[test]
    fn missing_in_counts_a_lost_head_and_tail() {
        let r = TickReport::from_ticks([3, 4, 6, 7].map(Some));
        assert_eq!(r.missing_in(0..=9), 3 + 1 + 2);
        assert_eq!(r.missing_in(3..=7), 1);
        assert_eq!(r.missing_in(5..=6), 1);
        assert_eq!(r.missing_in(0..=1), 2, "a range before the first tick");
        assert_eq!(r.missing_in(10..=12), 3, "a range after the last tick");
        assert_eq!(TickReport::default().missing_in(0..=4), 5);
    }

    #[test]
    fn empty() {
        let r = TickReport::from_ticks([]);
        assert_eq!(r, TickReport::default());
        assert!(r.is_contiguous());
    }
}
