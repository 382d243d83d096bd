//! The seeded fault plan of a campaign: which runs, in which time mode, and which faults hit
//! which processes, in order.
//!
//! Faults go round the six processes that may fail without ending the run (the simulator's death
//! ends it), in a new seeded order each round, and each process's faults cycle through the kinds
//! (a kill, a stop for a while, a kill of two processes at once, a busy machine that squeezes
//! the process) from where its place in the first round puts it, so every kind, double kills
//! too, comes from the first round on. So `k` faults of one run reach every process ⌈k/6⌉ or
//! ⌊k/6⌋ times, and 24 faults give each process each kind once.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rover_config::TimeMode;
use std::time::Duration;

/// The processes faults are injected into: every one of a default run but the simulator, whose
/// death ends the run (the viewer runs only with `viewer.listen`; `tests/viewer.rs` kills it).
pub fn targets() -> Vec<&'static str> {
    use rover_config::Process;
    Process::ALL
        .into_iter()
        .filter(|&p| !matches!(p, Process::Simulator | Process::Viewer))
        .map(|p| p.name())
        .collect()
}

/// Shortest and longest random stop.
const STOP_RANGE_S: (f64, f64) = (0.1, 2.5);
/// Shortest and longest random load.
const LOAD_RANGE_S: (f64, f64) = (1.0, 4.0);
/// The kinds of fault a plan draws from, in the order each process's faults cycle through
/// them (`rover chaos --kinds`).
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum KindChoice {
    /// SIGKILL.
    Kill,
    /// SIGSTOP for a while.
    Stop,
    /// SIGKILL of two processes at once.
    Pair,
    /// A busy machine, the process squeezed.
    Load,
}

/// Every kind.
pub const ALL_KINDS: [KindChoice; 4] = [
    KindChoice::Kill,
    KindChoice::Stop,
    KindChoice::Pair,
    KindChoice::Load,
];

/// One fault.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// SIGKILL.
    Kill,
    /// SIGSTOP, then SIGCONT after this long (the launcher kills a process stopped for longer
    /// than its `hang_timeout_ms`).
    Stop(Duration),
    /// SIGKILL of two processes at once.
    KillPair,
    /// For this long, busy loops on every core beside the stack, and the process squeezed onto
    /// one core at the lowest priority: it must be slowed, never restarted.
    Load(Duration),
}

impl Kind {
    /// Its name in tables and JSON.
    pub fn name(&self) -> String {
        match self {
            Self::Kill => "kill".into(),
            Self::Stop(d) => format!("stop {:.2} s", d.as_secs_f64()),
            Self::KillPair => "kill pair".into(),
            Self::Load(d) => format!("load {:.2} s", d.as_secs_f64()),
        }
    }
}

/// One fault of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// What is done.
    pub kind: Kind,
    /// To which processes (two for [`Kind::KillPair`]).
    pub targets: Vec<&'static str>,
}

/// One run of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// Lockstep or real time.
    pub mode: TimeMode,
    /// Its faults, in order.
    pub faults: Vec<Fault>,
}

/// The plan of `runs` runs sharing `faults` faults (the first runs take one more when they do
/// not divide), in the time modes of `modes` in turn, of the kinds of `kinds` (all when empty),
/// seeded by `seed`; `stop` fixes the duration of every stop (random within 0.1–2.5 s
/// otherwise).
pub fn plan(
    runs: usize,
    faults: usize,
    seed: u64,
    stop: Option<Duration>,
    modes: &[TimeMode],
    kinds: &[KindChoice],
) -> Vec<RunPlan> {
    let kinds = if kinds.is_empty() {
        &ALL_KINDS[..]
    } else {
        kinds
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..runs)
        .map(|r| {
            let n = faults / runs + usize::from(r < faults % runs);
            let mut list = Vec::with_capacity(n);
            let all = targets();
            let mut order = all.clone();
            // Per process: the index in `kinds` of its next fault's kind.
            let mut next_kind: Vec<usize> = vec![0; all.len()];
            for i in 0..n {
                if i % order.len() == 0 {
                    order.shuffle(&mut rng);
                    if i == 0 {
                        for (place, t) in order.iter().enumerate() {
                            let k = all.iter().position(|a| a == t).unwrap_or(0);
                            next_kind[k] = place % kinds.len();
                        }
                    }
                }
                let target = order[i % order.len()];
                let k = all.iter().position(|a| *a == target).unwrap_or(0);
                let this_kind = next_kind[k];
                next_kind[k] = (this_kind + 1) % kinds.len();
                let kind = match kinds[this_kind] {
                    KindChoice::Kill => Kind::Kill,
                    KindChoice::Stop => Kind::Stop(stop.unwrap_or_else(|| {
                        Duration::from_secs_f64(rng.random_range(STOP_RANGE_S.0..STOP_RANGE_S.1))
                    })),
                    KindChoice::Pair => Kind::KillPair,
                    KindChoice::Load => Kind::Load(Duration::from_secs_f64(
                        rng.random_range(LOAD_RANGE_S.0..LOAD_RANGE_S.1),
                    )),
                };
                let mut targets = vec![target];
                if kind == Kind::KillPair {
                    let others: Vec<_> = all.iter().filter(|t| **t != target).collect();
                    targets.push(*others[rng.random_range(0..others.len())]);
                }
                list.push(Fault { kind, targets });
            }
            RunPlan {
                mode: modes
                    .get(r % modes.len().max(1))
                    .copied()
                    .unwrap_or_default(),
                faults: list,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOTH: [TimeMode; 2] = [TimeMode::Lockstep, TimeMode::Realtime];

    #[test]
    fn faults_are_shared_out_alternate_modes_and_reach_every_process() {
        let p = plan(3, 40, 1, None, &BOTH, &[]);
        assert_eq!(
            p.iter().map(|r| r.faults.len()).collect::<Vec<_>>(),
            [14, 13, 13]
        );
        assert_eq!(p[0].mode, TimeMode::Lockstep);
        assert_eq!(p[1].mode, TimeMode::Realtime);
        for run in &p {
            for t in targets() {
                assert!(
                    run.faults.iter().any(|f| f.targets.contains(&t)),
                    "{t} never hit"
                );
            }
        }
        let pairs: Vec<_> = p[0]
            .faults
            .iter()
            .filter(|f| f.kind == Kind::KillPair)
            .collect();
        assert!(!pairs.is_empty());
        assert!(
            pairs
                .iter()
                .all(|f| f.targets.len() == 2 && f.targets[0] != f.targets[1])
        );
    }

    #[test]
    fn twenty_four_faults_give_each_process_each_kind_and_a_seed_gives_one_plan() {
        let p = plan(1, 24, 7, Some(Duration::from_secs(2)), &BOTH, &[]);
        for t in targets() {
            let mut kinds: Vec<_> = p[0]
                .faults
                .iter()
                .filter(|f| f.targets[0] == t)
                .map(|f| f.kind.name().split(' ').next().unwrap_or("").to_string())
                .collect();
            kinds.sort();
            kinds.dedup();
            assert_eq!(kinds, ["kill", "load", "stop"], "{t}");
        }
        let pairs = p[0].faults.iter().filter(|f| f.kind == Kind::KillPair);
        assert_eq!(pairs.count(), 6);
        assert_eq!(
            plan(2, 30, 5, None, &BOTH, &[]),
            plan(2, 30, 5, None, &BOTH, &[])
        );
        assert_ne!(
            plan(2, 30, 5, None, &BOTH, &[]),
            plan(2, 30, 6, None, &BOTH, &[])
        );
    }

    #[test]
    fn every_kind_comes_in_the_first_round_and_modes_follow_the_choice() {
        for seed in 0..20 {
            let p = plan(1, 6, seed, None, &BOTH, &[]);
            let kinds = |f: &Fault| f.kind.name().split(' ').next().unwrap_or("").to_string();
            let mut seen: Vec<String> = p[0].faults.iter().map(kinds).collect();
            seen.sort();
            seen.dedup();
            assert_eq!(seen, ["kill", "load", "stop"], "seed {seed}");
            let pairs = p[0].faults.iter().filter(|f| f.kind == Kind::KillPair);
            assert!(pairs.count() >= 1, "seed {seed}");
        }
        let p = plan(3, 9, 1, None, &[TimeMode::Realtime], &[]);
        assert!(p.iter().all(|r| r.mode == TimeMode::Realtime));
        // Only the kinds asked for.
        let p = plan(1, 12, 3, None, &BOTH, &[KindChoice::Load, KindChoice::Kill]);
        assert!(
            p[0].faults
                .iter()
                .all(|f| matches!(f.kind, Kind::Load(_) | Kind::Kill))
        );
        assert_eq!(
            p[0].faults.iter().filter(|f| f.kind == Kind::Kill).count(),
            6
        );
    }
}
