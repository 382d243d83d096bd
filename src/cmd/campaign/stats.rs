//! `DIR/stats.json`: each baseline controller mode compared, pair by pair, with `torque`.
//!
//! A *pair key* is [`RunRow::pair_key`]: one terrain (kind or file, and seed), one friction and
//! one replicate. Runs of two modes with the same key drove the same ground with the same sensor
//! noise, so their slips S (equation 9, `total_slip_m`) are compared directly; no percentage is
//! ever averaged.
//!
//! For a baseline mode B:
//!
//! - **pairs**: every pair key with both a `torque` row and a B row (`n_pairs`). Several rows of
//!   one mode with one key make the campaign ambiguous and are an error
//!   ([`StatsError::DuplicateRun`]), whatever the mode.
//! - **valid pair** (the paper's 0.1 m rule): both outcomes are `finished`, both total slips are
//!   finite, S_B > 0, and the Euclidean distance between the two final body positions (x, y, z)
//!   is below [`SAME_END_M`]. Every other pair is counted under the first reason it fails, in
//!   this order: `invalid_unfinished` (an outcome other than `finished`), `invalid_slip` (a
//!   non-finite slip, or S_B ≤ 0), `invalid_apart` (the runs ended [`SAME_END_M`] or more apart,
//!   or at a non-finite position). So `n_pairs = valid_pairs + invalid_unfinished +
//!   invalid_slip + invalid_apart`, and no pair is dropped silently.
//! - **`median_ratio`**: the median of S_torque / S_B over the valid pairs (the mean of the
//!   middle two for an even count); `null` without a valid pair.
//! - **`ci95`**: `[lo, hi]`, the 95 % percentile bootstrap interval of that median from
//!   [`robust_stats::bootstrap_median_ci`]: each of [`BOOTSTRAP_RESAMPLES`] resamples draws
//!   terrains ([`RunRow::terrain_key`]) with replacement from those with at least one valid pair,
//!   then, inside each drawn terrain, its valid pairs (its frictions × replicates) with
//!   replacement, and takes the median of every ratio drawn. ChaCha8 seeded with
//!   [`BOOTSTRAP_SEED`] makes it reproducible; `null` with fewer than two such terrains.
//! - **`wilcoxon_p`**: two-sided Wilcoxon signed-rank test
//!   ([`robust_stats::wilcoxon_signed_rank`]) of d = S_torque − S_B over the valid pairs: zero
//!   differences dropped, average ranks for ties, the exact null distribution when at most 50
//!   differences remain and none tie, otherwise the normal approximation with tie-corrected
//!   variance and no continuity correction. `wilcoxon_method` (`"exact"` or `"normal"`),
//!   `w_plus`, `w_minus` (rank sums of the positive and negative d) and `n_nonzero` go with it;
//!   all but `n_nonzero` are `null` when no difference is non-zero.
//! - **`torque_wins`**: valid pairs with S_torque < S_B.
//! - **`median_slip_torque_m`**, **`median_slip_baseline_m`**: the median S of each mode over the
//!   valid pairs (`null` without one).
//!
//! The valid pairs enter every statistic in pair-key order, so the output depends only on the
//! rows, not on their order in `runs.csv`.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use super::row::RunRow;

/// The mode every baseline is compared with.
pub const TORQUE_MODE: &str = "torque";

/// The outcome of a run that reached the end of its course.
pub const FINISHED: &str = "finished";

/// Two runs of a pair are comparable when their final positions are closer than this (m).
pub const SAME_END_M: f64 = 0.1;

/// Bootstrap resamples behind `ci95`.
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// Seed of the bootstrap's random stream; fixed so that recomputing `stats.json` from the same
/// rows gives the same interval. Written to `stats.json` as `bootstrap_seed`.
pub const BOOTSTRAP_SEED: u64 = 0x5EED;

/// Confidence level of `ci95`.
pub const CI_LEVEL: f64 = 0.95;

/// The content of `DIR/stats.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// One entry per baseline mode, by mode name.
    pub baselines: BTreeMap<String, BaselineStats>,
    /// [`BOOTSTRAP_SEED`].
    pub bootstrap_seed: u64,
    /// [`BOOTSTRAP_RESAMPLES`].
    pub bootstrap_resamples: usize,
}

/// One baseline mode against `torque`; the [module documentation](self) defines every field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineStats {
    /// Pair keys with a `torque` row and a baseline row.
    pub n_pairs: usize,
    /// Pairs that pass the 0.1 m rule.
    pub valid_pairs: usize,
    /// Pairs where a run did not finish.
    pub invalid_unfinished: usize,
    /// Finished pairs with a non-finite slip or a baseline slip ≤ 0.
    pub invalid_slip: usize,
    /// Remaining pairs whose runs ended [`SAME_END_M`] or more apart.
    pub invalid_apart: usize,
    /// Terrains with at least one valid pair: the bootstrap's outer units.
    pub valid_terrains: usize,
    /// Median of S_torque / S_baseline over the valid pairs.
    pub median_ratio: Option<f64>,
    /// 95 % nested bootstrap interval `[lo, hi]` of `median_ratio`.
    pub ci95: Option<[f64; 2]>,
    /// Two-sided Wilcoxon signed-rank p-value of S_torque − S_baseline.
    pub wilcoxon_p: Option<f64>,
    /// `"exact"` or `"normal"`.
    pub wilcoxon_method: Option<String>,
    /// Rank sum of the pairs where torque slipped more.
    pub w_plus: Option<f64>,
    /// Rank sum of the pairs where torque slipped less.
    pub w_minus: Option<f64>,
    /// Valid pairs whose slips differ.
    pub n_nonzero: usize,
    /// Valid pairs where torque slipped less.
    pub torque_wins: usize,
    /// Median S of the torque runs of the valid pairs (m).
    pub median_slip_torque_m: Option<f64>,
    /// Median S of the baseline runs of the valid pairs (m).
    pub median_slip_baseline_m: Option<f64>,
}

/// Why the rows or the baselines asked for cannot give `stats.json`.
#[derive(Debug, Clone, PartialEq)]
pub enum StatsError {
    /// Two rows of one mode share a pair key, so it is unclear which run to compare.
    DuplicateRun {
        mode: String,
        terrain: String,
        seed: u64,
        friction: f64,
        replicate: u64,
    },
    /// `torque` was listed as a baseline of itself.
    TorqueAsBaseline,
    /// A baseline mode was listed more than once.
    RepeatedBaseline(String),
}

impl fmt::Display for StatsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StatsError::DuplicateRun {
                mode,
                terrain,
                seed,
                friction,
                replicate,
            } => write!(
                f,
                "several `{mode}` runs of terrain {terrain} seed {seed} friction {friction} \
                 replicate {replicate}"
            ),
            StatsError::TorqueAsBaseline => {
                write!(f, "`{TORQUE_MODE}` cannot be a baseline of itself")
            }
            StatsError::RepeatedBaseline(mode) => {
                write!(f, "baseline `{mode}` is listed more than once")
            }
        }
    }
}

impl std::error::Error for StatsError {}

type PairKey = (String, u64, u64, u64);

/// Why a pair is left out of the statistics, or that it is not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Verdict {
    Valid,
    Unfinished,
    Slip,
    Apart,
}

/// The 0.1 m rule, with the reasons checked in the order the module documentation gives.
pub(super) fn verdict(torque: &RunRow, baseline: &RunRow) -> Verdict {
    if torque.outcome != FINISHED || baseline.outcome != FINISHED {
        return Verdict::Unfinished;
    }
    if !torque.total_slip_m.is_finite()
        || !baseline.total_slip_m.is_finite()
        || baseline.total_slip_m <= 0.0
    {
        return Verdict::Slip;
    }
    let [tx, ty, tz] = torque.final_position();
    let [bx, by, bz] = baseline.final_position();
    let apart = ((tx - bx).powi(2) + (ty - by).powi(2) + (tz - bz).powi(2)).sqrt();
    // A non-finite distance fails the comparison too.
    if apart < SAME_END_M {
        Verdict::Valid
    } else {
        Verdict::Apart
    }
}

/// The median of the values, `None` for none.
fn median_of(mut v: Vec<f64>) -> Option<f64> {
    (!v.is_empty()).then(|| robust_stats::median(&mut v))
}

/// Compares each of `baselines` with `torque` over `rows` (all the runs of a campaign); the
/// [module documentation](self) defines the statistics. A baseline without any run gives
/// `n_pairs = 0` and `null` statistics.
pub fn campaign_stats(rows: &[RunRow], baselines: &[&str]) -> Result<Stats, StatsError> {
    for (i, b) in baselines.iter().enumerate() {
        if *b == TORQUE_MODE {
            return Err(StatsError::TorqueAsBaseline);
        }
        if baselines[..i].contains(b) {
            return Err(StatsError::RepeatedBaseline(b.to_string()));
        }
    }

    let mut by_mode: BTreeMap<&str, BTreeMap<PairKey, &RunRow>> = BTreeMap::new();
    for row in rows {
        let runs = by_mode.entry(row.mode.as_str()).or_default();
        if runs.insert(row.pair_key(), row).is_some() {
            return Err(StatsError::DuplicateRun {
                mode: row.mode.clone(),
                terrain: row.terrain.clone(),
                seed: row.seed,
                friction: row.friction,
                replicate: row.replicate,
            });
        }
    }

    let none = BTreeMap::new();
    let torque = by_mode.get(TORQUE_MODE).unwrap_or(&none);
    let baselines = baselines
        .iter()
        .map(|b| {
            let runs = by_mode.get(b).unwrap_or(&none);
            (b.to_string(), baseline_stats(torque, runs))
        })
        .collect();
    Ok(Stats {
        baselines,
        bootstrap_seed: BOOTSTRAP_SEED,
        bootstrap_resamples: BOOTSTRAP_RESAMPLES,
    })
}

/// One baseline's statistics from the torque runs and its runs, both by pair key.
fn baseline_stats(
    torque: &BTreeMap<PairKey, &RunRow>,
    baseline: &BTreeMap<PairKey, &RunRow>,
) -> BaselineStats {
    let mut n_pairs = 0;
    let (mut unfinished, mut slip, mut apart) = (0, 0, 0);
    // Valid pairs as (S_torque, S_baseline), and their ratios grouped by terrain.
    let mut valid: Vec<(f64, f64)> = Vec::new();
    let mut by_terrain: BTreeMap<(String, u64), Vec<f64>> = BTreeMap::new();
    for (key, t) in torque {
        let Some(b) = baseline.get(key) else {
            continue;
        };
        n_pairs += 1;
        match verdict(t, b) {
            Verdict::Valid => {
                let (st, sb) = (t.total_slip_m, b.total_slip_m);
                valid.push((st, sb));
                by_terrain.entry(t.terrain_key()).or_default().push(st / sb);
            }
            Verdict::Unfinished => unfinished += 1,
            Verdict::Slip => slip += 1,
            Verdict::Apart => apart += 1,
        }
    }

    let ratios: Vec<f64> = valid.iter().map(|(st, sb)| st / sb).collect();
    let differences: Vec<f64> = valid.iter().map(|(st, sb)| st - sb).collect();
    let groups: Vec<Vec<f64>> = by_terrain.into_values().collect();
    let ci95 =
        robust_stats::bootstrap_median_ci(&groups, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CI_LEVEL)
            .map(|(lo, hi)| [lo, hi]);
    let wilcoxon = robust_stats::wilcoxon_signed_rank(&differences);
    BaselineStats {
        n_pairs,
        valid_pairs: valid.len(),
        invalid_unfinished: unfinished,
        invalid_slip: slip,
        invalid_apart: apart,
        valid_terrains: groups.len(),
        median_ratio: median_of(ratios),
        ci95,
        wilcoxon_p: wilcoxon.map(|w| w.p_value),
        wilcoxon_method: wilcoxon.map(|w| w.method.as_str().to_owned()),
        w_plus: wilcoxon.map(|w| w.w_plus),
        w_minus: wilcoxon.map(|w| w.w_minus),
        n_nonzero: differences.iter().filter(|d| **d != 0.0).count(),
        torque_wins: valid.iter().filter(|(st, sb)| st < sb).count(),
        median_slip_torque_m: median_of(valid.iter().map(|v| v.0).collect()),
        median_slip_baseline_m: median_of(valid.iter().map(|v| v.1).collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use std::process::Command;

    /// A finished run at the origin; tests change what they need.
    fn run(terrain: &str, seed: u64, friction: f64, mode: &str, slip: f64) -> RunRow {
        RunRow {
            terrain: terrain.to_owned(),
            seed,
            friction,
            mode: mode.to_owned(),
            replicate: 1,
            outcome: FINISHED.to_owned(),
            total_slip_m: slip,
            slip_front_m: slip / 6.0,
            slip_left_front_m: slip / 6.0,
            slip_left_rear_m: slip / 6.0,
            slip_right_front_m: slip / 6.0,
            slip_right_rear_m: slip / 6.0,
            slip_rear_m: slip / 6.0,
            contact_slip_m: slip,
            distance_m: 5.0,
            final_x_m: 5.0,
            final_y_m: 0.0,
            final_z_m: 0.2,
            duration_s: 20.0,
            energy_j: 100.0,
        }
    }

    /// Four valid pairs over three terrains, one unfinished pair, one pair 0.2 m apart and a
    /// torque run without a partner:
    ///
    /// | terrain   | friction | S_torque | S_speed | ratio    | d      |
    /// |-----------|----------|----------|---------|----------|--------|
    /// | type1 / 1 | 0.5      | 1.0      | 2.0     | 0.5      | −1.0   |
    /// | type1 / 1 | 0.8      | 2.0      | 2.5     | 0.8      | −0.5   |
    /// | type1 / 2 | 0.5      | 3.0      | 2.2     | 1.3636…  | +0.8   |
    /// | type2 / 1 | 0.5      | 4.0      | 8.0     | 0.5      | −4.0   |
    /// | type2 / 1 | 0.8      | unfinished speed run                  |
    /// | type1 / 2 | 0.8      | final positions 0.2 m apart           |
    /// | type3 / 1 | 0.5      | torque only                           |
    fn hand_made() -> Vec<RunRow> {
        let mut rows = vec![
            run("type1", 1, 0.5, "torque", 1.0),
            run("type1", 1, 0.5, "speed", 2.0),
            run("type1", 1, 0.8, "torque", 2.0),
            run("type1", 1, 0.8, "speed", 2.5),
            run("type1", 2, 0.5, "torque", 3.0),
            run("type1", 2, 0.5, "speed", 2.2),
            run("type2", 1, 0.5, "torque", 4.0),
            run("type2", 1, 0.5, "speed", 8.0),
            run("type2", 1, 0.8, "torque", 1.0),
            run("type2", 1, 0.8, "speed", 3.0),
            run("type1", 2, 0.8, "torque", 1.0),
            run("type1", 2, 0.8, "speed", 3.0),
            run("type3", 1, 0.5, "torque", 1.0),
        ];
        rows[9].outcome = "time_limit".to_owned();
        rows[11].final_y_m = 0.2;
        // A small offset keeps the pair valid.
        rows[1].final_x_m += 0.05;
        rows[1].final_z_m -= 0.05;
        rows
    }

    #[test]
    fn hand_made_pairs() {
        let stats = campaign_stats(&hand_made(), &["speed"]).unwrap();
        assert_eq!(stats.bootstrap_seed, BOOTSTRAP_SEED);
        assert_eq!(stats.bootstrap_resamples, BOOTSTRAP_RESAMPLES);
        let s = &stats.baselines["speed"];
        assert_eq!(s.n_pairs, 6);
        assert_eq!(s.valid_pairs, 4);
        assert_eq!(
            (s.invalid_unfinished, s.invalid_slip, s.invalid_apart),
            (1, 0, 1)
        );
        assert_eq!(s.valid_terrains, 3);
        // Ratios 0.5, 0.5, 0.8, 1.3636…: median (0.5 + 0.8)/2.
        assert_eq!(s.median_ratio, Some(0.65));
        assert_eq!(s.torque_wins, 3);
        // Slips 1, 2, 3, 4 and 2, 2.2, 2.5, 8.
        assert_eq!(s.median_slip_torque_m, Some(2.5));
        assert_eq!(s.median_slip_baseline_m, Some(2.35));
        // |d| ranks: 0.5 → 1 (−), 0.8 → 2 (+), 1.0 → 3 (−), 4.0 → 4 (−): W+ = 2, W− = 8.
        // Exact with n = 4: W+ ≤ 2 for {}, {1}, {2} of 16 sign patterns, p = 2·3/16.
        assert_eq!(s.n_nonzero, 4);
        assert_eq!((s.w_plus, s.w_minus), (Some(2.0), Some(8.0)));
        assert_eq!(s.wilcoxon_method.as_deref(), Some("exact"));
        assert_eq!(s.wilcoxon_p, Some(0.375));
        let [lo, hi] = s.ci95.unwrap();
        assert!(
            (0.5..=0.65).contains(&lo) && (0.65..=3.0 / 2.2).contains(&hi),
            "{lo} {hi}"
        );
        // Row order does not matter.
        let mut reversed = hand_made();
        reversed.reverse();
        assert_eq!(campaign_stats(&reversed, &["speed"]).unwrap(), stats);
    }

    #[test]
    fn invalid_slips_zero_differences_and_a_single_terrain() {
        let mut rows = vec![
            run("t", 0, 0.5, "torque", 1.0),
            run("t", 0, 0.5, "speed", 1.0),
            run("t", 0, 0.6, "torque", 1.0),
            run("t", 0, 0.6, "speed", 0.0),
            run("t", 0, 0.7, "torque", f64::NAN),
            run("t", 0, 0.7, "speed", 1.0),
            run("t", 0, 0.8, "torque", 0.5),
            run("t", 0, 0.8, "speed", 1.0),
            run("t", 0, 0.9, "torque", 1.0),
            run("t", 0, 0.9, "speed", 1.0),
        ];
        rows[9].final_x_m = f64::NAN;
        let s = &campaign_stats(&rows, &["speed"]).unwrap().baselines["speed"];
        assert_eq!(s.n_pairs, 5);
        assert_eq!((s.valid_pairs, s.invalid_slip, s.invalid_apart), (2, 2, 1));
        // One zero difference is dropped from the test; one terrain gives no interval.
        assert_eq!(s.n_nonzero, 1);
        assert_eq!(
            (s.w_plus, s.w_minus, s.wilcoxon_p),
            (Some(0.0), Some(1.0), Some(1.0))
        );
        assert_eq!(s.valid_terrains, 1);
        assert_eq!(s.ci95, None);
        assert_eq!(s.median_ratio, Some(0.75));
        assert_eq!(s.torque_wins, 1);

        // Only equal slips: no test at all.
        let s = &campaign_stats(&rows[..2], &["speed"]).unwrap().baselines["speed"];
        assert_eq!((s.valid_pairs, s.n_nonzero), (1, 0));
        assert_eq!(
            (s.wilcoxon_p, s.w_plus, s.wilcoxon_method.as_deref()),
            (None, None, None)
        );
    }

    #[test]
    fn a_baseline_without_runs_is_empty_not_an_error() {
        let stats = campaign_stats(&hand_made(), &["speed", "fixed"]).unwrap();
        let s = &stats.baselines["fixed"];
        assert_eq!((s.n_pairs, s.valid_pairs, s.valid_terrains), (0, 0, 0));
        assert_eq!((s.median_ratio, s.ci95, s.wilcoxon_p), (None, None, None));
        assert_eq!(s.median_slip_torque_m, None);
    }

    #[test]
    fn errors() {
        let mut rows = hand_made();
        rows.push(run("type1", 1, 0.8, "speed", 9.0));
        let err = campaign_stats(&rows, &["speed"]).unwrap_err();
        assert_eq!(
            err,
            StatsError::DuplicateRun {
                mode: "speed".to_owned(),
                terrain: "type1".to_owned(),
                seed: 1,
                friction: 0.8,
                replicate: 1,
            }
        );
        assert!(err.to_string().contains("friction 0.8"), "{err}");
        assert_eq!(
            campaign_stats(&hand_made(), &["torque"]),
            Err(StatsError::TorqueAsBaseline)
        );
        assert_eq!(
            campaign_stats(&hand_made(), &["speed", "speed"]),
            Err(StatsError::RepeatedBaseline("speed".to_owned()))
        );
    }

    #[test]
    fn json_shape() {
        let stats = campaign_stats(&hand_made(), &["speed", "fixed"]).unwrap();
        let json = serde_json::to_value(&stats).unwrap();
        let top: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        assert_eq!(top, ["baselines", "bootstrap_resamples", "bootstrap_seed"]);
        assert_eq!(json["bootstrap_seed"], BOOTSTRAP_SEED);
        let speed = &json["baselines"]["speed"];
        assert!(speed["ci95"].as_array().is_some_and(|a| a.len() == 2));
        assert_eq!(speed["wilcoxon_method"], "exact");
        assert_eq!(speed["median_ratio"], 0.65);
        assert!(json["baselines"]["fixed"]["ci95"].is_null());
        assert!(json["baselines"]["fixed"]["median_ratio"].is_null());
        let back: Stats = serde_json::from_value(json).unwrap();
        assert_eq!(back, stats);
    }

    /// splitmix64: a tiny deterministic stream for the fixture.
    struct Stream(u64);

    impl Stream {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A campaign of 6 terrains × 3 frictions × 4 replicates: `speed` on replicates 1–2 only
    /// (exact test), `fixed` everywhere (n > 50, normal approximation) and `coarse` with slips
    /// on the torque runs' 0.25 m grid (ties and zero differences). Among each baseline's runs,
    /// in order, every 13th (from the 6th) falls off, every 11th (from the 4th) ends 0.15 m to
    /// the side, and every 29th (from the 8th) has a non-finite slip.
    fn fixture() -> Vec<RunRow> {
        let mut rng = Stream(11);
        let mut rows = Vec::new();
        let mut counters: BTreeMap<&str, usize> = BTreeMap::new();
        for terrain in ["type1", "type2", "type3"] {
            for seed in 1..=2 {
                for friction in [0.4, 0.6, 0.9] {
                    for replicate in 1..=4 {
                        let torque_slip = 1.0 + 0.25 * (rng.next() * 12.0).floor();
                        let mut r = run(terrain, seed, friction, "torque", torque_slip);
                        r.replicate = replicate;
                        r.final_x_m += 0.01 * rng.next();
                        rows.push(r);
                        for mode in ["speed", "fixed", "coarse"] {
                            if mode == "speed" && replicate > 2 {
                                continue;
                            }
                            let slip = if mode == "coarse" {
                                1.0 + 0.25 * (rng.next() * 12.0).floor()
                            } else {
                                torque_slip * (0.6 + rng.next())
                            };
                            let mut r = run(terrain, seed, friction, mode, slip);
                            r.replicate = replicate;
                            r.final_x_m += 0.01 * rng.next();
                            let i = counters.entry(mode).or_default();
                            if *i % 13 == 5 {
                                r.outcome = "fell_off".to_owned();
                            } else if *i % 11 == 3 {
                                r.final_y_m = 0.15;
                            } else if *i % 29 == 7 {
                                r.total_slip_m = f64::NAN;
                            }
                            *i += 1;
                            rows.push(r);
                        }
                    }
                }
            }
        }
        rows
    }

    #[test]
    fn fixture_covers_both_test_methods() {
        let stats = campaign_stats(&fixture(), &["speed", "fixed", "coarse"]).unwrap();
        let method = |b: &str| stats.baselines[b].wilcoxon_method.clone().unwrap();
        assert_eq!(method("speed"), "exact");
        assert_eq!(method("fixed"), "normal");
        assert_eq!(method("coarse"), "normal");
        let coarse = &stats.baselines["coarse"];
        assert!(
            coarse.n_nonzero < coarse.valid_pairs,
            "some zero differences"
        );
        for s in stats.baselines.values() {
            assert!(
                s.invalid_unfinished > 0 && s.invalid_slip > 0 && s.invalid_apart > 0,
                "{s:?}"
            );
            assert!(s.ci95.is_some());
        }
        assert!(stats.baselines["fixed"].n_nonzero > robust_stats::EXACT_MAX_N);
    }

    /// Runs `scripts/check_campaign_stats.py` on the fixture: it must agree with
    /// [`campaign_stats`], and it must catch a tampered `stats.json`.
    #[test]
    fn python_checker_agrees() {
        let python = Command::new("python3").arg("--version").output();
        if !python.is_ok_and(|o| o.status.success()) {
            assert!(
                std::env::var("ROVER_REQUIRE_PYTHON_MCAP").as_deref() != Ok("1"),
                "python3 is missing and ROVER_REQUIRE_PYTHON_MCAP=1"
            );
            println!("skipping the stats.json check: python3 is missing");
            return;
        }
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_campaign_stats.py");
        // Removed when dropped, also when the test fails.
        let scratch = tempfile::tempdir().unwrap();
        let dir = scratch.path();
        let rows = fixture();
        super::super::write_csv(&dir.join("runs.csv"), &rows).unwrap();
        let stats = campaign_stats(&rows, &["speed", "fixed", "coarse"]).unwrap();
        let write_stats = |s: &Stats| {
            std::fs::write(
                dir.join("stats.json"),
                serde_json::to_string_pretty(s).unwrap(),
            )
            .unwrap()
        };
        let check = || {
            let out = Command::new("python3")
                .arg(&script)
                .arg(dir)
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&out.stdout).into_owned()
                + &String::from_utf8_lossy(&out.stderr);
            (out.status.code(), text)
        };

        write_stats(&stats);
        let (code, text) = check();
        assert_eq!(code, Some(0), "{text}");
        assert!(
            text.contains("stats.json agrees with runs.csv (3 baselines)"),
            "{text}"
        );

        let mut tampered = stats.clone();
        let fixed = tampered.baselines.get_mut("fixed").unwrap();
        fixed.median_ratio = fixed.median_ratio.map(|m| m * (1.0 + 1e-6));
        fixed.torque_wins += 1;
        let speed = tampered.baselines.get_mut("speed").unwrap();
        speed.wilcoxon_p = speed.wilcoxon_p.map(|p| p * 0.5);
        speed.ci95 = Some([10.0, 11.0]);
        write_stats(&tampered);
        let (code, text) = check();
        assert_eq!(code, Some(1), "{text}");
        for field in ["median_ratio", "torque_wins", "wilcoxon_p", "ci95"] {
            assert!(
                text.contains(field),
                "no {field} mismatch reported:\n{text}"
            );
        }
    }
}
